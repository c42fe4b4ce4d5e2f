"""Compare two result tables: how closely does another tool's run follow ours?

    tethersim compare results/TetheredVehicle.csv their_run.csv --tolerance 1e-9

Both are CSV files with a time column first and one column per variable (tethersim's results;
libcosim's, fmpy's or any tool's output written so). Rows are paired by time, not by position:
masters record at different moments (libcosim's first sample is t_1, fmpy.ssp labels a row with the
start of its step, see tethersim.interop.peers), and only the times present in both files within
TIME_TOLERANCE are compared. Each variable's gap is the largest absolute difference over those rows,
relative to the variable's range in the reference (max |value|; an identically zero reference column
is compared absolutely). A variable passes when its relative gap is <= tolerance; a NaN on either side
of a paired row is a gap of NaN, which never passes.

    from tethersim.analysis.compare import compare_tables
    report = compare_tables(ref_header, ref_rows, other_header, other_rows, tolerance=1e-9)
"""
from __future__ import annotations

import math
from collections.abc import Sequence
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Two times pair when |t_a - t_b| <= TIME_TOLERANCE * max(1, |t_a|) (clocks that count integer
#: nanoseconds or accumulate the step agree with t0 + k h to far better than this).
TIME_TOLERANCE = 1e-9


class CompareError(ValueError):
    """The tables cannot be compared (no time column, no common variable or time); one line."""


@dataclass(frozen=True)
class Gap:
    """variable; absolute gap (largest |other - reference|) at `time` [s]; scale = max |reference|;
    relative = absolute / scale (absolute when scale is 0)."""

    variable: str
    absolute: float
    relative: float
    scale: float
    time: float


@dataclass(frozen=True)
class Comparison:
    gaps: tuple[Gap, ...]
    rows: int                   # rows paired by time
    tolerance: float
    missing: tuple[str, ...]    # requested variables absent from the other table
    notes: tuple[str, ...] = ()  # a table that holds a cut run (compare_files: master.results.cut_note)

    @property
    def ok(self) -> bool:
        return not self.missing and all(g.relative <= self.tolerance for g in self.gaps)

    @property
    def worst(self) -> Gap | None:
        return max(self.gaps, key=lambda g: (math.isnan(g.relative), g.relative), default=None)

    def lines(self) -> list[str]:
        out = [f"{'variable':<32} {'max gap':>12} {'of range':>10} {'at t [s]':>10}"]
        for g in self.gaps:
            mark = "" if g.relative <= self.tolerance else "   over the tolerance"
            out.append(f"{g.variable:<32} {g.absolute:12.3e} {g.relative:10.2e} {g.time:10.4g}{mark}")
        for name in self.missing:
            out.append(f"{name:<32} missing in the other table")
        worst = self.worst
        verdict = "match" if self.ok else "differ"
        summary = f"{self.rows} common rows, {len(self.gaps)} variables: {verdict} (tolerance {self.tolerance:g}"
        if worst is not None:
            summary += f"; worst {worst.variable} {worst.relative:.2e} of its range"
        out.append(summary + ")")
        return out


def _pair_rows(t_ref: np.ndarray, t_other: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i_ref, i_other) of the rows whose times agree within TIME_TOLERANCE (nearest match)."""
    order = np.argsort(t_ref, kind="stable")
    sorted_ref = t_ref[order]
    right = np.clip(np.searchsorted(sorted_ref, t_other), 0, len(sorted_ref) - 1)
    left = np.clip(right - 1, 0, len(sorted_ref) - 1)
    nearest = np.where(np.abs(sorted_ref[left] - t_other) <= np.abs(sorted_ref[right] - t_other), left, right)
    close = np.abs(sorted_ref[nearest] - t_other) <= TIME_TOLERANCE * np.maximum(1.0, np.abs(t_other))
    return order[nearest[close]], np.flatnonzero(close)


def compare_tables(ref_header: Sequence[str], ref_rows: np.ndarray, other_header: Sequence[str],
                   other_rows: np.ndarray, variables: Sequence[str] | None = None,
                   tolerance: float = 1e-9) -> Comparison:
    """Compare the `variables` (default: every column of the reference but time that the other table
    also has) of two tables (header, 2-D rows with the time first)."""
    if not (math.isfinite(tolerance) and tolerance >= 0.0):
        raise CompareError(f"tolerance {tolerance!r} must be finite and >= 0")
    for name, header in (("reference", ref_header), ("other", other_header)):
        if not header or header[0] != "time":
            raise CompareError(f"the {name} table must have 'time' as its first column, not {header[:1]}")
    ref_rows, other_rows = np.atleast_2d(ref_rows), np.atleast_2d(other_rows)
    ref_index = {n: k for k, n in enumerate(ref_header)}
    other_index = {n: k for k, n in enumerate(other_header)}
    if variables is None:
        variables = [n for n in ref_header[1:] if n in other_index]
        missing: list[str] = []
    else:
        unknown = [n for n in variables if n not in ref_index]
        if unknown:
            raise CompareError(f"the reference table has no column {unknown[0]!r}")
        missing = [n for n in variables if n not in other_index]
        variables = [n for n in variables if n in other_index]
    if not variables:
        raise CompareError("the two tables have no variable in common")
    i_ref, i_other = _pair_rows(ref_rows[:, 0], other_rows[:, 0])
    if len(i_ref) == 0:
        raise CompareError(f"no common time: the reference runs {ref_rows[0, 0]:g}..{ref_rows[-1, 0]:g} s, the "
                           f"other {other_rows[0, 0]:g}..{other_rows[-1, 0]:g} s")
    gaps = []
    for name in variables:
        ref = ref_rows[:, ref_index[name]]
        difference = np.abs(other_rows[i_other, other_index[name]] - ref[i_ref])
        undefined = np.flatnonzero(np.isnan(difference))   # a NaN on either side is the worst gap there is
        k = int(undefined[0]) if len(undefined) else int(np.argmax(difference))
        scale = float(np.max(np.abs(ref)))
        absolute = float(difference[k])
        gaps.append(Gap(name, absolute, absolute / scale if scale > 0.0 else absolute, scale,
                        float(ref_rows[i_ref[k], 0])))
    return Comparison(tuple(gaps), len(i_ref), float(tolerance), tuple(missing))


def compare_files(reference: Path, other: Path, variables: Sequence[str] | None = None,
                  tolerance: float = 1e-9) -> Comparison:
    """compare_tables of two CSV files (header line, then numbers; CompareError for a file that is
    missing or not such a table)."""
    from tethersim.master.results import cut_note, read_csv_rows

    tables, notes = [], []
    for path in (Path(reference), Path(other)):
        if not path.is_file():
            raise CompareError(f"results file not found: {path}")
        try:
            header, rows, cut = read_csv_rows(path)
        except ValueError as exc:
            raise CompareError(f"{path}: not a table of numbers after the header ({exc})") from None
        if rows.size == 0 or rows.shape[1] != len(header):
            raise CompareError(f"{path}: {rows.shape[1] if rows.size else 0} values per row, the header has "
                               f"{len(header)} columns")
        tables.append((header, rows))
        note = cut_note(path, rows, cut)
        if note is not None:
            notes.append(note)
    comparison = compare_tables(tables[0][0], tables[0][1], tables[1][0], tables[1][1], variables, tolerance)
    return dataclasses.replace(comparison, notes=tuple(notes))
