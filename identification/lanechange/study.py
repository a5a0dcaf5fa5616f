"""Synthetic re-runs of the lane-change papers' comparisons (000 and 001), resumable and parallel.

A study is a virtual cohort (:func:`steerfeel.lanechange.virtual.draw_virtual_drivers`),
every scenario, and for each driver and scenario a 2-fold cross-validation
(:func:`identification.lanechange.fit.cross_validate`) of every model and method
of the design:

``000`` ("A Simple State-Space Model of Human Driver Applicable to Windy Conditions")
    Models ``donges``, ``mcruer``, ``mcruer1``, indirect identification,
    closed-loop validation: ME per model and scenario (its Figure 9), the
    identified parameters (Figures 10, 11), validation time histories
    (Figures 12-14).  12 drivers.
``001`` ("Comparison of Direct and Indirect Identification of a Human Driver Model")
    Model ``mcruer``, direct and indirect identification: mean ME per scenario
    for direct/closed-loop, indirect/closed-loop and direct/open-loop
    validation (its Table I), and the count of direct models unstable in
    closed loop.  23 drivers.

Each (driver, scenario, model, method) is one task: it regenerates its
record from the study's seed (so a task ships no data), runs the
cross-validation and returns a JSON-able dict, which the runner writes to
``OUT/tasks/`` atomically as soon as it arrives.  ``resume=True`` skips the
tasks already there, so an interrupted study loses at most the tasks
running; the summary is built from the task files only.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from identification.engine.parallel import SerialEngine
from identification.lanechange.fit import LaneChangeConfig, cross_validate, prepare, simulate_segment
from steerfeel.errors import ParameterError
from steerfeel.files import (
    LOCK_NAME,
    atomic_write_json,
    atomic_write_text,
    check_lock,
    output_lock,
    remove_temporary_files,
)
from steerfeel.lanechange.virtual import FAMILIES, draw_virtual_drivers, simulate_lanechange

__all__ = [
    "DESIGNS",
    "StudySpec",
    "run_study",
    "summarize",
    "summary_markdown",
    "summary_latex",
    "task_name",
    "record_for",
    "write_report",
]

DESIGNS = {
    "000": {"models": ("donges", "mcruer", "mcruer1"), "methods": ("indirect",), "n_drivers": 12},
    "001": {"models": ("mcruer",), "methods": ("direct", "indirect"), "n_drivers": 23},
}
"""dict: models, methods and cohort size of each paper's comparison."""


@dataclass(frozen=True)
class StudySpec:
    """Everything that defines a study (saved as ``OUT/spec.json``).

    Attributes
    ----------
    paper : {"000", "001"}
    family : {"single", "multiloop"}
        Virtual-driver family.
    n_drivers : int
    scenarios : tuple of int
    seed : int
        The one seed: cohort, lane sequences, wind and remnant.
    duration : float
        Record length [s].
    Ts : float
        Sample period [s].
    delays : tuple of int
        Driver delays scanned [samples].
    delay_step : int
        Coarse step of the delay scan [samples].
    """

    paper: str
    family: str
    n_drivers: int
    scenarios: tuple = (1, 2, 3, 4)
    seed: int = 0
    duration: float = 200.0
    Ts: float = 0.007
    delays: tuple = (0, 100)
    delay_step: int = 5

    def __post_init__(self):
        if self.paper not in DESIGNS:
            raise ParameterError(f"--paper: unknown comparison {self.paper!r} (known: {', '.join(DESIGNS)})")
        if self.family not in FAMILIES:
            raise ParameterError(
                f"--family: unknown virtual-driver family {self.family!r} (known: {', '.join(FAMILIES)})"
            )
        if not (isinstance(self.n_drivers, int) and self.n_drivers >= 1):
            raise ParameterError(f"--drivers: expected an integer >= 1, got {self.n_drivers!r}")
        bad = [s for s in self.scenarios if s not in (1, 2, 3, 4)]
        if bad or not self.scenarios:
            raise ParameterError(f"--scenarios: expected a subset of 1,2,3,4, got {self.scenarios!r}")

    @property
    def models(self):
        return DESIGNS[self.paper]["models"]

    @property
    def methods(self):
        return DESIGNS[self.paper]["methods"]

    @property
    def config(self):
        return LaneChangeConfig(delays=tuple(self.delays), delay_step=self.delay_step)

    def tasks(self):
        return [
            (d, s, m, meth)
            for d in range(self.n_drivers)
            for s in self.scenarios
            for m in self.models
            for meth in self.methods
        ]

    def to_dict(self):
        d = asdict(self)
        d["scenarios"], d["delays"] = list(self.scenarios), list(self.delays)
        return d

    @classmethod
    def from_dict(cls, d):
        d = dict(d)
        d["scenarios"], d["delays"] = tuple(d["scenarios"]), tuple(d["delays"])
        return cls(**d)


def task_name(task):
    d, s, m, meth = task
    return f"driver_{d + 1:02d}_scenario_{s}_{m}_{meth}"


def _cohort(spec):
    return draw_virtual_drivers(spec.n_drivers, spec.family, seed=spec.seed, Ts=spec.Ts)


def record_for(spec: StudySpec, driver_index: int, scenario: int):
    """The synthetic log of one driver and scenario (deterministic in the study's seed)."""
    driver = _cohort(spec).drivers[driver_index]
    return driver, simulate_lanechange(driver, scenario, duration=spec.duration, Ts=spec.Ts, seed=spec.seed)


class _Task:
    """Picklable task function: one cross-validation."""

    def __init__(self, spec_dict):
        self.spec_dict = spec_dict

    def __call__(self, task):
        spec = StudySpec.from_dict(self.spec_dict)
        d, s, m, meth = task
        t0 = time.perf_counter()
        driver, rec = record_for(spec, d, s)
        data = prepare(rec)
        cv = cross_validate(data, model=m, method=meth, config=spec.config)
        out = cv.to_dict()
        out.update(
            driver=driver.driver_id,
            driver_index=d,
            scenario=s,
            family=spec.family,
            truth=dict(driver.params),
            seconds=time.perf_counter() - t0,
        )
        return out


def _write_json(path, obj):
    """Atomic, and refusing NaN (task results map non-finite values to None)."""
    atomic_write_json(path, obj, allow_nan=False, parents=True)


def run_study(spec: StudySpec, out, *, engine=None, resume=False, progress=None) -> dict:
    """Run (or resume) a study; returns :func:`summarize` of its task files.

    Parameters
    ----------
    spec : StudySpec
    out : path
        Study directory: ``spec.json``, ``tasks/*.json``, ``summary.json``.
    engine : Engine, optional
        Parallel map (default serial); tasks are distributed whole.
    resume : bool
        Continue a study in ``out`` (its spec must be identical); without it
        a non-empty ``out`` is refused.
    progress : callable, optional
        Called with ``(done, total, task_name, seconds)`` after each task.
    """
    out = Path(out)
    what = f"--out {out}"
    tasks_dir = out / "tasks"
    spec_path = out / "spec.json"
    check_lock(out / LOCK_NAME, what=what)
    if out.exists() and any(p.name != LOCK_NAME for p in out.iterdir()):
        if not resume:
            raise ParameterError(f"--out {out}: directory exists and is not empty (use --resume to continue it)")
        if not spec_path.exists():
            raise ParameterError(f"--resume: {out} holds no spec.json (not a lane-change study directory)")
        old = json.loads(spec_path.read_text())
        if old != spec.to_dict():
            raise ParameterError(f"--resume: {out} was started with different settings ({spec_path})")
    _cohort(spec)  # validates the family and draws once here (fails before any long work)
    tasks_dir.mkdir(parents=True, exist_ok=True)
    with output_lock(out / LOCK_NAME, what=what):
        if resume:
            remove_temporary_files(out, what=what)
        if not spec_path.exists():
            _write_json(spec_path, spec.to_dict())
        todo = [t for t in spec.tasks() if not (tasks_dir / f"{task_name(t)}.json").exists()]
        engine = SerialEngine() if engine is None else engine
        total = len(spec.tasks())
        done = total - len(todo)
        fn = _Task(spec.to_dict())
        for i, result in engine.map_unordered(fn, todo):
            _write_json(tasks_dir / f"{task_name(todo[i])}.json", result)
            done += 1
            if progress is not None:
                progress(done, total, task_name(todo[i]), result["seconds"])
        summary = summarize(out)
        _write_json(out / "summary.json", summary)
    return summary


def _load_tasks(out):
    spec = StudySpec.from_dict(json.loads((Path(out) / "spec.json").read_text()))
    results = []
    for t in spec.tasks():
        p = Path(out) / "tasks" / f"{task_name(t)}.json"
        if p.exists():
            results.append(json.loads(p.read_text()))
    return spec, results


def _mean(values):
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def summarize(out) -> dict:
    """Mean ME per scenario, model, method and validation loop, and unstable counts.

    Means are over the drivers whose two fold models are stable in closed
    loop; ``n_unstable`` counts the drivers with at least one fold model
    unstable in closed loop (their closed-loop ME is "unstable", not a
    number; paper 001's Table I averaged the unstable values themselves,
    down to -1.8e20 %).
    """
    spec, results = _load_tasks(out)
    rows = []
    for s in spec.scenarios:
        for m in spec.models:
            for meth in spec.methods:
                sel = [r for r in results if r["scenario"] == s and r["model"] == m and r["method"] == meth]
                if not sel:
                    continue
                rows.append(
                    {
                        "scenario": s,
                        "model": m,
                        "method": meth,
                        "n": len(sel),
                        "n_unstable": sum(r["n_unstable"] > 0 for r in sel),
                        "closed_error": _mean(r["me"]["closed"]["error"] for r in sel),
                        "closed_theta_sw": _mean(r["me"]["closed"]["theta_sw"] for r in sel),
                        "closed_mean": _mean(r["me"]["closed"]["mean"] for r in sel),
                        "open_theta_sw": _mean(r["me"]["open"]["theta_sw"] for r in sel),
                        "no_continuous": sum(not f["continuous"]["exists"] for r in sel for f in r["fits"]),
                    }
                )
    return {
        "spec": spec.to_dict(),
        "n_tasks": len(spec.tasks()),
        "n_done": len(results),
        "rows": rows,
        "seconds": float(sum(r["seconds"] for r in results)),
    }


def _pct(v):
    return "unstable" if v is None else f"{100.0 * v:.1f}"


def summary_markdown(summary) -> str:
    """The summary as a Markdown table (ME in %)."""
    spec = summary["spec"]
    lines = [
        f"Paper {spec['paper']} comparison, {spec['family']} virtual drivers, {spec['n_drivers']} drivers, "
        f"seed {spec['seed']} ({summary['n_done']} of {summary['n_tasks']} tasks)",
        "",
        "| scenario | model | method | ME closed loop, mean [%] | error [%] | theta_sw [%] | "
        "ME open loop, theta_sw [%] | drivers unstable in closed loop | fits without continuous equivalent |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary["rows"]:
        ol = _pct(r["open_theta_sw"]) if r["method"] == "direct" else "-"
        lines.append(
            f"| {r['scenario']} | {r['model']} | {r['method']} | {_pct(r['closed_mean'])} | "
            f"{_pct(r['closed_error'])} | {_pct(r['closed_theta_sw'])} | {ol} | {r['n_unstable']} of {r['n']} | "
            f"{r['no_continuous']} of {2 * r['n']} |"
        )
    return "\n".join(lines) + "\n"


def summary_latex(summary) -> str:
    """The summary as a booktabs LaTeX table (ME in %)."""
    spec = summary["spec"]
    out = [
        r"\begin{table}",
        r"\centering",
        rf"\caption{{Mean ME per scenario (paper {spec['paper']} comparison, {spec['family']} virtual drivers, "
        rf"{spec['n_drivers']} drivers, seed {spec['seed']}).}}",
        r"\begin{tabular}{rllrrrrr}",
        r"\toprule",
        r"Scenario & Model & Method & ME CL mean (\%) & ME CL error (\%) & ME CL $\theta_{sw}$ (\%) & "
        r"ME OL $\theta_{sw}$ (\%) & Unstable \\",
        r"\midrule",
    ]
    for r in summary["rows"]:
        ol = _pct(r["open_theta_sw"]) if r["method"] == "direct" else "--"
        out.append(
            f"{r['scenario']} & {r['model']} & {r['method']} & {_pct(r['closed_mean'])} & "
            f"{_pct(r['closed_error'])} & {_pct(r['closed_theta_sw'])} & {ol} & {r['n_unstable']}/{r['n']} \\\\"
        )
    out += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(out) + "\n"


def _validation_traces(spec, result, fold):
    """Measured and predicted signals of one task on the validation fold of fold ``fold``'s model."""
    _, rec = record_for(spec, result["driver_index"], result["scenario"])
    data = prepare(rec)
    fit = result["fits"][fold]
    seg = tuple(data.folds[1 - fold])
    m = result["model"]
    with np.errstate(all="ignore"):
        cl = simulate_segment(m, fit["params"], fit["delay_steps"], data, seg, "closed")
        ol = simulate_segment(m, fit["params"], fit["delay_steps"], data, seg, "open")
    a, b = seg
    t = rec.time[a:b]
    return t, {"error": data.error[a:b], "theta_sw": data.theta_sw[a:b]}, cl, ol


def write_report(out, *, time_history_drivers=1) -> list:
    """Summary tables (Markdown, LaTeX) and figures of a study directory; returns the files written.

    Figures (``OUT/figures/``): ``me_closed_<output>.png`` (000 Fig. 9, 001 Fig. 5: ME per driver and
    scenario, one bar per model/method; for 001 also the open-loop-validated direct models),
    ``params_<model>.png`` (000 Figs. 10-11), ``validation_<driver>_scenario<S>.png`` (000 Figs.
    12-14, 001 Figs. 6-7) for the first ``time_history_drivers`` drivers.
    """
    from steerfeel.plots.lanechange import plot_lanechange_params, plot_lanechange_validation, plot_me_bars
    from steerfeel.plots.time_history import save_figure

    out = Path(out)
    spec, results = _load_tasks(out)
    summary = summarize(out)
    written = []
    for name, text in (("summary.md", summary_markdown(summary)), ("summary.tex", summary_latex(summary))):
        p = out / name
        atomic_write_text(p, text)
        written.append(p)
    _write_json(out / "summary.json", summary)
    figdir = out / "figures"
    figdir.mkdir(exist_ok=True)
    if not results:
        return written
    series = [(m, meth, "closed") for m in spec.models for meth in spec.methods]
    if "direct" in spec.methods:
        series += [(m, "direct", "open") for m in spec.models]
    for output in ("mean", "theta_sw"):
        ser = series if output == "theta_sw" else [s for s in series if s[2] == "closed"]
        fig = plot_me_bars(
            results,
            series=ser,
            output=output,
            title=f"Paper {spec.paper} comparison ({spec.family} virtual drivers): ME of {output} on validation data",
        )
        p = figdir / f"me_{output}.png"
        save_figure(fig, p)
        written.append(p)
    for m in spec.models:
        meth = "indirect" if "indirect" in spec.methods else spec.methods[0]
        fig = plot_lanechange_params(results, model=m, method=meth)
        p = figdir / f"params_{m}.png"
        save_figure(fig, p)
        written.append(p)
    for d in range(min(time_history_drivers, spec.n_drivers)):
        for s in spec.scenarios:
            preds, base = {}, None
            for r in results:
                if r["driver_index"] != d or r["scenario"] != s:
                    continue
                t, meas, cl, ol = _validation_traces(spec, r, 0)
                base = (t, meas)
                preds[f"{r['model']} {r['method']}, closed loop"] = {"error": cl["error"], "theta_sw": cl["theta_sw"]}
                if r["method"] == "direct":
                    preds[f"{r['model']} direct, open loop"] = {"theta_sw": ol["theta_sw"]}
            if base is None:
                continue
            t, meas = base
            k = slice(0, min(t.size, int(round(40.0 / spec.Ts))))  # 40 s of the validation fold
            fig = plot_lanechange_validation(
                t[k],
                {n: v[k] for n, v in meas.items()},
                {lab: {n: v[k] for n, v in p.items()} for lab, p in preds.items()},
                title=f"driver {d + 1:02d}, scenario {s}: validation fold (model of fold 1)",
            )
            p = figdir / f"validation_driver_{d + 1:02d}_scenario{s}.png"
            save_figure(fig, p)
            written.append(p)
    return written
