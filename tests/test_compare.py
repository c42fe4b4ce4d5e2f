"""tethersim.analysis.compare and `tethersim compare`: pairing rows by time, gaps relative to the range."""
from __future__ import annotations

import numpy as np
import pytest

from tethersim import cli
from tethersim.analysis.compare import CompareError, compare_files, compare_tables

HEADER = ["time", "a.x", "a.v"]


def table(times, x, v):
    return np.column_stack([times, x, v])


def test_rows_are_paired_by_time_not_by_position():
    t = 0.1 * np.arange(11)
    ref = table(t, np.sin(t), np.cos(t))
    # the other tool starts at t_1 (libcosim) and its clock counts nanoseconds: times off by 1e-12
    other = table(t[1:] + 1e-12, np.sin(t[1:]), np.cos(t[1:]))
    report = compare_tables(HEADER, ref, HEADER, other)
    assert report.rows == 10 and report.ok
    assert max(g.relative for g in report.gaps) == 0.0
    # compared by position the same data would differ by a step's worth of motion
    shifted = table(t[:-1], np.sin(t[1:]), np.cos(t[1:]))
    assert not compare_tables(HEADER, ref, HEADER, shifted, tolerance=1e-3).ok


def test_gap_is_relative_to_the_reference_range_and_located():
    t = np.arange(5.0)
    ref = table(t, [0.0, 10.0, 20.0, 30.0, 40.0], [0.0] * 5)
    other = table(t, [0.0, 10.0, 20.0 + 8e-8, 30.0, 40.0], [0.0, 0.0, 0.0, 3e-12, 0.0])
    report = compare_tables(HEADER, ref, HEADER, other, tolerance=1e-9)
    x, v = report.gaps
    assert (x.variable, x.time, x.scale) == ("a.x", 2.0, 40.0)
    assert x.absolute == pytest.approx(8e-8) and x.relative == pytest.approx(2e-9)
    assert v.scale == 0.0 and v.relative == v.absolute == pytest.approx(3e-12)  # zero reference: absolute
    assert not report.ok and report.worst is x
    assert compare_tables(HEADER, ref, HEADER, other, tolerance=3e-9).ok


def test_a_nan_in_the_other_run_fails_and_is_the_worst_gap():
    t = np.arange(4.0)
    ref = table(t, t, 10.0 * t)
    other = table(t, [0.0, 1.0, np.nan, 3.0], 10.0 * t + 1.0)
    report = compare_tables(HEADER, ref, HEADER, other, tolerance=1.0)
    x, v = report.gaps
    assert np.isnan(x.absolute) and x.time == 2.0 and v.relative == pytest.approx(1.0 / 30.0)
    assert report.worst is x and not report.ok


def test_requested_variables_missing_in_the_other_table_fail_the_comparison():
    t = np.arange(3.0)
    report = compare_tables(HEADER, table(t, t, t), ["time", "a.x"], np.column_stack([t, t]),
                            variables=["a.x", "a.v"])
    assert report.missing == ("a.v",) and not report.ok
    assert "a.v" in report.lines()[-2] and "missing" in report.lines()[-2]


@pytest.mark.parametrize("kwargs, message", [
    ({"other_header": ["t", "a.x"]}, "'time' as its first column"),
    ({"variables": ["b.y"]}, "no column 'b.y'"),
    ({"other_header": ["time", "b.y"]}, "no variable in common"),
    ({"other_rows": np.array([[5.0, 1.0]])}, "no common time"),
    ({"tolerance": -1.0}, "tolerance -1.0"),
])
def test_tables_that_cannot_be_compared_are_refused_in_one_line(kwargs, message):
    args = dict(ref_header=["time", "a.x"], ref_rows=np.array([[0.0, 1.0], [1.0, 2.0]]),
                other_header=["time", "a.x"], other_rows=np.array([[0.0, 1.0]]))
    args.update(kwargs)
    with pytest.raises(CompareError, match=message):
        compare_tables(**args)


def test_command_line_exit_codes(tmp_path, capsys):
    ref, same, off = tmp_path / "ref.csv", tmp_path / "same.csv", tmp_path / "off.csv"
    ref.write_text("time,a.x\n0,1\n0.1,2\n0.2,3\n")
    same.write_text("time,a.x\n0.1,2\n0.2,3\n")
    off.write_text("time,a.x\n0.1,2\n0.2,3.001\n")
    assert cli.main(["compare", str(ref), str(same)]) == 0
    assert "2 common rows, 1 variables: match" in capsys.readouterr().out
    assert cli.main(["compare", str(ref), str(off), "--tolerance", "1e-3"]) == 0   # 0.001 / 3 = 3.3e-4 of range
    capsys.readouterr()
    assert cli.main(["compare", str(ref), str(off), "--tolerance", "1e-4"]) == 1
    out = capsys.readouterr().out
    assert "over the tolerance" in out and "differ" in out and "worst a.x 3.33e-04" in out
    assert cli.main(["compare", str(ref), str(tmp_path / "nope.csv")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tethersim: error: results file not found: {tmp_path / 'nope.csv'}"]
    (tmp_path / "bad.csv").write_text("time,a.x\n0,one\n")
    assert cli.main(["compare", str(ref), str(tmp_path / "bad.csv")]) == 1
    assert "not a table of numbers" in capsys.readouterr().err


def test_compare_files_reads_tethersim_results_csv(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("time,a.x,a.v\n0,0.5,1\n0.5,0.25,2\n")
    report = compare_files(path, path, ["a.v"])
    assert report.ok and [g.variable for g in report.gaps] == ["a.v"]
