"""The disk recorder: chosen columns, every n-th row and the last, three formats that
read back exactly, and metric columns kept whole whatever is chosen for the file."""
import numpy as np
import pytest

from orchestrator.errors import NetworkError
from orchestrator.running.recorder import DiskRecorder, select_columns
from orchestrator.running.store import OutputFolder

COLUMNS = ["i.x", "i.y", "j_ctrl.e_L", "k_ctrl.e_L", "j_ctrl.v"]


def rows(n=1001, seed=0):
    r = np.random.default_rng(seed).normal(size=(n, 1 + len(COLUMNS)))
    r[:, 0] = np.arange(n) * 0.005
    r[:, 3] = np.arange(n)            # an integral column must come back exactly
    return r


def record(tmp_path, fmt, chunks=(1, 63, 400, 537), **kw):
    data = rows(sum(chunks))
    folder = OutputFolder(tmp_path / fmt).open()
    rec = DiskRecorder(folder, COLUMNS, fmt=fmt, metric_columns=["j_ctrl.e_L", "time"], **kw)
    start = 0
    for n in chunks:
        rec.rows(data[start:start + n])
        start += n
    metric = rec.column("j_ctrl.e_L").copy()
    path = rec.close()
    folder.close()
    return data, path, metric


def read(path, fmt):
    if fmt == "csv":
        from fmpy.util import read_csv
        d = read_csv(str(path))
        return list(d.dtype.names), np.column_stack([d[n] for n in d.dtype.names])
    if fmt == "parquet":
        import pyarrow.parquet as pq
        t = pq.read_table(path)
        return t.column_names, np.column_stack([t[c].to_numpy() for c in t.column_names])
    z = np.load(path)
    names = ["time"] + [n for n in z.files if n != "time"]
    return names, np.column_stack([z[n] for n in names])


@pytest.mark.parametrize("fmt", ["csv", "parquet", "npz"])
def test_every_format_reads_back_bit_for_bit(tmp_path, fmt):
    data, path, _ = record(tmp_path, fmt)
    assert path.name == f"results.{fmt}"
    names, back = read(path, fmt)
    assert names[0] == "time" and sorted(names[1:]) == sorted(COLUMNS)
    order = [0] + [1 + COLUMNS.index(n) for n in names[1:]]
    np.testing.assert_array_equal(back, data[:, order])
    assert not [p for p in path.parent.iterdir() if ".partial" in p.name]


@pytest.mark.parametrize("fmt", ["csv", "parquet", "npz"])
def test_interval_keeps_every_nth_row_and_the_last_and_metrics_keep_all(tmp_path, fmt):
    data, path, metric = record(tmp_path, fmt, interval=7,
                                variables=["*_ctrl.e_L"])
    names, back = read(path, fmt)
    assert names == ["time", "j_ctrl.e_L", "k_ctrl.e_L"]
    expect = list(range(0, len(data), 7))
    if expect[-1] != len(data) - 1:
        expect.append(len(data) - 1)
    np.testing.assert_array_equal(back[:, 0], data[expect, 0])
    np.testing.assert_array_equal(back[:, 2], data[expect, 4])
    np.testing.assert_array_equal(metric, data[:, 3])      # all 1001 rows


def test_a_pattern_that_matches_nothing_is_refused_naming_it():
    assert select_columns(COLUMNS, ["i.*"]) == ["i.x", "i.y"]
    assert select_columns(COLUMNS, []) == COLUMNS
    with pytest.raises(NetworkError, match=r"--output-variables 'q\.\*': matches no output"):
        select_columns(COLUMNS, ["q.*"])


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_an_interval_that_is_not_a_whole_number_is_refused(tmp_path, bad):
    with OutputFolder(tmp_path / "o") as folder:
        with pytest.raises(NetworkError, match="--output-interval"):
            DiskRecorder(folder, COLUMNS, interval=bad)


@pytest.mark.parametrize("fmt", ["csv", "parquet", "npz"])
def test_rows_inside_a_whole_window_are_all_kept_and_every_nth_elsewhere(tmp_path, fmt):
    data, path, _ = record(tmp_path, fmt, interval=10, whole=[(1.0, 1.5)])
    _, back = read(path, fmt)
    t = data[:, 0]
    keep = (np.arange(len(data)) % 10 == 0) | ((t >= 1.0 - 1e-9) & (t <= 1.5 + 1e-9))
    keep[-1] = True
    np.testing.assert_array_equal(back[:, 0], t[keep])
    assert np.count_nonzero((back[:, 0] >= 1.0) & (back[:, 0] <= 1.5)) == 101


FORMATION = {"reference": "reference", "leader": "i", "followers": {"j": "i"},
             "controllers": {"i": "i_ctrl", "j": "j_ctrl"}}
OUTPUTS = ["reference.x", "reference.y", "reference.theta", "reference.v", "disturbance.rho",
           "i.x", "i.y", "i.theta", "j.x", "j.y", "j.theta", "i_ctrl.v", "i_ctrl.L",
           "i_ctrl.e1", "j_ctrl.v", "j_ctrl.omega", "j_ctrl.e_L", "j_ctrl.sigma1", "j_ctrl.Psi"]


def recorded(record, variables, interval, outputs, info, t0, t_end, t_settle):
    """What a run records: the recorder's choice on the formation's suggestion (the
    formation annotation's ``recording`` hook), as ``run_into`` asks for it."""
    from orchestrator.formation.reader import recording as suggestion
    from orchestrator.running.recorder import recording
    s = None if info is None else suggestion(info, outputs, t0, t_end, t_settle)
    return recording(record, variables, interval, s)


def test_a_formation_records_the_readers_columns_every_10th_row_by_default():
    variables, interval, whole = recorded("reader", [], None, OUTPUTS, FORMATION,
                                           0.0, 160.0, 20.0)
    assert select_columns(OUTPUTS, variables) == [
        "reference.x", "reference.y", "reference.theta", "i.x", "i.y", "i.theta", "j.x",
        "j.y", "j.theta", "i_ctrl.v", "j_ctrl.v", "j_ctrl.omega", "j_ctrl.e_L",
        "j_ctrl.sigma1"]
    assert (interval, whole) == (10, [(20.0, 20.5)])
    # a short run keeps its first half second whole; an explicit interval is kept
    assert recorded("reader", [], 4, OUTPUTS, FORMATION, 0.0, 5.0, 20.0)[1:] == (
        4, [(0.0, 0.5)])


def test_record_all_and_a_network_without_a_formation_record_every_output():
    assert recorded("all", [], None, OUTPUTS, FORMATION, 0.0, 160.0, 20.0) == ([], 1, [])
    assert recorded("reader", [], None, OUTPUTS, None, 0.0, 160.0, 20.0) == ([], 1, [])
    # --output-variables chooses exactly, at every row
    assert recorded("reader", ["j_ctrl.*"], None, OUTPUTS, FORMATION,
                     0.0, 160.0, 20.0) == (["j_ctrl.*"], 1, [])
    with pytest.raises(NetworkError, match="--record all and --output-variables"):
        recorded("all", ["i.x"], None, OUTPUTS, FORMATION, 0.0, 160.0, 20.0)
    with pytest.raises(NetworkError, match="--record 'some'"):
        recorded("some", [], None, OUTPUTS, FORMATION, 0.0, 160.0, 20.0)


def test_a_column_name_with_glob_characters_is_recorded_as_itself():
    """A controller instance named ``ctrl[j]``: as a glob, ``ctrl[j].v`` would match
    ``ctrlj.v`` and not itself."""
    outputs = ["reference.x", "i.x", "j.x", "ctrl[j].v", "ctrlj.v"]
    formation = dict(FORMATION, controllers={"i": "i_ctrl", "j": "ctrl[j]"})
    variables, _, _ = recorded("reader", [], None, outputs, formation, 0.0, 160.0, 20.0)
    assert select_columns(outputs, variables) == ["reference.x", "i.x", "j.x", "ctrl[j].v"]


def test_a_robot_driven_through_another_block_keeps_its_controllers_columns_too():
    """The obstacles preset: ROBOT_avoid drives the robot, ROBOT_ctrl (whose errors the
    metrics read) feeds it."""
    outputs = ["reference.x", "i.x", "j.x", "i_avoid.v", "i_avoid.clearance", "j_avoid.v",
               "i_ctrl.v", "j_ctrl.e_L", "j_ctrl.e1"]
    formation = dict(FORMATION, controllers={"i": "i_avoid", "j": "j_avoid"})
    variables, _, _ = recorded("reader", [], None, outputs, formation, 0.0, 160.0, 20.0)
    assert select_columns(outputs, variables) == [
        "reference.x", "i.x", "j.x", "i_avoid.v", "j_avoid.v", "i_ctrl.v", "j_ctrl.e_L"]


def test_an_interval_of_zero_is_refused_before_the_run(capsys, tmp_path):
    from conftest import run_cli
    code, _, err = run_cli(capsys, "run", "kinematic", "--backend", "inprocess", "--stop",
                           "1", "--out", tmp_path / "o", "--quiet", "--output-interval", "0")
    assert code == 2 and "--output-interval 0: use a whole number >= 1" in err
