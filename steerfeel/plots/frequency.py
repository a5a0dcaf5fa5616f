"""Bode plots of identified drivers: model band beside the Box-Jenkins response.

:func:`plot_frequency_responses` draws, per transfer (``theta_sw/r``,
``theta_sw/T_d``, ...), the magnitude and phase of one or more
:class:`steerfeel.frequency.FrequencyBand` (the identified model's nominal
response with its uncertainty band) and of any
:class:`steerfeel.frequency.FrequencyResponse` (e.g. the Box-Jenkins model
of the same driver and trial, from ``identification.studies.frequency``).

Built on :class:`matplotlib.figure.Figure` with the Agg canvas (no display,
no pyplot state), like :mod:`steerfeel.plots.time_history`; save with
:func:`steerfeel.plots.time_history.save_figure`.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from steerfeel.errors import ParameterError
from steerfeel.frequency import FrequencyBand, FrequencyResponse, transfer_unit

__all__ = ["plot_frequency_responses"]

_PHASE_UNITS = {"deg": 180.0 / math.pi, "rad": 1.0}


def _as_list(x, cls, what):
    if x is None:
        return []
    items = [x] if isinstance(x, cls) else list(x)
    for it in items:
        if not isinstance(it, cls):
            raise ParameterError(f"{what}: expected {cls.__name__} objects, got {type(it).__name__}")
    return items


def _trial_text(obj):
    return "" if obj.trial is None else f", trial {obj.trial}"


def _clip_magnitude_axis(ax, lines, *, margin=30.0):
    """Keep the magnitude axis on the lines: a band far wider than them is cut at the frame."""
    vals = np.concatenate([np.ravel(v) for v in lines]) if lines else np.array([])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if vals.size:
        ax.set_ylim(vals.min() / margin, vals.max() * margin)


def plot_frequency_responses(
    bands=None, *, responses=None, keys=None, phase_unit="deg", fig=None, title=None
) -> Figure:
    """Bode plot: model bands and other responses, one column per transfer.

    Parameters
    ----------
    bands : FrequencyBand or sequence of FrequencyBand, optional
        Identified-model responses with their uncertainty band (solid line:
        nominal; shaded: ``[lower, upper]``).
    responses : FrequencyResponse or sequence of FrequencyResponse, optional
        Further responses drawn dashed, e.g. Box-Jenkins models (labelled by
        their ``system`` and trial).
    keys : sequence of str, optional
        Transfers to show, one column each (default every key found, in
        order of appearance).
    phase_unit : {"deg", "rad"}
        Unit of the phase axis (the data are in rad).
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (default a new Agg figure).
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Two rows (magnitude, log-log; phase, semilog-x) by one column per
        transfer.  The magnitude axis spans the drawn lines (times/divided
        by 30); a band wider than that is cut at the frame.

    Raises
    ------
    ParameterError
        Nothing to plot, an unknown ``phase_unit``, or a requested key that no
        band or response has.
    """
    bands = _as_list(bands, FrequencyBand, "bands")
    responses = _as_list(responses, FrequencyResponse, "responses")
    if phase_unit not in _PHASE_UNITS:
        raise ParameterError(f"phase_unit must be 'deg' or 'rad', got {phase_unit!r}")
    found = list(dict.fromkeys([k for b in bands for k in b.keys()] + [k for r in responses for k in r.keys()]))
    if keys is None:
        keys = found
    else:
        keys = [keys] if isinstance(keys, str) else list(keys)
        missing = [k for k in keys if k not in found]
        if missing:
            raise ParameterError(f"no band or response has '{missing[0]}' (have: {', '.join(found) or 'none'})")
    if not keys:
        raise ParameterError("nothing to plot: give at least one band or response")
    scale = _PHASE_UNITS[phase_unit]
    if fig is None:
        fig = Figure(figsize=(4.8 * len(keys), 6.4), layout="constrained")
        FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(keys), squeeze=False, sharex="col")
    colours = [f"C{i}" for i in range(10)]
    for col, key in enumerate(keys):
        am, ap = axes[0, col], axes[1, col]
        ci = 0
        lines = []
        for b in bands:
            if key not in b.magnitude:
                continue
            c = colours[ci % 10]
            ci += 1
            w = b.omega
            m, p = b.magnitude[key], b.phase[key]
            label = f"model{_trial_text(b)}"
            am.loglog(w, np.abs(b.nominal[key]), color=c, lw=1.6, label=label)
            lines.append(np.abs(b.nominal[key]))
            am.fill_between(
                w,
                m.lower,
                m.upper,
                color=c,
                alpha=0.25,
                lw=0,
                label=f"{100 * b.level:.0f} % band ({b.method.replace('_', ' ')})",
            )
            ap.semilogx(w, b.nominal.phase(key) * scale, color=c, lw=1.6)
            ap.fill_between(w, p.lower * scale, p.upper * scale, color=c, alpha=0.25, lw=0)
        for r in responses:
            if key not in r:
                continue
            c = colours[ci % 10]
            ci += 1
            label = f"{r.system or 'response'}{_trial_text(r)}"
            am.loglog(r.omega, r.magnitude(key), color=c, ls="--", lw=1.4, label=label)
            lines.append(r.magnitude(key))
            ap.semilogx(r.omega, r.phase(key) * scale, color=c, ls="--", lw=1.4)
        _clip_magnitude_axis(am, lines)
        out, inp = key.split("/")
        am.set_title(f"{out} / {inp}")
        am.set_ylabel(f"magnitude [{transfer_unit(out, inp)}]")
        ap.set_ylabel(f"phase [{phase_unit}]")
        ap.set_xlabel("angular frequency [rad/s]")
        for ax in (am, ap):
            ax.grid(True, which="both", alpha=0.3)
        am.legend(fontsize="small", loc="best")
    if title:
        fig.suptitle(title)
    return fig
