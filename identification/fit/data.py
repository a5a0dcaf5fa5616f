"""Loading trial records for a fit, and the averaged driver.

A fit reads cohort directories (written by ``steerfeel cohort``, or by hand:
a ``manifest.json`` listing ``{file, driver, trial}`` entries, or a
``manifest.csv`` with the header ``file,driver,trial`` for a folder of raw
simulator logs; :func:`steerfeel.read_manifest`) or trial files whose headers
carry their driver id and trial number.  Every record is checked against the
experiment (:func:`steerfeel.resolve_experiment`: the explicit one, else the
one the cohort's manifest or the records carry, else ``niu_cole_2024``) and
given its header.  The logs of a ``manifest.csv`` are read through the
experiment's ``[logs]`` table when it has one
(:meth:`steerfeel.Experiment.read_log`), as steerfeel records otherwise.
All problems are reported before any computation, as one-line
:class:`steerfeel.DataError` messages naming the file.

The *averaged driver* of Niu & Cole [1]_ (section 4) is the sample-by-sample
mean of the handwheel angle over drivers who saw identical disturbance
histories; drivers whose histories differ are refused.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import steerfeel as sf
from steerfeel.manifest import check_driver_id

__all__ = ["FitData", "load_data", "load_records", "average_driver", "check_driver_records", "AVERAGED"]

AVERAGED = "averaged"
"""Driver id of the averaged driver."""


@dataclass(frozen=True)
class FitData:
    """What :func:`load_data` read.

    Attributes
    ----------
    experiment : steerfeel.Experiment
        The experiment every record was checked against.
    records : dict
        ``driver -> {trial number -> TrialData}``, each with the
        experiment's header.
    logs : dict
        ``driver -> {trial: file}`` of the records read as raw logs (the
        others are steerfeel records).
    """

    experiment: object
    records: dict
    logs: dict = field(default_factory=dict)


def load_data(paths, *, experiment=None, sampling=None, only=None, trials=None) -> FitData:
    """Read every record of a fit, validating all of them first.

    Parameters
    ----------
    paths : str, os.PathLike or sequence of them
        Cohort directories (``manifest.json`` or ``manifest.csv``), or trial
        files (``.csv`` or ``.mat``) whose headers give ``driver`` and
        ``trial``.
    experiment : steerfeel.Experiment, str or os.PathLike, optional
        The experiment (``--experiment``); default: the one the manifest or
        the records carry, else ``niu_cole_2024``.
    sampling : {None, "auto", "mean", "resample"}
        The toolkit's sampling policy (``--sampling``).
    only : sequence of str, optional
        Driver ids to keep (``--only``); an unknown id is an error.
    trials : sequence of int, optional
        Trials every driver must have.

    Returns
    -------
    FitData
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    explicit = None if experiment is None else sf.experiment(experiment)
    items, carried = [], []
    for p in paths:
        if p.is_dir():
            m = sf.read_manifest(p)
            items += [(e.path, e.driver, e.trial, m.kind) for e in m.entries]
            if m.experiment is not None:
                carried.append((m.path, m.experiment))
        else:
            items.append((p, None, None, None))
    if not items:
        raise sf.DataError("no trial data given")
    exp = explicit
    if exp is None and carried:
        heads = {str(h.get("hash")) for _, h in carried}
        if len(heads) > 1:
            raise sf.DataError(
                f"{carried[1][0]}: the cohorts carry different experiments; fit them separately or "
                f"give one --experiment"
            )
        exp = sf.experiment_from_header(carried[0][1], source=str(carried[0][0]))
    reader = exp or sf.EXPERIMENTS[sf.DEFAULT_EXPERIMENT]
    out: dict = {}
    logs: dict = {}
    for path, driver, number, kind in items:
        raw = kind == "csv" and reader.logs is not None
        try:
            rec = sf.read_record(
                path,
                driver=driver,
                trial=number,
                experiment=reader if raw else None,
                raw=raw,
                sampling=sampling,
                require_ids=kind is None,
            )
        except sf.DataError as exc:
            if kind == "csv" and not raw and "missing required column" in str(exc):
                raise sf.DataError(
                    f"{exc}; raw simulator logs are read through an experiment's [logs] table: "
                    f"give --experiment FILE.toml"
                ) from None
            raise
        if raw:
            logs.setdefault(driver, {})[number] = str(path)
        driver, number = str(rec.metadata["driver"]), int(rec.metadata["trial"])
        check_driver_id(driver, str(path))
        if number in out.setdefault(driver, {}):
            raise sf.DataError(f"{path}: driver {driver} trial {number} is given twice")
        out[driver][number] = rec
    if only:
        unknown = sorted(set(only) - set(out))
        if unknown:
            raise sf.DataError(f"--only: no driver {unknown[0]!r} in the data (drivers: {', '.join(sorted(out))})")
        out = {d: out[d] for d in only}
    exp = sf.resolve_experiment([r for recs in out.values() for r in recs.values()], experiment=exp)
    for driver, recs in out.items():
        for n, rec in list(recs.items()):
            rec = exp.prepare(rec)
            if "identification" not in (rec.metadata.get("windows") or {}):
                raise sf.DataError(f"{rec.metadata.get('file', driver)}: no identification window in the header")
            recs[n] = rec
        check_driver_records(driver, recs, trials=trials)
    return FitData(experiment=exp, records=out, logs=logs)


def load_records(paths, *, experiment=None, sampling=None, only=None, trials=None) -> dict:
    """The records of :func:`load_data`: ``driver -> {trial number -> TrialData}``."""
    return load_data(paths, experiment=experiment, sampling=sampling, only=only, trials=trials).records


def check_driver_records(driver, records, *, trials=None):
    """Refuse a driver whose records cannot be fitted together (one-line DataError)."""
    if trials is not None:
        missing = sorted(set(trials) - set(records))
        if missing:
            raise sf.DataError(f"driver {driver}: trial {missing[0]} missing (needed: {', '.join(map(str, trials))})")
    dts = {round(float(r.dt), 12) for r in records.values()}
    if len(dts) > 1:
        raise sf.DataError(f"driver {driver}: records have different sample periods {sorted(dts)}")


def _name(rec):
    return rec.metadata.get("file") or f"driver {rec.metadata.get('driver')} trial {rec.metadata.get('trial')}"


def average_driver(records_by_driver: dict, *, rtol=1e-9) -> dict:
    """The averaged driver: mean handwheel angle over drivers with identical disturbances.

    Parameters
    ----------
    records_by_driver : dict
        ``driver -> {trial -> TrialData}`` (at least two drivers).
    rtol : float
        Tolerance for "identical" disturbance histories (relative to their RMS).

    Returns
    -------
    dict
        ``trial -> TrialData`` of driver ``"averaged"``: ``time``, ``r``,
        ``T_d`` (``F_y``, ``M_z`` where recorded) of the first driver and
        ``theta_sw`` the mean over drivers.
    """
    drivers = sorted(records_by_driver)
    if len(drivers) < 2:
        raise sf.DataError("the averaged driver needs at least two drivers")
    trial_sets = [set(records_by_driver[d]) for d in drivers]
    common = sorted(set.intersection(*trial_sets))
    if not common:
        raise sf.DataError("the drivers share no trial: nothing to average")
    out = {}
    for n in common:
        first = records_by_driver[drivers[0]][n]
        inputs = ("r", "T_d") + tuple(sig for sig in ("F_y", "M_z") if sig in first)
        thetas = []
        for d in drivers:
            rec = records_by_driver[d][n]
            if rec.n_samples != first.n_samples or not np.allclose(rec.time, first.time, rtol=0, atol=1e-9):
                raise sf.DataError(f"{_name(rec)}: time base differs from {_name(first)}: cannot average drivers")
            for sig in inputs:
                if sig not in rec:
                    raise sf.DataError(
                        f"{_name(rec)}: no column {sig!r}, which {_name(first)} has: cannot average drivers"
                    )
                a, b = np.asarray(rec[sig]), np.asarray(first[sig])
                scale = max(float(np.sqrt(np.mean(b**2))), 1e-12)
                if np.max(np.abs(a - b)) > rtol * scale:
                    raise sf.DataError(
                        f"{_name(rec)}: disturbance '{sig}' differs from {_name(first)}: the averaged "
                        f"driver needs identical disturbance histories for every driver"
                    )
            thetas.append(np.asarray(rec.theta_sw, float))
        meta = {k: v for k, v in first.metadata.items() if k not in ("file", "sampling", "seed", "noise")}
        meta.update(driver=AVERAGED, trial=n, source=f"mean of theta_sw over drivers {', '.join(drivers)}")
        out[n] = sf.TrialData.from_arrays(
            first.time, metadata=meta, **{sig: first[sig] for sig in inputs}, theta_sw=np.mean(thetas, axis=0)
        )
    return out
