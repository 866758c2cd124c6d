"""FMU slave ``WmrPlant``: the plain block ``plant.WmrPlant`` behind FMI 2.0 co-simulation."""
from fmus.base import BlockSlave, keep_module_alive
from plant import WmrPlant as _Block


class WmrPlant(BlockSlave):
    block_class = _Block


keep_module_alive(globals())
