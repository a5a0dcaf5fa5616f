"""Figures of the lane-change studies (papers 000 and 001), from their JSON task results.

* :func:`plot_me_bars`: ME on validation data per driver and scenario, one
  bar per model or method (000 Fig. 9, 001 Fig. 5); unstable closed loops
  drawn as a hatched marker at the bottom of the axis, not as a number.
* :func:`plot_lanechange_params`: the identified continuous parameters per
  driver and scenario (000 Figs. 10 and 11), fits without a continuous
  equivalent left out and counted in the title.
* :func:`plot_lanechange_validation`: measured and predicted signals on a
  validation fold (000 Figs. 12-14, 001 Figs. 6 and 7).

Inputs are plain dicts (the task files of
:mod:`identification.lanechange.study`), so this module imports neither the
identification package nor the model code.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["plot_me_bars", "plot_lanechange_params", "plot_lanechange_validation"]

_ME_FLOOR = -1.0  # bottom of the ME axis [-]; lower values (and "unstable") are drawn at the floor


def _figure(w, h):
    fig = Figure(figsize=(w, h), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_me_bars(results, *, key="closed", output="mean", series=None, title=None) -> Figure:
    """Bar chart of the cross-validated ME per driver, one panel per scenario.

    Parameters
    ----------
    results : list of dict
        Task results (``driver``, ``scenario``, ``model``, ``method``, ``me``).
    key : {"closed", "open"}
        Validation loop.
    output : {"mean", "error", "theta_sw"}
    series : list of (model, method, key), optional
        Bars per driver (default: every model/method in ``results`` with ``key``).
    title : str, optional
    """
    if series is None:
        series = sorted({(r["model"], r["method"], key) for r in results})
    scenarios = sorted({r["scenario"] for r in results})
    drivers = sorted({r["driver"] for r in results})
    fig = _figure(2.2 + 1.1 * len(drivers) * max(1, len(series)) / 3, 2.0 * len(scenarios) + 0.6)
    axes = fig.subplots(len(scenarios), 1, sharex=True, squeeze=False)[:, 0]
    width = 0.8 / len(series)
    x = np.arange(len(drivers))
    for ax, s in zip(axes, scenarios):
        for j, (m, meth, k) in enumerate(series):
            vals, unstable = [], []
            for d in drivers:
                r = next(
                    (
                        r
                        for r in results
                        if r["driver"] == d and r["scenario"] == s and r["model"] == m and r["method"] == meth
                    ),
                    None,
                )
                v = None if r is None else r["me"][k].get(output)
                vals.append(np.nan if v is None else max(100 * v, 100 * _ME_FLOOR))
                unstable.append(r is not None and v is None)
            xs = x - 0.4 + (j + 0.5) * width
            ax.bar(xs, vals, width, label=f"{m}, {meth}, {k}-loop validation")
            for xi, u in zip(xs, unstable):
                if u:
                    ax.plot(xi, 100 * _ME_FLOOR, marker="x", color="k", ms=6)
        ax.set_ylim(100 * _ME_FLOOR, 100)
        ax.axhline(0, color="0.5", lw=0.6)
        ax.set_ylabel(f"scenario {s}\nME [%]")
    axes[-1].set_xticks(x, [d.replace("driver_", "") for d in drivers])
    axes[-1].set_xlabel("driver (x: unstable in closed loop; bars clipped at -100 %)")
    axes[0].legend(fontsize="small", loc="lower left")
    fig.suptitle(title or f"ME of {output} on validation data")
    return fig


_PARAMS = {
    "donges": ("K_Y", "T", "K_psi", "tau"),
    "mcruer": ("K_R", "T_R", "zeta", "tau"),
    "mcruer1": ("K_R", "T_R", "tau"),
}
_UNITS = {"K_Y": "rad/m", "T": "s", "K_psi": "rad/rad", "tau": "s", "K_R": "rad s/m", "T_R": "s", "zeta": "-"}


def plot_lanechange_params(results, *, model, method="indirect", truth_keys=None, title=None) -> Figure:
    """Identified continuous parameters per driver (markers) and scenario (colours), both folds.

    Fits without a continuous equivalent are not drawn; their number is in
    the panel title.
    """
    names = _PARAMS[model]
    sel = [r for r in results if r["model"] == model and r["method"] == method]
    drivers = sorted({r["driver"] for r in sel})
    scenarios = sorted({r["scenario"] for r in sel})
    fig = _figure(3.0 * len(names), 3.0)
    axes = fig.subplots(1, len(names), squeeze=False)[0]
    missing = 0
    for ax, name in zip(axes, names):
        for s in scenarios:
            xs, ys = [], []
            for r in sel:
                if r["scenario"] != s:
                    continue
                for f in r["fits"]:
                    c = f["continuous"]
                    if not c.get("exists"):
                        missing += name == names[0]
                        continue
                    xs.append(drivers.index(r["driver"]) + 1)
                    ys.append(c[name])
            ax.plot(xs, ys, "o", ms=4, label=f"scenario {s}")
        ax.set_xlabel("driver")
        ax.set_ylabel(f"{name} [{_UNITS[name]}]")
    axes[0].legend(fontsize="small")
    fig.suptitle(
        title
        or f"{model} ({method}): continuous parameters, both folds"
        f"{f'; {missing} fit(s) without continuous equivalent' if missing else ''}"
    )
    return fig


def plot_lanechange_validation(time, measured, predictions, *, title=None) -> Figure:
    """Measured and predicted signals on a validation segment.

    Parameters
    ----------
    time : array_like
        Time [s].
    measured : dict
        ``{"error": ..., "theta_sw": ..., "lane": ...}`` (lane optional).
    predictions : dict of str to dict
        Label -> ``{"error": ..., "theta_sw": ...}`` (an entry may lack
        ``error``: open-loop predictions).
    """
    t = np.asarray(time, float)
    fig = _figure(8.0, 5.0)
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(t, measured["error"], "k", lw=1.0, label="measured")
    ax2.plot(t, measured["theta_sw"], "k", lw=1.0, label="measured")
    for label, p in predictions.items():
        if p.get("error") is not None:
            ax1.plot(t, p["error"], lw=0.9, label=label)
        ax2.plot(t, p["theta_sw"], lw=0.9, label=label)
    ax1.set_ylabel("error = lane - y [m]")
    ax2.set_ylabel("theta_sw [rad]")
    ax2.set_xlabel("time [s]")
    ax1.legend(fontsize="small")
    ax2.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return fig
