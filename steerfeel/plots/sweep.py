"""CSV file and figure of a parameter sweep (:func:`steerfeel.sweep.sweep`).

* :func:`write_sweep_csv` / :func:`read_sweep_csv`: one row per parameter
  value and trial (columns :data:`CSV_COLUMNS` plus ``rms_<signal>`` per
  reported signal), written atomically;
* :func:`plot_sweep`: one panel per RMS metric against the parameter, one
  line per trial, points where the closed loop is not stable marked on the
  horizontal axis.

The figure is built on :class:`matplotlib.figure.Figure` with the Agg
canvas (no display, no pyplot state); save it with
:func:`steerfeel.plots.time_history.save_figure`.
"""

from __future__ import annotations

import csv
import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from steerfeel.errors import DataError
from steerfeel.files import atomic_write_text, csv_text
from steerfeel.signals import SIGNAL_UNITS

__all__ = ["CSV_COLUMNS", "plot_sweep", "read_sweep_csv", "sweep_csv_text", "write_sweep_csv"]

CSV_COLUMNS = ("parameter", "unit", "value", "trial", "d", "status", "spectral_radius")
"""tuple of str: leading columns of a sweep CSV; then ``rms_<signal>`` [signal unit], ``method``, ``seeds``,
``reason``."""

_LABELS = {
    "e": "RMS path error",
    "theta_sw": "RMS handwheel angle",
    "T_a": "RMS muscle activation torque",
    "a_y": "RMS lateral acceleration",
}
_COLOURS = {1: "tab:blue", 2: "tab:orange", 3: "tab:green", 4: "tab:purple", 5: "tab:brown"}


def sweep_csv_text(result) -> str:
    """The CSV text of a :class:`steerfeel.sweep.SweepResult` (floats written exactly, ``nan`` where unstable)."""
    rows = result.rows()
    return csv_text(list(rows[0]), (list(row.values()) for row in rows))


def write_sweep_csv(result, path) -> None:
    """Write a sweep result as CSV, atomically (temporary file, then rename).

    Parameters
    ----------
    result : SweepResult
        The sweep.
    path : str or os.PathLike
        Target file; its directory must exist.

    Raises
    ------
    DataError
        The file cannot be written (one line naming it).
    """
    atomic_write_text(path, sweep_csv_text(result))


def read_sweep_csv(path) -> list:
    """Read a sweep CSV back: one dict per row, numbers as float (``trial`` as int).

    Raises
    ------
    DataError
        Missing file or columns, or a non-numeric value (one line naming the
        file, row and column).
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    if not rows:
        raise DataError(f"{path}: no data rows")
    missing = [c for c in CSV_COLUMNS if c not in rows[0]]
    if missing:
        raise DataError(f"{path}: missing column {missing[0]!r}")
    numeric = {"value", "d", "spectral_radius"} | {c for c in rows[0] if c.startswith("rms_")}
    out = []
    for i, row in enumerate(rows, start=1):
        parsed = dict(row)
        for col in numeric:
            try:
                parsed[col] = float(row[col])
            except (TypeError, ValueError):
                raise DataError(f"{path}: row {i}, column {col!r}: not a number ({row[col]!r})") from None
        try:
            parsed["trial"] = int(row["trial"])
        except (TypeError, ValueError):
            raise DataError(f"{path}: row {i}, column 'trial': not an integer ({row['trial']!r})") from None
        out.append(parsed)
    return out


def plot_sweep(result, *, metrics=None, xscale=None, title=None, fig=None) -> Figure:
    """RMS metrics against the swept parameter, one line per trial.

    Parameters
    ----------
    result : SweepResult
        The sweep.
    metrics : sequence of str, optional
        Signals to plot (default every reported one), one panel each.
    xscale : {"linear", "log"}, optional
        Horizontal scale; default log when every value is positive and they
        span at least a factor 20, else linear.
    title : str, optional
        Figure title (default: parameter, method and seeds).
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (default a new Agg figure).

    Returns
    -------
    matplotlib.figure.Figure
        Points that are not stable have no metric; they are marked with a
        cross in the trial's colour just above the horizontal axis of every
        panel (legend "trial N: not stable").
    """
    metrics = tuple(result.outputs if metrics is None else metrics)
    values = np.asarray(result.values, float)
    order = np.argsort(values, kind="stable")
    x = values[order]
    if xscale is None:
        xscale = "log" if (np.all(x > 0) and x[-1] / x[0] >= 20.0) else "linear"
    n = len(metrics)
    ncols = 2 if n > 1 else 1
    nrows = math.ceil(n / ncols)
    if fig is None:
        fig = Figure(figsize=(5.0 * ncols, 3.4 * nrows + 0.6), layout="constrained")
        FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, name in zip(axes, metrics):
        for i, t in enumerate(result.trials):
            colour = _COLOURS.get(t, f"C{i}")
            y = result.metric(name, t)[order]
            ax.plot(x, y, marker="o", markersize=3.5, linewidth=1.2, color=colour, label=f"trial {t}")
            bad = ~result.stable(t)[order]
            if np.any(bad):
                # crosses in the trial's colour, one row per trial just above the horizontal axis
                ax.plot(
                    x[bad],
                    np.full(int(bad.sum()), 0.03 + 0.05 * i),
                    linestyle="none",
                    marker="x",
                    markersize=7,
                    markeredgewidth=1.8,
                    color=colour,
                    transform=ax.get_xaxis_transform(),
                    label=f"trial {t}: not stable",
                )
        ax.set_xscale(xscale)
        ax.set_xlabel(f"{result.param} [{result.unit}]")
        ax.set_ylabel(f"{_LABELS.get(name, 'RMS ' + name)} [{SIGNAL_UNITS.get(name, '')}]")
        ax.grid(True, linewidth=0.4, alpha=0.6)
    for ax in axes[n:]:
        ax.set_visible(False)
    handles, labels = axes[0].get_legend_handles_labels()
    seen = {}
    for h, lab in zip(handles, labels):
        seen.setdefault(lab, h)
    axes[0].legend(list(seen.values()), list(seen), fontsize="small", framealpha=0.8)
    if title is None:
        how = (
            f"simulation, seeds {result.seeds[0]}-{result.seeds[-1]}"
            if len(result.seeds) > 1
            else f"simulation, seed {result.seeds[0]}"
            if result.seeds
            else "stationary RMS"
        )
        title = f"RMS metrics against {result.param} ({how})"
    fig.suptitle(title)
    return fig
