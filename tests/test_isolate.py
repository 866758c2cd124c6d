"""Process isolation (``--isolate``): each FMU in a child process, the same numbers as
without it, and a crash inside an FMU (SIGSEGV, SIGABRT, SIGBUS) one line naming the
instance, the signal, the call and the time, with the rows before it kept."""
import numpy as np
import pytest

from orchestrator.errors import SimulationError
from orchestrator.formation.builder import preset
from orchestrator.networks.network import Network
from orchestrator.running.master import RunOptions, simulate


def test_isolated_units_give_the_same_rows_bit_for_bit(fmu_paths):
    net = preset("kinematic")
    net.experiment.stop = 0.5
    plain = simulate(net)
    isolated = simulate(net, options=RunOptions(isolate=True))
    assert isolated.rows.shape == (101, plain.rows.shape[1])
    np.testing.assert_array_equal(isolated.rows, plain.rows)


def crashing(fmu, mode):
    net = Network(name="crash")
    net.experiment.start, net.experiment.stop, net.experiment.step = 0.0, 1.0, 0.1
    net.add("reference", "EightTrajectory")
    net.add("good", str(fmu), mode=0.0)
    net.add("bad", str(fmu), mode=float(mode), t_fault=0.5)
    net.connect("reference.x", "good.u")
    net.connect("good.y", "bad.u")
    return net


@pytest.mark.parametrize("mode, signal_name", [(6, "SIGSEGV"), (7, "SIGABRT"), (8, "SIGBUS")])
def test_a_crash_inside_an_fmu_is_one_line_and_the_rows_are_kept(faulty_fmu, fmu_paths,
                                                                 mode, signal_name):
    with pytest.raises(SimulationError) as info:
        simulate(crashing(faulty_fmu, mode), options=RunOptions(isolate=True))
    message = str(info.value)
    assert message == (f"instance 'bad' (Faulty.fmu): the FMU's process was killed by "
                       f"{signal_name} during fmi2DoStep at t = 0.5 s (run with --isolate, "
                       "so only that process ended)")
    rows = info.value.result.rows
    assert len(rows) == 6 and rows[-1, 0] == pytest.approx(0.5)
    assert info.value.result.status == "failed"
