"""The output folder: one run at a time, files through temporary names, rows streamed
so that a killed run leaves a readable CSV, columns spilled to disk."""
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from orchestrator.errors import OutputExistsError
from orchestrator.running.recorder import DiskRecorder
from orchestrator.running.store import (LOCK_NAME, ColumnSpill, OutputError, OutputFolder,
                                        check_capacity, remove_stale_temp_dirs)


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_second_run_into_a_locked_folder_is_refused_naming_the_holder(tmp_path):
    with OutputFolder(tmp_path / "out"):
        with pytest.raises(OutputError, match=rf"process {os.getpid()} .*is writing into"):
            OutputFolder(tmp_path / "out", force=True).open()
    # released: a later run may take it
    with OutputFolder(tmp_path / "out", force=True):
        pass
    assert not (tmp_path / "out" / LOCK_NAME).exists()


def test_a_lock_left_by_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": dead_pid(), "host": os.uname().nodename,
                                             "started": "then"}))
    with OutputFolder(out) as folder:
        assert json.loads((out / LOCK_NAME).read_text())["pid"] == os.getpid()
        assert folder.path == out


def test_a_non_empty_folder_needs_force_and_the_lock_is_not_content(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.txt").write_text("x")
    with pytest.raises(OutputExistsError, match="not empty; pass --force"):
        OutputFolder(out).open()
    assert not (out / LOCK_NAME).exists()          # the refused run let go of it
    with OutputFolder(out, force=True):
        pass


@pytest.mark.parametrize("make, match", [
    (lambda p: p / "a\0b", "NUL byte"),
    (lambda p: p / ("x" * 256), "longer than 255 bytes"),
    (lambda p: (p / "f").write_text("") or p / "f", "is a file, not a folder"),
    (lambda p: (p / "g").write_text("") or p / "g" / "sub", "is a file, so no folder"),
])
def test_paths_no_folder_can_have_are_refused_in_one_line(tmp_path, make, match):
    with pytest.raises(OutputError, match=match):
        OutputFolder(make(tmp_path)).open()


def test_a_link_planted_at_the_result_is_replaced_not_followed(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").symlink_to(victim)
    with OutputFolder(out, force=True) as folder:
        rec = DiskRecorder(folder, ["a"])
        rec.rows(np.array([[0.0, 1.0]]))
        rec.close()
    assert victim.read_text() == "precious"
    assert not (out / "results.csv").is_symlink()
    assert (out / "results.csv").read_text().splitlines()[0] == '"time","a"'


def test_a_link_planted_at_the_temporary_name_is_refused(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    with OutputFolder(tmp_path / "out") as folder:
        folder.temp_name("results.csv").symlink_to(victim)
        with pytest.raises(OutputError, match="cannot create"):
            folder.create("results.csv")
    assert victim.read_text() == "precious"


def test_two_folders_never_share_a_temporary_name(tmp_path):
    a, b = OutputFolder(tmp_path / "a"), OutputFolder(tmp_path / "b")
    assert a.temp_name("results.csv").name != b.temp_name("results.csv").name


def test_rows_written_before_sigkill_are_readable_by_fmpy(tmp_path):
    """A child writes 3 chunks of 100 rows, flushes nothing itself, and kills itself
    with SIGKILL: the partial CSV holds exactly the 300 rows."""
    script = textwrap.dedent(f"""
        import os, signal, numpy as np
        from functools import partial
        from orchestrator.files.csv import CsvStream
        from orchestrator.running.store import OutputFolder
        folder = OutputFolder({str(tmp_path / 'out')!r}).open()
        tmp, fd = folder.create("results.csv")
        s = CsvStream(partial(folder.append, fd), ["u.y", "u.z"])
        for c in range(3):
            k = np.arange(100 * c, 100 * (c + 1), dtype=float)
            s.write(np.column_stack([k * 0.1, k, -k]))
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], timeout=60)
    assert proc.returncode == -9
    partial = [p for p in (tmp_path / "out").iterdir() if ".partial" in p.name]
    assert len(partial) == 1
    from fmpy.util import read_csv
    data = read_csv(str(partial[0]))
    assert data.dtype.names == ("time", "u.y", "u.z")
    assert len(data) == 300
    np.testing.assert_array_equal(data["u.y"], np.arange(300.0))


def test_the_spill_gives_back_each_column_exactly(tmp_path):
    rows = np.random.default_rng(1).normal(size=(1000, 4))
    spill = ColumnSpill(["a", "b", "c"], keep=["time", "c", "a", "missing"])
    try:
        for chunk in np.array_split(rows, 7):
            spill.write(chunk)
        np.testing.assert_array_equal(spill.column("c"), rows[:, 3])
        np.testing.assert_array_equal(spill.column("time"), rows[:, 0])
        np.testing.assert_array_equal(spill.column("a"), rows[:, 1])
        with pytest.raises(KeyError):
            spill.column("b")
    finally:
        spill.close()
    assert not spill.root.exists()


def test_capacity_refuses_too_many_rows_and_a_full_disk(tmp_path, monkeypatch):
    assert check_capacity(tmp_path, 1000, 3) == 1000 * 4 * 25
    with pytest.raises(OutputError, match="over the limit of 10000000; .*--max-rows"):
        check_capacity(tmp_path, 20_000_000_001, 75)
    import shutil
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(1, 1, 10))
    with pytest.raises(OutputError, match="the disk has 0 MiB free"):
        check_capacity(tmp_path / "not" / "yet", 1000, 3)


def test_stale_temporary_folders_of_dead_processes_are_removed(tmp_path):
    stale = tmp_path / f"fcosim_fmus_{dead_pid()}_abc"
    live = tmp_path / f"fcosim_fmus_{os.getpid()}_abc"
    other = tmp_path / "fcosim_fmus_nopid"
    for d in (stale, live, other):
        d.mkdir()
    assert remove_stale_temp_dirs(tmp=tmp_path) == [stale]
    assert live.exists() and other.exists() and not stale.exists()


def test_a_full_disk_while_rows_are_appended_is_one_line(tmp_path):
    # /dev/full refuses every write with ENOSPC, as a full disk does
    fd = os.open("/dev/full", os.O_WRONLY)
    try:
        with OutputFolder(tmp_path / "out") as folder:
            with pytest.raises(OutputError, match=r"^the disk is full: the results written "
                                                  r"so far are kept; free some space"):
                folder.append(fd, b"0,1\n")
    finally:
        os.close(fd)


def test_a_file_that_fails_to_write_leaves_no_temporary_behind(tmp_path, monkeypatch):
    import orchestrator.files.atomic as atomic

    def full(fd, data):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(atomic, "write_all", full)
    with OutputFolder(tmp_path / "out") as folder:
        with pytest.raises(OutputError, match="the disk is full"):
            folder.write_text("summary.json", "{}")
        assert sorted(p.name for p in folder.path.iterdir()) == [LOCK_NAME]
