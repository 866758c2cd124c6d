"""FMU slave ``Afsbsmc``: the plain block ``controllers.smc.Afsbsmc`` behind FMI 2.0 co-simulation."""
from fmus.base import BlockSlave, keep_module_alive
from controllers.smc import Afsbsmc as _Block


class Afsbsmc(BlockSlave):
    block_class = _Block


keep_module_alive(globals())
