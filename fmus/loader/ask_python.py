"""Three lines about the Python that runs this script: its CPython shared library (an
empty line for a Python without one), its ``sys.base_prefix`` and its executable.

The Python loader asks this twice (``docs/interop.md``): ``fmus/build.py`` asks the
interpreter that builds an FMU and stores the answer in the FMU as
``resources/formation_cosim_python.txt``; ``loader.c`` runs this file (compiled in) with
the ``python3`` on the host's ``PATH`` when that record does not load. Kept to what
Python 2.7 and every Python 3 can run."""
import os
import sys
import sysconfig


def answer():
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    names = [sysconfig.get_config_var(key) or "" for key in ("INSTSONAME", "LDLIBRARY")]
    found = [os.path.join(libdir, name) for name in names
             if name.startswith("libpython") and os.path.isfile(os.path.join(libdir, name))]
    home = sys.base_prefix if hasattr(sys, "base_prefix") else sys.prefix
    return "%s\n%s\n%s\n" % (found[0] if found else "", home, sys.executable)


if __name__ == "__main__":
    sys.stdout.write(answer())
