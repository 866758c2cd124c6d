"""``RunResult.to_pandas``: the rows as a DataFrame where pandas is installed (the
optional extra), and one line saying how to add it where it is not."""
import sys

import numpy as np
import pytest

from orchestrator.running.results import RunResult


def a_result():
    rows = np.array([[0.0, 1.0, 2.0], [0.005, 1.5, -2.0], [0.01, 2.0, np.nan]])
    return RunResult(rows=rows, columns=["j_ctrl.e_L", "j_ctrl.v"])


def test_to_pandas_gives_every_column_bit_for_bit_time_first():
    pytest.importorskip("pandas")
    r = a_result()
    df = r.to_pandas()
    assert list(df.columns) == ["time", "j_ctrl.e_L", "j_ctrl.v"]
    np.testing.assert_array_equal(df.to_numpy(), r.rows)


def test_to_pandas_of_a_run_recorded_to_disk_reads_its_columns():
    pytest.importorskip("pandas")
    full = a_result().rows
    names = ["time", "j_ctrl.e_L", "j_ctrl.v"]
    r = RunResult(rows=np.empty((0, 3)), columns=names[1:],
                  reader=lambda name: full[:, names.index(name)])
    np.testing.assert_array_equal(r.to_pandas()["j_ctrl.v"].to_numpy(), full[:, 2])


def test_to_pandas_without_pandas_names_the_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)      # import pandas fails
    with pytest.raises(ImportError, match=r'pip install -e "\.\[pandas\]"'):
        a_result().to_pandas()
