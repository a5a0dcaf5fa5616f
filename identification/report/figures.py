"""Figures of a fit: Figures 6, 7, 8 and 11 of Niu & Cole [1]_ and the SNR figures.

* :func:`plot_vaf`: VAF per driver and trial (Figure 6);
* :func:`plot_parameter_sets`: identified parameter sets per driver
  (Figure 7);
* :func:`plot_signal_noise`: noise against signal level (Figure 8);
* :func:`plot_snr_parameters`, :func:`plot_validation_vaf`: the SNR
  re-identification's parameters and validation VAF;
* :func:`plot_fit_time_history`: measured against simulated handwheel angle
  (Figure 11).

The figures of a cohort take ``driver -> IdentificationResult`` (typed
results, e.g. from :func:`identification.report.tables.load_results`; a
dict of ``result.json`` dicts converts with
:func:`identification.report.tables.as_results`) and read their attributes;
the SNR figures read each result's SNR re-identification as an
:class:`~identification.fit.snr.SNRResult`
(:func:`identification.report.inputs.snr_result`).  Each function draws
into a new Agg figure unless given ``fig`` (cleared first) or ``ax``, as
those of :mod:`steerfeel.plots.time_history` do; save the figures with its
:func:`~steerfeel.plots.time_history.save_figure`.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from identification import metrics
from identification.report.inputs import parameter_status, snr_result, typed_results
from steerfeel.errors import DataError, ParameterError
from steerfeel.plots.time_history import SIGNAL_LABELS, prepare_figure, time_window
from steerfeel.signals import SIGNAL_UNITS

__all__ = [
    "AVERAGED_DRIVER",
    "SNR_PARAMETERS",
    "plot_fit_time_history",
    "plot_parameter_sets",
    "plot_signal_noise",
    "plot_snr_parameters",
    "plot_validation_vaf",
    "plot_vaf",
    "validation_vaf",
]

AVERAGED_DRIVER = "averaged"
"""str: driver id of the averaged driver (drawn last in :func:`plot_vaf`, as a line in :func:`plot_parameter_sets`)."""

_VAF_SERIES = (
    # (source, key, label, marker, colour, filled)
    ("single", "bj_vaf_identification", "Box-Jenkins", "x", "tab:blue", True),
    ("single", "vaf_identification", "single set", "^", "tab:red", True),
    ("per_trial", "vaf_identification", "per-trial sets", "o", "tab:green", True),
    ("single", "vaf_validation", "single set, validation", "^", "tab:red", False),
    ("per_trial", "vaf_validation", "per-trial sets, validation", "o", "tab:green", False),
)
_VALIDATION_OFFSET = 0.25  # [driver spacing] validation markers sit beside the identification ones


def _cohort(results) -> dict:
    """``driver -> IdentificationResult`` of a figure's ``results`` (:func:`typed_results`), not empty."""
    res = typed_results(results)
    if not res:
        raise ParameterError("results: expected a non-empty dict driver -> IdentificationResult")
    return res


def _driver_order(drivers) -> list:
    """Drivers sorted by id, the averaged driver last."""
    return sorted(drivers, key=lambda d: (d == AVERAGED_DRIVER, d))


def _driver_labels(drivers) -> list:
    """Short tick labels: ``driver_01`` -> ``1`` when every id is a common prefix and a number."""
    plain = [d for d in drivers if d != AVERAGED_DRIVER]
    prefix = os.path.commonprefix(plain) if len(plain) > 1 else ""
    while prefix and prefix[-1].isdigit():
        prefix = prefix[:-1]
    short = {}
    if prefix and all(d[len(prefix) :].isdigit() for d in plain):
        short = {d: str(int(d[len(prefix) :])) for d in plain}
    return [short.get(d, d) for d in drivers]


def _finite(value) -> float:
    """``value`` as a float, ``nan`` for None or anything not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return float("nan")
    return v if math.isfinite(v) else float("nan")


def _vaf_value(res, source, key, trial):
    """VAF ``key`` [%] of a result's single set or per-trial set in ``trial`` (nan where missing)."""
    if source == "single":
        row = res.vaf.get(trial) or {}
    else:
        row = (res.per_trial.get(trial) or {}).get("vaf") or {}
    return _finite(row.get(key))


def plot_vaf(results, *, ax=None) -> Figure:
    """VAF of the fitted models per driver and trial, like Figure 6 of [1]_.

    One panel per trial, drivers along the x axis (sorted, the averaged
    driver last and labelled ``averaged``).  Markers: Box-Jenkins model
    (blue crosses), single parameter set (red triangles) and per-trial sets
    (green circles) on the identification window; open triangles and
    circles beside them give the validation-window VAF of the single and
    per-trial sets.  Missing values (no per-trial sets, an unstable loop)
    are left out.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``; read: ``vaf`` (``{trial: {vaf_identification,
        vaf_validation, bj_vaf_identification, ...}}``) and ``per_trial``
        (``{trial: {"vaf": ...}}``).
    ax : matplotlib.axes.Axes or sequence of Axes, optional
        Axes to draw into, one per trial (in trial order).

    Returns
    -------
    matplotlib.figure.Figure
        The new figure, or that of ``ax`` (legend in its first Axes).

    Raises
    ------
    ParameterError
        Empty ``results`` (or result dicts), or ``ax`` not one Axes per trial.
    DataError
        No result has a VAF table.
    """
    res = _cohort(results)
    drivers = _driver_order(res)
    trials = sorted({int(n) for r in res.values() for n in r.vaf})
    if not trials:
        raise DataError("results: no VAF table in any result (nothing to plot)")
    if ax is None:
        fig = prepare_figure(None, figsize=(max(6.5, 2.0 + 0.45 * len(drivers)), 1.4 + 2.2 * len(trials)))
        axes = list(fig.subplots(len(trials), 1, sharex=True, squeeze=False)[:, 0])
    else:
        axes = [ax] if hasattr(ax, "plot") else list(ax)
        if len(axes) != len(trials):
            raise ParameterError(f"ax: {len(axes)} axes for {len(trials)} trials (one per trial)")
        fig = axes[0].figure
    x = np.arange(len(drivers), dtype=float)
    lowest = 0.0
    for a, n in zip(axes, trials):
        for source, key, label, marker, colour, filled in _VAF_SERIES:
            y = np.array([_vaf_value(res[d], source, key, n) for d in drivers])
            keep = np.isfinite(y)
            if not keep.any():
                continue
            dx = 0.0 if filled else _VALIDATION_OFFSET
            a.plot(
                x[keep] + dx,
                y[keep],
                linestyle="none",
                marker=marker,
                markersize=6 if filled else 5,
                color=colour,
                markerfacecolor=colour if filled else "none",
                markeredgewidth=1.2,
                label=label,
            )
            lowest = min(lowest, float(np.min(y[keep])))
        a.set_ylabel(f"trial {n}\nVAF [%]")
        a.grid(True, linewidth=0.4, alpha=0.6)
    for a in axes:
        a.set_ylim(lowest - 5.0 if lowest < 0 else 0.0, 103.0)
        a.set_xlim(-0.6, len(drivers) - 0.4)
        a.set_xticks(x)
        a.set_xticklabels(_driver_labels(drivers))
    axes[-1].set_xlabel("driver")
    handles = {}
    for a in axes:
        for h, lab in zip(*a.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    if handles:
        order = [s[2] for s in _VAF_SERIES if s[2] in handles]
        if ax is None:
            fig.legend(
                [handles[k] for k in order],
                order,
                loc="outside lower center",
                fontsize="small",
                ncol=min(len(order), 3),
            )
        else:
            axes[0].legend(
                [handles[k] for k in order],
                order,
                loc="lower left",
                fontsize="small",
                ncol=min(len(order), 3),
                framealpha=0.8,
            )
    if ax is None:
        fig.suptitle("VAF: identification window (filled), validation window (open)", fontsize="medium")
    return fig


def _unit_text(unit: str) -> str:
    """A unit for an axis label, powers as superscripts (``kg m^2`` -> ``kg m$^{2}$``)."""
    return re.sub(r"\^(-?\d+)", r"$^{\1}$", unit)


def _set_value(res, name):
    """``(value, se, status)`` of parameter ``name`` in a result's single set."""
    return _finite(getattr(res.params, name)), _finite(res.se.get(name)), parameter_status(res.flags, name)


_DRIVER_MARKER = {
    "linestyle": "none",
    "marker": "x",
    "color": "k",
    "markersize": 6,
    "markeredgewidth": 1.2,
    "label": "driver",
}
_UNSEEN_MARKER = {
    "linestyle": "none",
    "marker": "o",
    "markersize": 5,
    "markerfacecolor": "none",
    "markeredgecolor": "0.6",
    "color": "0.6",
    "label": "unseen",
}


def _parameter_panels(fig, names, units, individual, averaged, value_of, *, top, skip_nan, grouped, panel_extra=None):
    """The grid of parameter panels of :func:`plot_parameter_sets` and :func:`plot_snr_parameters`.

    One panel per parameter, at most four a row, the individual drivers
    along the x axis: a black cross with a ±1.96 standard-error bar where
    the se is finite and the status printed beside it unless "identified";
    "unseen" values grey and hollow with an "unseen" label; the averaged
    driver as a horizontal line (grey dashed and labelled when unseen,
    else solid black with a light ±1.96 se band).

    Parameters
    ----------
    fig : matplotlib.figure.Figure or None
        Figure to draw into (cleared first); None: a new Agg figure.
    names : list of str
        Parameters, one panel each.
    units : dict
        ``name -> unit`` for the y labels.
    individual : dict
        ``driver -> block`` of the individual drivers, in x-axis order.
    averaged : dict or None
        Block of the averaged driver.
    value_of : callable
        ``value_of(block, name) -> (value, se, status)``.
    top : float
        Figure height besides the panel rows [in].
    skip_nan : bool
        Leave out non-finite values (else drawn as they are, i.e. not seen).
    grouped : bool
        One line per panel for all crosses and one for all hollow circles
        (else one line per driver).
    panel_extra : callable, optional
        ``panel_extra(ax, name, legend)``, called after the averaged line,
        before the axes are labelled.

    Returns
    -------
    fig : matplotlib.figure.Figure
    legend : dict
        ``label -> handle``, in the order first drawn.
    """
    ncols = min(4, len(names))
    nrows = math.ceil(len(names) / ncols)
    fig = prepare_figure(fig, figsize=(2.9 * ncols, top + 2.3 * nrows))
    x = np.arange(1, len(individual) + 1, dtype=float)
    legend = {}
    for i, name in enumerate(names):
        ax = fig.add_subplot(nrows, ncols, i + 1)
        points = {"driver": ([], []), "unseen": ([], [])}
        for xi, block in zip(x, individual.values()):
            value, se, status = value_of(block, name)
            if skip_nan and not math.isfinite(value):
                continue
            unseen = status == "unseen"
            if grouped:
                xs, ys = points["unseen" if unseen else "driver"]
                xs.append(xi)
                ys.append(value)
            else:
                (h,) = ax.plot([xi], [value], **(_UNSEEN_MARKER if unseen else _DRIVER_MARKER))
                legend.setdefault(h.get_label(), h)
            if unseen:
                ax.annotate("unseen", (xi, value), textcoords="offset points", xytext=(4, 3), fontsize=6, color="0.5")
                continue
            if math.isfinite(se):
                ax.errorbar([xi], [value], yerr=[1.96 * se], fmt="none", ecolor="k", elinewidth=0.8, capsize=2)
            if status != "identified":
                ax.annotate(
                    status.replace("_", " "), (xi, value), textcoords="offset points", xytext=(4, 3), fontsize=6
                )
        for style in (_DRIVER_MARKER, _UNSEEN_MARKER):
            xs, ys = points[style["label"]]
            if xs:
                (h,) = ax.plot(xs, ys, **style)
                legend.setdefault(style["label"], h)
        if averaged is not None:
            value, se, status = value_of(averaged, name)
            if not skip_nan or math.isfinite(value):
                unseen = status == "unseen"
                h = ax.axhline(
                    value,
                    color="0.6" if unseen else "k",
                    linestyle="--" if unseen else "-",
                    linewidth=1.2,
                    label="averaged, unseen" if unseen else "averaged",
                )
                if unseen:
                    ax.annotate(
                        "averaged: unseen",
                        (0.0, value),
                        xycoords=("axes fraction", "data"),
                        textcoords="offset points",
                        xytext=(3, -8),
                        ha="left",
                        fontsize=6,
                        color="0.5",
                    )
                elif math.isfinite(se) and se > 0:
                    ax.axhspan(value - 1.96 * se, value + 1.96 * se, color="k", alpha=0.08, linewidth=0)
                legend.setdefault(h.get_label(), h)
        if panel_extra is not None:
            panel_extra(ax, name, legend)
        ax.set_ylabel(f"{name} [{_unit_text(units[name])}]")
        ax.grid(True, linewidth=0.4, alpha=0.6)
        if individual:
            ax.set_xlim(0.4, len(individual) + 0.6)
            ax.set_xticks(x)
            ax.set_xticklabels(_driver_labels(individual), fontsize="small")
        else:
            ax.set_xticks([])
        if i >= len(names) - ncols:
            ax.set_xlabel("driver")
    return fig, legend


def plot_parameter_sets(results, *, names=None, fig=None) -> Figure:
    """Identified single parameter sets per driver, like Figure 7 of [1]_.

    One small panel per parameter: each driver's value as a black cross
    (drivers along the x axis) with a ±1.96 standard-error bar where the
    standard error is finite, and the averaged driver as a solid horizontal
    line with a light ±1.96 se band.  Parameters flagged ``unseen`` (the
    data cannot pin them down: the value is the start value, not an
    estimate) are drawn grey and hollow, without error bar, and labelled
    "unseen"; parameters at a search bound are labelled "at bound".

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``; read: ``params``, ``se`` and ``flags``
        (``unseen``, ``at_bound``).
    names : sequence of str, optional
        Parameters to show, one panel each (default the eleven identified
        parameters, in the paper's order).
    fig : matplotlib.figure.Figure, optional
        Figure to draw into.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per parameter, at most four a row, a shared legend below.

    Raises
    ------
    ParameterError
        Empty ``results`` or ``names``, an unknown parameter name.
    DataError
        A result lacks a value of a requested parameter.
    """
    from steerfeel.parameters import IDENTIFIED, parameter_info

    res = _cohort(results)
    names = list(IDENTIFIED if names is None else ([names] if isinstance(names, str) else names))
    if not names:
        raise ParameterError("names: no parameter given")
    units = {n: parameter_info(n)["unit"] for n in names}
    for d, r in res.items():
        missing = [n for n in names if not hasattr(r.params, n)]
        if missing:
            raise DataError(f"result of driver {d}: no value of parameter '{missing[0]}'")
    individual = {d: res[d] for d in _driver_order(d for d in res if d != AVERAGED_DRIVER)}
    fig, legend = _parameter_panels(
        fig, names, units, individual, res.get(AVERAGED_DRIVER), _set_value, top=0.6, skip_nan=False, grouped=True
    )
    if legend and len(names) > 1:
        fig.legend(list(legend.values()), list(legend), loc="outside lower center", ncol=len(legend), fontsize="small")
    title = "identified single parameter sets (bars: ±1.96 standard errors)"
    fig.suptitle(title, fontsize="medium")
    return fig


def _vaf_percent(measured, simulated) -> float:
    """VAF [%] of eq. (4) of [1]_ (:func:`identification.metrics.vaf`), NaN where it is undefined."""
    try:
        return metrics.vaf(measured, simulated)
    except DataError:  # no measured energy: the legend then shows no VAF
        return float("nan")


def plot_fit_time_history(
    time, measured, simulated, *, window=None, title=None, fig=None, linewidth: float = 0.8
) -> Figure:
    """Measured against simulated handwheel angle, like Figure 11 of [1]_.

    The simulated curve's legend gives the VAF (eq. 4 of [1]_) over the
    samples shown.

    Parameters
    ----------
    time : array_like
        Time stamps [s].
    measured, simulated : array_like
        Handwheel angle theta_sw [rad], measured and simulated, one value
        per time stamp.
    window : (float, float), optional
        ``(start, end)`` [s]: show only ``start <= time < end``; default
        everything given.
    title : str, optional
        Figure title (default: "handwheel angle, measured and simulated").
    fig : matplotlib.figure.Figure, optional
        Figure to draw into.
    linewidth : float
        Line width [pt].

    Returns
    -------
    matplotlib.figure.Figure
        One Axes: measured (black) and simulated (red) over time.

    Raises
    ------
    ParameterError
        Arrays of different lengths or not 1-D, a bad ``window``
        (:func:`steerfeel.plots.time_history.time_window`).
    DataError
        No samples (in the window).
    """
    t = np.asarray(time, dtype=float)
    y = np.asarray(measured, dtype=float)
    s = np.asarray(simulated, dtype=float)
    if t.ndim != 1 or y.shape != t.shape or s.shape != t.shape:
        raise ParameterError(
            f"time, measured, simulated: expected 1-D arrays of one length, got shapes {t.shape}, {y.shape}, {s.shape}"
        )
    if window is not None:
        start, end = time_window(window, what="window")
        mask = (t >= start) & (t < end)
        t, y, s = t[mask], y[mask], s[mask]
    if t.size == 0:
        raise DataError("no samples to plot" + ("" if window is None else f" in the window {start:g} to {end:g} s"))
    fig = prepare_figure(fig, figsize=(9.0, 3.2))
    ax = fig.subplots()
    vaf = _vaf_percent(y, s)
    ax.plot(t, y, color="k", linewidth=linewidth, label="measured")
    ax.plot(
        t,
        s,
        color="tab:red",
        linewidth=linewidth,
        label="simulated" + (f" (VAF {vaf:.1f} %)" if math.isfinite(vaf) else ""),
    )
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"{SIGNAL_LABELS['theta_sw']}\ntheta_sw [{SIGNAL_UNITS.get('theta_sw', 'rad')}]")
    ax.grid(True, linewidth=0.4, alpha=0.6)
    ax.legend(loc="upper right", fontsize="small", ncol=2, framealpha=0.8)
    fig.suptitle("handwheel angle, measured and simulated" if title is None else title)
    return fig


# -- signal-dependent noise, SNR parameters, validation VAF (Figures 8-10 of [1]_) ----------------------------

SNR_PARAMETERS = ("SNR_W", "SNR_e", "SNR_psi", "SNR_theta_a")
"""tuple of str: the SNR noise parameters of [1]_ eq. (5), in the order of the stds they replace."""

_SNR_OF_STD = {"W": "SNR_W", "V_e": "SNR_e", "V_psi": "SNR_psi", "V_theta_a": "SNR_theta_a"}
_STD_OF_SNR = {v: k for k, v in _SNR_OF_STD.items()}
_NOISE_CHANNELS = (  # (channel, std name, signal label, signal unit)
    ("e", "V_e", "path error", "m"),
    ("psi", "V_psi", "heading", "rad"),
    ("theta_a", "V_theta_a", "muscle angle", "rad"),
)


def _typed(obj, what, expected):
    """``obj`` itself, a ParameterError when it is a dict (the figures read result objects)."""
    if isinstance(obj, Mapping):
        raise ParameterError(f"{what}: expected {expected}, got a dict")
    return obj


def _origin_line(ax, line, x_max, *, colour="k", label_prefix=""):
    """Draw ``y = slope x`` (an OriginLine, or None) from 0 to ``x_max`` with slope and R^2 in the label."""
    slope = _finite(getattr(line, "slope", None))
    if not (math.isfinite(slope) and x_max > 0):
        return None
    r2 = _finite(getattr(line, "r_squared", None))
    label = f"{label_prefix}line through origin, slope {slope:.3g}" + (f", R² {r2:.2f}" if math.isfinite(r2) else "")
    (h,) = ax.plot([0.0, x_max], [0.0, slope * x_max], color=colour, linewidth=1.0, label=label)
    return h


def plot_signal_noise(noise, *, measurement=None, fig=None) -> Figure:
    """Signal-dependent driver noise, like Figure 8 of [1]_.

    (a) the identified process-noise std ``W`` of each driver against the
    RMS of its estimated muscle activation torque ``T_a(exp)``, with the
    least-squares line through the origin; (b) the SNR ``RMS(T_a(exp))/W``
    per driver (crosses) and its mean over the drivers (solid line); (c),
    when ``measurement`` is given, the identified measurement-noise stds
    ``V_e``, ``V_psi``, ``V_theta_a`` of each trial against the RMS of the
    signals they corrupt (path error, heading, muscle angle), one panel
    each, with lines through the origin.

    Parameters
    ----------
    noise : identification.studies.signal_noise.SignalDependentNoise
        Its ``drivers`` (each ``driver``, ``W`` [N m], ``rms_T_a`` [N m],
        ``snr`` [-]), ``line`` (``slope`` [-], ``r_squared`` [-]) and
        ``mean_snr`` [-].
    measurement : identification.studies.signal_noise.MeasurementNoiseSignal, optional
        Its ``trials`` (each ``trial``, ``stds``: ``V_e`` [m], ``V_psi``
        [rad], ``V_theta_a`` [rad]; ``rms``: ``e`` [m], ``psi`` [rad],
        ``theta_a`` [rad]) and ``lines`` per channel.  Without it panel (c)
        is left out.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into.

    Returns
    -------
    matplotlib.figure.Figure
        Panels (a) and (b) in the top row, the three panels (c) below them.

    Raises
    ------
    ParameterError
        ``noise`` or ``measurement`` is a dict, not the result object.
    DataError
        No driver in ``noise`` (or no trial in ``measurement``).
    """
    noise = _typed(noise, "noise", "a SignalDependentNoise")
    drivers = list(noise.drivers or ())
    if not drivers:
        raise DataError("noise: no driver to plot (W against RMS T_a(exp))")
    if measurement is not None:
        measurement = _typed(measurement, "measurement", "a MeasurementNoiseSignal")
    trials = list(measurement.trials or ()) if measurement is not None else []
    if measurement is not None and not trials:
        raise DataError("measurement: no trial to plot (measurement noise against RMS signal)")
    fig = prepare_figure(fig, figsize=(10.0, 7.2 if trials else 3.8))
    if trials:
        grid = fig.add_gridspec(2, 6)
        ax_a, ax_b = fig.add_subplot(grid[0, :3]), fig.add_subplot(grid[0, 3:])
        ax_c = [fig.add_subplot(grid[1, 2 * i : 2 * i + 2]) for i in range(3)]
    else:
        ax_a, ax_b = fig.subplots(1, 2)
        ax_c = []
    order = _driver_order(str(d.driver) for d in drivers)
    by_id = {str(d.driver): d for d in drivers}
    labels = dict(zip(order, _driver_labels(order)))
    x = np.array([_finite(by_id[d].rms_T_a) for d in order])
    y = np.array([_finite(by_id[d].W) for d in order])
    ax_a.plot(x, y, linestyle="none", marker="x", color="k", markersize=7, markeredgewidth=1.3, label="driver")
    for d, xi, yi in zip(order, x, y):
        if math.isfinite(xi) and math.isfinite(yi):
            ax_a.annotate(labels[d], (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7)
    finite_x = x[np.isfinite(x)]
    _origin_line(ax_a, noise.line, 1.1 * float(finite_x.max()) if finite_x.size else 0.0)
    ax_a.set_xlim(left=0.0)
    ax_a.set_ylim(bottom=0.0)
    ax_a.set_xlabel("RMS T_a(exp) [N m]")
    ax_a.set_ylabel("W [N m]")
    ax_a.set_title("(a) process noise against RMS muscle torque", fontsize="medium")
    ax_a.legend(loc="upper left", fontsize="small", framealpha=0.8)

    snr = np.array([_finite(by_id[d].snr) for d in order])
    pos = np.arange(1, len(order) + 1, dtype=float)
    ax_b.plot(pos, snr, linestyle="none", marker="x", color="k", markersize=7, markeredgewidth=1.3, label="driver")
    mean = _finite(noise.mean_snr)
    if math.isfinite(mean):
        ax_b.axhline(mean, color="k", linewidth=1.2, label=f"mean SNR {mean:.3g}")
    ax_b.set_xlim(0.4, len(order) + 0.6)
    ax_b.set_xticks(pos)
    ax_b.set_xticklabels([labels[d] for d in order], fontsize="small")
    top = np.nanmax(np.append(snr, mean)) if np.isfinite(np.append(snr, mean)).any() else 1.0
    ax_b.set_ylim(0.0, 1.15 * top if top > 0 else 1.0)
    ax_b.set_xlabel("driver")
    ax_b.set_ylabel("SNR = RMS T_a(exp) / W [-]")
    ax_b.set_title("(b) signal-to-noise ratio per driver", fontsize="medium")
    ax_b.legend(loc="lower right", fontsize="small", framealpha=0.8)
    for a in (ax_a, ax_b):
        a.grid(True, linewidth=0.4, alpha=0.6)

    if trials:
        lines = measurement.lines or {}
        for ax, (channel, std, what, unit) in zip(ax_c, _NOISE_CHANNELS):
            xs = np.array([_finite((t.rms or {}).get(channel)) for t in trials])
            ys = np.array([_finite((t.stds or {}).get(std)) for t in trials])
            ax.plot(xs, ys, linestyle="none", marker="x", color="k", markersize=7, markeredgewidth=1.3, label="trial")
            for t, xi, yi in zip(trials, xs, ys):
                if math.isfinite(xi) and math.isfinite(yi):
                    ax.annotate(f"trial {t.trial}", (xi, yi), textcoords="offset points", xytext=(4, 3), fontsize=7)
            fx = xs[np.isfinite(xs)]
            _origin_line(ax, lines.get(channel), 1.1 * float(fx.max()) if fx.size else 0.0)
            ax.set_xlim(left=0.0)
            ax.set_ylim(bottom=0.0)
            ax.set_xlabel(f"RMS {what} {channel} [{unit}]")
            ax.set_ylabel(f"{std} [{unit}]")
            ax.grid(True, linewidth=0.4, alpha=0.6)
            ax.legend(loc="upper left", fontsize="x-small", framealpha=0.8)
        ax_c[1].set_title("(c) measurement noise against RMS signal", fontsize="medium")
    fig.suptitle("signal-dependent driver noise", fontsize="medium")
    return fig


def _snr_value(block, name):
    """(value, se, status) of one parameter of an SNR re-identification.

    SNRs: the identified (or scaled) value; for a kept (unseen) noise std,
    the geometric mean over the trials of the SNR it implies, status
    ``unseen``.  Other parameters: their value (shared by the trials).
    """
    flags = block.flags or {}
    unseen = set(flags.get("unseen") or ())
    se = _finite((block.se or {}).get(name))
    status = (
        "at_bound"
        if name in (flags.get("at_bound") or ())
        else ("poorly identified" if name in (flags.get("poorly_identified") or ()) else "identified")
    )
    if name in SNR_PARAMETERS:
        value = _finite((block.snr or {}).get(name))
        if not math.isfinite(value):
            implied = [_finite((v or {}).get(name)) for v in block.implied_snr.values()]
            implied = [v for v in implied if math.isfinite(v) and v > 0]
            value = float(np.exp(np.mean(np.log(implied)))) if implied else float("nan")
            status = "unseen"
        elif _STD_OF_SNR[name] in unseen:
            status = "unseen"
        return value, se, status
    per_trial = block.params
    value = _finite(getattr(per_trial[min(per_trial)], name, None) if per_trial else None)
    return value, se, ("unseen" if name in unseen else status)


def plot_snr_parameters(results, *, names=None, fig=None) -> Figure:
    """Parameter sets of the SNR re-identification per driver, like Figure 9 of [1]_.

    The single sets fitting trials 2 and 3 with the noise parameterised by
    signal-to-noise ratios ([1]_ section 5, eq. 5): one panel per parameter,
    each driver's value as a black cross with a ±1.96 standard-error bar
    where one is finite, the averaged driver as a solid horizontal line and,
    on the SNR_W panel, the mean of the individual drivers' scaled SNR_W as
    a red dashed line.  Parameters kept at their single-set values (unseen
    by these trials) are drawn grey and hollow and labelled "unseen" (for a
    kept noise std, the SNR it implies); "at bound" and "poorly identified"
    are labelled too.  Drivers without an SNR result are listed under the
    figure.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``; read: the SNR re-identification of each
        (:func:`~identification.report.inputs.snr_result`: ``snr``, ``se``,
        ``params`` per trial, ``implied_snr`` per trial, ``flags``).
    names : sequence of str, optional
        Parameters, one panel each (default: the eleven identified
        parameters in the paper's order, the four noise stds replaced by
        their SNRs).
    fig : matplotlib.figure.Figure, optional
        Figure to draw into.

    Returns
    -------
    matplotlib.figure.Figure
        One panel per parameter; the drivers without an SNR result are
        named in its title.

    Raises
    ------
    ParameterError
        Empty ``results`` (or result dicts) or ``names``, an unknown
        parameter name.
    DataError
        No result has an SNR re-identification.
    """
    from steerfeel.parameters import IDENTIFIED, parameter_info

    res = _cohort(results)
    names = (
        [_SNR_OF_STD.get(n, n) for n in IDENTIFIED]
        if names is None
        else ([names] if isinstance(names, str) else list(names))
    )
    if not names:
        raise ParameterError("names: no parameter given")
    units = {}
    for n in names:
        units[n] = "-" if n in SNR_PARAMETERS else parameter_info(n)["unit"]
    blocks = {d: snr_result(r) for d, r in res.items()}
    missing = [d for d in _driver_order(res) if not blocks[d]]
    have = {d: b for d, b in blocks.items() if b}
    if not have:
        raise DataError("results: no SNR re-identification in any result (nothing to plot)")
    individual = {d: have[d] for d in _driver_order(d for d in have if d != AVERAGED_DRIVER)}

    def mean_snr_w(ax, name, legend):
        if name == "SNR_W" and individual:
            vals = [_snr_value(b, name) for b in individual.values()]
            vals = [v for v, _, s in vals if math.isfinite(v) and s != "unseen"]
            if vals:
                h = ax.axhline(
                    float(np.mean(vals)),
                    color="tab:red",
                    linestyle="--",
                    linewidth=1.2,
                    label="mean of the drivers' SNR_W",
                )
                legend.setdefault(h.get_label(), h)
        ax.margins(y=0.12)  # room for the "unseen" / "at bound" labels

    fig, legend = _parameter_panels(
        fig,
        names,
        units,
        individual,
        have.get(AVERAGED_DRIVER),
        _snr_value,
        top=0.9,
        skip_nan=True,
        grouped=False,
        panel_extra=mean_snr_w,
    )
    if legend:
        fig.legend(
            list(legend.values()), list(legend), loc="outside lower center", ncol=min(len(legend), 4), fontsize="small"
        )
    trials = sorted({int(n) for b in have.values() for n in (b.trials or ())})
    title = "parameter sets with SNR noise parameters" + (f", trials {', '.join(map(str, trials))}" if trials else "")
    title += " (bars: ±1.96 standard errors)"
    if missing:
        title += f"\nno SNR result: {', '.join(missing)}"
    fig.suptitle(title, fontsize="medium")
    return fig


_VALIDATION_SERIES = (
    # (key, label, marker, colour, linestyle)
    ("bj_vaf_identification", "Box-Jenkins, identification data", "^", "k", "-"),
    ("vaf_identification", "parametric model, identification data", "x", "tab:red", "-"),
    ("vaf_validation", "parametric model, validation data", "x", "k", "--"),
)


def validation_vaf(results, *, source="snr") -> dict:
    """Mean VAF over the trials per driver: the data of :func:`plot_validation_vaf`.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``.
    source : {"snr", "single"}
        ``"snr"``: the VAF table of the SNR re-identification (the ``vaf``
        of :func:`~identification.report.inputs.snr_result`, trials 2 and
        3); ``"single"``: that of the single parameter set (the result's
        ``vaf``, every fitted trial).

    Returns
    -------
    dict
        ``driver -> {key: mean VAF [%], "trials": [...], "unstable": [...]}``
        for the keys ``bj_vaf_identification``, ``vaf_identification``,
        ``vaf_validation`` (nan where a trial lacks the value; trials whose
        parametric VAF is missing because the closed loop was unstable are
        listed under ``unstable``); drivers without the table are left out.
    """
    if source not in ("snr", "single"):
        raise ParameterError(f"source: expected 'snr' or 'single', got {source!r}")
    out = {}
    for d, r in _cohort(results).items():
        if source == "snr":
            snr = snr_result(r)
            rows = snr.vaf if snr is not None else {}
        else:
            rows = r.vaf
        if not rows:
            continue
        entry = {
            "trials": sorted(rows),
            "unstable": sorted(
                n
                for n, v in rows.items()
                if (v or {}).get("vaf_identification", 0.0) is None or (v or {}).get("vaf_validation", 0.0) is None
            ),
        }
        for key, *_ in _VALIDATION_SERIES:
            vals = [_finite((rows[n] or {}).get(key)) for n in sorted(rows)]
            entry[key] = float(np.mean(vals)) if vals and all(math.isfinite(v) for v in vals) else float("nan")
        out[d] = entry
    return out


def plot_validation_vaf(results, *, source="snr", ax=None) -> Figure:
    """Identification and validation VAF per driver, like Figure 10 of [1]_.

    Mean VAF over the trials for each driver, the averaged driver last
    (``averaged``, driver 14 in [1]_): the Box-Jenkins model on the
    identification data (triangles on a black solid line), the parametric
    model on the identification data (red crosses on a red solid line) and
    on the validation data (black crosses on a dashed line).  A driver whose
    closed loop is unstable in some trial has no parametric VAF there: it is
    marked "unstable" instead of a value.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``.
    source : {"snr", "single"}
        The parameter sets: the SNR re-identification of [1]_ section 5
        (default, as the paper's figure) or the single sets of all trials
        (see :func:`validation_vaf`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw into.

    Returns
    -------
    matplotlib.figure.Figure
        The new figure or that of ``ax``: one line per VAF series over the
        drivers.

    Raises
    ------
    ParameterError
        Empty ``results`` (or result dicts) or an unknown ``source``.
    DataError
        No result has the VAF table of ``source``.
    """
    table = validation_vaf(results, source=source)
    if not table:
        what = "an SNR re-identification" if source == "snr" else "a VAF table"
        raise DataError(f"results: no result has {what} (nothing to plot)")
    drivers = _driver_order(table)
    if ax is None:
        fig = prepare_figure(None, figsize=(max(6.5, 2.0 + 0.5 * len(drivers)), 4.2))
        ax = fig.subplots()
    else:
        fig = ax.figure
    x = np.arange(len(drivers), dtype=float)
    lowest = 0.0
    for key, label, marker, colour, style in _VALIDATION_SERIES:
        y = np.array([table[d][key] for d in drivers])
        ax.plot(
            x,
            y,
            linestyle=style,
            marker=marker,
            color=colour,
            markersize=6,
            markeredgewidth=1.2,
            markerfacecolor="none" if marker == "^" else colour,
            linewidth=1.0,
            label=label,
        )
        if np.isfinite(y).any():
            lowest = min(lowest, float(np.nanmin(y)))
    for xi, d in zip(x, drivers):
        if table[d]["unstable"]:
            ax.annotate(
                "unstable: trial " + ", ".join(map(str, table[d]["unstable"])),
                (xi, 2.0),
                rotation=90,
                ha="center",
                va="bottom",
                fontsize=7,
                color="tab:red",
            )
    ax.set_xlim(-0.6, len(drivers) - 0.4)
    ax.set_ylim(lowest - 5.0 if lowest < 0 else 0.0, 103.0)
    ax.set_xticks(x)
    ax.set_xticklabels(_driver_labels(drivers))
    ax.set_xlabel("driver")
    ax.set_ylabel("mean VAF over the trials [%]")
    ax.grid(True, linewidth=0.4, alpha=0.6)
    ax.legend(loc="lower left", fontsize="small", framealpha=0.8)
    trials = sorted({n for d in drivers for n in table[d]["trials"]})
    sets = "SNR noise parameters" if source == "snr" else "single parameter sets"
    fig.suptitle(
        f"validation of the parametric model ({sets}), mean over trials {', '.join(map(str, trials))}",
        fontsize="medium",
    )
    return fig
