"""FMU slave ``EightTrajectory``: the plain block ``controllers.reference.EightTrajectory`` behind FMI 2.0 co-simulation."""
from fmus.base import BlockSlave, keep_module_alive
from controllers.reference import EightTrajectory as _Block


class EightTrajectory(BlockSlave):
    block_class = _Block


keep_module_alive(globals())
