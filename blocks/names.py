"""The one "did you mean" of every refusal of a name: commands, options, presets,
controllers, blocks, instances.

A typo gets the closest known name, as git (``git: 'rn' is not a git command ... The
most similar command is``) and pip (``maybe you meant "install"``) answer, by
``difflib.get_close_matches``: the refusal stays one line, the hint at its end.

>>> did_you_mean("kinematc", ["kinematic", "disturbed", "v6"])
"; did you mean 'kinematic'?"
>>> did_you_mean("zzz", ["kinematic", "disturbed"])
''
"""
from __future__ import annotations

import difflib
from typing import Iterable

__all__ = ["did_you_mean", "closest"]

#: how alike a typo and a name must be (difflib's ratio; its own default)
CUTOFF = 0.6


def closest(name: str, known: Iterable[str]) -> str:
    """The known name closest to ``name`` (compared without case), or ``""``."""
    known = [str(k) for k in known]
    lower = {k.lower(): k for k in known}
    found = difflib.get_close_matches(str(name).lower(), list(lower), n=1, cutoff=CUTOFF)
    return lower[found[0]] if found else ""


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``"; did you mean 'NAME'?"`` for the known name closest to ``name``, to end a
    refusal's line with; ``""`` when none is close."""
    match = closest(name, known)
    return f"; did you mean {match!r}?" if match and match != name else ""
