"""A user's block file with blocks that fail on purpose, for the tests (never shipped):
each is the AFSBSMC controller, so that it fits a formation's controller slot
(``--swap j_ctrl=faults.py:Hang``), with one fault from ``t_fault`` on.

- ``Hang``: its step never returns (a hung model); it first writes its process id
  into the file named by the environment variable ``HANG_MARKER``, if set, so that a
  test knows the hang has begun and which process hangs;
- ``BadOutputs``: its ``outputs()`` returns one value too few (``mode`` 1), one too
  many (2), or a string for ``omega`` (3).
"""
import os
import time

from blocks import Param
from controllers import Afsbsmc


class Hang(Afsbsmc):
    """AFSBSMC whose step from ``t_fault`` on never returns."""
    PARAMETERS = Afsbsmc.PARAMETERS + (
        Param("t_fault", 0.5, "s", "time from which the step hangs"),)

    def _advance(self, t, h):
        if t + 1e-12 >= self.t_fault:
            marker = os.environ.get("HANG_MARKER")
            if marker:
                with open(marker, "w") as fh:
                    fh.write(str(os.getpid()))
            while True:
                time.sleep(1.0)
        super()._advance(t, h)


class BadOutputs(Afsbsmc):
    """AFSBSMC whose outputs from ``t_fault`` on are the wrong number or type."""
    PARAMETERS = Afsbsmc.PARAMETERS + (
        Param("t_fault", 0.5, "s", "time from which the outputs are wrong"),
        Param("mode", 1.0, "1", "1 a value too few, 2 a value too many, 3 a string"))

    def _reset(self, start_time):
        super()._reset(start_time)
        self.t = start_time

    def _evaluate(self):
        out = super()._evaluate()
        if self.t + 1e-12 < self.t_fault:
            return out
        if self.mode == 1:
            return out[:-1]
        if self.mode == 2:
            return out + (0.0,)
        return (out[0], "fast") + out[2:]

    def _advance(self, t, h):
        super()._advance(t, h)
        self.t = t + h
