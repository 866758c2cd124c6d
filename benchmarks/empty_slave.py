"""The FMI floor: a pythonfmu slave that does next to nothing. One Real input ``u``,
one Real output ``y``; ``do_step`` sets ``y`` to the time reached, so that a master
wired through ``u`` sees a new value every step and cannot leave a set out.
``benchmarks/bench.py`` builds it and times fmpy's raw ``fmi2SetReal``/``fmi2GetReal``/
``fmi2DoStep`` on it."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Real

from fmus.base import keep_module_alive


class Empty(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = current_time + step_size
        return True


keep_module_alive(globals())
