"""The results files, one module per format (orchestrator/files/): each format writes
and reads back bit for bit, the recorder's streamed files equal the whole-file
writers' and read back through one reader, a run folder is read whatever format it
holds (``plot`` and ``animate`` of such folders: tests/test_plots.py, test_animate.py),
and the one atomic write's steps."""
import os

import numpy as np
import pytest

from orchestrator.files import atomic
from orchestrator.files.columns import MissingColumn
from orchestrator.files.csv import read_csv, write_csv
from orchestrator.files.folder import (RESULT_FILES, ResultsError, RunFolder, read_results)
from orchestrator.files.npz import read_npz, write_npz
from orchestrator.files.parquet import read_parquet, write_parquet
from orchestrator.files.strings import read_strings, write_strings
from orchestrator.running.recorder import DiskRecorder
from orchestrator.running.results import RunResult
from orchestrator.running.store import OutputFolder

FORMATS = {"csv": (write_csv, read_csv), "parquet": (write_parquet, read_parquet),
           "npz": (write_npz, read_npz)}
COLUMNS = ["p.x", "c.v", "q\"r.y"]


def a_result(n=257, seed=3):
    rows = np.random.default_rng(seed).normal(size=(n, 1 + len(COLUMNS)))
    rows[:, 0] = np.arange(n) * 0.005
    rows[1, 1], rows[2, 2], rows[3, 3] = 1e-300, -0.0, np.pi
    return RunResult(rows=rows, columns=list(COLUMNS))


@pytest.mark.parametrize("fmt", FORMATS)
def test_each_format_reads_back_what_it_wrote_bit_for_bit(tmp_path, fmt):
    write, read = FORMATS[fmt]
    r = a_result()
    path = write(tmp_path / f"results.{fmt}", r)
    names, rows = read(path)
    assert names == ["time", *COLUMNS]
    assert rows.dtype == np.float64 and rows.tobytes() == r.rows.tobytes()
    assert [p.name for p in tmp_path.iterdir()] == [f"results.{fmt}"]   # no temporary


@pytest.mark.parametrize("fmt", FORMATS)
def test_a_result_without_rows_reads_back_as_no_rows_of_its_columns(tmp_path, fmt):
    write, read = FORMATS[fmt]
    empty = RunResult(rows=np.empty((0, 1 + len(COLUMNS))), columns=list(COLUMNS))
    names, rows = read(write(tmp_path / f"results.{fmt}", empty))
    assert names == ["time", *COLUMNS] and rows.shape == (0, 4)


@pytest.mark.parametrize("fmt", FORMATS)
def test_variable_names_choose_time_and_those_columns_as_fmpy_does(tmp_path, fmt):
    write, read = FORMATS[fmt]
    r = a_result()
    path = write(tmp_path / f"all.{fmt}", r)
    names, rows = read(path, ["c.v"])
    assert names == ["time", "c.v"] and rows.tobytes() == r.rows[:, [0, 2]].copy().tobytes()
    with pytest.raises(MissingColumn, match="no column 'nope' in the results"):
        read(path, ["nope"])
    # and on writing: fmpy's write_csv(filename, result, columns)
    names, rows = read(write(tmp_path / f"some.{fmt}", r, ["q\"r.y"]))
    assert names == ["time", "q\"r.y"] and np.array_equal(rows, r.rows[:, [0, 3]])


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_recorders_file_equals_the_whole_file_writer_and_reads_back(tmp_path, fmt):
    """The streamed file (three chunks) reads back as the rows; for CSV and NPZ it is
    byte for byte the file the whole-file writer gives (Parquet differs only in its
    row groups, one per chunk)."""
    r = a_result()
    folder = OutputFolder(tmp_path / "run").open()
    rec = DiskRecorder(folder, COLUMNS, fmt=fmt)
    for chunk in np.array_split(r.rows, 3):
        rec.rows(chunk)
    path = rec.close()
    folder.close()
    names, rows = read_results(tmp_path / "run")
    assert names == ["time", *COLUMNS] and rows.tobytes() == r.rows.tobytes()
    whole = FORMATS[fmt][0](tmp_path / f"whole.{fmt}", r)
    if fmt != "parquet":
        assert path.read_bytes() == whole.read_bytes()


def test_strings_csv_reads_back_its_changes(tmp_path):
    r = RunResult(rows=np.zeros((1, 1)), columns=[],
                  strings=[(0.0, "c.mode", "idle"), (0.1, "c.mode", 'say "hi", go'),
                           (1e-17, "c.λ", "1.5")])
    write_strings(tmp_path / "strings.csv", r)
    assert read_strings(tmp_path / "strings.csv") == r.strings


def run_folder(tmp_path, fmt, summary=None):
    folder = tmp_path / fmt
    folder.mkdir()
    FORMATS[fmt][0](folder / RESULT_FILES[fmt], a_result())
    if summary is not None:
        atomic.write_json(folder / "summary.json", summary)
    return folder


def test_a_run_folder_is_read_from_the_file_its_summary_names(tmp_path):
    folder = run_folder(tmp_path, "npz", {"results": "results.npz"})
    write_csv(folder / "results.csv", RunResult(rows=np.zeros((2, 2)), columns=["old.x"]))
    run = RunFolder(folder)
    assert run.format == "npz" and run.results.name == "results.npz"
    assert run.read()[0] == ["time", *COLUMNS]


def test_a_run_folder_with_two_results_and_no_summary_is_refused_in_one_line(tmp_path):
    folder = run_folder(tmp_path, "csv")
    write_npz(folder / "results.npz", a_result())
    with pytest.raises(ResultsError, match=r"holds results.csv and results.npz, and no "
                                           r"summary.json says which is the run's"):
        RunFolder(folder)


@pytest.mark.parametrize("make, match", [
    (lambda p: p / "none", "no such run folder"),
    (lambda p: p, "no results.csv, results.parquet or results.npz in this folder"),
    (lambda p: (p / "results.npz").write_bytes(b"not a zip") and p,
     "results.npz: not a results NPZ file"),
    (lambda p: (p / "results.parquet").write_bytes(b"PAR1 nothing") and p,
     "results.parquet: not a results Parquet file"),
    (lambda p: (p / "results.csv").write_text('"x","y"\n1,2\n') and p,
     r"results.csv: not a results CSV file \(its first column must be \"time\"\)"),
    (lambda p: np.savez(p / "results.npz", x=np.zeros(2), time=np.ones(2)) or p,
     r"results.npz: not a results NPZ file \(its first column must be \"time\"\)"),
    (lambda p: np.savez(p / "results.npz", time=np.zeros(2), x=np.ones(3)) or p,
     r"results.npz: not a results NPZ file \(could not broadcast"),
])
def test_an_unreadable_run_folder_is_one_clear_line(tmp_path, make, match):
    with pytest.raises(ResultsError, match=match):
        read_results(make(tmp_path))


def test_the_atomic_steps_create_exclusively_and_commit_or_remove(tmp_path):
    tmp = tmp_path / "t.partial"
    fd = atomic.create(tmp)
    atomic.write_all(fd, b"x" * 100_000)
    os.close(fd)
    with pytest.raises(FileExistsError):
        atomic.create(tmp)
    assert atomic.commit(tmp, tmp_path / "t") == tmp_path / "t"
    assert (tmp_path / "t").read_bytes() == b"x" * 100_000 and not tmp.exists()
    (tmp_path / "u.partial").write_bytes(b"half")
    with pytest.raises(RuntimeError):
        with atomic.committing(tmp_path / "u.partial", tmp_path / "u"):
            raise RuntimeError("stop")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t"]


# ------------------------------------------------------------------ %.17g, vectorised

def _savetxt(rows):
    import io
    buf = io.StringIO()
    np.savetxt(buf, rows, delimiter=",", fmt="%.17g")
    return buf.getvalue().encode()


def test_format_17g_takes_the_vectorised_path_where_long_double_is_wide():
    from orchestrator.files import g17
    if np.finfo(np.longdouble).nmant < 63:
        pytest.skip("long double is no wider than double here: savetxt's path serves")
    assert g17.fast_path()


def test_format_17g_is_savetxt_byte_for_byte_on_every_kind_of_double():
    from orchestrator.files.g17 import format_17g
    rng = np.random.default_rng(26)
    bits = rng.integers(0, 2 ** 64, size=(60000, 5), dtype=np.uint64).view(np.float64)
    tens = 10.0 ** np.arange(-330, 309, dtype=float)
    edges = np.concatenate([
        tens, np.nextafter(tens, 0), np.nextafter(tens, np.inf), -tens,
        np.arange(-3000, 3000) * 0.005, np.arange(-50, 50) * 0.5, 2.0 ** np.arange(-1074, 1024),
        [0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
         1.7976931348623157e308, 1e16, 1e17, 99999999999999999.0, 9.9999999999999995e-5, 1e-4,
         123456789012345678.0, 0.1, 1 / 3]])
    edges = edges[: len(edges) // 7 * 7].reshape(-1, 7)
    scaled = rng.normal(size=(20000, 6)) * 10.0 ** rng.integers(-20, 20, size=(20000, 6))
    for rows in (bits, edges, scaled, bits[:1, :1], np.arange(12.0).reshape(3, 4)):
        assert format_17g(rows) == _savetxt(rows)


def test_csv_text_is_the_same_as_savetxt_writes_for_a_recorded_run_chunk(tmp_path):
    """The recorder's CSV (CsvStream through format_rows) is savetxt's text."""
    data = a_result(n=2000).rows
    from orchestrator.files.csv import CsvStream
    out = []
    stream = CsvStream(out.append, COLUMNS)
    stream.write(data[:512])
    stream.write(data[512:])
    assert b"".join(out[1:]) == _savetxt(data)


def test_format_17g_matches_python_on_random_doubles():
    from hypothesis import given, settings, strategies as st
    from orchestrator.files.g17 import format_17g

    @settings(max_examples=300, deadline=None)
    @given(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=40))
    def check(values):
        rows = np.array(values, dtype=float).reshape(1, -1)
        assert format_17g(rows) == (",".join("%.17g" % v for v in values) + "\n").encode()
    check()
