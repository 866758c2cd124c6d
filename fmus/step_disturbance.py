"""FMU slave ``StepDisturbance``: the plain block ``controllers.disturbance.StepDisturbance`` behind FMI 2.0 co-simulation."""
from fmus.base import BlockSlave, keep_module_alive
from controllers.disturbance import StepDisturbance as _Block


class StepDisturbance(BlockSlave):
    block_class = _Block


keep_module_alive(globals())
