"""``--stepping jacobi`` as libcosim's fixed-step algorithm steps a system: on
libcosim's own demo (tests/data/libcosim/demo: OSP's crane controller and
knuckle-boom crane, whose model descriptions declare no output dependencies) and on a
loop of C FMUs with direct feed-through, every row equal to libcosim's, the row at
t = 0 included (the outputs after libcosim's initialization iterations)."""
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from orchestrator.files.csv import read_csv
from orchestrator.running.peers import run_in_child
from thirdparty import typed_fmu

DEMO = Path(__file__).parent / "data" / "libcosim" / "demo" / "demo.ssp"
DEMO_STOP = 0.2                      # 2000 steps of the SSP's 1e-4 s
RTOL = 1e-12


def libcosim_rows(ssp, stop, step, out):
    pytest.importorskip("libcosimpy")
    run_in_child("libcosim", ssp, stop, step, out, timeout=300)
    return read_csv(out / "results.csv")


def assert_equal_rows(ours, theirs):
    """Every column of ``theirs`` (libcosim records Real outputs) equal in ``ours`` to
    ``RTOL`` of the larger magnitude, at every row; the time to rounding (the peer's
    recorder scales nanoseconds by 1e-9, libcosim's units get the count over 1e9)."""
    ocols, orows = ours
    cols, rows = theirs
    assert orows.shape[0] == rows.shape[0]
    np.testing.assert_allclose(orows[:, 0], rows[:, 0], rtol=0, atol=1e-15)
    for c in cols[1:]:
        a, b = orows[:, ocols.index(c)], rows[:, cols.index(c)]
        scale = np.maximum(np.abs(a), np.abs(b))
        bad = np.nonzero(np.abs(a - b) > RTOL * scale)[0]
        assert not len(bad), (f"{c} at row {bad[0]}: ours {a[bad[0]]!r}, libcosim "
                              f"{b[bad[0]]!r}")


def test_libcosims_demo_steps_with_jacobi_equal_to_libcosim_from_its_initialised_row(
        tmp_path, capsys):
    theirs = libcosim_rows(DEMO, DEMO_STOP, 1e-4, tmp_path / "lc")
    code, _, err = run_cli(capsys, "run", DEMO, "--stepping", "jacobi", "--stop",
                           str(DEMO_STOP), "--out", tmp_path / "ours", "--quiet")
    assert code == 0, err
    ours = read_csv(tmp_path / "ours" / "results.csv")
    assert_equal_rows(ours, theirs)
    cols, rows = ours
    first = dict(zip(cols, rows[0]))
    # the initialised values, not zeros: the controller's 353,429 and the crane's 69
    assert first["CraneController.p_Crane.e[2]"] == pytest.approx(353429.17352885124)
    assert first["KnuckleBoomCrane.Act_Limits[1]"] == 69.0


def test_libcosims_demo_at_zero_delay_is_refused_naming_both_ways_out(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", DEMO, "--stop", "0.01", "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1
    assert ("CraneController, KnuckleBoomCrane declare no output dependencies, so by FMI "
            "every output depends on every input at the same time point; pass --stepping "
            "jacobi") in err
    assert "--algebraic-loops iterate" in err


def test_info_of_libcosims_demo_prints_the_network_and_its_loop(capsys):
    code, out, err = run_cli(capsys, "info", DEMO)
    assert code == 0, err
    assert "CraneController.p_Crane.e[1] -> KnuckleBoomCrane.p_Crane.e[1]  (Real)" in out
    assert "algebraic loop of CraneController, KnuckleBoomCrane: " in out
    assert "pass --stepping jacobi" in out


def test_a_loop_of_c_fmus_with_direct_feed_through_steps_with_jacobi_equal_to_libcosim(
        tmp_path):
    """A.y_ft = 2 A.u_r + A.x feeds B.u_r and B.y_ft feeds A.u_r: a loop of variables
    that zero-delay stepping refuses; Jacobi steps it as libcosim does."""
    from orchestrator.networks.network import Network
    from orchestrator.networks.ssp import export_ssp
    from orchestrator.running.master import simulate
    fmu = typed_fmu(tmp_path / "fmus")
    net = Network(name="loop")
    net.experiment.stop, net.experiment.step = 2.0, 0.1
    net.add("A", str(fmu), gain=0.5, offset=3)
    net.add("B", str(fmu), gain=-0.25, offset=-1)
    for src, dst in [("A.y_ft", "B.u_r"), ("B.y_ft", "A.u_r"), ("B.x", "A.u_late"),
                     ("A.count", "B.n_i")]:
        net.connect(src, dst)
    net.stepping = "jacobi"             # what export_ssp checks the loop for
    ssp = export_ssp(net, tmp_path / "loop.ssp")
    theirs = libcosim_rows(ssp, 2.0, 0.1, tmp_path / "lc")
    r = simulate(net, stepping="jacobi")
    assert_equal_rows((["time"] + r.columns, r.rows), theirs)
    assert r.rows[-1, 1 + r.columns.index("A.y_ft")] != r.rows[0, 1 + r.columns.index("A.y_ft")]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """A short run of the demo, whose every column name has brackets."""
    from orchestrator.cli import main
    out = tmp_path_factory.mktemp("demo") / "run"
    assert main(["run", str(DEMO), "--stepping", "jacobi", "--stop", "0.01", "--out",
                 str(out), "--quiet"]) == 0
    return out


def test_a_run_of_the_demo_plots_with_no_arguments(demo_run, capsys):
    code, out, err = run_cli(capsys, "plot", demo_run)
    assert code == 0, err
    assert out.strip().endswith("variables.png")


def test_a_bracketed_name_is_that_variable_wherever_a_user_names_one(demo_run, tmp_path,
                                                                     capsys):
    from orchestrator.running.recorder import select_columns
    from orchestrator.analysis.plots import load_run
    cols = list(load_run(demo_run).columns)
    assert select_columns(cols, ["CraneController.p_Crane.e[1]"]) == [
        "CraneController.p_Crane.e[1]"]
    # a name that is no column stays a glob: [23] is one character of 2 and 3
    assert select_columns(cols, ["CraneController.p_Crane.e?[23]?"]) == [
        "CraneController.p_Crane.e[2]", "CraneController.p_Crane.e[3]"]
    out = tmp_path / "one"
    code, _, err = run_cli(capsys, "run", DEMO, "--stepping", "jacobi", "--stop", "0.01",
                           "--out", out, "--quiet", "--output-variables",
                           "CraneController.p_Crane.e[1]")
    assert code == 0, err
    assert read_csv(out / "results.csv")[0] == ["time", "CraneController.p_Crane.e[1]"]
    code, _, err = run_cli(capsys, "plot", demo_run, "KnuckleBoomCrane.p_Crane.f[1]",
                           "--out", tmp_path / "fig")
    assert code == 0, err
    code, _, err = run_cli(capsys, "run", DEMO, "--stepping", "jacobi", "--stop", "0.01",
                           "--out", tmp_path / "lim", "--quiet", "--limit",
                           "CraneController.p_Crane.e[2]=1")
    assert code == 1 and "--limit CraneController.p_Crane.e[2]=1: CraneController." in err
