"""FMU slave ``Sbsmc``: the plain block ``controllers.smc.Sbsmc`` behind FMI 2.0 co-simulation."""
from fmus.base import BlockSlave, keep_module_alive
from controllers.smc import Sbsmc as _Block


class Sbsmc(BlockSlave):
    block_class = _Block


keep_module_alive(globals())
