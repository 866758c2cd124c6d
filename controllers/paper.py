"""The paper's experiment, in one place: how long, how finely, and from when on the
chattering is measured. Everything that defaults to the paper's numbers (the presets'
``[experiment]``, ``paper``, ``compare``, the metrics' window, the built-in blocks'
default experiment) reads them from here."""

__all__ = ["START", "STOP", "STEP", "T_SETTLE", "EXPERIMENT"]

START = 0.0      # [s]  the paper's simulations start at t = 0
STOP = 160.0     # [s]  section 6: 160 s, two laps of the eight
STEP = 0.005     # [s]  the communication step h of the Simulink diagram
T_SETTLE = 20.0  # [s]  start of the chattering window: after the initial transient

#: the paper's experiment as a block declares it (``blocks.Block.DEFAULT_EXPERIMENT``)
EXPERIMENT = {"start": START, "stop": STOP, "step": STEP}
