"""Plot a results CSV to PNG with matplotlib (Agg backend: no display, no browser)."""
from __future__ import annotations

import math
from pathlib import Path

from .errors import ConfigurationError, SystemFileError
from .results import cut_note, read_csv_rows


def plot_results(csv_path: Path, png_path: Path | None = None,
                 variables: list[str] | None = None) -> tuple[Path, str | None]:
    """One subplot per variable over time; returns the PNG path (default: beside the CSV) and the note that
    the run was cut (results.cut_note), or None."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    csv_path = Path(csv_path)
    if not csv_path.is_file():
        raise SystemFileError(f"results file not found: {csv_path}")
    try:
        header, data, cut = read_csv_rows(csv_path)
    except ValueError as e:
        raise SystemFileError(f"{csv_path}: not a results CSV ({e})") from None
    if not header or header[0] != "time" or data.shape[0] == 0:
        raise SystemFileError(f"{csv_path}: not a results CSV (needs a 'time' column and rows)")
    columns = header[1:] if variables is None else list(variables)
    unknown = [v for v in columns if v not in header[1:]]
    if unknown:
        raise ConfigurationError(f"{csv_path}: no column {unknown[0]!r} (columns: {', '.join(header[1:])})")
    if not columns:
        raise ConfigurationError(f"{csv_path}: nothing to plot")
    ncols = 1 if len(columns) < 4 else 3
    nrows = math.ceil(len(columns) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5 * ncols, 2.2 * nrows), sharex=True, squeeze=False)
    t = data[:, 0]
    for ax, name in zip(axes.flat, columns):
        ax.plot(t, data[:, header.index(name)], lw=1)
        ax.set_title(name, fontsize=9)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(columns):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    note = cut_note(csv_path, data, cut)
    if note is not None:   # the figure says so too, not only the console
        fig.suptitle(f"cut run: up to t = {t[-1]:g} s", fontsize=9, color="darkred")
    fig.tight_layout()
    png_path = csv_path.with_suffix(".png") if png_path is None else Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
    return png_path, note
