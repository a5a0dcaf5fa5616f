"""Loading trial records for a fit, and the averaged driver.

A fit reads either a cohort directory (written by ``steerfeel cohort``, or by
hand: a ``manifest.json`` listing ``{file, driver, trial}`` entries) or a list
of trial files whose headers carry their driver id and trial number.  All
problems are reported before any computation, as one-line
:class:`steerfeel.DataError` messages naming the file.

The *averaged driver* of Niu & Cole [1]_ (section 4) is the sample-by-sample
mean of the handwheel angle over drivers who saw identical disturbance
histories; drivers whose histories differ are refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import steerfeel as sf

__all__ = ["load_records", "average_driver", "check_driver_records", "AVERAGED"]

AVERAGED = "averaged"
"""Driver id of the averaged driver."""


def _manifest_entries(directory: Path):
    path = directory / "manifest.json"
    if not path.exists():
        raise sf.DataError(f"{directory}: no manifest.json (a cohort directory needs one; or pass the trial files)")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise sf.DataError(f"{path}: not readable JSON ({str(exc).splitlines()[0]})") from None
    entries = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(entries, list):
        raise sf.DataError(f"{path}: no 'files' list of {{file, driver, trial}} entries")
    out = []
    for i, ent in enumerate(entries):
        if not (isinstance(ent, dict) and {"file", "driver", "trial"} <= set(ent)):
            raise sf.DataError(f"{path}: entry {i + 1} needs 'file', 'driver' and 'trial'")
        out.append((directory / ent["file"], str(ent["driver"]), int(ent["trial"])))
    return out


def load_records(paths, *, sampling=None, only=None, trials=None) -> dict:
    """Read every record of a fit, validating all of them first.

    Parameters
    ----------
    paths : str, os.PathLike or sequence of them
        A cohort directory with ``manifest.json``, or trial files (``.csv``
        or ``.mat``) whose headers give ``driver`` and ``trial``.
    sampling : {None, "auto", "mean", "resample"}
        The toolkit's sampling policy (``--sampling``).
    only : sequence of str, optional
        Driver ids to keep (``--only``); an unknown id is an error.
    trials : sequence of int, optional
        Trials every driver must have.

    Returns
    -------
    dict
        ``driver -> {trial number -> TrialData}``.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    items = []
    for p in paths:
        if p.is_dir():
            items += [(f, d, t, True) for f, d, t in _manifest_entries(p)]
        else:
            items.append((p, None, None, False))
    if not items:
        raise sf.DataError("no trial data given")
    out: dict = {}
    for path, driver, number, from_manifest in items:
        rec = sf.read_trial_data(path, sampling=sampling, require_ids=not from_manifest)
        if from_manifest:
            for key, value in (("driver", driver), ("trial", number)):
                stated = rec.metadata.get(key)
                if stated is not None and str(stated) != str(value):
                    raise sf.DataError(f"{path}: header says {key} {stated!r}, the manifest {value!r}")
            rec.metadata["driver"], rec.metadata["trial"] = driver, number
        driver, number = str(rec.metadata["driver"]), int(rec.metadata["trial"])
        if number in out.setdefault(driver, {}):
            raise sf.DataError(f"{path}: driver {driver} trial {number} is given twice")
        sf.trial(number)  # a known trial number, or a one-line error
        if "identification" not in (rec.metadata.get("windows") or {}):
            raise sf.DataError(f"{path}: no identification window in the header")
        out[driver][number] = rec
    if only:
        unknown = sorted(set(only) - set(out))
        if unknown:
            raise sf.DataError(f"--only: no driver {unknown[0]!r} in the data (drivers: {', '.join(sorted(out))})")
        out = {d: out[d] for d in only}
    for driver, recs in out.items():
        check_driver_records(driver, recs, trials=trials)
    return out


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
        ``T_d`` of the first driver and ``theta_sw`` the mean over drivers.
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
        thetas = []
        for d in drivers:
            rec = records_by_driver[d][n]
            if rec.n_samples != first.n_samples or not np.allclose(rec.time, first.time, rtol=0, atol=1e-9):
                raise sf.DataError(f"{_name(rec)}: time base differs from {_name(first)}: cannot average drivers")
            for sig in ("r", "T_d"):
                a, b = np.asarray(rec[sig]), np.asarray(first[sig])
                scale = max(float(np.sqrt(np.mean(b**2))), 1e-12)
                if np.max(np.abs(a - b)) > rtol * scale:
                    raise sf.DataError(f"{_name(rec)}: disturbance '{sig}' differs from {_name(first)}: the averaged "
                                       f"driver needs identical disturbance histories for every driver")
            thetas.append(np.asarray(rec.theta_sw, float))
        meta = {k: v for k, v in first.metadata.items() if k not in ("file", "sampling", "seed", "noise")}
        meta.update(driver=AVERAGED, trial=n, source=f"mean of theta_sw over drivers {', '.join(drivers)}")
        out[n] = sf.TrialData.from_arrays(first.time, metadata=meta, r=first.r, T_d=first.T_d,
                                          theta_sw=np.mean(thetas, axis=0))
    return out
