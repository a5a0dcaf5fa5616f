"""Figures of sensitivity studies: Sobol' indices, Morris screening, local derivatives, identifiability.

* :func:`plot_sobol`: first-order ``S1`` and total ``ST`` Sobol' indices
  [2]_ as bars with their confidence intervals, one panel per output;
* :func:`plot_morris`: Morris ``mu*`` against ``sigma`` [3]_ [4]_, with
  the interval of ``mu*``, one panel per output;
* :func:`plot_local`: normalised local derivatives, one panel per output;
* :func:`plot_identifiability`: eigenvectors of the normalised Fisher
  information, poorest-identified combination first, with the eigenvalues.

The functions take the typed results of ``identification.studies.sensitivity``
(:class:`~identification.studies.sensitivity.GlobalSensitivity`,
:class:`~identification.studies.sensitivity.LocalSensitivity`,
:class:`~identification.studies.sensitivity.Identifiability`); a
``sensitivity.json`` read back becomes one by
:func:`~identification.studies.sensitivity.sensitivity_from_dict`.
Figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas
(no display, no pyplot state); save them with
:func:`steerfeel.plots.time_history.save_figure`.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024.
.. [2] A. Saltelli et al., *Global Sensitivity Analysis: The Primer*,
   Wiley, 2008.  doi:10.1002/9780470725184
.. [3] M. D. Morris, "Factorial sampling plans for preliminary computational
   experiments", Technometrics 33(2), 161-174, 1991.
   doi:10.1080/00401706.1991.10484804
.. [4] F. Campolongo, J. Cariboni and A. Saltelli, "An effective screening
   design for sensitivity analysis of large models", Environmental
   Modelling & Software 22(10), 1509-1518, 2007.
   doi:10.1016/j.envsoft.2006.10.004
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from identification.studies.sensitivity import GlobalSensitivity, Identifiability, LocalSensitivity
from steerfeel.errors import DataError, ParameterError

__all__ = ["plot_sobol", "plot_morris", "plot_local", "plot_identifiability"]


def _typed(result, cls, caller, needs):
    """``result`` if it is a ``cls``; a dict or anything else is refused in one line."""
    if isinstance(result, dict):
        raise ParameterError(
            f"{caller}: expected a {cls.__name__}, got a dict (read a sensitivity.json with "
            f"identification.studies.sensitivity.sensitivity_from_dict)"
        )
    if not isinstance(result, cls):
        raise DataError(f"{caller} needs {needs}, got {type(result).__name__}")
    return result


def _num(v):
    return math.nan if v is None else float(v)


def _arr(values):
    return np.array([_num(v) for v in values], float)


def _outputs(result, outputs):
    known = list(result.outputs)
    if outputs is None:
        return known
    if isinstance(outputs, str):
        outputs = [outputs]
    for o in outputs:
        if o not in known:
            raise ParameterError(f"unknown output '{o}' (in the result: {', '.join(known)})")
    return list(outputs)


def _global_parts(result, outputs, method, caller):
    """``(result, outputs to draw, parameter names)`` of a global result of ``method`` for ``caller``."""
    label = {"sobol": "a Sobol' result", "morris": "a Morris result"}[method]
    result = _typed(result, GlobalSensitivity, caller, label)
    if result.method != method:
        raise DataError(f"{caller} needs {label}, got method {result.method!r}")
    outs = _outputs(result, outputs)
    if not outs:
        raise DataError("result: no outputs to plot")
    return result, outs, list(result.names)


def _grid(n, fig, width=4.2, height=3.2):
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    if fig is None:
        fig = Figure(figsize=(width * cols + 0.6, height * rows + 0.6), layout="constrained")
        FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for a in axes[n:]:
        a.set_visible(False)
    return fig, axes[:n]


def _unit(result, o):
    u = (result.units or {}).get(o)
    return u if u and u != "-" else ""


def _unit_label(result, o):
    u = _unit(result, o)
    return f"{o} [{u}]" if u else o


def plot_sobol(result, *, outputs=None, fig=None) -> Figure:
    """Sobol' ``S1`` and ``ST`` per parameter as bars with interval error bars.

    Parameters
    ----------
    result : GlobalSensitivity
        A Sobol' result (``method == "sobol"``).
    outputs : sequence of str, optional
        Outputs to draw (default all), one panel each.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (default a new Agg figure).

    Returns
    -------
    matplotlib.figure.Figure
        Each panel's title gives the output, the blocks used and, where some
        were left out or clipped, the unstable rule.
    """
    res, outs, names = _global_parts(result, outputs, "sobol", "plot_sobol")
    fig, axes = _grid(len(outs), fig, width=max(4.2, 0.55 * len(names) + 1.5))
    x = np.arange(len(names), dtype=float)
    conf = res.settings.get("conf_level", 0.95)
    unstable = res.unstable or {}
    for a, o in zip(axes, outs):
        ind = res.indices[o]
        for key, dx, colour in (("S1", -0.2, "tab:blue"), ("ST", 0.2, "tab:orange")):
            v, c = _arr(ind[key]), _arr(ind[f"{key}_conf"])
            a.bar(
                x + dx,
                np.nan_to_num(v),
                width=0.4,
                color=colour,
                label=key,
                yerr=np.nan_to_num(c),
                capsize=3,
                error_kw={"elinewidth": 1.0},
            )
        a.axhline(0.0, color="k", linewidth=0.6)
        a.set_xticks(x)
        a.set_xticklabels(names, rotation=45, ha="right")
        a.set_ylabel("Sobol' index [-]")
        n_used, n = ind.get("n_used"), res.n
        pu = unstable.get("per_output", {}).get(o, {})
        extra = ""
        if pu.get("n_rows_nonfinite"):
            extra = f"; {pu['n_rows_nonfinite']} unstable rows, {unstable.get('rule_name', '')}"
        a.set_title(f"{_unit_label(res, o)}\nN = {n_used} of {n}{extra}", fontsize=9)
        a.grid(True, axis="y", linewidth=0.4, alpha=0.6)
    axes[0].legend(title=f"{100 * conf:.0f} % intervals", fontsize=8, title_fontsize=8)
    return fig


def plot_morris(result, *, outputs=None, fig=None) -> Figure:
    """Morris screening: ``mu*`` against ``sigma`` per parameter, with the interval of ``mu*``.

    Parameters
    ----------
    result : GlobalSensitivity
        A Morris result (``method == "morris"``).
    outputs : sequence of str, optional
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
        The dashed line ``sigma = mu*`` separates mostly linear/additive
        effects (below) from non-linear or interacting ones (above) [4]_.
    """
    res, outs, names = _global_parts(result, outputs, "morris", "plot_morris")
    fig, axes = _grid(len(outs), fig)
    for a, o in zip(axes, outs):
        ind = res.indices[o]
        mu, conf, sig = _arr(ind["mu_star"]), _arr(ind["mu_star_conf"]), _arr(ind["sigma"])
        keep = np.isfinite(mu) & np.isfinite(sig)
        a.errorbar(
            mu[keep],
            sig[keep],
            xerr=np.nan_to_num(conf[keep]),
            fmt="o",
            color="tab:blue",
            ms=5,
            capsize=3,
            elinewidth=1.0,
        )
        for j in np.flatnonzero(keep):
            a.annotate(names[j], (mu[j], sig[j]), textcoords="offset points", xytext=(4, 3), fontsize=7)
        top = max(
            float(np.nanmax(np.r_[mu[keep] + np.nan_to_num(conf[keep]), sig[keep]])) if keep.any() else 1.0, 1e-300
        )
        a.plot([0, top * 1.05], [0, top * 1.05], "--", color="0.5", linewidth=0.8)
        a.set_xlim(0, top * 1.1)
        a.set_ylim(0, top * 1.1)
        unit = f" [{_unit(res, o)}]" if _unit(res, o) else ""
        a.set_xlabel(f"mu*{unit}")
        a.set_ylabel(f"sigma{unit}")
        a.set_title(f"{o}: r = {ind.get('n_used')} of {res.n} trajectories", fontsize=9)
        a.grid(True, linewidth=0.4, alpha=0.6)
    return fig


def plot_local(result, *, outputs=None, fig=None) -> Figure:
    """Normalised local derivatives (``d out / d log x`` or ``d out / d x * width``) as horizontal bars.

    Parameters
    ----------
    result : LocalSensitivity
    outputs : sequence of str, optional
    fig : matplotlib.figure.Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
        Parameters normalised by their bound width are marked ``(w)``.
    """
    res = _typed(result, LocalSensitivity, "plot_local", "a local-sensitivity result")
    outs = _outputs(res, outputs)
    names = list(res.names)
    all_outs = list(res.outputs)
    S = np.asarray(res.sensitivity, float)
    labels = [n + (" (w)" if str(res.normalisation[n]).startswith("width") else "") for n in names]
    fig, axes = _grid(len(outs), fig, height=max(3.0, 0.28 * len(names) + 1.2))
    y = np.arange(len(names), dtype=float)
    for a, o in zip(axes, outs):
        v = S[:, all_outs.index(o)]
        a.barh(y, np.nan_to_num(v), color=np.where(v >= 0, "tab:blue", "tab:red"))
        a.set_yticks(y)
        a.set_yticklabels(labels, fontsize=8)
        a.invert_yaxis()
        a.axvline(0.0, color="k", linewidth=0.6)
        u = _unit(res, o)
        a.set_xlabel(f"normalised derivative{f' [{u}]' if u else ''}")
        a.set_title(o, fontsize=9)
        a.grid(True, axis="x", linewidth=0.4, alpha=0.6)
    return fig


def plot_identifiability(result, *, fig=None, max_vectors=None) -> Figure:
    """Eigenvectors of the normalised Fisher information, least identifiable first.

    Top panel: eigenvalues (log scale; small = poorly identifiable).
    Bottom panel: the eigenvector components as a signed colour map
    (columns = eigenvectors in the order of the top panel, rows =
    parameters), each annotated with its weight.

    Parameters
    ----------
    result : Identifiability
    fig : matplotlib.figure.Figure, optional
    max_vectors : int, optional
        Draw only the first (poorest) ones.

    Returns
    -------
    matplotlib.figure.Figure
    """
    res = _typed(result, Identifiability, "plot_identifiability", "an identifiability result")
    names = list(res.names)
    lam = np.asarray(res.eigenvalues, float)
    V = np.asarray(res.eigenvectors, float)
    k = len(lam) if max_vectors is None else max(1, min(int(max_vectors), len(lam)))
    lam, V = lam[:k], V[:, :k]
    if fig is None:
        fig = Figure(figsize=(max(5.0, 0.6 * k + 2.5), 2.2 + 0.38 * len(names) + 1.5), layout="constrained")
        FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, gridspec_kw={"height_ratios": [1, max(2.0, 0.3 * len(names))]})
    x = np.arange(k)
    top.semilogy(x, np.clip(lam, 1e-300, None), "o-", color="tab:blue")
    top.set_xlim(-0.5, k - 0.5)
    top.set_xticks(x)
    top.set_xticklabels([str(i + 1) for i in x])
    top.set_ylabel("eigenvalue")
    top.set_title("normalised Fisher information: poorest-identified combinations first", fontsize=9)
    top.grid(True, linewidth=0.4, alpha=0.6)
    im = bottom.imshow(V, cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    for i in range(V.shape[0]):
        for j in range(k):
            if abs(V[i, j]) >= 0.2:
                bottom.text(
                    j,
                    i,
                    f"{V[i, j]:+.2f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if abs(V[i, j]) > 0.6 else "black",
                )
    bottom.set_xticks(x)
    bottom.set_xticklabels([str(i + 1) for i in x])
    bottom.set_yticks(np.arange(len(names)))
    bottom.set_yticklabels([f"{n} ({'log' if str(res.normalisation[n]) == 'log' else 'w'})" for n in names], fontsize=8)
    bottom.set_xlabel("eigenvector (rank)")
    fig.colorbar(im, ax=bottom, shrink=0.8, label="weight")
    return fig
