/* The Python loader of formation-cosim's FMUs (docs/interop.md, "A native host").

   pythonfmu's bridge (the FMU's real library, shipped beside this one as
   libpythonfmu-export.so) leaves the Python C API to the host process. This library is
   the FMU's binary: on the first fmi2Instantiate / fmi3Instantiate* it makes sure a
   CPython 3 shared library is loaded with its symbols global, then loads the bridge
   and forwards every FMI call to it. A host that has Python loaded already (fmpy,
   libcosimpy) is used as it is. */
#ifndef FCOSIM_LOADER_H
#define FCOSIM_LOADER_H

#include <stddef.h>

/* the environment variable naming a CPython 3 shared library to load */
#define FCOSIM_ENV_LIBPYTHON "FORMATION_COSIM_LIBPYTHON"

/* fmus/build.py, where each of these is written once, defines them when it compiles:
   FCOSIM_RECORD, the file under resources/ holding the answer of ask_python.py run by
   the interpreter the FMU was built with; FCOSIM_BRIDGE, pythonfmu's bridge beside this
   library in binaries/<platform>/; FCOSIM_ASK_PYTHON, the text of ask_python.py */
#if !defined(FCOSIM_RECORD) || !defined(FCOSIM_BRIDGE) || !defined(FCOSIM_ASK_PYTHON)
#error "compile the loader with fmus/build.py: it defines FCOSIM_RECORD, FCOSIM_BRIDGE, FCOSIM_ASK_PYTHON"
#endif

/* Load Python (unless the host has it) and the bridge, once per process; fill
   table[k] with the bridge's function names[k]. resources is the FMU's resource
   location as the host gave it (a file: URI or a path; may be NULL). Returns 0 when the
   bridge is loaded. Otherwise nonzero, and why holds one line saying what was searched
   and how to point the FMU at a Python. When this call loaded Python itself, note
   says which one (else it is empty). */
int fcosim_load(const char *resources, const char *const names[], void *table[],
                size_t n, char *why, size_t nwhy, char *note, size_t nnote);

/* 1 once fcosim_load has succeeded in this process */
int fcosim_loaded(void);

#endif
