"""Figures and tables of a fit: the glue between results and :mod:`steerfeel.plots.time_history`.

:func:`write_fit_figures` writes, under ``OUT/figures/``,

* ``vaf.png``: VAF per driver and trial (Figure 6 of Niu & Cole [1]_),
* ``parameters.png``: the single parameter sets (Figure 7),
* ``timehistory_<driver>_trial<N>.png``: measured against simulated
  handwheel angle over the validation window (Figure 11), for every driver
  or, in a larger cohort, for the averaged driver and the first driver;
* ``error.txt`` when a figure could not be made (the others are written).

:func:`parameter_rows`, :func:`result_frame` and :func:`latex_table` back
``IdentificationResult.to_frame`` and ``to_latex``.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, Figures 6, 7 and 11.
"""

from __future__ import annotations

import math
import re
import traceback
from pathlib import Path

import numpy as np

import steerfeel as sf
from identification.fit.objective import identification_window, record_inputs, trial_for_record
from identification.report.figures import AVERAGED_DRIVER, plot_fit_time_history, plot_parameter_sets, plot_vaf
from identification.report.inputs import parameter_status, typed_result, typed_results
from steerfeel.files import atomic_write_text
from steerfeel.plots.time_history import save_figure

__all__ = [
    "FIGURES_DIR",
    "MAX_TIME_HISTORY_DRIVERS",
    "LATEX_NAMES",
    "write_fit_figures",
    "time_history_drivers",
    "fitted_trials",
    "time_history_figure",
    "safe_name",
    "parameter_rows",
    "result_frame",
    "latex_table",
    "round_to_se",
]

FIGURES_DIR = "figures"
"""str: sub-directory of a fit directory holding its figures."""

MAX_TIME_HISTORY_DRIVERS = 3
"""int: up to this many drivers (the averaged one included) each get time-history figures; beyond it only
the averaged driver and the first driver do."""

_STATUS_TEXT = {"identified": "identified", "unseen": "unseen", "at_bound": "at bound"}

LATEX_NAMES = {
    "c_a": r"$c_\mathrm{a}$",
    "I_arm": r"$I_\mathrm{arm}$",
    "k_r": r"$k_\mathrm{r}$",
    "W": r"$W$",
    "V_e": r"$V_\mathrm{e}$",
    "V_psi": r"$V_\psi$",
    "V_theta_a": r"$V_{\theta\mathrm{a}}$",
    "q_e": r"$q_\mathrm{e}$",
    "t_s": r"$t_\mathrm{s}$",
    "tau_vi": r"$\tau_\mathrm{vi}$",
    "tau_theta_a": r"$\tau_{\theta\mathrm{a}}$",
}
"""dict of str to str: the LaTeX symbol of each identified parameter, for tables."""


# -- tables -------------------------------------------------------------------------------------------------


def _float(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def parameter_rows(result, *, names=None) -> list:
    """One dict per identified parameter: ``name, value, se, crb, unit, status``.

    Parameters
    ----------
    result : IdentificationResult
        The result; read: ``params``, ``se``, ``crb`` and ``flags``.
    names : sequence of str, optional
        Parameters (default the eleven identified ones, paper order).

    Returns
    -------
    list of dict
        ``value`` [unit], ``se`` [unit] and ``crb`` (nan where not
        estimated); ``status`` one of ``identified``, ``unseen``,
        ``at_bound`` (as in ``params.csv``).
    """
    result = typed_result(result)
    se, crb = result.se or {}, result.crb or {}
    rows = []
    for name in sf.IDENTIFIED if names is None else names:
        rows.append(
            {
                "name": name,
                "value": float(getattr(result.params, name)),
                "se": _float(se.get(name)),
                "crb": _float(crb.get(name)),
                "unit": sf.parameter_info(name)["unit"],
                "status": parameter_status(result.flags, name),
            }
        )
    return rows


def result_frame(result):
    """The parameter table of a result as a :class:`pandas.DataFrame` (index: parameter).

    Parameters
    ----------
    result : IdentificationResult
        The result (:func:`parameter_rows`).

    Returns
    -------
    pandas.DataFrame
        Columns ``value, se, crb, unit, status``, one row per identified
        parameter.

    Raises
    ------
    steerfeel.ParameterError
        pandas is not installed (it is optional).
    """
    try:
        import pandas as pd
    except ImportError:
        raise sf.ParameterError("to_frame needs pandas, which is not installed: pip install pandas") from None
    rows = parameter_rows(result)
    frame = pd.DataFrame(
        [{k: v for k, v in r.items() if k != "name"} for r in rows],
        index=pd.Index([r["name"] for r in rows], name="parameter"),
        columns=["value", "se", "crb", "unit", "status"],
    )
    return frame


def round_to_se(value: float, se: float, *, digits: int = 2) -> tuple:
    """Value and standard error as strings, rounded to the se's significant figures.

    The standard error keeps ``digits`` significant digits and the value is
    rounded to the same decimal place (value 2.34567, se 0.0123 ->
    ``("2.346", "0.012")``).  Very large or small values (magnitude from
    1e5, or below 1e-3) are written with an exponent (``"1.20e-05"``).
    Without a finite positive se the value gets 4 significant digits and the
    se is ``None``.

    Returns
    -------
    tuple of (str, str or None)
    """
    value, se = float(value), float(se)
    if not math.isfinite(value):
        return repr(value), None
    if not (math.isfinite(se) and se > 0):
        return f"{value:.4g}", None
    decimals = digits - 1 - math.floor(math.log10(se))
    se_r = round(se, decimals)
    if se_r > 0 and math.floor(math.log10(se_r)) > math.floor(math.log10(se)):  # 0.0996 -> 0.10
        decimals -= 1
        se_r = round(se, decimals)
    value_r = round(value, decimals)
    exponent = math.floor(math.log10(abs(value_r))) if value_r != 0 else 0
    if value_r != 0 and (abs(value_r) >= 1e5 or abs(value_r) < 1e-3) and decimals + exponent >= 0:
        mant = decimals + exponent
        se_exp = math.floor(math.log10(se_r))
        return f"{value_r:.{mant}e}", f"{se_r:.{max(decimals + se_exp, 0)}e}"
    places = max(decimals, 0)
    return f"{value_r:.{places}f}", f"{se_r:.{places}f}"


def _latex_unit(unit: str) -> str:
    if unit in ("-", ""):
        return "--"
    return re.sub(r"\^(\d+)", r"$^{\1}$", unit).replace(" ", r"\,")


def latex_table(result, *, names=None) -> str:
    r"""The parameter table of a result as a booktabs LaTeX ``tabular``.

    Columns: parameter, unit, value, standard error, status; numbers in
    siunitx ``\num{}``, rounded by :func:`round_to_se`.  Needs
    ``\usepackage{booktabs, siunitx}``.

    Parameters
    ----------
    result : IdentificationResult
        The result (:func:`parameter_rows`).
    names : sequence of str, optional
        Parameters, one row each (default the eleven identified ones).

    Returns
    -------
    str
        Beginning with ``\begin{tabular}`` and ending with
        ``\end{tabular}``.
    """
    lines = [
        r"\begin{tabular}{llrrl}",
        r"\toprule",
        r"Parameter & Unit & Value & Standard error & Status \\",
        r"\midrule",
    ]
    for row in parameter_rows(result, names=names):
        value, se = round_to_se(row["value"], row["se"])
        name = LATEX_NAMES.get(row["name"], r"\texttt{" + row["name"].replace("_", r"\_") + "}")
        se_cell = "--" if se is None else rf"\num{{{se}}}"
        lines.append(
            rf"{name} & {_latex_unit(row['unit'])} & \num{{{value}}} & {se_cell} & "
            rf"{_STATUS_TEXT[row['status']]} \\"
        )
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


# -- figures ------------------------------------------------------------------------------------------------


def safe_name(driver: str) -> str:
    """``driver`` as a file-name stem: every run of characters other than letters, digits, ``_.-`` as ``_``."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(driver)) or "driver"


def time_history_drivers(results, records) -> list:
    """Drivers that get time-history figures (see :data:`MAX_TIME_HISTORY_DRIVERS`).

    Those with both a result and records; all of them when there are at
    most :data:`MAX_TIME_HISTORY_DRIVERS`, else the averaged driver and the
    first individual driver.
    """
    have = sorted((d for d in results if d in (records or {})), key=lambda d: (d == AVERAGED_DRIVER, d))
    if len(have) <= MAX_TIME_HISTORY_DRIVERS:
        return have
    individual = [d for d in have if d != AVERAGED_DRIVER]
    return individual[:1] + ([AVERAGED_DRIVER] if AVERAGED_DRIVER in have else [])


def fitted_trials(result, driver_records) -> list:
    """The trials of ``driver_records`` (``trial -> record``) that the result's ``vaf`` covers (all if none)."""
    fitted = {int(k) for k in result.vaf or {}}
    trials = sorted(int(n) for n in driver_records)
    return [n for n in trials if n in fitted] if fitted else trials


def time_history_figure(driver, result, record):
    """Measured against simulated handwheel angle [rad] of one record, with the result's single set.

    Parameters
    ----------
    driver : str
        Driver id (the title).
    result : IdentificationResult
        The result (its ``params``, the single set).
    record : steerfeel.TrialData
        The prepared record; its validation window is shown when it has one.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    steerfeel.UnstableClosedLoop
        The closed loop of the set is unstable in the record's trial.
    """
    trial = trial_for_record(record)
    model = sf.DriverModel(result.params, trial)
    if not model.is_stable:
        raise sf.UnstableClosedLoop(
            f"driver {driver}: closed loop of the identified set is unstable in trial {record.metadata.get('trial')}"
        )
    sim = np.asarray(model.response(record_inputs(record, trial), outputs=("theta_sw",))["theta_sw"], float)
    windows = record.metadata.get("windows") or {}
    name = "validation" if "validation" in windows else None
    if name is None:
        k0, k1, what = 0, record.n_samples, "whole record (no validation window)"
    else:
        k0, k1 = identification_window(record, name)
        start, end = windows[name]
        what = f"validation window, {float(start):g} to {float(end):g} s"
    title = f"{driver}, trial {record.metadata.get('trial')}: handwheel angle, measured and simulated ({what})"
    return plot_fit_time_history(record.time[k0:k1], record.theta_sw[k0:k1], sim[k0:k1], title=title)


def write_fit_figures(fit_dir, results, records=None) -> list:
    """Write the figures of a fit to ``fit_dir/figures/``.

    Parameters
    ----------
    fit_dir : str or os.PathLike
        The fit's results directory (created if missing).
    results : dict of str to IdentificationResult
        ``driver -> result`` (e.g. from
        :func:`identification.report.tables.load_results`).
    records : dict, optional
        ``driver -> {trial -> steerfeel.TrialData}`` (the averaged driver's
        under ``"averaged"``); without them no time histories are drawn.

    Returns
    -------
    list of pathlib.Path
        The figures written, in order: ``vaf.png``, ``parameters.png``,
        then ``timehistory_<driver>_trial<N>.png`` per chosen driver
        (:func:`time_history_drivers`) and trial.

    Notes
    -----
    Each figure is made and saved (atomically) on its own: one that fails
    does not stop the others.  The failures are listed, with tracebacks, in
    ``figures/error.txt``; a run without failures removes a stale one.
    """
    fig_dir = Path(fit_dir) / FIGURES_DIR
    fig_dir.mkdir(parents=True, exist_ok=True)
    results = typed_results(results)
    written, errors = [], []

    def attempt(filename, build):
        path = fig_dir / filename
        try:
            save_figure(build(), path)
        except Exception as exc:  # a figure failure must not stop the other figures (nor lose results)
            first = str(exc).splitlines()[0] if str(exc) else ""
            errors.append((f"{filename}: {type(exc).__name__}: {first}", traceback.format_exc()))
        else:
            written.append(path)

    if results:
        attempt("vaf.png", lambda: plot_vaf(results))
        attempt("parameters.png", lambda: plot_parameter_sets(results))
    for driver in time_history_drivers(results, records):
        for n in fitted_trials(results[driver], records[driver]):
            record = records[driver][n]
            attempt(
                f"timehistory_{safe_name(driver)}_trial{n}.png",
                lambda d=driver, rec=record: time_history_figure(d, results[d], rec),
            )
    err = fig_dir / "error.txt"
    if errors:
        text = "\n".join(e[0] for e in errors) + "\n\n" + "\n".join(e[1] for e in errors)
        atomic_write_text(err, text)
    elif err.exists():
        err.unlink()
    return written
