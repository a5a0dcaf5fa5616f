"""The report of a cohort fit: one self-contained HTML page with every table and figure.

:func:`write_report` reads a results directory of ``steerfeel fit`` /
:func:`identification.fit_cohort` and writes ``OUT/``:

* ``index.html``: one page, no external resources and no JavaScript (the
  figures are embedded as base64 PNG ``data:`` URIs, the CSS is inline),
  with the fit's settings, the notes (what is missing and why), the flags
  of every driver (parameters unseen or at a bound, unstable closed loops,
  failed drivers), the tables of :mod:`identification.report.tables` (Table 3
  layout, per-driver sets, VAF, SNR) and the figures of Niu & Cole [1]_:
  VAF per driver and trial (Figure 6), the parameter sets (Figure 7), noise
  against RMS muscle torque (Figure 8), the SNR parameter sets (Figure 9),
  the validation VAF (Figure 10), time histories (Figure 11), and the
  frequency responses and sensitivity results where those modules and
  results are present;
* ``figures/<name>.png`` and ``.pdf``: every figure of the page;
* ``figures/error.txt``: the figures that could not be made, with
  tracebacks (the page lists them too; the other figures are written);
* ``tables/``: the tables in LaTeX, Markdown and CSV
  (:func:`identification.report.tables.write_tables`);
* ``report.json``: what the page holds (figures, failures, notes), which
  also marks the directory as a report that a later run may replace.

The report is built in a temporary sibling directory and moved into place
(:func:`steerfeel.atomic_directory`), so ``OUT`` is either the previous report or the
complete new one.

The records of the fit (for the time histories and Figure 8) are found
through ``RESULTS/fit.json``, which lists each driver's trial files as the
fit read them; relative paths are tried from the working directory, then
from the results directory's parent.  When they are gone, those figures are
left out with a note; everything else comes from the results alone.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, Tables 3, Figures 6-11.
"""

from __future__ import annotations

import base64
import datetime
import html
import json
import math
import os
import re
import traceback
from pathlib import Path

import numpy as np

import steerfeel as sf
from identification.fit.data import average_driver
from identification.fit.procedure import profile_interval_text
from identification.report.figures import (
    AVERAGED_DRIVER,
    plot_parameter_sets,
    plot_signal_noise,
    plot_snr_parameters,
    plot_vaf,
    plot_validation_vaf,
)
from identification.report.inputs import snr_error, snr_result
from identification.report.results import (
    MAX_TIME_HISTORY_DRIVERS,
    fitted_trials,
    safe_name,
    time_history_drivers,
    time_history_figure,
)
from identification.report.tables import load_results
from steerfeel.plots.time_history import save_figure

__all__ = ["REPORT_PAGE", "REPORT_MARKER", "FIGURE_FORMATS", "write_report", "load_fit_records", "markdown_table_html"]

REPORT_PAGE = "index.html"
"""str: the report page inside the report directory."""
REPORT_MARKER = "report.json"
"""str: the file that marks a directory as a steerfeel report (a later report may replace it)."""
FIGURE_FORMATS = (".png", ".pdf")
"""tuple of str: every figure is written in these formats under ``figures/``."""

_PAPER = "Niu &amp; Cole (2024)"


# -- loading ------------------------------------------------------------------------------------------------


def _one_line(exc) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _driver_key(driver):
    natural = tuple(int(t) if t.isdigit() else t for t in re.split(r"(\d+)", str(driver)))
    return (str(driver) == AVERAGED_DRIVER, natural)


def _load_results(root: Path):
    """(results, failed, notes): the finished drivers (:func:`load_results`), the failed ones with their reason,
    problems met."""
    unreadable, failed, notes = {}, {}, []
    results = load_results(root, unreadable=unreadable)
    for sub in sorted((p for p in root.iterdir() if p.is_dir()), key=lambda p: _driver_key(p.name)):
        if sub.name in unreadable:
            reason = unreadable[sub.name]
            notes.append(f"{sub / 'result.json'}: unreadable result ({reason}); driver {sub.name} left out")
            failed[sub.name] = f"unreadable result.json ({reason})"
        elif not (sub / "result.json").is_file() and (sub / "error.txt").is_file():
            lines = (sub / "error.txt").read_text(errors="replace").splitlines()
            failed[sub.name] = lines[0] if lines else "failed (empty error.txt)"
    summary = root / "summary.json"
    if summary.is_file():
        try:
            for d, msg in (json.loads(summary.read_text()).get("failed") or {}).items():
                if d == "figures":  # the fit's own figures (RESULTS/figures/), not a driver
                    notes.append(f"the fit's figures in {root / 'figures'}: {msg}")
                else:
                    failed.setdefault(str(d), str(msg))
        except (OSError, ValueError, AttributeError) as exc:
            notes.append(f"{summary}: unreadable ({_one_line(exc)}); failures listed from the driver directories")
    try:  # every driver the fit was given is listed: one without a result or a failure did not finish
        listed = json.loads((root / "fit.json").read_text()).get("drivers") or []
    except (OSError, ValueError, AttributeError):
        listed = []
    for d in listed:
        if str(d) not in results and str(d) not in failed:
            failed[str(d)] = "no result: the fit did not finish this driver (resume it with steerfeel fit --resume)"
    return results, failed, notes


def _candidates(path: Path, root: Path):
    """Where a trial file listed in fit.json may be now: relative to the results directory (as fit.json stores
    it), then, for fit.json files of earlier versions, relative to the working directory of that fit."""
    if not path.is_absolute():
        yield root / path
    yield path
    if not path.is_absolute():
        parts = path.parts
        for base in (root.absolute().parent, root.absolute()):
            for i in range(len(parts)):
                yield base.joinpath(*parts[i:])


def load_fit_records(results_dir, *, drivers=None) -> tuple:
    """The trial records of a fit, found through ``RESULTS/fit.json``.

    Parameters
    ----------
    results_dir : str or os.PathLike
        The fit's results directory.
    drivers : iterable of str, optional
        Drivers whose results are at hand; the averaged driver is rebuilt
        (:func:`identification.fit.data.average_driver`) when it is among them
        and every individual driver's records were found.

    Returns
    -------
    tuple of (dict, list of str)
        ``driver -> {trial -> steerfeel.TrialData}`` of the drivers whose
        every record was found and read, and one note per driver (or file)
        left out and why.  No ``fit.json``: ``({}, [note])``.
    """
    root = Path(results_dir)
    fit_json = root / "fit.json"
    if not fit_json.is_file():
        return {}, [f"{fit_json}: not found, so the trial records of the fit are unknown"]
    try:
        manifest = json.loads(fit_json.read_text())
        files = manifest.get("files") or {}
        assert isinstance(files, dict)
    except (OSError, ValueError, AttributeError, AssertionError) as exc:
        return {}, [f"{fit_json}: unreadable ({_one_line(exc) if not isinstance(exc, AssertionError) else 'no files'})"]
    records, notes = {}, []
    try:
        exp = (
            sf.experiment_from_header(manifest.get("experiment"), source=str(fit_json))
            or sf.EXPERIMENTS[sf.DEFAULT_EXPERIMENT]
        )
    except sf.SteerfeelError as exc:
        return {}, [f"{fit_json}: experiment unreadable ({_one_line(exc)})"]
    logs = manifest.get("logs") or {}
    for driver in sorted(files, key=_driver_key):
        recs, problem = {}, None
        for n, name in sorted(((int(k), v) for k, v in (files[driver] or {}).items())):
            if not name:
                problem = f"trial {n}: no file recorded in fit.json"
                break
            path = next((p for p in _candidates(Path(name), root) if p.is_file()), None)
            if path is None:
                problem = f"trial {n}: file {name} not found"
                break
            raw = str(n) in (logs.get(driver) or {})
            try:
                recs[n] = sf.read_record(path, driver=str(driver), trial=n, experiment=exp, raw=raw)
            except sf.SteerfeelError as exc:
                problem = f"trial {n}: {_one_line(exc)}"
                break
        if problem is None and recs:
            records[str(driver)] = recs
        else:
            notes.append(f"driver {driver}: records not available ({problem or 'none listed'})")
    wanted = set(drivers or ())
    if AVERAGED_DRIVER in wanted:
        individual = [d for d in (manifest.get("drivers") or files) if d != AVERAGED_DRIVER]
        if individual and all(d in records for d in individual):
            try:
                records[AVERAGED_DRIVER] = average_driver({d: records[d] for d in individual})
            except sf.SteerfeelError as exc:
                notes.append(f"driver {AVERAGED_DRIVER}: records not rebuilt ({_one_line(exc)})")
        else:
            notes.append(f"driver {AVERAGED_DRIVER}: records not rebuilt (it needs every driver's records)")
    return records, notes


def _read_manifest(root: Path) -> dict:
    try:
        return json.loads((root / "fit.json").read_text())
    except (OSError, ValueError):
        return {}


# -- HTML helpers -------------------------------------------------------------------------------------------


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _inline_md(text: str) -> str:
    """Escaped text with Markdown ``code`` spans as <code>."""
    parts = re.split(r"`([^`]*)`", text)
    return "".join(f"<code>{_e(p)}</code>" if i % 2 else _e(p) for i, p in enumerate(parts))


def _split_row(line: str) -> list:
    s = line.strip()
    if s.startswith("|"):
        s = s[1:]
    if s.endswith("|") and not s.endswith("\\|"):
        s = s[:-1]
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", s)]


_ALIGN = {(True, False): "left", (False, True): "right", (True, True): "center", (False, False): "left"}


def markdown_table_html(text: str, *, caption: str | None = None) -> str:
    """A Markdown pipe table (and the note paragraphs after it) as an HTML <table>.

    Parameters
    ----------
    text : str
        As :mod:`identification.report.tables` writes it with ``fmt="markdown"``:
        header row, alignment row, body rows, then optional notes; text
        without a table becomes paragraphs.
    caption : str, optional
        Table caption (plain text).

    Returns
    -------
    str
        HTML (cells escaped, ``code`` spans kept).
    """
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("|")), None)
    if start is None or start + 1 >= len(lines) or not re.fullmatch(r"\s*\|?[\s:|-]+\|?\s*", lines[start + 1]):
        return "".join(f"<p class='note'>{_inline_md(ln)}</p>" for ln in lines if ln.strip())
    header = _split_row(lines[start])
    aligns = [_ALIGN[(c.startswith(":"), c.endswith(":"))] for c in _split_row(lines[start + 1])]
    aligns += ["left"] * (len(header) - len(aligns))
    end = start + 2
    while end < len(lines) and lines[end].lstrip().startswith("|"):
        end += 1
    out = ["<div class='tablewrap'><table>"]
    if caption:
        out.append(f"<caption>{_e(caption)}</caption>")
    out.append(
        "<thead><tr>"
        + "".join(f"<th style='text-align:{a}'>{_inline_md(h)}</th>" for h, a in zip(header, aligns))
        + "</tr></thead><tbody>"
    )
    for ln in lines[start + 2 : end]:
        cells = _split_row(ln)
        out.append(
            "<tr>"
            + "".join(f"<td style='text-align:{a}'>{_inline_md(c)}</td>" for c, a in zip(cells, aligns))
            + "</tr>"
        )
    out.append("</tbody></table></div>")
    for ln in lines[:start] + lines[end:]:
        if ln.strip():
            out.append(f"<p class='note'>{_inline_md(ln)}</p>")
    return "".join(out)


def _plain_table(header, rows, *, cls="") -> str:
    out = [
        f"<div class='tablewrap'><table class='{cls}'><thead><tr>"
        + "".join(f"<th>{_e(h)}</th>" for h in header)
        + "</tr></thead><tbody>"
    ]
    for row in rows:
        out.append("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>")
    out.append("</tbody></table></div>")
    return "".join(out)


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,'DejaVu Sans',sans-serif;margin:0 auto;max-width:1200px;
padding:0 1.2em 3em;color:#1d1d1f;line-height:1.45}
h1{font-size:1.6em;margin-top:1.2em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:2em}h3{font-size:1.05em;margin-top:1.4em}
nav ul{columns:2;padding-left:1.2em}
.note{color:#444;font-size:.92em;margin:.3em 0}
.warn{background:#fff6e0;border-left:4px solid #e6a100;padding:.5em .8em;margin:.5em 0}
.fail{background:#fdecec;border-left:4px solid #c62828;padding:.5em .8em;margin:.5em 0}
.missing{background:#f1f1f1;border-left:4px solid #888;padding:.5em .8em;margin:.5em 0}
.tablewrap{overflow-x:auto;margin:.6em 0}
table{border-collapse:collapse;font-size:.88em}
th,td{border:1px solid #d0d0d0;padding:.25em .55em;vertical-align:top}
th{background:#f3f3f3}caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}
figure{margin:1.2em 0}figure img{max-width:100%;height:auto;border:1px solid #e3e3e3}
figcaption{font-size:.9em;color:#333;margin-top:.3em}
code{font-size:.92em;background:#f4f4f4;padding:0 .2em}
dl.meta{display:grid;grid-template-columns:max-content auto;gap:.15em 1em}dl.meta dt{font-weight:600}
dl.meta dd{margin:0}
.flag{color:#b71c1c;font-weight:600}
"""


# -- the figures --------------------------------------------------------------------------------------------


class _Figures:
    """Make, save (PNG and PDF) and embed figures; a failure is recorded, never raised."""

    def __init__(self, fig_dir: Path):
        self.dir = fig_dir
        self.made = []  # stems of the figures on the page
        self.failed = []  # (stem, one-line reason, traceback)

    def attempt(self, stem, build):
        try:
            fig = build()
            for ext in FIGURE_FORMATS:
                save_figure(fig, self.dir / f"{stem}{ext}")
            png = (self.dir / f"{stem}.png").read_bytes()
        except Exception as exc:  # a figure failure must not stop the other figures
            for ext in FIGURE_FORMATS:
                p = self.dir / f"{stem}{ext}"
                if p.exists():
                    p.unlink()
            self.failed.append((stem, _one_line(exc), traceback.format_exc()))
            return None
        return png

    def html(self, stem, png, alt, caption) -> str:
        if png is None:
            reason = next(r for s, r, _ in self.failed if s == stem)
            return (
                f"<div class='fail' id='fig-{_e(stem)}'>Figure <code>{_e(stem)}</code> could not be made: "
                f"{_e(reason)} (details in <code>figures/error.txt</code>)</div>"
            )
        data = base64.b64encode(png).decode("ascii")
        self.made.append(stem)
        links = " · ".join(f"<a href='figures/{_e(stem)}{ext}'>{ext[1:].upper()}</a>" for ext in FIGURE_FORMATS)
        return (
            f"<figure id='fig-{_e(stem)}'><img src='data:image/png;base64,{data}' alt='{_e(alt)}'>"
            f"<figcaption>{caption} [{links}]</figcaption></figure>"
        )


def _missing(text) -> str:
    return f"<div class='missing'>{text}</div>"


def _fitted_trials(res) -> list:
    return sorted(int(n) for n in res.vaf)


def _signal_noise(results, records):
    """(SignalDependentNoise, MeasurementNoiseSignal or None, section notes) for Figure 8."""
    from identification.studies.signal_noise import (
        SignalDependentNoise,
        fit_origin_line,
        measurement_noise_vs_signal,
        signal_dependent_noise,
    )

    individual = [d for d in results if d != AVERAGED_DRIVER and d in records]
    pool = individual or [d for d in results if d in records]
    drivers, section = [], []
    for d in pool:
        recs = {n: records[d][n] for n in _fitted_trials(results[d]) if n in records[d]}
        if not recs:
            section.append(f"driver {d}: no records of its fitted trials; left out")
            continue
        try:
            drivers.append(signal_dependent_noise({d: (results[d].params, recs)}).drivers[0])
        except (sf.SteerfeelError, ArithmeticError) as exc:
            section.append(f"driver {d} left out: {_one_line(exc)}")
    missing = [d for d in results if d != AVERAGED_DRIVER and d not in records]
    if missing:
        section.append(f"no records for {', '.join(missing)}: left out")
    if not drivers:
        raise sf.DataError("no driver with records and a stable closed loop for Figure 8")
    snrs = np.array([d.snr for d in drivers])
    noise = SignalDependentNoise(
        drivers=tuple(drivers),
        line=fit_origin_line([d.rms_T_a for d in drivers], [d.W for d in drivers]),
        mean_snr=float(snrs.mean()),
        snr_std=float(snrs.std(ddof=1)) if snrs.size > 1 else float("nan"),
    )
    src = AVERAGED_DRIVER if AVERAGED_DRIVER in results else (next(iter(results)) if len(results) == 1 else None)
    measurement = None
    variants = [n for n in (3, 4, 5) if src is not None and n in results[src].per_trial and n in records.get(src, {})]
    if len(variants) >= 2:
        try:
            measurement = measurement_noise_vs_signal(
                {n: (results[src].per_trial[n]["params"], records[src][n]) for n in variants}
            )
        except (sf.SteerfeelError, ArithmeticError) as exc:
            section.append(f"panel (c) left out: {_one_line(exc)}")
    else:
        have = sorted(results[src].per_trial) if src is not None else []
        section.append(
            "panel (c) (measurement noise against RMS signal) needs per-trial sets of at least two of "
            "trial 3 and its variants 4 and 5"
            + (
                (
                    f" for the {src} driver; this fit has per-trial sets of trials {', '.join(map(str, have))}"
                    if have
                    else f" for the {src} driver; this fit has no per-trial sets"
                )
                if src
                else " of the averaged driver"
            )
            + ": left out"
        )
    return noise, measurement, section


# -- optional parts written by other modules ------------------------------------------------------------------


def _tables_section(results, out_tables: Path):
    """(html, notes): the tables of identification.report.tables, rendered from their Markdown."""
    try:
        from identification.report import tables
    except Exception as exc:  # the module is optional for the report
        return _missing(f"Tables left out: identification.report.tables does not import ({_e(_one_line(exc))})."), [
            f"tables left out: identification.report.tables does not import ({_one_line(exc)})"
        ]
    parts, notes = [], []
    has_snr = any(snr_result(r) is not None for r in results.values())
    specs = [
        ("Parameters (Table 3 layout), single parameter sets", lambda: tables.parameter_table(results, fmt="markdown"))
    ]
    if has_snr:
        specs.append(
            (
                "Parameters (Table 3 layout), SNR re-identification (trials 2 and 3)",
                lambda: tables.parameter_table(results, fmt="markdown", sets="snr"),
            )
        )
    specs += [("Parameter set of every driver", lambda: tables.driver_table(results, fmt="markdown"))]
    if has_snr:
        specs.append(
            ("SNR parameter set of every driver", lambda: tables.driver_table(results, fmt="markdown", sets="snr"))
        )
    specs += [
        ("VAF per driver and trial", lambda: tables.vaf_table(results, fmt="markdown")),
        ("SNR parameters per driver", lambda: tables.snr_table(results, fmt="markdown")),
    ]
    for title, make in specs:
        try:
            parts.append(f"<h3>{_e(title)}</h3>" + markdown_table_html(make()))
        except Exception as exc:  # one table failing leaves the others
            parts.append(f"<h3>{_e(title)}</h3><div class='fail'>Table could not be made: {_e(_one_line(exc))}</div>")
            notes.append(f"table '{title}' failed: {_one_line(exc)}")
    try:
        written = tables.write_tables(results, out_tables)
        parts.append(
            "<p class='note'>The tables as LaTeX, Markdown and CSV: "
            + ", ".join(f"<a href='tables/{_e(p.name)}'>{_e(p.name)}</a>" for p in written)
            + "</p>"
        )
    except Exception as exc:  # the files are an extra; the page has the tables
        notes.append(f"table files not written: {_one_line(exc)}")
    return "".join(parts), notes


FREQUENCY_DRAWS = 100
"""int: Monte Carlo draws of the parameters per frequency-response band (seeded by the fit's seed); each
draw is one closed loop, about 0.1 s."""
FREQUENCY_LEVEL = 0.95
"""float: coverage of the frequency-response bands."""


def _excited_key(trial) -> str:
    inputs = trial.excited_inputs
    return f"theta_sw/{inputs[0] if len(inputs) == 1 else 'r'}"


def _band_notes(bands) -> list:
    out = []
    for b in bands:
        where = f"trial {b.trial}" if b.trial is not None else "band"
        bits = list(b.notes)
        if b.n_draws and not any("draws unstable" in t for t in bits):
            bits.append(
                f"{b.n_unstable} of {b.n_draws} draws unstable and {b.n_invalid} outside the parameter "
                f"domain, left out of the band"
            )
        out.append(f"{where}: " + "; ".join(bits) if bits else f"{where}: -")
    return out


def _margins_rows(results):
    """One row per driver and fitted trial: crossover and margins of the path-following loop."""
    from steerfeel.frequency import path_loop_margins

    rows = []
    for d, res in results.items():
        for n in _fitted_trials(res):
            try:
                m = path_loop_margins(res.params, res.rebuild_experiment().trial(n))
            except (sf.SteerfeelError, ArithmeticError, ValueError) as exc:
                rows.append([_e(d), str(n), f"<span class='flag'>{_e(_one_line(exc))}</span>", "", "", "", ""])
                continue

            def fmt(v, scale=1.0, spec=".3g"):
                return "–" if v is None or not np.isfinite(v) else format(v * scale, spec)

            stable = "yes" if m.closed_loop_stable else "<span class='flag'>NO (unstable)</span>"
            rows.append(
                [
                    _e(d),
                    str(n),
                    fmt(m.crossover_frequency),
                    fmt(m.phase_margin, 180.0 / math.pi, ".1f"),
                    fmt(m.gain_margin),
                    fmt(m.stability_margin),
                    stable + (f" – {_e(m.reason)}" if m.reason else ""),
                ]
            )
    return rows


def _frequency_section(results, figures, workers=1):
    """HTML of the frequency responses (identification.studies.frequency, steerfeel.plots.frequency)."""
    try:
        from identification.engine.parallel import make_engine
        from identification.studies.frequency import DEFAULT_KEYS, box_jenkins_response, response_band
        from steerfeel.frequency import frequency_grid
        from steerfeel.plots.frequency import plot_frequency_responses
    except Exception as exc:  # the modules are optional for the report
        text = f"frequency responses left out: the frequency-response modules do not import ({_one_line(exc)})"
        return _missing(_e(text[0].upper() + text[1:]) + "."), [text]
    parts, notes = [], []
    driver = AVERAGED_DRIVER if AVERAGED_DRIVER in results else next(iter(results))
    res = results[driver]
    trials = _fitted_trials(res)
    seed = int(res.seed or 0)
    info = {}

    def closed_loop():
        bands, bjs = [], []
        for n in trials:
            t = res.rebuild_experiment().trial(n)
            w = frequency_grid(t, n=200, omega_min=0.05, omega_max=min(2 * math.pi * 10.0, math.pi / t.dt))
            key = _excited_key(t)
            if n in res.box_jenkins:
                bj = box_jenkins_response(res, t, omega=w)
                bjs.append(bj)
                key = bj.keys()[0]
            bands.append(
                response_band(
                    res,
                    t,
                    omega=w,
                    kind="closed_loop",
                    keys=(key,),
                    n_draws=FREQUENCY_DRAWS,
                    level=FREQUENCY_LEVEL,
                    seed=seed,
                    engine=engine,
                )
            )
        info["closed"] = (bands, [n for n in trials if n not in res.box_jenkins])
        return plot_frequency_responses(
            bands,
            responses=bjs or None,
            title=f"{driver}: closed-loop handwheel angle responses, model "
            f"{100 * FREQUENCY_LEVEL:.0f} % band and Box-Jenkins model",
        )

    def driver_alone():
        n = 3 if 3 in trials else trials[-1]
        t = res.rebuild_experiment().trial(n)
        w = frequency_grid(t, n=200, omega_min=0.05, omega_max=min(2 * math.pi * 10.0, math.pi / t.dt))
        band = response_band(
            res,
            t,
            omega=w,
            kind="driver",
            keys=DEFAULT_KEYS["driver"],
            n_draws=FREQUENCY_DRAWS,
            level=FREQUENCY_LEVEL,
            seed=seed,
            engine=engine,
        )
        info["driver"] = [band]
        return plot_frequency_responses(band, title=f"{driver}: the driver alone (visual loops cut), trial {n}")

    stem = f"frequency_closed_loop_{safe_name(driver)}"
    with make_engine(workers=workers) as engine:
        png = figures.attempt(stem, closed_loop)
        png_driver = figures.attempt(f"frequency_driver_{safe_name(driver)}", driver_alone)
    caption = (
        f"Closed-loop frequency responses of the identified single parameter set of {_e(driver)}: handwheel "
        "angle to the input each trial excites (column torque disturbance in trial 1, target path in "
        f"the others), nominal response and {100 * FREQUENCY_LEVEL:.0f} % band from the parameter "
        f"covariance ({FREQUENCY_DRAWS} seeded Monte Carlo draws, seed {seed}, the fit's), beside the "
        "Box-Jenkins model's response for the same driver and trial (dashed)."
    )
    parts.append(figures.html(stem, png, f"closed-loop frequency responses of {driver}", caption))
    if "closed" in info:
        bands, no_bj = info["closed"]
        if no_bj:
            parts.append(
                f"<p class='note'>No Box-Jenkins model stored for trial(s) {_e(', '.join(map(str, no_bj)))}"
                ": model band only.</p>"
            )
        parts += [f"<p class='note'>{_e(t)}</p>" for t in _band_notes(bands)]
    stem = f"frequency_driver_{safe_name(driver)}"
    png = png_driver
    parts.append(
        figures.html(
            stem,
            png,
            f"driver-alone frequency responses of {driver}",
            f"The driver alone (visual loops cut): handwheel angle per perceived path error and "
            f"heading, {_e(driver)}, with the {100 * FREQUENCY_LEVEL:.0f} % band from the "
            "parameter covariance.",
        )
    )
    if "driver" in info:
        parts += [f"<p class='note'>{_e(t)}</p>" for t in _band_notes(info["driver"])]
    try:
        rows = _margins_rows(results)
        parts.append(
            "<h3>Crossover and margins of the path-following loop</h3>"
            "<p class='note'>Loop broken at the driver's lateral-error input; principal gain crossover, "
            "phase margin there, gain margin at the phase crossover nearest to gain 1, stability margin "
            "min |1 + L|. Single parameter sets.</p>"
            + _plain_table(
                [
                    "driver",
                    "trial",
                    "crossover [rad/s]",
                    "phase margin [deg]",
                    "gain margin [-]",
                    "stability margin [-]",
                    "closed loop stable",
                ],
                rows,
            )
        )
    except Exception as exc:  # the table is one part of the section
        parts.append(f"<div class='fail'>Loop margins could not be computed: {_e(_one_line(exc))}</div>")
        notes.append(f"loop margins failed: {_one_line(exc)}")
    others = [d for d in results if d != driver]
    if others:
        parts.append(
            f"<p class='note'>Frequency-response bands are drawn for the {_e(driver)} driver only (each "
            f"band costs {FREQUENCY_DRAWS} closed loops per trial); the margins table covers every "
            "driver.</p>"
        )
    return "".join(parts), notes


def _sensitivity_files(directory: Path) -> list:
    files = [directory / "sensitivity.json"] if (directory / "sensitivity.json").is_file() else []
    files += sorted(p for p in directory.glob("*/sensitivity.json") if p.is_file())
    return files


def _fmt(v, digits=3):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return "–"
    return f"{v:.{digits}g}" if math.isfinite(v) else "–"


def _sensitivity_table(result) -> str:
    """An HTML table of one typed sensitivity result (Sobol', Morris, local or identifiability)."""
    from identification.studies.sensitivity import GlobalSensitivity, Identifiability, LocalSensitivity

    if isinstance(result, GlobalSensitivity):
        sobol = result.method == "sobol"
        rows = []
        for o in result.outputs:
            ind = result.indices.get(o) or {}
            for j, name in enumerate(result.names):
                if sobol:
                    cells = [
                        f"{_fmt(ind['S1'][j])} ± {_fmt(ind['S1_conf'][j], 2)}",
                        f"{_fmt(ind['ST'][j])} ± {_fmt(ind['ST_conf'][j], 2)}",
                    ]
                else:
                    cells = [f"{_fmt(ind['mu_star'][j])} ± {_fmt(ind['mu_star_conf'][j], 2)}", _fmt(ind["sigma"][j])]
                rows.append([_e(o), f"<code>{_e(name)}</code>", *cells, _e(ind.get("n_used", "–"))])
            if sobol and "sum_S1" in ind:
                rows.append(
                    [
                        _e(o),
                        "sum of S1",
                        f"{_fmt(ind['sum_S1'])} ± {_fmt(ind.get('sum_S1_conf'), 2)}",
                        "",
                        _e(ind.get("n_used", "–")),
                    ]
                )
        head = (
            ["output", "parameter"]
            + (["S1", "ST"] if sobol else ["mu*", "sigma"])
            + ["blocks used" if sobol else "trajectories used"]
        )
        return _plain_table(head, rows)
    if isinstance(result, Identifiability):
        rows = [
            [
                str(r["rank"]),
                _fmt(r["eigenvalue"]),
                _fmt(r["std"]),
                _e(" ".join(f"{w:+.2f} {n}" for n, w in r["combination"])),
            ]
            for r in result.ranking()
        ]
        return _plain_table(["rank", "eigenvalue", "std along it", "dominant parameters (weights)"], rows)
    if isinstance(result, LocalSensitivity):
        rows = []
        for i, name in enumerate(result.names):
            rows.append(
                [f"<code>{_e(name)}</code>", _e(str(result.normalisation.get(name, "")))]
                + [
                    f"{_fmt(result.sensitivity[i, k], 4)} ({_fmt(result.agreement[i, k], 1)})"
                    for k in range(len(result.outputs))
                ]
            )
        return _plain_table(["parameter", "normalisation"] + [f"{o} (step agreement)" for o in result.outputs], rows)
    raise sf.DataError("not a sensitivity result (no Sobol', Morris, local or identifiability fields)")


def _sensitivity_section(sensitivity_dir, figures):
    """HTML of the sensitivity results (identification.studies.sensitivity, identification.report.sensitivity_plots)."""
    try:
        from identification.report import sensitivity_plots as splots
        from identification.studies.sensitivity import sensitivity_from_dict
    except Exception as exc:  # the module is optional for the report
        text = (
            f"sensitivity results left out: identification.report.sensitivity_plots does not import ({_one_line(exc)})"
        )
        return _missing(_e(text[0].upper() + text[1:]) + "."), [text]
    directory = Path(sensitivity_dir)
    files = _sensitivity_files(directory)
    if not files:
        text = f"sensitivity results left out: no sensitivity.json in {directory} or its sub-directories"
        return _missing(_e(text[0].upper() + text[1:]) + "."), [text]
    parts, notes = [], []
    for path in files:
        rel = path.parent.relative_to(directory).as_posix()
        label = rel if rel != "." else directory.name
        try:
            result = sensitivity_from_dict(json.loads(path.read_text()))
            kind = getattr(result, "method", None) or (
                "identifiability" if hasattr(result, "eigenvectors") else "local"
            )
            plot = {
                "sobol": splots.plot_sobol,
                "morris": splots.plot_morris,
                "local": splots.plot_local,
                "identifiability": splots.plot_identifiability,
            }.get(kind)
            if plot is None:
                raise sf.DataError("not a sensitivity result")
            table = _sensitivity_table(result)
        except (OSError, ValueError, KeyError, TypeError, IndexError, sf.SteerfeelError) as exc:
            parts.append(f"<h3>{_e(label)}</h3><div class='fail'>{_e(path)}: unreadable ({_e(_one_line(exc))})</div>")
            notes.append(f"{path}: unreadable sensitivity result ({_one_line(exc)})")
            continue
        stem = f"sensitivity_{safe_name(label)}_{kind}"
        png = figures.attempt(stem, lambda result=result, plot=plot: plot(result))
        what = {
            "sobol": "Sobol' first-order (S1) and total (ST) indices with their intervals",
            "morris": "Morris screening, mu* against sigma (dashed: sigma = mu*)",
            "local": "normalised local derivatives (d output / d log x, or times the bound width: (w))",
            "identifiability": "eigenvectors of the normalised Fisher information, poorest first",
        }[kind]
        parts.append(f"<h3>{_e(label)}: {_e(kind)}</h3>")
        parts.append(figures.html(stem, png, f"sensitivity {label}", _e(what[0].upper() + what[1:]) + "."))
        unstable = getattr(result, "unstable", None) or {}
        if unstable:
            parts.append(
                f"<p class='note'>Unstable samples: {_e(unstable.get('n_rows_nonfinite', 0))} of "
                f"{_e(getattr(result, 'n_evaluations', '?'))} rows; rule: {_e(unstable.get('rule', '?'))}</p>"
            )
        for w in getattr(result, "warnings", ()) or ():
            parts.append(f"<div class='warn'>{_e(w)}</div>")
        if kind == "local" and math.isfinite(result.max_disagreement):
            parts.append(
                f"<p class='note'>Largest step-size disagreement of the significant sensitivities: "
                f"{_e(_fmt(result.max_disagreement, 2))}</p>"
            )
        parts.append(table)
    return "".join(parts), notes


# -- the page -------------------------------------------------------------------------------------------------


def _status_list(names) -> str:
    return ", ".join(f"<code>{_e(n)}</code>" for n in names) if names else "–"


def _flags_rows(results, failed):
    rows = []
    for d, res in results.items():
        flags = res.flags or {}
        unstable = []
        for n, v in sorted(res.vaf.items()):
            bad = [w for w in ("identification", "validation") if f"vaf_{w}" in v and v[f"vaf_{w}"] is None]
            if bad:
                unstable.append(f"single set, trial {n}")
        for n, pt in sorted(res.per_trial.items()):
            vaf = pt.get("vaf") or {}
            if any(k in vaf and vaf[k] is None for k in ("vaf_identification", "vaf_validation")):
                unstable.append(f"per-trial set {n}")
        per_trial = (
            "; ".join(
                f"trial {n}: " + _status_list((pt.get("flags") or {}).get("unseen") or ())
                for n, pt in sorted(res.per_trial.items())
            )
            or "–"
        )
        snr, error = snr_result(res), snr_error(res)
        if error:
            snr_text = f"<span class='flag'>{_e(error)}</span>"
        elif snr is None:
            snr_text = "not run"
        else:
            sf_ = snr.flags or {}
            for n, v in sorted(snr.vaf.items()):
                if any(k in (v or {}) and v[k] is None for k in ("vaf_identification", "vaf_validation")):
                    unstable.append(f"SNR set, trial {n}")
            bits = [f"unseen (kept): {_status_list(sf_.get('unseen') or ())}"]
            if sf_.get("poorly_identified"):
                bits.append(f"poorly identified: {_status_list(sf_['poorly_identified'])}")
            if sf_.get("at_bound"):
                bits.append(f"at bound: {_status_list(sf_['at_bound'])}")
            snr_text = "; ".join(bits)
        messages = [str(flags[k]) for k in ("W_scaling", "uncertainty", "snr") if flags.get(k)]
        messages += [c["message"] for c in flags.get("correlated") or ()]
        messages += [profile_interval_text(n, iv) for n, iv in (res.profile_intervals or {}).items()]
        unstable_html = f"<span class='flag'>{_e('; '.join(unstable))}</span>" if unstable else "–"
        rows.append(
            [
                f"<b>{_e(d)}</b>",
                _status_list(flags.get("unseen") or ()),
                _status_list(flags.get("at_bound") or ()),
                unstable_html,
                per_trial,
                snr_text,
                "<br>".join(_e(m) for m in messages) or "–",
            ]
        )
    for d, msg in sorted(failed.items(), key=lambda kv: _driver_key(kv[0])):
        if d in results:
            continue
        rows.append([f"<b>{_e(d)}</b>", f"<span class='flag'>FAILED: {_e(msg)}</span>", "", "", "", "", ""])
    return rows


def _meta(root: Path, manifest: dict, results, *, root_label) -> str:
    config = manifest.get("config") or next((r.config for r in results.values() if r.config), {})
    opt = config.get("optimizer") or {}
    versions = manifest.get("versions") or {}
    unknown = "not recorded"

    def listed(values):
        return ", ".join(map(str, values or [])) or unknown

    head = manifest.get("experiment") or next((r.experiment for r in results.values() if r.experiment), None)
    try:
        exp = sf.experiment_from_header(head, source="fit.json") or sf.EXPERIMENTS[sf.DEFAULT_EXPERIMENT]
        app = exp.apparatus
        exp_html = (
            f"{_e(exp.name)} (<code>{_e(exp.short_hash)}</code>): U = {app['U']:g} m/s, m = {app['m']:g} kg, "
            f"G = {app['G']:g}, trials {_e(', '.join(map(str, sorted(exp.trials))))} at dt = {exp.dt:g} s"
            f"<details><summary>definition (TOML)</summary><pre>{_e(exp.to_toml())}</pre></details>"
        )
    except sf.SteerfeelError as exc:
        exp_html = f"<span class='flag'>{_e(_one_line(exc))}</span>"
    items = [
        ("Results directory", f"<code>{_e(root_label)}</code> (relative to this report)"),
        ("Experiment", exp_html),
        ("Drivers", _e(", ".join(results)) + f" ({len(results)} with results)"),
        ("Trials", _e(listed(config.get("trials")))),
        ("Seed of the fit", _e(manifest.get("seed", next((r.seed for r in results.values()), unknown)))),
        ("Steps", _e(listed(config.get("steps")))),
        (
            "Per-trial sets / SNR re-identification",
            _e(f"{config.get('per_trial', unknown)} / {config.get('snr', unknown)}"),
        ),
        ("Optimizer", _e(", ".join(f"{k} {v}" for k, v in opt.items()) or unknown)),
        ("Versions", _e(", ".join(f"{k} {v}" for k, v in versions.items()) or unknown)),
        (
            "Report written",
            _e(datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC") + f" by steerfeel {sf.__version__}"),
        ),
    ]
    return "<dl class='meta'>" + "".join(f"<dt>{k}</dt><dd>{v}</dd>" for k, v in items) + "</dl>"


def _build(root: Path, tmp: Path, sensitivity_dir, workers):
    results, failed, notes = _load_results(root)
    if not results:
        raise sf.DataError(f"{root}: no results (no <driver>/result.json; is it a 'steerfeel fit' output directory?)")
    manifest = _read_manifest(root)
    records, rec_notes = load_fit_records(root, drivers=results)
    notes += rec_notes
    fig_dir = tmp / "figures"
    fig_dir.mkdir()
    figs = _Figures(fig_dir)
    sections = []  # (id, title, html)

    def section(sid, title, body):
        sections.append((sid, title, body))

    # flags
    section(
        "flags",
        "Flags of every driver",
        "<p class='note'>Unseen: the data cannot pin the parameter down; its value is the start value, not "
        "an estimate. At bound: the estimate sits on a search bound. Unstable: the closed loop of that set is "
        "unstable in the trial, so it has no VAF there.</p>"
        + _plain_table(
            [
                "driver",
                "unseen (single set)",
                "at bound",
                "unstable",
                "per-trial sets: unseen",
                "SNR re-identification",
                "messages",
            ],
            _flags_rows(results, failed),
            cls="flags",
        ),
    )

    # tables
    body, tnotes = _tables_section(results, tmp / "tables")
    notes += tnotes
    section("tables", "Tables", body)

    # Figure 6, 7
    png = figs.attempt("vaf", lambda: plot_vaf(results))
    section(
        "fig6",
        "VAF per driver and trial (Figure 6)",
        figs.html(
            "vaf",
            png,
            "VAF per driver and trial",
            f"VAF of the handwheel angle per driver and trial, layout of Figure 6 of {_PAPER}: Box-Jenkins model "
            "(blue crosses), single parameter set fitting all trials (red triangles), per-trial sets (green circles); "
            "open markers: the validation window. Missing markers: no such set, or an unstable closed loop "
            "(see the flags).",
        ),
    )
    png = figs.attempt("parameters", lambda: plot_parameter_sets(results))
    section(
        "fig7",
        "Identified parameter sets (Figure 7)",
        figs.html(
            "parameters",
            png,
            "identified single parameter sets",
            f"Single parameter sets fitting all trials, layout of Figure 7 of {_PAPER}: individual drivers (crosses, "
            "bars ±1.96 standard errors), the averaged driver (solid line, band ±1.96 se). Grey hollow markers: "
            "unseen (the start value, not an estimate); labelled: at a search bound.",
        ),
    )

    # Figure 8
    fig8 = {}

    def build8():
        noise, measurement, snotes = _signal_noise(results, records)
        fig8.update(noise=noise, notes=snotes)
        return plot_signal_noise(noise, measurement=measurement)

    if records:
        png = figs.attempt("signal_noise", build8)
        extra = "".join(f"<p class='note'>{_e(n)}</p>" for n in fig8.get("notes", ()))
        notes += [f"Figure 8: {n}" for n in fig8.get("notes", ())]
        noise = fig8.get("noise")
        summary = ""
        if noise is not None:
            summary = (
                f" Mean SNR over the {len(noise.drivers)} drivers {noise.mean_snr:.3g} (0.47 in the paper); "
                f"line through the origin W = {noise.line.slope:.3g} RMS(T_a(exp)), R² "
                f"{noise.line.r_squared:.3f}."
            )
        body = (
            figs.html(
                "signal_noise",
                png,
                "process noise against RMS muscle torque",
                f"Signal-dependent driver noise, layout of Figure 8 of {_PAPER}: (a) identified process-"
                "noise std W against the RMS of the estimated muscle activation torque T_a(exp) (smoothed "
                "closed-loop response to the measured records, identification windows, pooled over the "
                "fitted trials), (b) SNR = RMS(T_a(exp))/W per driver and its mean (solid line), (c) "
                "measurement-noise stds against the RMS of their signals over trial 3 and its variants "
                "(where fitted). Lines through the origin test for a constant SNR." + _e(summary),
            )
            + extra
        )
    else:
        body = _missing(
            "Figure 8 left out: the trial records of the fit were not found (see the notes); it needs "
            "them to estimate the muscle torque T_a(exp)."
        )
        notes.append("Figure 8 left out: no trial records")
    section("fig8", "Noise against RMS muscle torque (Figure 8)", body)

    # Figure 9, 10
    has_snr = {d: r for d, r in results.items() if snr_result(r) is not None}
    snr_errors = {d: snr_error(r) for d, r in results.items() if snr_error(r)}
    err_note = "".join(f"<p class='note'>{_e(d)}: {_e(m)}</p>" for d, m in snr_errors.items())
    if has_snr:
        png = figs.attempt("snr_parameters", lambda: plot_snr_parameters(results))
        body = (
            figs.html(
                "snr_parameters",
                png,
                "SNR parameter sets",
                f"Parameter sets with the noise as signal-to-noise ratios (eq. 5 of {_PAPER}) fitting "
                "trials 2 and 3, layout of Figure 9: individual drivers (crosses, ±1.96 se), the averaged "
                "driver (solid line), the mean of the drivers' scaled SNR_W (red dashed line). Grey "
                "hollow: unseen by these trials, kept at the single-set value (for a kept noise std, the "
                "SNR it implies).",
            )
            + err_note
        )
    else:
        body = _missing(
            "Figure 9 left out: no driver has an SNR re-identification (fit setting "
            "<code>snr = false</code>, or trials 2 and 3 were not fitted)." + err_note
        )
        notes.append("Figure 9 left out: no SNR re-identification in this fit; Figure 10 shows the single sets")
    section("fig9", "SNR parameter sets (Figure 9)", body)
    source = "snr" if has_snr else "single"
    png = figs.attempt("validation_vaf", lambda: plot_validation_vaf(results, source=source))
    what = (
        "the SNR parameter sets (section 5 of the paper), mean over trials 2 and 3"
        if has_snr
        else "the single parameter sets, mean over every fitted trial (no SNR re-identification in this fit, so "
        "not the paper's SNR sets)"
    )
    section(
        "fig10",
        "Validation VAF (Figure 10)",
        figs.html(
            "validation_vaf",
            png,
            "validation VAF per driver",
            f"Validation of the parametric model, layout of Figure 10 of {_PAPER}, for {_e(what)}: Box-Jenkins VAF "
            "on the identification data (triangles, black solid line), parametric model on the identification data "
            "(red crosses, red solid line) and on the validation data (black crosses, dashed line); the averaged "
            "driver last. Drivers marked unstable have no parametric VAF in that trial.",
        ),
    )

    # Figure 11
    chosen = time_history_drivers(results, records)
    parts = []
    for d in chosen:
        for n in fitted_trials(results[d], records[d]):
            stem = f"timehistory_{safe_name(d)}_trial{n}"
            png = figs.attempt(stem, lambda d=d, rec=records[d][n]: time_history_figure(d, results[d], rec))
            parts.append(
                figs.html(
                    stem,
                    png,
                    f"time history {d} trial {n}",
                    f"Handwheel angle of {_e(d)} in trial {n}, measured and simulated with the "
                    f"single parameter set over the validation window (Figure 11 of {_PAPER}).",
                )
            )
    if not chosen:
        parts.append(_missing("Time histories left out: the trial records of the fit were not found (see the notes)."))
        notes.append("Figure 11 (time histories) left out: no trial records")
    else:
        without = [d for d in results if d not in records]
        if without:
            parts.append(f"<p class='note'>No time histories for {_e(', '.join(without))}: records not found.</p>")
        others = [d for d in results if d in records and d not in chosen]
        if others:
            parts.append(
                f"<p class='note'>Time histories are drawn for at most {MAX_TIME_HISTORY_DRIVERS} drivers "
                f"(else the first and the averaged one); not drawn: {_e(', '.join(others))}.</p>"
            )
    section("fig11", "Time histories (Figure 11)", "".join(parts))

    # frequency responses, sensitivity
    body, fnotes = _frequency_section(results, figs, workers)
    notes += fnotes
    section("frequency", "Frequency responses", body)
    if sensitivity_dir is not None:
        body, snotes = _sensitivity_section(sensitivity_dir, figs)
        notes += snotes
    else:
        body = _missing(
            "No sensitivity results given (<code>--sensitivity DIR</code>, or a "
            "<code>sensitivity/</code> directory in the results)."
        )
    section("sensitivity", "Sensitivity", body)

    # failures
    if figs.failed:
        (fig_dir / "error.txt").write_text(
            "\n".join(f"{s}: {r}" for s, r, _ in figs.failed) + "\n\n" + "\n".join(t for _, _, t in figs.failed)
        )
    return results, failed, notes, manifest, sections, figs


def _page(root, manifest, results, failed, notes, sections, figs, *, root_label) -> str:
    title = f"steerfeel report: {root.absolute().name}"
    top = [
        f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width, initial-scale=1'><title>{_e(title)}</title>"
        f"<style>{_CSS}</style></head><body><h1>{_e(title)}</h1>",
        f"<p>Identification of the neuromuscular LQG driver model by the procedure of {_PAPER}: tables and "
        f"figures of the cohort fit in <code>{_e(root_label)}</code>.</p>",
        _meta(root, manifest, results, root_label=root_label),
    ]
    nav = [("notes", "Notes")] + [(sid, t) for sid, t, _ in sections]
    top.append("<nav><ul>" + "".join(f"<li><a href='#{sid}'>{_e(t)}</a></li>" for sid, t in nav) + "</ul></nav>")
    top.append("<section id='notes'><h2>Notes</h2>")
    if figs.failed:
        top.append(
            "<div class='fail'><b>Figures that could not be made</b> (the others are complete; tracebacks in "
            "<code>figures/error.txt</code>):<ul>"
            + "".join(f"<li><code>{_e(s)}</code>: {_e(r)}</li>" for s, r, _ in figs.failed)
            + "</ul></div>"
        )
    real_failed = {d: m for d, m in failed.items() if d not in results}
    if real_failed:
        top.append(
            "<div class='fail'><b>Failed drivers</b> (no results):<ul>"
            + "".join(f"<li>{_e(d)}: {_e(m)}</li>" for d, m in sorted(real_failed.items()))
            + "</ul></div>"
        )
    if notes:
        top.append("<div class='warn'><ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul></div>")
    if not (figs.failed or real_failed or notes):
        top.append("<p class='note'>Nothing is missing.</p>")
    top.append("</section>")
    for sid, t, body in sections:
        top.append(f"<section id='{sid}'><h2>{_e(t)}</h2>{body}</section>")
    top.append("</body></html>\n")
    return "".join(top)


# -- atomic output ----------------------------------------------------------------------------------------------


def _check_target(out: Path, root: Path):
    out_abs, root_abs = out.absolute().resolve(), root.absolute().resolve()
    if out_abs == root_abs or out_abs in root_abs.parents:
        raise sf.SteerfeelError(f"--out {out}: would replace the results directory {root}; choose another --out")
    if out.exists():
        if not out.is_dir():
            raise sf.SteerfeelError(f"--out {out}: exists and is not a directory")
        if any(out.iterdir()) and not (out / REPORT_MARKER).is_file():
            raise sf.SteerfeelError(
                f"--out {out}: exists and is not a steerfeel report (no {REPORT_MARKER}); choose another --out"
            )


def _relative_to(path: Path, out: Path) -> str:
    """``path`` relative to the report directory ``out`` (so that a committed report names no machine's paths)."""
    try:
        return os.path.relpath(Path(path).absolute(), Path(out).absolute())
    except ValueError:  # another drive (Windows)
        return str(Path(path).absolute())


def write_report(results_dir, out_dir, *, sensitivity_dir=None, workers: int = 1) -> Path:
    """Write the report of a cohort fit: one self-contained HTML page and its figures.

    Parameters
    ----------
    results_dir : str or os.PathLike
        Output directory of ``steerfeel fit`` / :func:`identification.fit_cohort`
        (``<driver>/result.json``, ``fit.json``).
    out_dir : str or os.PathLike
        Report directory: created, or replaced when it holds an earlier
        report (``report.json``) or nothing.
    sensitivity_dir : str or os.PathLike, optional
        Directory of sensitivity results to include: one written by
        ``steerfeel sensitivity`` (``sensitivity.json``) or a directory of
        such directories (default: ``results_dir/sensitivity`` when it
        exists, else none).
    workers : int, optional
        Local worker processes for the Monte Carlo frequency-response bands
        (:func:`identification.engine.parallel.make_engine`; default 1, serial).

    Returns
    -------
    pathlib.Path
        The page, ``out_dir/index.html``.

    Raises
    ------
    steerfeel.DataError
        ``results_dir`` or ``sensitivity_dir`` does not exist, or holds no
        result.
    steerfeel.SteerfeelError
        ``out_dir`` cannot be written or is not a report that may be
        replaced (or would replace the results).

    Notes
    -----
    A figure that fails is listed in the page and in
    ``figures/error.txt``; the other figures are written.  Data that are
    absent (no SNR re-identification, records gone, another module
    missing) leave that section out with a visible note.
    """
    root = Path(results_dir)
    if not root.is_dir():
        raise sf.DataError(f"{root}: no such results directory")
    if sensitivity_dir is not None:
        sensitivity_dir = Path(sensitivity_dir)
        if not sensitivity_dir.is_dir():
            raise sf.DataError(f"--sensitivity {sensitivity_dir}: no such directory")
    elif (root / "sensitivity").is_dir():
        sensitivity_dir = root / "sensitivity"
    out = Path(out_dir)
    _check_target(out, root)
    with sf.atomic_directory(out, overwrite=True, marker=REPORT_MARKER) as tmp:
        try:
            results, failed, notes, manifest, sections, figs = _build(root, tmp, sensitivity_dir, workers)
            label = _relative_to(root, out)
            page = _page(root, manifest, results, failed, notes, sections, figs, root_label=label)
            (tmp / REPORT_PAGE).write_text(page, encoding="utf-8")
            marker = {
                "steerfeel_version": sf.__version__,
                "results_dir": label,
                "sensitivity_dir": None if sensitivity_dir is None else _relative_to(Path(sensitivity_dir), out),
                "paths_relative_to": "the report directory",
                "drivers": list(results),
                "figures": list(figs.made),
                "failed_figures": {s: r for s, r, _ in figs.failed},
                "failed_drivers": failed,
                "notes": notes,
                "sections": [sid for sid, _, _ in sections],
            }
            (tmp / REPORT_MARKER).write_text(json.dumps(marker, indent=1, allow_nan=True) + "\n", encoding="utf-8")
        except OSError as exc:
            raise sf.SteerfeelError(
                f"--out {out}: cannot write the report ({exc.strerror or type(exc).__name__})"
            ) from None
        _check_target(out, root)  # it may have changed meanwhile
    return out / REPORT_PAGE
