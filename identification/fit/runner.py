"""Fitting a cohort: every driver, the averaged driver, checkpoints and resume.

:func:`fit_cohort` validates all the data first (missing trials, records
shorter than the windows, NaN, records that disagree with the experiment),
then fits each driver with :func:`identification.fit.procedure.identify` in the
cohort's experiment and writes

* ``OUT/<driver>/result.json`` and ``params.csv`` (atomically, once the
  driver is finished; never overwritten by a failed run),
* ``OUT/<driver>/checkpoints/`` (every finished stage),
* ``OUT/<driver>/error.txt`` when a driver fails (the others go on),
* ``OUT/averaged/`` for the averaged driver,
* ``OUT/summary.csv``, ``OUT/summary.json`` and ``OUT/fit.json`` (settings,
  seed, the experiment, data, versions, notes),
* ``OUT/figures/`` (:func:`identification.report.results.write_fit_figures`: VAF,
  parameter sets, time histories), written last; a figure that fails is
  listed in ``OUT/figures/error.txt`` and as ``failed["figures"]`` of the
  :class:`CohortFit`, the results being complete.

With ``resume=True`` finished drivers are kept and unfinished ones continue
from their last checkpoint; the final numbers are identical to an
uninterrupted run.  When the drivers' disturbance histories differ, each is
fitted and the averaged driver is skipped with a note (``CohortFit.notes``,
``fit.json``).  Drivers are spread over the engine's workers (one task
per driver, each fitted serially inside its worker), or, for a single
driver, the objective evaluations are.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import steerfeel as sf
from identification.engine.parallel import SerialEngine, make_engine
from identification.fit.checkpoint import software_versions
from identification.fit.config import FitConfig
from identification.fit.data import AVERAGED, average_driver, check_driver_records, load_data
from identification.fit.procedure import IdentificationResult, effective_config, identify
from steerfeel.files import (
    LOCK_NAME,
    atomic_write_json,
    atomic_write_text,
    check_lock,
    loads_json,
    output_lock,
    remove_temporary_files,
    write_csv,
)
from steerfeel.threads import DEFAULT_BLAS_THREADS, blas_limits

__all__ = ["CohortFit", "fit_cohort", "summary_rows"]


@dataclass(frozen=True)
class CohortFit:
    """Outcome of :func:`fit_cohort`.

    Attributes
    ----------
    out_dir : pathlib.Path
    results : dict
        ``driver -> IdentificationResult`` of the finished drivers.
    failed : dict
        ``driver -> one-line reason`` (``"figures"``: some figures could
        not be made, see ``OUT/figures/error.txt``; the results are complete).
    resumed : tuple of str
        Drivers whose finished result was kept from an earlier run.
    experiment : steerfeel.Experiment
        The experiment of the fit.
    notes : tuple of str
        What was left out and why (e.g. the averaged driver when the
        drivers' disturbance histories differ).
    config : FitConfig
        The effective settings (:func:`identification.fit.procedure.effective_config`).
    """

    out_dir: Path
    results: dict
    failed: dict
    resumed: tuple
    experiment: object = None
    notes: tuple = ()
    config: object = None


def _relative(path, out_dir):
    """A data path as fit.json stores it: relative to the results directory, so that a report finds the
    records from any working directory (absolute where no relative path exists)."""
    if not path:
        return ""
    try:
        return os.path.relpath(os.path.abspath(path), os.path.abspath(out_dir))
    except ValueError:  # another drive (Windows)
        return os.path.abspath(path)


def _fit_manifest(data, config, seed, drivers, notes, out_dir):
    return {
        "seed": int(seed),
        "config": config.to_dict(),
        "drivers": list(drivers),
        "experiment": {"name": data.experiment.name, "hash": data.experiment.hash, "toml": data.experiment.to_toml()},
        "files": {
            d: {str(n): _relative(r.metadata.get("file", ""), out_dir) for n, r in sorted(recs.items())}
            for d, recs in data.records.items()
        },
        "files_relative_to": "the results directory (the directory of this fit.json)",
        "logs": {d: {str(n): _relative(f, out_dir) for n, f in sorted(v.items())} for d, v in data.logs.items()},
        "notes": list(notes),
        "versions": software_versions(),
    }


class _DriverTask:
    """Picklable task: fit one driver, write its result; returns (driver, result dict or error)."""

    def __init__(self, out_dir, *, config, seed, experiment, blas_threads, progress=None):
        self.out_dir = str(out_dir)
        self.config = config
        self.seed = seed
        self.experiment = experiment
        self.blas_threads = blas_threads
        self.progress = progress

    def __call__(self, item):
        driver, records, W_fixed = item
        return _fit_one(
            driver,
            records,
            out_dir=Path(self.out_dir),
            config=self.config,
            seed=self.seed,
            engine=None,
            progress=self.progress,
            W_fixed=W_fixed,
            experiment=self.experiment,
            blas_threads=self.blas_threads,
        )


def _fit_one(driver, records, *, out_dir, config, seed, engine, progress, experiment, blas_threads, W_fixed=None):
    ddir = out_dir / driver
    root = out_dir.resolve()
    # a driver id never names a folder outside --out, nor does a symbolic link planted in it
    if ddir.resolve().parent != root or root not in (ddir / "checkpoints").resolve().parents:
        raise sf.DataError(f"{ddir}: would write outside {out_dir} (a symbolic link?); refusing")
    try:
        res = identify(
            records,
            experiment=experiment,
            config=config,
            seed=seed,
            engine=engine,
            progress=progress,
            checkpoint=ddir / "checkpoints",
            driver=driver,
            W_after_step1=W_fixed,
            blas_threads=blas_threads,
        )
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a failed driver is reported; the others go on
        msg = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        ddir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(ddir / "error.txt", msg + "\n\n" + traceback.format_exc())
        return driver, None, msg
    res.save(ddir)
    err = ddir / "error.txt"
    if err.exists():
        err.unlink()
    return driver, res.to_dict(), ""


def summary_rows(results: dict) -> list:
    """One row per driver: every identified parameter, its se and status, VAF per trial and window."""
    rows = []
    for driver in sorted(results, key=lambda d: (d == AVERAGED, d)):
        res = results[driver]
        row = {"driver": driver}
        for name in sf.IDENTIFIED:
            row[name] = getattr(res.params, name)
            row[f"se_{name}"] = res.se.get(name, float("nan"))
            row[f"status_{name}"] = (
                "unseen"
                if name in res.flags.get("unseen", ())
                else "at_bound"
                if name in res.flags.get("at_bound", ())
                else "identified"
            )
        for n, v in sorted(res.vaf.items()):
            for key in ("vaf_identification", "vaf_validation", "bj_vaf_identification", "bj_vaf_validation"):
                if key in v:
                    row[f"trial{n}_{key}"] = v[key]
            if n in res.per_trial:
                row[f"trial{n}_per_trial_vaf_identification"] = res.per_trial[n]["vaf"].get("vaf_identification")
        rows.append(row)
    return rows


def _write_summary(out_dir, results, failed):
    rows = summary_rows(results)
    atomic_write_json(out_dir / "summary.json", {"drivers": rows, "failed": failed}, parents=True)
    if rows:
        cols = list(dict.fromkeys(k for r in rows for k in r))
        write_csv(out_dir / "summary.csv", cols, ([r.get(c) for c in cols] for r in rows))


def fit_cohort(
    data,
    out_dir,
    *,
    config: FitConfig,
    experiment=None,
    seed: int = 0,
    workers: int = 1,
    scheduler=None,
    resume: bool = False,
    only=None,
    sampling=None,
    progress=None,
    blas_threads: int = DEFAULT_BLAS_THREADS,
    security=None,
) -> CohortFit:
    """Fit every driver of a cohort (and the averaged driver).

    Parameters
    ----------
    data : path or sequence of paths
        A cohort directory (``manifest.json``, or ``manifest.csv`` of raw
        logs) or trial files.
    out_dir : path
        Results directory.
    config : FitConfig
    experiment : steerfeel.Experiment, str or os.PathLike, optional
        The experiment (default: the one the cohort or its records carry,
        else ``niu_cole_2024``); see :func:`identification.fit.data.load_data`.
    seed : int
    workers : int
        Local worker processes (1: serial).
    scheduler : str, optional
        Address of a Dask distributed scheduler (instead of a local cluster).
    resume : bool
        Continue an interrupted run in ``out_dir``.
    only : sequence of str, optional
        Drivers to fit.
    sampling : str, optional
        The reader's sampling policy.
    progress : callable, optional
        Called with event dicts (driver, stage, event).
    blas_threads : int, optional
        BLAS threads of this process and of every worker (default 1,
        :mod:`steerfeel.threads`).
    security : distributed.security.Security, optional
        TLS settings of a ``tls://`` scheduler
        (:func:`identification.engine.parallel.tls_security`).

    Returns
    -------
    CohortFit
    """
    with blas_limits(blas_threads):
        return _fit_cohort(
            data,
            out_dir,
            config=config,
            experiment=experiment,
            seed=seed,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            only=only,
            sampling=sampling,
            progress=progress,
            blas_threads=blas_threads,
            security=security,
        )


def _fit_cohort(
    data,
    out_dir,
    *,
    config,
    experiment,
    seed,
    workers,
    scheduler,
    resume,
    only,
    sampling,
    progress,
    blas_threads,
    security,
):
    out_dir = Path(out_dir)
    loaded = load_data(data, experiment=experiment, sampling=sampling, only=only)
    exp, records = loaded.experiment, loaded.records
    config = effective_config(config, exp)
    for d, recs in records.items():
        check_driver_records(d, recs, trials=config.trials)
    drivers = sorted(records)
    averaged, notes = None, []
    if config.averaged and len(drivers) >= 2:
        if AVERAGED in records:
            raise sf.DataError(f"a driver is called '{AVERAGED}', the averaged driver's reserved id")
        try:
            averaged = average_driver({d: {n: records[d][n] for n in config.trials} for d in drivers})
        except sf.DataError as exc:
            notes.append(f"averaged driver skipped: {' '.join(str(exc).split())}; every driver is fitted on its own")
    manifest = _fit_manifest(loaded, config, seed, drivers + ([AVERAGED] if averaged else []), notes, out_dir)
    what = f"--out {out_dir}"
    _check_out_dir(out_dir, resume, manifest, exp, what)  # every refusal that needs no engine, before it starts
    # a scheduler that cannot be reached fails here, before --out exists
    with make_engine(workers=workers, scheduler=scheduler, blas_threads=blas_threads, security=security) as engine:
        out_dir.mkdir(parents=True, exist_ok=True)
        with output_lock(out_dir / LOCK_NAME, what=what):
            _check_out_dir(out_dir, resume, manifest, exp, what)
            if resume:
                remove_temporary_files(out_dir, what=what)
            atomic_write_json(out_dir / "fit.json", manifest, parents=True)
            results, failed, resumed = _fit_drivers(
                out_dir,
                records,
                averaged,
                drivers,
                config=config,
                seed=seed,
                exp=exp,
                engine=engine,
                resume=resume,
                progress=progress,
                blas_threads=blas_threads,
            )
            _write_summary(out_dir, results, failed)
            _write_figures(
                out_dir, results, {**records, **({AVERAGED: averaged} if averaged is not None else {})}, failed
            )
    return CohortFit(
        out_dir=out_dir,
        results=results,
        failed=failed,
        resumed=tuple(resumed),
        experiment=exp,
        notes=tuple(notes),
        config=config,
    )


def _check_out_dir(out_dir, resume, manifest, exp, what):
    """Refuse a results directory that is in use, not empty without --resume, or another run's."""
    check_lock(out_dir / LOCK_NAME, what=what)
    fit_json = out_dir / "fit.json"
    entries = [p for p in out_dir.iterdir() if p.name != LOCK_NAME] if out_dir.is_dir() else []
    if out_dir.exists() and not out_dir.is_dir():
        raise sf.SteerfeelError(f"{out_dir}: exists and is not a directory")
    if not entries:
        return
    if not resume:
        raise sf.SteerfeelError(
            f"{out_dir}: results directory exists and is not empty (use --resume to "
            f"continue that run, or choose another --out)"
        )
    if not fit_json.exists():
        raise sf.SteerfeelError(f"{out_dir}: not a steerfeel fit directory (no fit.json); cannot resume")
    try:
        old = loads_json(fit_json.read_text(encoding="utf-8"), source=str(fit_json))
    except (OSError, ValueError) as exc:
        raise sf.SteerfeelError(f"{fit_json}: unreadable ({' '.join(str(exc).split())[:100]}); cannot resume") from None
    for key in ("seed", "config", "drivers"):
        if old.get(key) != json.loads(json.dumps(manifest[key])):
            raise sf.SteerfeelError(f"{out_dir}: --resume with a different {key} than the interrupted run")
    if (old.get("experiment") or {}).get("hash") != exp.hash:
        raise sf.SteerfeelError(
            f"{out_dir}: --resume with a different experiment than the interrupted run ({exp.name!r} {exp.short_hash})"
        )


def _fit_drivers(out_dir, records, averaged, drivers, *, config, seed, exp, engine, resume, progress, blas_threads):
    """Fit the drivers (and the averaged driver) not finished yet: ``(results, failed, resumed)``."""
    results, failed, resumed = {}, {}, []
    todo = []
    for d in drivers:
        if resume and (out_dir / d / "result.json").exists():
            results[d] = IdentificationResult.load(out_dir / d)
            resumed.append(d)
        else:
            todo.append(d)
    averaged_done = averaged is None
    if averaged is not None and resume and (out_dir / AVERAGED / "result.json").exists():
        results[AVERAGED] = IdentificationResult.load(out_dir / AVERAGED)
        resumed.append(AVERAGED)
        averaged_done = True
    # with W scaled to its own residual the averaged driver needs no individual result: it is one more
    # task beside them (otherwise it runs last, on the W of their results)
    parallel_averaged = not averaged_done and config.averaged_W == "scaled"
    n_tasks = len(todo) + parallel_averaged
    if progress:
        progress(
            {
                "driver": "",
                "stage": "cohort",
                "event": "start",
                "todo": list(todo) + ([AVERAGED] if not averaged_done else []),
                "resumed": list(resumed),
            }
        )

    def fit_here(d, recs, *, engine, W_fixed=None):
        # one driver in this process, its outcome collected
        d_, res, msg = _fit_one(
            d,
            recs,
            out_dir=out_dir,
            config=config,
            seed=seed,
            engine=engine,
            progress=progress,
            experiment=exp,
            blas_threads=blas_threads,
            W_fixed=W_fixed,
        )
        _collect(d_, res, msg, results, failed, progress)

    if n_tasks > 1 and engine.n_workers > 1:
        items = [(d, records[d], None) for d in todo]
        if parallel_averaged:
            items.append((AVERAGED, averaged, None))
            averaged_done = True
        # the drivers' stage reports come back from the workers through the engine's events
        with engine.events(progress) if progress else contextlib.nullcontext() as send:
            task = _DriverTask(
                out_dir, config=config, seed=seed, experiment=exp, blas_threads=blas_threads, progress=send
            )
            for _, (d, res, msg) in engine.map_unordered(task, items):
                _collect(d, res, msg, results, failed, progress)
    else:
        for d in todo:
            fit_here(d, records[d], engine=engine if engine.n_workers > 1 else SerialEngine(blas_threads=blas_threads))
    if not averaged_done:
        W_fixed = None
        if config.averaged_W == "mean":
            Ws = [_step1_W(results[d]) for d in drivers if d in results]
            Ws = [w for w in Ws if math.isfinite(w)]
            if not Ws:
                failed[AVERAGED] = "no individual driver's scaled W to average"
            W_fixed = float(np.mean(Ws)) if Ws else None
        if AVERAGED not in failed:
            fit_here(AVERAGED, averaged, engine=engine, W_fixed=W_fixed)
    return results, failed, resumed


def _write_figures(out_dir, results, records, failed):
    """Figures of the fit (:func:`identification.report.results.write_fit_figures`); a failure is reported.

    The results are on disk before this runs.  A figure that cannot be made
    is listed in ``OUT/figures/error.txt`` and reported as ``failed["figures"]``.
    """
    err = out_dir / "figures" / "error.txt"
    msg = ""
    try:
        from identification.report.results import write_fit_figures

        write_fit_figures(out_dir, results, records)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # figures must not lose the results
        msg = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        try:
            err.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(err, msg + "\n\n" + traceback.format_exc())
        except OSError:
            pass
    if not msg and err.exists():
        lines = err.read_text().splitlines()
        msg = lines[0] if lines else "see error.txt"
    if msg:
        failed["figures"] = f"figures incomplete (results are complete): {msg} (details in {err})"


def _step1_W(result):
    for st in result.steps:
        if st.get("stage") == "step1" and "W_scaling" in st:
            return float(st["W_scaling"]["W"])
    return float("nan")


def _collect(driver, res, msg, results, failed, progress):
    if res is None:
        failed[driver] = msg
        if progress:
            progress({"driver": driver, "stage": "driver", "event": "failed", "message": msg})
    else:
        results[driver] = IdentificationResult.from_dict(res)
        if progress:
            progress({"driver": driver, "stage": "driver", "event": "done"})
