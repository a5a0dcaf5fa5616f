"""Paper tables of a cohort fit: parameters (Table 3 layout), per-driver sets, VAF and SNR.

Every table comes in three formats: ``"latex"`` (a booktabs ``tabular``
with siunitx ``\\num{}``/``\\si{}``, its notes in a footnote-size paragraph
below it; compiles in
``\\documentclass{article}\\usepackage{booktabs,siunitx}``), ``"markdown"``
(a pipe table with its notes below) and ``"csv"`` (full-precision numbers,
one header line, for programs).

* :func:`parameter_table`: the layout of Table 3 of Niu & Cole [1]_:
  parameter, unit, number of drivers ``n``, mean and standard deviation over
  the individual drivers, the averaged driver in its own column, and the
  literature the paper compares with (:func:`load_literature`).
* :func:`driver_table`: every driver's set, value ± standard error, with
  marks for unseen parameters and parameters at a search bound.
* :func:`vaf_table`: VAF (eq. 4 of [1]_) per driver and trial: Box-Jenkins,
  single set, per-trial sets, validation (Figures 6 and 10 of [1]_).
* :func:`snr_table`: the SNR parameters of section 5 (eq. 5) per driver.
* :func:`write_tables`: all of them, in all formats, into a directory.

Rounding
--------
Numbers in the LaTeX and Markdown tables are rounded from their standard
errors by :func:`identification.report.results.round_to_se` (two significant digits
of the uncertainty, the value to the same decimal place).  The mean over
``n`` drivers takes ``std / sqrt(n)`` as its uncertainty, and the standard
deviation is given to the same decimal place.  VAF values have no standard
error and are given to 0.1 %.  CSV output is not rounded.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, Table 3, Figures 6, 9 and 10, eq. (4), (5).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from importlib import resources
from pathlib import Path

import numpy as np

import steerfeel as sf
from identification.fit.data import AVERAGED
from identification.fit.procedure import IdentificationResult
from identification.report.inputs import snr_error, snr_result
from identification.report.results import LATEX_NAMES, parameter_rows, round_to_se
from steerfeel.files import atomic_write_text, csv_text

__all__ = [
    "FORMATS",
    "KINDS",
    "SETS",
    "LITERATURE_COLUMNS",
    "SNR_PARAMETERS",
    "load_result",
    "load_results",
    "as_results",
    "load_literature",
    "parameter_table",
    "driver_table",
    "vaf_table",
    "snr_table",
    "write_tables",
    "experiment_line",
    "input_files",
]

FORMATS = ("latex", "markdown", "csv")
"""tuple of str: the table formats (``--format``)."""
KINDS = ("parameters", "drivers", "vaf", "snr")
"""tuple of str: the tables (``--kind``; ``all`` is every one of them)."""
SETS = ("single", "snr")
"""tuple of str: parameter sets tabulated: the single set of the four-step procedure, or the SNR
re-identification of section 5 of [1]_ (the set of the paper's Table 3)."""
LITERATURE_COLUMNS = ("parameter", "unit", "low", "high", "value", "source", "citation")
"""tuple of str: the columns of a literature file (SI units)."""
SNR_PARAMETERS = ("SNR_W", "SNR_e", "SNR_psi", "SNR_theta_a")
"""tuple of str: the SNR parameters of [1]_ eq. (5) [-]."""

_EXTENSIONS = {"latex": ".tex", "markdown": ".md", "csv": ".csv"}
_STD_OF = dict(zip(SNR_PARAMETERS, ("W", "V_e", "V_psi", "V_theta_a")))
_SNR_LATEX = {
    "SNR_W": r"$\mathrm{SNR}_W$",
    "SNR_e": r"$\mathrm{SNR}_\mathrm{e}$",
    "SNR_psi": r"$\mathrm{SNR}_\psi$",
    "SNR_theta_a": r"$\mathrm{SNR}_{\theta\mathrm{a}}$",
}
_MARK = {"unseen": "u", "at_bound": "b", "fixed": "f"}
_MD_MARK = {"unseen": "ᵘ", "at_bound": "ᵇ", "fixed": "ᶠ"}
_MARK_TEXT = {"unseen": "unseen (kept, not identified)", "at_bound": "at a search bound", "fixed": "fixed in this fit"}
_VAF_KEYS = (
    ("bj_vaf_identification", "BJ"),
    ("vaf_identification", "single"),
    ("per_trial_vaf_identification", "per-trial"),
    ("vaf_validation", "single, val."),
    ("per_trial_vaf_validation", "per-trial, val."),
    ("bj_vaf_validation", "BJ, val."),
)
_DASH = ("--", "--")


# -- loading ------------------------------------------------------------------------------------------------


def _driver_key(driver: str):
    natural = tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(driver)))
    return (str(driver) == AVERAGED, natural)


def _reason(exc) -> str:
    """``Type: first line`` of an exception (the type alone without a message)."""
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _read_result(path: Path):
    """``(result, None)`` of a result.json, or ``(None, reason)`` when it cannot be read."""
    try:
        return IdentificationResult.from_dict(json.loads(path.read_text())), None
    except (OSError, ValueError, KeyError, TypeError, AttributeError, sf.SteerfeelError) as exc:
        return None, _reason(exc)


def load_result(path) -> IdentificationResult:
    """One driver's result: a ``result.json`` or the directory holding it.

    Parameters
    ----------
    path : str or os.PathLike
        ``<driver>/result.json`` (:meth:`IdentificationResult.save`) or
        ``<driver>/``.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    steerfeel.DataError
        The file cannot be read or is not a result (the message names it).
    """
    path = Path(path)
    if path.is_dir():
        path = path / "result.json"
    res, reason = _read_result(path)
    if res is None:
        raise sf.DataError(f"{path}: unreadable result ({reason})")
    return res


def input_files(results_dir, literature=None) -> list:
    """The files a table of a fit reads or the fit made: an output must not replace any of them.

    ``fit.json``, ``summary.csv``, ``summary.json``, every ``<driver>/result.json`` and
    ``params.csv``, the trial files ``fit.json`` lists, and the literature file.
    """
    root = Path(results_dir)
    out = [root / name for name in ("fit.json", "summary.csv", "summary.json", "result.json", "params.csv")]
    if root.is_dir():
        for sub in root.iterdir():
            if sub.is_dir():
                out += [sub / "result.json", sub / "params.csv"]
    try:
        files = json.loads((root / "fit.json").read_text()).get("files") or {}
        out += [root / f for trials in files.values() for f in (trials or {}).values() if isinstance(f, str) and f]
        out += [Path(f) for trials in files.values() for f in (trials or {}).values() if isinstance(f, str) and f]
    except (OSError, ValueError, AttributeError):
        pass
    if literature is not None:
        out.append(Path(literature))
    return out


def load_results(results_dir, *, unreadable=None) -> dict:
    """Every driver's result of a fit directory: the one loader of the presentation room.

    Parameters
    ----------
    results_dir : str or os.PathLike
        The output directory of ``steerfeel fit`` /
        :func:`identification.fit_cohort` (``<driver>/result.json`` per
        driver, ``averaged/result.json``), or one driver's directory.
    unreadable : dict, optional
        When given, a ``result.json`` that cannot be read does not raise:
        its driver is left out and entered here (``driver -> reason``, one
        line), and a directory without a readable result gives ``{}``.

    Returns
    -------
    dict of str to IdentificationResult
        Drivers in natural order (``driver_2`` before ``driver_10``), the
        averaged driver last.  Drivers without ``result.json`` (failed or
        unfinished) are left out.

    Raises
    ------
    steerfeel.DataError
        The directory does not exist, holds no result, or a ``result.json``
        cannot be read (without ``unreadable``).
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise sf.DataError(f"{root}: no such results directory")
    if (root / "result.json").is_file():
        paths = {None: root / "result.json"}
    else:
        paths = {p.name: p / "result.json" for p in sorted(root.iterdir()) if (p / "result.json").is_file()}
    found = {}
    for driver, path in paths.items():
        if unreadable is None:
            res = load_result(path)
        else:
            res, reason = _read_result(path)
            if res is None:
                unreadable[driver or root.name] = reason
                continue
        found[str(res.driver) if driver is None else driver] = res
    if not found and unreadable is None:
        raise sf.DataError(f"{root}: no results (no <driver>/result.json; run 'steerfeel fit' first)")
    return {d: found[d] for d in sorted(found, key=_driver_key)}


def as_results(results) -> dict:
    """``driver -> IdentificationResult`` of results or ``result.json`` dicts: the one converter.

    Parameters
    ----------
    results : mapping of str to IdentificationResult or dict
        Results, or their :meth:`IdentificationResult.to_dict` (the dicts
        of ``result.json``), which are converted
        (:meth:`IdentificationResult.from_dict`).

    Returns
    -------
    dict of str to IdentificationResult
        In natural driver order, the averaged driver last.

    Raises
    ------
    steerfeel.DataError
        A dict that is not a result.
    """
    out = {}
    for d, r in results.items():
        if not isinstance(r, IdentificationResult):
            try:
                r = IdentificationResult.from_dict(r)
            except (KeyError, TypeError, ValueError, AttributeError, sf.SteerfeelError) as exc:
                raise sf.DataError(f"results: driver {d}: not a result ({_reason(exc)})") from None
        out[str(d)] = r
    return {d: out[d] for d in sorted(out, key=_driver_key)}


def experiment_line(results, *, fmt: str) -> str:
    """One line naming the experiment(s) of the results (name and hash), for the top of a table.

    LaTeX ``% experiment: ...`` (a comment), Markdown ``Experiment: ...`` (a
    paragraph); CSV gets nothing, so that every CSV reader parses it (the
    experiment is in each ``result.json``).  Results that predate
    experiments count as ``niu_cole_2024``.
    """
    results = _table_input(results, fmt)
    seen = {}
    for res in results.values():
        e = res.experiment or {"name": sf.DEFAULT_EXPERIMENT, "hash": sf.EXPERIMENTS[sf.DEFAULT_EXPERIMENT].hash}
        seen.setdefault((e.get("name"), str(e.get("hash"))[:12]), []).append(res.driver)
    text = "; ".join(
        f"{name} ({digest})" + (f" for {', '.join(ds)}" if len(seen) > 1 else "") for (name, digest), ds in seen.items()
    )
    return {"latex": f"% experiment: {text}\n", "markdown": f"Experiment: {text}\n\n", "csv": ""}[fmt]


def _table_input(results, fmt="latex", sets="single") -> dict:
    """The checked input of a table: ``fmt`` and ``sets`` known, ``results`` not empty, typed (:func:`as_results`)."""
    _check_fmt(fmt)
    _check_sets(sets)
    if not results:
        raise sf.DataError("no results to tabulate")
    return as_results(results)


def _known_unit(name: str):
    if name in SNR_PARAMETERS:
        return "-"
    try:
        return sf.parameter_info(name)["unit"]
    except sf.ParameterError:
        return None


def _float_cell(text, path, line, column):
    text = (text or "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise sf.DataError(f"{path} line {line}: column '{column}' is not a number: {text!r}") from None
    if not math.isfinite(value):
        raise sf.DataError(f"{path} line {line}: column '{column}' must be finite, got {text!r}")
    return value


def load_literature(path=None) -> list:
    """Rows of a literature file (default: the file shipped with steerfeel).

    Parameters
    ----------
    path : str or os.PathLike, optional
        A CSV file with the columns :data:`LITERATURE_COLUMNS` (SI units):
        ``parameter`` (a steerfeel parameter or SNR name), ``unit`` (must be
        steerfeel's unit of that parameter), ``low``/``high`` (a range) and/or
        ``value`` (may all be empty: a reference without numbers),
        ``source`` (what the reference reports), ``citation`` (a citation
        key, required).  Default ``identification/data/literature.csv``.

    Returns
    -------
    list of dict
        ``parameter, unit, low, high, value, source, citation``; numbers as
        float or None.

    Raises
    ------
    steerfeel.DataError
        Missing file, missing column, unknown parameter, wrong unit, a
        number that does not parse, ``low > high`` or an empty citation.
    """
    if path is None:
        ref = resources.files("identification").joinpath("data", "literature.csv")
        text, where = ref.read_text(encoding="utf-8"), "identification/data/literature.csv"
    else:
        where = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except FileNotFoundError:
            raise sf.DataError(f"literature file {where}: no such file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise sf.DataError(f"literature file {where}: cannot read ({type(exc).__name__})") from None
    reader = csv.DictReader(io.StringIO(text))
    columns = [c.strip() for c in (reader.fieldnames or [])]
    missing = [c for c in LITERATURE_COLUMNS if c not in columns]
    if missing:
        raise sf.DataError(
            f"literature file {where}: missing column '{missing[0]}' (need {', '.join(LITERATURE_COLUMNS)})"
        )
    rows = []
    for raw in reader:
        line = reader.line_num
        cells = {(k or "").strip(): (v or "").strip() if isinstance(v, str) else "" for k, v in raw.items()}
        name = cells["parameter"]
        if not name:
            raise sf.DataError(f"{where} line {line}: empty 'parameter'")
        unit = _known_unit(name)
        if unit is None:
            raise sf.DataError(f"{where} line {line}: unknown parameter '{name}'")
        if " ".join(cells["unit"].split()) != unit:
            raise sf.DataError(
                f"{where} line {line}: unit '{cells['unit']}' of {name} is not steerfeel's SI unit '{unit}'"
            )
        if not cells["citation"]:
            raise sf.DataError(f"{where} line {line}: empty 'citation' (every row must cite its source)")
        row = {"parameter": name, "unit": unit, "source": cells["source"], "citation": cells["citation"]}
        for col in ("low", "high", "value"):
            row[col] = _float_cell(cells[col], where, line, col)
        if row["low"] is not None and row["high"] is not None and row["low"] > row["high"]:
            raise sf.DataError(f"{where} line {line}: low {row['low']} > high {row['high']}")
        rows.append(row)
    return rows


def _literature_rows(literature) -> list:
    if literature is None or isinstance(literature, (str, os.PathLike)):
        return load_literature(literature)
    return [dict(r) for r in literature]


# -- formatting helpers -------------------------------------------------------------------------------------


def _check_fmt(fmt):
    if fmt not in FORMATS:
        raise sf.ParameterError(f"--format: unknown table format {fmt!r} (known: {', '.join(FORMATS)})")


def _check_sets(sets):
    if sets not in SETS:
        raise sf.ParameterError(f"--sets: unknown parameter sets {sets!r} (known: {', '.join(SETS)})")


_TEX_ESCAPES = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "±": r"$\pm$",
    "–": "--",
    "≥": r"$\geq$",
    "≤": r"$\leq$",
}


def _tex(text) -> str:
    return "".join(_TEX_ESCAPES.get(c, c) for c in str(text))


def _md(text) -> str:
    return str(text).replace("|", r"\|")


def _text(text):
    """A plain-text cell: (latex, markdown)."""
    return _tex(text), _md(text)


def _si(unit: str) -> str:
    if unit in ("-", ""):
        return "--"
    return r"\si{" + ".".join(unit.split()) + "}"


def _unit_cell(unit):
    return _si(unit), _md(unit)


def _name_cell(name):
    latex = _SNR_LATEX.get(name) or LATEX_NAMES.get(name) or r"\texttt{" + _tex(name) + "}"
    return latex, f"`{name}`"


def _num(text):
    return rf"\num{{{text}}}", text


def _value_se_cell(value, se, status="identified"):
    """``value ± se`` rounded by round_to_se, with a status mark."""
    if value is None or not math.isfinite(value):
        cell = _DASH
    else:
        v, s = round_to_se(value, se)
        cell = (rf"\num{{{v}}}", v) if s is None else (rf"\num{{{v}}} $\pm$ \num{{{s}}}", f"{v} ± {s}")
    return _marked(cell, status)


def _marked(cell, status):
    if status in _MARK:
        return cell[0] + rf"$^\mathrm{{{_MARK[status]}}}$", cell[1] + _MD_MARK[status]
    return cell


def _vaf_cell(row, key):
    if not isinstance(row, dict) or key not in row:
        return _DASH
    value = row[key]
    if value is None:
        return _text("unstable")
    return _num(f"{float(value):.1f}")


def _render(fmt, header, rows, notes, align, *, units=None):
    """A LaTeX tabular or a Markdown pipe table from (latex, markdown) cells, the notes below it.

    ``units``: an optional second header row (LaTeX), appended to the header
    as ``[unit]`` in Markdown (None: no unit for that column).
    """
    if fmt == "latex":
        lines = [rf"\begin{{tabular}}{{{align}}}", r"\toprule", " & ".join(h[0] for h in header) + r" \\"]
        if units is not None:
            lines.append(" & ".join("" if u is None else u[0] for u in units) + r" \\")
        lines.append(r"\midrule")
        lines += [" & ".join(c[0] for c in row) + r" \\" for row in rows]
        lines += [r"\bottomrule", r"\end{tabular}"]
        if notes:  # after the tabular, so that their length does not widen its columns
            lines += [r"\par\smallskip", "{\\footnotesize"] + [note[0] + r"\par" for note in notes] + ["}"]
        return "\n".join(lines) + "\n"
    md_align = {"l": ":---", "r": "---:", "c": ":---:"}
    if units is not None:
        header = [h if u is None else (h[0], f"{h[1]} [{u[1]}]") for h, u in zip(header, units)]
    lines = ["| " + " | ".join(h[1] for h in header) + " |", "| " + " | ".join(md_align[a] for a in align) + " |"]
    lines += ["| " + " | ".join(c[1] for c in row) + " |" for row in rows]
    if notes:
        lines.append("")
        lines += [note[1] for note in notes]
    return "\n".join(lines) + "\n"


def _csv_text(columns, rows) -> str:
    """The CSV of row dicts over ``columns`` (:func:`steerfeel.files.csv_text`: floats round-trip exact)."""
    return csv_text(columns, ([row.get(c) for c in columns] for row in rows))


def _note(latex, markdown=None):
    return latex, markdown if markdown is not None else latex


# -- parameter sets -----------------------------------------------------------------------------------------


def _as_float(x):
    try:
        x = float(x)
    except (TypeError, ValueError):
        return float("nan")
    return x


def _entries(result, sets) -> dict:
    """name -> {value, se, status} of one result's chosen set; {} when the set is absent."""
    if sets == "single":
        return {r["name"]: {"value": r["value"], "se": r["se"], "status": r["status"]} for r in parameter_rows(result)}
    snr = snr_result(result)
    if snr is None:
        return {}
    flags = snr.flags or {}
    unseen = set(flags.get("unseen") or ()) | set(flags.get("poorly_identified") or ())
    at_bound, fixed = set(flags.get("at_bound") or ()), set(flags.get("fixed") or ())
    se = snr.se or {}
    first = snr.params[min(snr.params)] if snr.params else None
    out = {}
    for name in SNR_PARAMETERS:
        value = (snr.snr or {}).get(name)
        seen = value is not None and name not in unseen and _STD_OF[name] not in unseen
        status = (
            "unseen"
            if not seen
            else "fixed"
            if name in fixed or _STD_OF[name] in fixed
            else "at_bound"
            if name in at_bound
            else "identified"
        )
        out[name] = {"value": _as_float(value), "se": _as_float(se.get(name)), "status": status}
    for name in sf.IDENTIFIED:
        if name in _STD_OF.values() or first is None or not hasattr(first, name):
            continue
        status = (
            "unseen"
            if name in unseen
            else "fixed"
            if name in fixed
            else "at_bound"
            if name in at_bound
            else "identified"
        )
        out[name] = {"value": _as_float(getattr(first, name)), "se": _as_float(se.get(name)), "status": status}
    return out


def _names(sets):
    if sets == "single":
        return list(sf.IDENTIFIED)
    return list(SNR_PARAMETERS) + [n for n in sf.IDENTIFIED if n not in _STD_OF.values()]


def _unit(name):
    return _known_unit(name) or ""


def _set_text(sets):
    return (
        "single parameter sets of the four-step procedure, all trials"
        if sets == "single"
        else "SNR re-identification (section 5 of Niu & Cole 2024)"
    )


# -- parameter table (Table 3 layout) -----------------------------------------------------------------------


def _summary(results, sets):
    """Per parameter: n, mean, std, se of the mean over the individual drivers, and the averaged driver's entry."""
    individual = [d for d in results if d != AVERAGED]
    entries = {d: _entries(results[d], sets) for d in results}
    with_set = [d for d in individual if entries[d]]
    out = []
    for name in _names(sets):
        values, n_unseen, n_bound = [], 0, 0
        for d in with_set:
            e = entries[d].get(name)
            if e is None or e["status"] in ("unseen", "fixed") or not math.isfinite(e["value"]):
                n_unseen += 1
                continue
            n_bound += e["status"] == "at_bound"
            values.append(e["value"])
        n = len(values)
        mean = float(np.mean(values)) if n else float("nan")
        std = float(np.std(values, ddof=1)) if n >= 2 else float("nan")
        if n >= 2 and std <= 16 * np.finfo(float).eps * max(abs(v) for v in values):
            std = 0.0  # equal values: rounding noise of the mean, not a spread
        avg = entries.get(AVERAGED, {}).get(name) if AVERAGED in results else None
        out.append(
            {
                "parameter": name,
                "unit": _unit(name),
                "n": n,
                "n_drivers": len(with_set),
                "n_unseen": n_unseen,
                "n_at_bound": n_bound,
                "mean": mean,
                "std": std,
                "se_mean": std / math.sqrt(n) if n >= 2 else float("nan"),
                "averaged": avg,
            }
        )
    return out


def _mean_std_cells(row):
    n, mean, std, se_mean = row["n"], row["mean"], row["std"], row["se_mean"]
    if n == 0:
        return _DASH, _DASH
    m, _ = round_to_se(mean, se_mean)
    mean_cell = _num(m)
    if row["n_at_bound"]:
        mean_cell = _marked(mean_cell, "at_bound")
    if not math.isfinite(std):
        return mean_cell, _DASH
    s, _ = round_to_se(std, se_mean)
    return mean_cell, _num(s)


def _literature_for(name, lit_rows):
    return [r for r in lit_rows if r["parameter"] == name]


def _literature_cell(rows):
    if not rows:
        return _DASH
    parts_tex, parts_md = [], []
    for r in rows:
        if r.get("low") is not None and r.get("high") is not None:
            nums = (rf"\num{{{r['low']:g}}}--\num{{{r['high']:g}}}", f"{r['low']:g}–{r['high']:g}")
        elif r.get("value") is not None:
            nums = (rf"\num{{{r['value']:g}}}", f"{r['value']:g}")
        elif r.get("low") is not None:
            nums = (rf"$\geq$ \num{{{r['low']:g}}}", f"≥ {r['low']:g}")
        elif r.get("high") is not None:
            nums = (rf"$\leq$ \num{{{r['high']:g}}}", f"≤ {r['high']:g}")
        else:
            nums = ("", "")
        key = str(r["citation"])
        cite_tex = r"\cite{" + re.sub(r"[^A-Za-z0-9:._+-]", "", key) + "}"
        parts_tex.append((nums[0] + " " + cite_tex).strip())
        parts_md.append((nums[1] + f" [{_md(key)}]").strip())
    return "; ".join(parts_tex), "; ".join(parts_md)


def parameter_table(results, *, fmt: str, literature=None, sets: str = "single") -> str:
    """The parameter table in the layout of Table 3 of Niu & Cole [1]_.

    One row per parameter: unit, the number ``n`` of individual drivers that
    count, the mean and the standard deviation (sample, ``ddof=1``) over
    them, the averaged driver (value ± standard error, in its own column;
    it never enters the mean) and the literature the paper compares with.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result`` (e.g. :func:`load_results`; ``result.json``
        dicts are converted by :func:`as_results`); the driver
        ``"averaged"`` is the averaged one.
    fmt : {"latex", "markdown", "csv"}
    literature : str, os.PathLike or list of dict, optional
        A literature file (:func:`load_literature`) or its rows; default
        the shipped file; ``[]`` for none (no literature column).
    sets : {"single", "snr"}, optional
        The single sets (default; the eleven identified parameters) or the
        SNR re-identification of section 5 of [1]_ (the four SNRs and the
        seven other parameters, as in the paper's Table 3).

    Returns
    -------
    str
        The table.  CSV columns: ``parameter, unit, n, n_drivers, n_unseen,
        n_at_bound, mean, std, se_mean, averaged, averaged_se,
        averaged_status, literature, citations`` (numbers unrounded [SI]).

    Notes
    -----
    A driver's estimate flagged unseen (or, in the SNR fit, fixed or poorly
    identified) does not enter the mean and std of that parameter, so ``n``
    can be below the number of drivers; estimates at a search bound do
    enter them (marked ``b``).  Mean and std are rounded to two significant
    figures of ``std / sqrt(n)``; the averaged driver to two of its
    standard error.

    Raises
    ------
    steerfeel.ParameterError
        Unknown ``fmt`` or ``sets``.
    steerfeel.DataError
        No results; an unreadable literature file.
    """
    results = _table_input(results, fmt, sets)
    lit_rows = _literature_rows(literature)
    if sets == "snr" and not any(snr_result(r) is not None for r in results.values()):
        text = f"No result has {_set_text(sets)}."
        return {"latex": f"% {text}\n", "markdown": text + "\n", "csv": "parameter\n"}[fmt]
    summary = _summary(results, sets)
    has_avg = AVERAGED in results
    if fmt == "csv":
        rows = []
        for row in summary:
            avg = row["averaged"] or {}
            lit = _literature_for(row["parameter"], lit_rows)
            rows.append(
                {
                    **{k: row[k] for k in ("parameter", "unit", "n", "n_drivers", "n_unseen", "n_at_bound")},
                    "mean": _nan_none(row["mean"]),
                    "std": _nan_none(row["std"]),
                    "se_mean": _nan_none(row["se_mean"]),
                    "averaged": _nan_none(avg.get("value")),
                    "averaged_se": _nan_none(avg.get("se")),
                    "averaged_status": avg.get("status", ""),
                    "literature": _literature_cell(lit)[1] if lit else "",
                    "citations": ";".join(str(r["citation"]) for r in lit),
                }
            )
        return _csv_text(
            [
                "parameter",
                "unit",
                "n",
                "n_drivers",
                "n_unseen",
                "n_at_bound",
                "mean",
                "std",
                "se_mean",
                "averaged",
                "averaged_se",
                "averaged_status",
                "literature",
                "citations",
            ],
            rows,
        )
    header = [_text("Parameter"), _text("Unit"), ("$n$", "n"), _text("Mean"), _text("Std")]
    align = "llrrr"
    if has_avg:
        header.append(_text("Averaged driver"))
        align += "l"
    if lit_rows:
        header.append(_text("Literature"))
        align += "l"
    body = []
    for row in summary:
        cells = [_name_cell(row["parameter"]), _unit_cell(row["unit"]), _num(str(row["n"])), *_mean_std_cells(row)]
        if has_avg:
            avg = row["averaged"]
            cells.append(_DASH if avg is None else _value_se_cell(avg["value"], avg["se"], avg["status"]))
        if lit_rows:
            cells.append(_literature_cell(_literature_for(row["parameter"], lit_rows)))
        body.append(cells)
    n_ind = max((r["n_drivers"] for r in summary), default=0)
    mark_tex = r"$^\mathrm{b}$ on Mean: at least one driver's estimate at a search bound (kept)"
    mark_md = f"{_MD_MARK['at_bound']} on Mean: at least one driver's estimate at a search bound (kept)"
    avg_marks = [m for m in _MARK if any((r["averaged"] or {}).get("status") == m for r in summary)]
    if has_avg and avg_marks:
        mark_tex += "; on the averaged driver: " + "; ".join(
            rf"$^\mathrm{{{_MARK[m]}}}$ {_MARK_TEXT[m]}" for m in avg_marks
        )
        mark_md += "; on the averaged driver: " + "; ".join(f"{_MD_MARK[m]} {_MARK_TEXT[m]}" for m in avg_marks)
    text = (
        f"Parameter sets: {_set_text(sets)}. Mean and Std: sample mean and standard deviation (ddof = 1) over "
        f"the n of the {n_ind} individual drivers whose estimate is not flagged unseen"
        + (" (nor fixed or poorly identified)" if sets == "snr" else "")
        + "; flagged estimates are left out, estimates at a search bound are kept. The averaged driver "
        "is not part of the mean and std. Mean and Std are rounded to 2 significant figures of "
        "Std/sqrt(n), the averaged driver's value to 2 of its standard error (4 significant figures where "
        "there is no uncertainty)."
    )
    notes = [_note(_tex(text), text)]
    notes.append(_note(mark_tex + ".", mark_md + "."))
    if lit_rows:
        lit_text = (
            "Literature: values or ranges of the literature file with their citation keys (the shipped "
            "file: the works section 5 of Niu & Cole 2024 compares with); a citation without numbers "
            "means the values are in the cited work, not in the file."
        )
        notes.append(_note(_tex(lit_text), lit_text))
    return _render(fmt, header, body, notes, align)


def _nan_none(x):
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


# -- per-driver table ---------------------------------------------------------------------------------------


def driver_table(results, *, fmt: str, sets: str = "single") -> str:
    """Every driver's parameter set: value ± standard error with status marks.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``, as in :func:`parameter_table`.
    fmt : {"latex", "markdown", "csv"}
    sets : {"single", "snr"}, optional
        As in :func:`parameter_table`.

    Returns
    -------
    str
        LaTeX/Markdown: one row per driver (the averaged driver last), one
        column per parameter (units in a second header row; Markdown:
        ``name [unit]``), marks ``u`` unseen, ``b`` at a search bound,
        ``f`` fixed.  CSV (long format): ``driver, parameter, unit, value,
        se, status`` [SI], unrounded.

    Raises
    ------
    steerfeel.ParameterError
        Unknown ``fmt`` or ``sets``.
    """
    results = _table_input(results, fmt, sets)
    entries = {d: _entries(r, sets) for d, r in results.items()}
    drivers = [d for d in results if entries[d]]
    missing = [d for d in results if not entries[d]]
    names = _names(sets)
    if fmt == "csv":
        rows = [
            {
                "driver": d,
                "parameter": n,
                "unit": _unit(n),
                "value": _nan_none(entries[d][n]["value"]),
                "se": _nan_none(entries[d][n]["se"]),
                "status": entries[d][n]["status"],
            }
            for d in drivers
            for n in names
            if n in entries[d]
        ]
        return _csv_text(["driver", "parameter", "unit", "value", "se", "status"], rows)
    if not drivers:
        t = f"No result has {_set_text(sets)}."
        return f"% {t}\n" if fmt == "latex" else t + "\n"
    header = [_text("Driver")] + [_name_cell(n) for n in names]
    units = [None] + [_unit_cell(_unit(n)) for n in names]
    body = []
    for d in drivers:
        cells = [_text(d)]
        for n in names:
            e = entries[d].get(n)
            cells.append(_DASH if e is None else _value_se_cell(e["value"], e["se"], e["status"]))
        body.append(cells)
    text = (
        f"Parameter sets: {_set_text(sets)}. Value ± standard error, rounded to 2 significant figures of "
        "the standard error (4 significant figures, no ±, where there is none)."
    )
    notes = [
        _note(_tex(text), text),
        _note(
            "; ".join(rf"$^\mathrm{{{_MARK[m]}}}$ {_MARK_TEXT[m]}" for m in _MARK) + ".",
            "; ".join(f"{_MD_MARK[m]} {_MARK_TEXT[m]}" for m in _MARK) + ".",
        ),
    ]
    if missing:
        t = f"No such set for: {', '.join(missing)}."
        notes.append(_note(_tex(t), t))
    return _render(fmt, header, body, notes, "l" * (1 + len(names)), units=units)


# -- VAF table ----------------------------------------------------------------------------------------------


def _vaf_rows(results):
    out = []
    for d, res in results.items():
        trials = sorted({int(n) for n in res.vaf} | {int(n) for n in res.per_trial})
        for n in trials:
            row = dict(res.vaf.get(n) or {})
            pt = res.per_trial.get(n)
            if pt is not None:
                for win in ("identification", "validation"):
                    key = f"vaf_{win}"
                    if key in (pt.get("vaf") or {}):
                        row[f"per_trial_{key}"] = pt["vaf"][key]
            out.append((d, n, row))
    return out


def vaf_table(results, *, fmt: str) -> str:
    """VAF [%] (eq. 4 of [1]_) per driver and trial.

    Columns: Box-Jenkins (identification window, the upper bound), single
    set, per-trial set (when the fit made them), and the same on the
    validation window; a column no result has is left out.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result`` (as in :func:`parameter_table`); read: ``vaf``
        and ``per_trial``.
    fmt : {"latex", "markdown", "csv"}

    Returns
    -------
    str
        LaTeX/Markdown to 0.1 %, "unstable" where the set's closed loop is
        unstable in that trial.  CSV: ``driver, trial`` and the VAF columns
        ``bj_vaf_identification, vaf_identification,
        per_trial_vaf_identification, vaf_validation,
        per_trial_vaf_validation, bj_vaf_validation`` [%] unrounded (empty
        where missing or unstable), then ``notes`` naming the unstable ones.

    Raises
    ------
    steerfeel.ParameterError
        Unknown ``fmt``.
    steerfeel.DataError
        No results, or a result dict that does not convert (:func:`as_results`).
    """
    results = _table_input(results, fmt)
    rows = _vaf_rows(results)
    keys = [(k, label) for k, label in _VAF_KEYS if any(k in r for _, _, r in rows)]
    if fmt == "csv":
        out = []
        for d, n, r in rows:
            unstable = [k for k, _ in keys if k in r and r[k] is None]
            out.append(
                {
                    "driver": d,
                    "trial": n,
                    **{k: _nan_none(r.get(k)) for k, _ in keys},
                    "notes": ("unstable: " + " ".join(unstable)) if unstable else "",
                }
            )
        return _csv_text(["driver", "trial"] + [k for k, _ in keys] + ["notes"], out)
    header = [_text("Driver"), _text("Trial")] + [_text(label) for _, label in keys]
    body = [[_text(d), _num(str(n))] + [_vaf_cell(r, k) for k, _ in keys] for d, n, r in rows]
    text = (
        "VAF [%] (eq. 4 of Niu & Cole 2024) of the handwheel angle, to 0.1 %, on the identification window "
        "and (val.) on the validation window: BJ, the Box-Jenkins model (the upper bound); single, the single "
        "parameter set of all trials; per-trial, the trial's own set. unstable: the set's closed loop is "
        "unstable in that trial; -- : not available."
    )
    return _render(fmt, header, body, [_note(_tex(text), text)], "lr" + "r" * len(keys))


# -- SNR table ----------------------------------------------------------------------------------------------


def snr_table(results, *, fmt: str) -> str:
    """The SNR parameters of section 5 of [1]_ (eq. 5) per driver, with their VAF.

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result`` (as in :func:`parameter_table`); read: the SNR
        re-identification (:func:`identification.report.inputs.snr_result`).
    fmt : {"latex", "markdown", "csv"}

    Returns
    -------
    str
        One row per driver with SNR results: ``SNR_W, SNR_e, SNR_psi,
        SNR_theta_a`` [-] (value ± standard error; unseen: kept std, marked
        ``u``) and the SNR set's VAF [%] per fitted trial on the
        identification and validation windows.  CSV: ``driver``, then
        ``<SNR>, se_<SNR>, status_<SNR>`` per SNR, ``trial<N>_vaf_identification,
        trial<N>_vaf_validation`` per trial, ``notes``.  When no result has
        SNR results: only a note (LaTeX: a comment; CSV: the header line of
        the driver column).

    Raises
    ------
    steerfeel.ParameterError
        Unknown ``fmt``.
    steerfeel.DataError
        No results, or a result whose SNR block cannot be read.
    """
    results = _table_input(results, fmt)
    snrs = {d: snr_result(r) for d, r in results.items()}
    with_snr = [d for d, snr in snrs.items() if snr is not None]
    failed = {d: snr_error(r) for d, r in results.items() if snr_error(r)}
    if not with_snr:
        text = "No result has SNR re-identification (section 5 of Niu & Cole 2024)"
        if failed:
            text += "; failed for " + ", ".join(failed)
        text += "."
        if fmt == "csv":
            return "driver\n"
        return f"% {text}\n" if fmt == "latex" else text + "\n"
    trials = sorted({int(n) for d in with_snr for n in snrs[d].vaf})
    entries = {d: _entries(results[d], "snr") for d in with_snr}
    if fmt == "csv":
        cols = ["driver"] + [c for s in SNR_PARAMETERS for c in (s, f"se_{s}", f"status_{s}")]
        cols += [f"trial{n}_vaf_{w}" for n in trials for w in ("identification", "validation")] + ["notes"]
        rows = []
        for d in with_snr:
            row = {"driver": d}
            for s in SNR_PARAMETERS:
                e = entries[d][s]
                row.update({s: _nan_none(e["value"]), f"se_{s}": _nan_none(e["se"]), f"status_{s}": e["status"]})
            vaf = snrs[d].vaf
            unstable = []
            for n in trials:
                for w in ("identification", "validation"):
                    v = (vaf.get(n) or {}).get(f"vaf_{w}")
                    row[f"trial{n}_vaf_{w}"] = _nan_none(v)
                    if f"vaf_{w}" in (vaf.get(n) or {}) and v is None:
                        unstable.append(f"trial{n}_vaf_{w}")
            row["notes"] = ("unstable: " + " ".join(unstable)) if unstable else ""
            rows.append(row)
        return _csv_text(cols, rows)
    header = [_text("Driver")] + [_name_cell(s) for s in SNR_PARAMETERS]
    header += [(rf"VAF {n}", f"VAF {n}") for n in trials] + [(rf"VAF {n}, val.", f"VAF {n}, val.") for n in trials]
    body = []
    for d in with_snr:
        cells = [_text(d)] + [
            _value_se_cell(entries[d][s]["value"], entries[d][s]["se"], entries[d][s]["status"]) for s in SNR_PARAMETERS
        ]
        vaf = snrs[d].vaf
        cells += [_vaf_cell(vaf.get(n), "vaf_identification") for n in trials]
        cells += [_vaf_cell(vaf.get(n), "vaf_validation") for n in trials]
        body.append(cells)
    text = (
        "SNR parameters [-] (eq. 5 of Niu & Cole 2024: SNR_W = RMS(T_a)/W, SNR_e = RMS(e)/V_e, "
        "SNR_psi = RMS(psi)/V_psi, SNR_theta_a = RMS(theta_a)/V_theta_a), value ± standard error rounded to 2 "
        "significant figures of it; VAF [%] of the SNR set per trial, identification and validation (val.) "
        "windows, to 0.1 %."
    )
    notes = [
        _note(_tex(text), text),
        _note(
            "; ".join(rf"$^\mathrm{{{_MARK[m]}}}$ {_MARK_TEXT[m]}" for m in _MARK)
            + " (unseen: the noise std is kept, no shared SNR).",
            "; ".join(f"{_MD_MARK[m]} {_MARK_TEXT[m]}" for m in _MARK)
            + " (unseen: the noise std is kept, no shared SNR).",
        ),
    ]
    if failed:
        t = "SNR re-identification failed for: " + "; ".join(f"{d} ({m})" for d, m in failed.items()) + "."
        notes.append(_note(_tex(t), t))
    return _render(fmt, header, body, notes, "l" + "l" * len(SNR_PARAMETERS) + "r" * (2 * len(trials)))


# -- writing ------------------------------------------------------------------------------------------------


def write_tables(results, out_dir, *, literature=None) -> list:
    """Write every table in every format to ``out_dir`` (created if missing).

    Files: ``parameters``, ``drivers``, ``vaf`` and, when some result has
    SNR results, ``parameters_snr`` (the set of the paper's Table 3) and
    ``snr``; each as ``.tex``, ``.md`` and ``.csv``.  Each file is written
    atomically (temporary file, then :func:`os.replace`).

    Parameters
    ----------
    results : dict of str to IdentificationResult
        ``driver -> result``, as in :func:`parameter_table`.
    out_dir : str or os.PathLike
    literature : str, os.PathLike or list of dict, optional
        As in :func:`parameter_table`.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    results = _table_input(results)
    lit_rows = _literature_rows(literature)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    makers = [
        ("parameters", lambda f: parameter_table(results, fmt=f, literature=lit_rows)),
        ("drivers", lambda f: driver_table(results, fmt=f)),
        ("vaf", lambda f: vaf_table(results, fmt=f)),
    ]
    if any(snr_result(r) is not None for r in results.values()):
        makers += [
            ("parameters_snr", lambda f: parameter_table(results, fmt=f, literature=lit_rows, sets="snr")),
            ("snr", lambda f: snr_table(results, fmt=f)),
        ]
    written = []
    for stem, make in makers:
        for fmt in FORMATS:
            path = out / f"{stem}{_EXTENSIONS[fmt]}"
            atomic_write_text(path, make(fmt))
            written.append(path)
    return written
