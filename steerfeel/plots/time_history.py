"""Time histories of trial records (the layout of Figure 11 of Niu & Cole [1]_) and saving figures.

The figures of a fit (Figures 6, 7, 8 and 11 of [1]_) are in
:mod:`identification.report.figures`.

The figures are built on :class:`matplotlib.figure.Figure` directly, with
the Agg canvas, so nothing here needs (or touches) a display or the pyplot
state; pass ``fig=matplotlib.pyplot.figure()`` to draw into an interactive
figure instead.  The only I/O is :func:`save_figure`.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

import math
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from steerfeel.errors import DataError, ParameterError, SteerfeelError
from steerfeel.files import atomic_open
from steerfeel.signals import SIGNAL_UNITS

__all__ = [
    "DEFAULT_SIGNALS",
    "FIGURE_FORMATS",
    "SIGNAL_LABELS",
    "plot_time_histories",
    "prepare_figure",
    "record_label",
    "resolve_signals",
    "save_figure",
    "time_window",
]

DEFAULT_SIGNALS = ("theta_sw", "r", "T_d", "e")
"""tuple of str: signals plotted by default (handwheel angle first, as in [1]_ Figure 11)."""

FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
"""dict: figure file extension -> matplotlib format."""

SIGNAL_LABELS = {
    "theta_sw": "handwheel angle",
    "theta_c": "column angle",
    "theta_a": "muscle length",
    "r": "target path",
    "y": "lateral position",
    "T_d": "torque disturbance",
    "T_a": "activation torque",
    "e": "path error",
    "e_ts": "previewed path error",
    "psi": "heading",
    "r_z": "yaw rate",
    "a_y": "lateral acc.",
    "F_yf": "front tyre force",
    "alpha": "cognitive command",
    "alpha_rd": "reflex command",
    "u": "muscle command",
}


def time_window(window, *, what: str = "window", expected: str = "(start, end) in s") -> tuple:
    """``(start, end)`` [s] of a time window given as two numbers, checked.

    Parameters
    ----------
    window : (float, float)
        Start and end time [s].
    what : str, optional
        The argument's name, for the error message (``"window"``,
        ``"--window"``).
    expected : str, optional
        What the argument may be, for the error message.

    Returns
    -------
    tuple of (float, float)
        ``(start, end)`` [s], finite, ``start < end``.

    Raises
    ------
    ParameterError
        Not two numbers, not finite, or ``start >= end``.
    """
    try:
        start, end = (float(v) for v in window)
    except (TypeError, ValueError):
        raise ParameterError(f"{what}: expected {expected}, got {window!r}") from None
    if not (math.isfinite(start) and math.isfinite(end) and start < end):
        raise ParameterError(f"{what}: need finite start < end, got ({start:g}, {end:g})")
    return start, end


def prepare_figure(fig, *, figsize: tuple) -> Figure:
    """The figure to draw into: ``fig`` cleared, or a new constrained-layout figure on the Agg canvas.

    Parameters
    ----------
    fig : matplotlib.figure.Figure or None
        A figure to reuse (e.g. ``matplotlib.pyplot.figure()``), or None.
    figsize : (float, float)
        Size of a new figure [in].

    Returns
    -------
    matplotlib.figure.Figure
        Empty; a new one needs no display and touches no pyplot state.
    """
    if fig is None:
        fig = Figure(figsize=figsize, layout="constrained")
        FigureCanvasAgg(fig)
    else:
        fig.clear()
    return fig


def _source(record, index):
    meta = record.metadata
    return meta.get("file") or f"record {index + 1}"


def record_label(record, index: int = 0, *, with_trial: bool = True) -> str:
    """Legend label of a record: ``"driver_01, trial 3"`` from its metadata.

    Falls back to the file name (or ``record N``) when driver and trial are
    unknown; ``with_trial=False`` leaves the trial out.
    """
    meta = record.metadata
    parts = []
    if meta.get("driver") is not None:
        parts.append(str(meta["driver"]))
    if with_trial and meta.get("trial") is not None:
        parts.append(f"trial {meta['trial']}")
    if meta.get("noise") is False:
        parts.append("noise-free")
    if not parts:
        return os.path.basename(str(meta.get("file") or f"record {index + 1}"))
    return ", ".join(parts)


def _select(record, index, window):
    """(time, signals) of a record restricted to the window."""
    if window is None:
        return record.time, record.signals
    if isinstance(window, str):
        try:
            part = record.window(window)
        except ParameterError as exc:
            raise ParameterError(f"{_source(record, index)}: --window: {exc}") from None
        if part.n_samples == 0:
            raise DataError(f"{_source(record, index)}: window {window!r} holds no samples")
        return part.time, part.signals
    start, end = time_window(window, what="--window", expected="a window name or (start, end) in s")
    mask = (record.time >= start) & (record.time <= end)
    if not mask.any():
        raise DataError(
            f"{_source(record, index)}: no samples in the time window {start:g} to {end:g} s "
            f"(record: {record.time[0]:g} to {record.time[-1]:g} s)"
        )
    return record.time[mask], {k: v[mask] for k, v in record.signals.items()}


def resolve_signals(records, signals=None) -> list:
    """The signals :func:`plot_time_histories` draws, in order.

    ``None`` gives :data:`DEFAULT_SIGNALS` without those that no record has
    or that are zero in every record (``r`` in trial 1, ``T_d`` in trials 2
    and 3); named signals must each be in at least one record.

    Raises
    ------
    ParameterError
        Empty list.
    DataError
        A named signal is in none of the records.
    """
    if signals is None:
        chosen = [s for s in DEFAULT_SIGNALS if any(s in r.signals and np.any(r.signals[s]) for r in records)]
        return chosen or [s for s in DEFAULT_SIGNALS if any(s in r.signals for r in records)]
    signals = [signals] if isinstance(signals, str) else list(signals)
    if not signals:
        raise ParameterError("--signals: no signal given")
    for s in signals:
        if not any(s in r.signals for r in records):
            have = sorted(set().union(*(r.signals for r in records)))
            raise DataError(f"--signals: signal {s!r} is in none of the records (signals found: {', '.join(have)})")
    return signals


def plot_time_histories(
    records, *, signals=None, window=None, fig=None, title=None, labels=None, linewidth: float = 0.8
) -> Figure:
    """Time histories of one or more trial records, one subplot per signal.

    Like Figure 11 of [1]_ (handwheel angle of the measured and simulated
    driver): the records are overlaid in each subplot and labelled with
    driver and trial from their metadata; axis labels carry the units of
    the records' metadata.

    Parameters
    ----------
    records : TrialData or sequence of TrialData
        Records to overlay.
    signals : sequence of str, optional
        Signals to plot, one subplot each, top to bottom.  Default
        :data:`DEFAULT_SIGNALS`, leaving out any that no record has or that
        is zero in every record (``r`` in trial 1, ``T_d`` in trials 2, 3);
        named signals must each be in at least one record.
    window : str or (float, float), optional
        A metadata window name (``"identification"``, ``"validation"``) or
        ``(start, end)`` [s]; default the whole record.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (cleared first); default a new Agg figure.
    title : str, optional
        Figure title (default: the trial(s) and window).
    labels : sequence of str, optional
        Legend labels, one per record (default :func:`record_label`).
    linewidth : float
        Line width [pt].

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ParameterError
        Bad ``window``, ``labels`` or an empty signal list.
    DataError
        A named signal is in none of the records, or a window holds no
        samples.
    """
    if hasattr(records, "signals"):
        records = [records]
    records = list(records)
    if not records:
        raise ParameterError("no records to plot")
    trials = sorted({r.metadata.get("trial") for r in records if r.metadata.get("trial") is not None})
    one_trial = len(trials) == 1 and all(r.metadata.get("trial") is not None for r in records)
    if labels is None:
        labels = [record_label(r, i, with_trial=not one_trial) for i, r in enumerate(records)]
    elif len(labels) != len(records):
        raise ParameterError(f"labels: {len(labels)} labels for {len(records)} records")
    signals = resolve_signals(records, signals)
    selected = [_select(r, i, window) for i, r in enumerate(records)]

    fig = prepare_figure(fig, figsize=(9.0, 1.2 + 1.9 * len(signals)))
    axes = fig.subplots(len(signals), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, signals):
        units = {r.metadata.get("units", {}).get(name) for r in records if name in r.signals}
        units.discard(None)
        unit = "/".join(sorted(units)) if units else SIGNAL_UNITS.get(name, "-")
        for (t, sig), label in zip(selected, labels):
            if name in sig:
                ax.plot(t, sig[name], linewidth=linewidth, label=label)
        descr = SIGNAL_LABELS.get(name)
        ax.set_ylabel(f"{descr}\n{name} [{unit}]" if descr else f"{name} [{unit}]")
        ax.grid(True, linewidth=0.4, alpha=0.6)
    axes[-1].set_xlabel("time [s]")
    if len(records) > 1 or labels[0]:
        axes[0].legend(loc="upper right", fontsize="small", ncol=min(len(records), 4), framealpha=0.8)
    if title is None:
        title = ("trial " + ", ".join(str(t) for t in trials)) if trials else "time histories"
        if isinstance(window, str):
            title += f" ({window} window)"
        elif window is not None:
            title += f" ({float(window[0]):g} to {float(window[1]):g} s)"
    fig.suptitle(title)
    return fig


def save_figure(fig, path, *, dpi: int = 150) -> None:
    """Save a figure atomically; the format follows the extension (.png, .pdf, .svg).

    The figure is written to a temporary file in the target directory and
    moved into place with :func:`os.replace`, so no partial file is left.

    Raises
    ------
    ParameterError
        Unknown extension.
    SteerfeelError
        The file cannot be written (e.g. the directory does not exist).
    """
    src = os.fspath(path)
    ext = os.path.splitext(src)[1].lower()
    fmt = FIGURE_FORMATS.get(ext)
    if fmt is None:
        raise ParameterError(
            f"{src}: unknown figure type {ext or '(no extension)'!r} (expected {', '.join(FIGURE_FORMATS)})"
        )
    directory = os.path.dirname(os.path.abspath(src))
    if not os.path.isdir(directory):
        raise SteerfeelError(f"{src}: cannot write figure (directory {directory!r} does not exist)")
    with atomic_open(src, binary=True) as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)
