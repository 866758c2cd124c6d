"""Results as files, pinned field by field: the columns of a run, the CSV header and its
refusals, the atomic write, the CSV and strings round trips, summary.json and the
output folder (orchestrator/running/results.py and the files it is written to,
orchestrator/files/)."""
import json
import math
import os

import numpy as np
import pytest

from orchestrator.errors import OutputExistsError
from orchestrator.networks.network import Experiment, Network
from orchestrator.files import atomic
from orchestrator.files import csv as C
from orchestrator.files import strings as S
from orchestrator.running import results as R
from orchestrator.formation.roles import Formation, set_formation


def a_result(**kw):
    rows = np.array([[0.0, 1.0, -2.5], [0.1, 1.0 / 3.0, 1e-300], [0.2, math.pi, -0.0]])
    return R.RunResult(rows=rows, columns=["p.x", "c.v"], **kw)


def test_missing_column_reads_as_one_line_and_is_a_key_error():
    e = R.MissingColumn("p.q")
    assert str(e) == "no column 'p.q' in the results"
    assert isinstance(e, KeyError) and isinstance(e, ValueError)


def test_columns_by_name_and_from_a_reader():
    r = a_result()
    assert list(r.column("time")) == [0.0, 0.1, 0.2]
    assert list(r.column("c.v")) == [-2.5, 1e-300, -0.0]
    assert list(r.column("p.x")) == [1.0, 1.0 / 3.0, math.pi]
    with pytest.raises(R.MissingColumn, match="no column 'p.y' in the results"):
        r.column("p.y")
    disk = R.RunResult(rows=np.empty((0, 3)), columns=["p.x", "c.v"],
                       reader=lambda name: np.array([len(name)], dtype=float))
    assert list(disk.column("c.v")) == [3.0]
    both = a_result(reader=lambda name: np.array([-1.0]))
    assert list(both.column("c.v")) == [-2.5, 1e-300, -0.0]   # rows in memory win


def test_structured_array_of_a_result():
    s = a_result().structured()
    assert s.dtype.names == ("time", "p.x", "c.v")
    assert all(s.dtype[k] == np.float64 for k in range(3))
    assert list(s["time"]) == [0.0, 0.1, 0.2] and list(s["c.v"]) == [-2.5, 1e-300, -0.0]


@pytest.mark.parametrize("name,problem", [
    ("p.x", ""), ('p."x".y', ""), ("X.x", ""), ("a,b", "a comma or a line break"),
    ("a\nb", "a comma or a line break"), ("a\rb", "a comma or a line break"),
    ("a\0b", "a comma or a line break"), ('"p.x', "a quote at its start or end"),
    ('p.x"', "a quote at its start or end"),
])
def test_header_problems(name, problem):
    assert C.header_problem(name) == problem


def test_csv_header_quotes_every_name():
    assert C.csv_header(["p.x", "c.v"]) == '"time","p.x","c.v"'
    assert C.csv_header(()) == '"time"'


def test_csv_round_trip_is_bit_for_bit(tmp_path):
    r = a_result()
    path = tmp_path / "results.csv"
    C.write_csv(path, r)
    text = path.read_text(encoding="utf-8")
    assert text.splitlines()[0] == '"time","p.x","c.v"'
    assert text.splitlines()[2] == "0.10000000000000001,0.33333333333333331,1e-300"
    cols, rows = C.read_csv(path)
    assert cols == ["time", "p.x", "c.v"]
    C.write_csv(tmp_path / "x.csv", R.RunResult(rows=r.rows, columns=["X.aX", "c.vX"]))
    assert C.read_csv(tmp_path / "x.csv")[0] == ["time", "X.aX", "c.vX"]
    assert rows.tobytes() == r.rows.tobytes()
    one = R.RunResult(rows=r.rows[:1], columns=["p.x", "c.v"])
    C.write_csv(path, one)
    assert C.read_csv(path)[1].shape == (1, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv", "x.csv"]  # no temporary


def test_strings_csv_quotes_text_and_not_numbers(tmp_path):
    r = a_result(strings=[(0.0, "c.mode", "idle"), (0.1, "c.mode", 'say "hi", go')])
    assert S.strings_csv(r) == ('"time","variable","value"\n0.0,"c.mode","idle"\n'
                                '0.1,"c.mode","say ""hi"", go"\n')
    S.write_strings(tmp_path / "strings.csv", r)
    assert (tmp_path / "strings.csv").read_text(encoding="utf-8") == S.strings_csv(r)


def test_an_atomic_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text("old", encoding="utf-8")

    def broken(fh):
        fh.write("half")
        raise RuntimeError("disk full")
    with pytest.raises(RuntimeError, match="disk full"):
        atomic.atomic_write(path, broken)
    assert path.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_an_atomic_write_replaces_a_planted_link_instead_of_following_it(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_text("keep", encoding="utf-8")
    path = tmp_path / "results.csv"
    os.symlink(target, path)
    seen = []

    def write(fh):
        seen.extend(p.name for p in tmp_path.iterdir() if p.name.endswith(".partial"))
        fh.write("new\n")
    atomic.atomic_write(path, write)
    assert not path.is_symlink() and path.read_text(encoding="utf-8") == "new\n"
    assert target.read_text(encoding="utf-8") == "keep"
    assert seen[0].startswith(".results.csv.") and seen[0].endswith(".partial")


def test_clean_turns_non_finite_floats_into_null_at_every_depth():
    out = R._clean({"a": math.inf, "b": {"c": math.nan, "d": -math.inf, "e": 1.5},
                    "f": 3, "g": "x", "h": [1.0]})
    assert out == {"a": None, "b": {"c": None, "d": None, "e": 1.5}, "f": 3, "g": "x",
                   "h": [1.0]}
    assert R._clean(math.nan) is None and R._clean(2.0) == 2.0


def formation_net():
    net = Network(name="mini")
    net.experiment = Experiment(0.0, 0.2, 0.1)
    for b in ("ref", "i", "i_ctrl"):
        net.add(b, "WmrPlant")
    set_formation(net, Formation("ref", "i", {}))
    return net


def test_summary_of_a_run_with_a_formation():
    rows = np.array([[0.0, 0.0, 0.0, 3.0, 4.0, 0.1, 0.2, 0.0],
                     [0.1, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.0],
                     [0.2, 0.0, 0.0, 0.0, 0.0, 0.1, 0.2, 2.0]])
    cols = ["ref.x", "ref.y", "i.x", "i.y", "i_ctrl.v", "i_ctrl.omega", "i_ctrl.guard_hits"]
    r = R.RunResult(rows=rows, columns=cols, status="stopped", reason="why", backend="inprocess",
                    stepping="jacobi", wall_s=1.234567, warnings=["w1"])
    s = R.summary(r, formation_net(), t_settle=0.0)
    assert {k: s[k] for k in ("network", "status", "reason", "backend", "stepping", "steps",
                              "rows", "wall_s", "experiment", "t_settle", "flags")} == {
        "network": "mini", "status": "stopped", "reason": "why", "backend": "inprocess",
        "stepping": "jacobi", "steps": 2, "rows": 3, "wall_s": 1.2346,
        "experiment": {"start": 0.0, "stop": 0.2, "step": 0.1}, "t_settle": 0.0,
        "flags": ["w1"]}
    assert s["leader_final"] == 0.0 and s["leader_rms"] == pytest.approx(math.sqrt(25 / 3))
    assert s["guard_hits"] == {"i": 2}
    # all three rows from t_settle = 0: v is constant (no variation), omega too
    assert s["chattering"]["i"]["v"]["tv_per_s"] == 0.0
    late = R.summary(r, formation_net(), t_settle=0.15)     # one row left: too short
    assert late["chattering"]["i"]["v"]["tv_per_s"] is None
    assert "metrics_missing" not in s
    json.dumps(s, allow_nan=False)


def test_summary_without_the_columns_the_metrics_need_says_so():
    r = R.RunResult(rows=np.array([[0.0, 1.0]]), columns=["i.x"])
    s = R.summary(r, formation_net())
    assert s["metrics_missing"] == (
        "formation metrics not computed: no column 'ref.x' in the results; they need each "
        "robot's controller outputs (e_L, e_Psi, v, omega, guard_hits) and the reference's x, y")
    assert s["t_settle"] == 20.0 and s["steps"] == 0 and s["rows"] == 1


def test_summary_of_an_empty_run_and_of_a_run_on_disk():
    net = formation_net()
    empty = R.summary(R.RunResult(rows=np.empty((0, 2)), columns=["i.x"]), net)
    assert (empty["steps"], empty["rows"]) == (0, 0) and "rms" not in empty
    assert "metrics_missing" not in empty
    set_formation(net, None)
    disk = R.RunResult(rows=np.empty((0, 2)), columns=["i.x"], recorded=7,
                       reader=lambda name: np.zeros(7))
    s = R.summary(disk, net)
    assert (s["steps"], s["rows"]) == (6, 7) and "rms" not in s


def test_write_summary_is_indented_json(tmp_path):
    atomic.write_json(tmp_path / "s.json", {"a": 1, "b": [2]})
    assert (tmp_path / "s.json").read_text(encoding="utf-8") == '{\n  "a": 1,\n  "b": [\n    2\n  ]\n}'


def test_the_output_folder(tmp_path):
    out = tmp_path / "a" / "b"
    assert R.prepare_out_dir(out, force=False, create=False) == out and not out.exists()
    assert R.prepare_out_dir(str(out), force=False) == out and out.is_dir()
    assert R.prepare_out_dir(out, force=False) == out          # empty: fine
    (out / "x.csv").write_text("", encoding="utf-8")
    with pytest.raises(OutputExistsError) as e:
        R.prepare_out_dir(out, force=False)
    assert str(e.value) == (f"{out}: the output folder is not empty; pass --force to "
                            "overwrite it or choose another --out")
    assert R.prepare_out_dir(out, force=True) == out


def test_results_files_are_utf8_on_a_machine_whose_locale_is_not(tmp_path):
    # a column named in Greek, written and read back by a process whose locale is
    # plain ASCII: the files are UTF-8 whatever the machine's default, and the CSV
    # lines end in "\n"
    from conftest import python_in_ascii_locale
    r = R.RunResult(rows=np.array([[0.0, 1.5]]), columns=["θ.x"])
    C.write_csv(tmp_path / "here.csv", r)               # the same calls in this process
    assert C.read_csv(tmp_path / "here.csv")[0] == ["time", "θ.x"]
    out = python_in_ascii_locale(
        "import sys, numpy as np\n"
        "from orchestrator.files import csv as C, strings as S\n"
        "from orchestrator.running import results as R\n"
        "r = R.RunResult(rows=np.array([[0.0, 1.5]]), columns=['\\u03b8.x'],\n"
        "                strings=[(0.0, 'c.mode', '\\u03bb')])\n"
        "C.write_csv(sys.argv[1] + '/results.csv', r)\n"
        "S.write_strings(sys.argv[1] + '/strings.csv', r)\n"
        "print(ascii(C.read_csv(sys.argv[1] + '/results.csv')[0]))\n", tmp_path)
    assert out.strip() == r"['time', '\u03b8.x']"
    assert (tmp_path / "results.csv").read_bytes() == b'"time","\xce\xb8.x"\n0,1.5\n'
    assert (tmp_path / "strings.csv").read_bytes() == \
        '"time","variable","value"\n0.0,"c.mode","λ"\n'.encode()


def test_a_run_on_disk_gets_its_metrics_from_the_pieces_of_its_columns():
    # a run recorded to disk gives its columns whole (reader) and in pieces (chunks):
    # the metrics read the pieces, so a long run's summary holds one piece at a time,
    # and they are those of the same rows in memory
    rows = np.array([[0.0, 0.0, 0.0, 3.0, 4.0, 0.1, 0.2, 0.0],
                     [0.1, 0.0, 0.0, 0.0, 0.0, 0.1, 0.3, 0.0],
                     [0.2, 0.0, 0.0, 0.0, 0.0, 0.4, 0.2, 2.0]])
    cols = ["ref.x", "ref.y", "i.x", "i.y", "i_ctrl.v", "i_ctrl.omega", "i_ctrl.guard_hits"]
    mem = R.RunResult(rows=rows, columns=cols)
    asked = []

    def pieces(name):
        asked.append(name)
        c = mem.column(name)
        return [c[:2], c[2:]]
    disk = R.RunResult(rows=np.empty((0, 8)), columns=cols, recorded=3, reader=mem.column,
                       chunks=pieces)
    s_disk, s_mem = R.summary(disk, formation_net(), 0.0), R.summary(mem, formation_net(), 0.0)
    assert s_disk == s_mem and "leader_rms" in s_disk
    assert {"ref.x", "i.x", "i_ctrl.v", "i_ctrl.omega"} <= set(asked)
