"""Synthetic driver cohorts: a population of drivers simulated in the trials.

:func:`draw_population` draws per-driver values of the eleven identified
parameters from a population around a base parameter set (the defaults);
every drawn driver is checked for a stable closed loop in every trial and
unstable draws are redrawn (and counted).  :func:`make_cohort` simulates
every driver in every trial with the same disturbance histories (as in the
experiment of [1]_, where every driver saw the same random histories) and
writes the records, the true parameters and a manifest to a directory,
atomically: the directory appears complete or not at all.

Population model (``spread``, one number per identified parameter):

* log-normal, median at the base value, with the coefficient of variation
  ``cv`` [-] in :data:`DEFAULT_SPREAD` (``sigma = sqrt(log(1 + cv**2))`` of
  the log): 25 % for ``c_a``, ``I_arm``, ``k_r``, ``W``, ``V_e``, ``V_psi``,
  ``V_theta_a``, ``q_e``; 10 % for the delays ``tau_vi``, ``tau_theta_a``;
* normal for the time shift ``t_s`` (it may be negative) with standard
  deviation 0.15 s;
* every value is then clipped into the search bounds
  (:meth:`steerfeel.Experiment.search_bounds`), so a fit can in principle recover it;
* the fixed parameters (vehicle, steering system, activation, tendon,
  reflex delay) are those of the base set for every driver.

These spreads are illustrative (of the order of the between-driver scatter
of the identified parameters in [1]_, Figures 7-9), not identified values.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from steerfeel.design import DEFAULT_EXPERIMENT, check_params_apparatus
from steerfeel.design import experiment as get_experiment
from steerfeel.driver import DriverModel
from steerfeel.errors import ParameterError, SteerfeelError
from steerfeel.files import atomic_directory, check_output_directory, format_csv_value
from steerfeel.parameters import IDENTIFIED, DriverParams, parameter_info, save_params
from steerfeel.simulation import simulate

__all__ = [
    "DEFAULT_SPREAD",
    "DISTRIBUTION",
    "SUMMARY_SIGNALS",
    "Population",
    "Cohort",
    "draw_population",
    "make_cohort",
    "driver_id",
    "trial_file_name",
    "rms_summary",
    "rms_summary_lines",
    "PAPER_RMS",
    "atomic_directory",
]

DEFAULT_SPREAD = {
    "c_a": 0.25,
    "I_arm": 0.25,
    "k_r": 0.25,
    "W": 0.25,
    "V_e": 0.25,
    "V_psi": 0.25,
    "V_theta_a": 0.25,
    "q_e": 0.25,
    "t_s": 0.15,
    "tau_vi": 0.10,
    "tau_theta_a": 0.10,
}
"""dict of str to float: default population spread of each identified parameter.

Coefficient of variation [-] of a log-normal (median at the base value) for
every parameter except ``t_s``, whose entry is the standard deviation [s] of
a normal distribution around the base value.
"""

DISTRIBUTION = {name: ("normal" if name == "t_s" else "lognormal") for name in IDENTIFIED}
"""dict of str to str: ``"lognormal"`` or ``"normal"`` per identified parameter."""

SUMMARY_SIGNALS = ("e", "theta_sw", "a_y")
"""tuple of str: signals whose RMS :func:`make_cohort` records per driver and trial."""

PAPER_RMS = {"e": (0.401, 0.370), "theta_sw": (0.457, 0.410)}
"""dict: RMS path error e [m] and handwheel angle theta_sw [rad], trial 2 and trial 3 group means of Niu & Cole
(2024), section 3.4 (13 drivers)."""

_SEED_STREAM = 2  # SeedSequence([seed, 2]): 0 = disturbances, 1 = driver noise (simulation)
_MANIFEST = "manifest.json"
_TRUTH = "truth.csv"
_TRUTH_PER_TRIAL = "truth_per_trial.csv"


def driver_id(i: int) -> str:
    """Id of the ``i``-th driver of a cohort (1-based): ``driver_01``, ``driver_02``..."""
    return f"driver_{int(i):02d}"


def trial_file_name(driver: str, trial_number: int, ext: str = ".csv") -> str:
    """File name of one record of a cohort: ``driver_01_trial_3.csv``."""
    return f"{driver}_trial_{int(trial_number)}{ext}"


# ----------------------------------------------------------------------------
# population
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Population:
    """Drivers drawn by :func:`draw_population`.

    Attributes
    ----------
    drivers : tuple of str
        Driver ids (``driver_01``...).
    params : tuple of DriverParams
        Parameters of each driver, in the order of ``drivers``.
    redraws : int
        Number of draws rejected because the closed loop was unstable (or
        could not be built) in one of the trials.
    redraw_reasons : tuple of str
        One line per rejected draw: driver, attempt, trial and reason.
    seed : int
        The seed.
    trials : tuple of int
        Trials in which every driver was checked to be stable.
    spread : dict
        The spread used (see :data:`DEFAULT_SPREAD`).
    trial_changes : dict
        ``trial -> {name: factor}``: the trials in which every driver's
        strategy differs from its drawn set, each parameter multiplied by its
        factor (:meth:`params_in`); empty: one set for every trial.
    """

    drivers: tuple
    params: tuple
    redraws: int
    redraw_reasons: tuple
    seed: int
    trials: tuple
    spread: dict = field(default_factory=dict)
    trial_changes: dict = field(default_factory=dict)

    def __len__(self):
        return len(self.drivers)

    def as_dict(self) -> dict:
        """Driver id -> DriverParams (the drawn set, which the trials without changes use)."""
        return dict(zip(self.drivers, self.params))

    def params_in(self, driver: str, trial: int) -> DriverParams:
        """The parameters ``driver`` steers trial ``trial`` with: its drawn set, times the trial's factors."""
        base = self.params[self.drivers.index(driver)]
        return apply_trial_changes(base, self.trial_changes.get(int(trial), {}))


def apply_trial_changes(params: DriverParams, factors) -> DriverParams:
    """``params`` with each parameter of ``factors`` (``name -> factor`` [-]) multiplied by its factor.

    The result is not clipped into any search bound: a strategy change may
    take a parameter beyond the bounds a fit searches (as the paper's
    single-set ``q_e`` ran to its bound).
    """
    if not factors:
        return params
    return params.replace(**{name: getattr(params, name) * float(f) for name, f in factors.items()})


def check_trial_changes(trial_changes, trials) -> dict:
    """``trial -> {name: factor}`` validated (identified names, positive finite factors, trials among ``trials``).

    Raises
    ------
    ParameterError
        One line naming the trial, parameter or factor.
    """
    if trial_changes is None:
        return {}
    if not isinstance(trial_changes, dict):
        raise ParameterError(f"trial changes: expected trial -> {{parameter: factor}}, got {trial_changes!r}")
    out = {}
    for key, factors in trial_changes.items():
        try:
            n = int(key)
        except (TypeError, ValueError):
            raise ParameterError(f"trial changes: {key!r} is not a trial number") from None
        if isinstance(key, bool) or n not in trials:
            raise ParameterError(
                f"trial changes: trial {key!r} is not one of the cohort's trials ({', '.join(map(str, trials))})"
            )
        if not isinstance(factors, dict) or not factors:
            raise ParameterError(f"trial changes, trial {n}: expected {{parameter: factor}}, got {factors!r}")
        checked = {}
        for name, f in factors.items():
            if name not in IDENTIFIED:
                raise ParameterError(
                    f"trial changes, trial {n}: {name!r} is not an identified parameter "
                    f"(known: {', '.join(IDENTIFIED)})"
                )
            if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
                raise ParameterError(f"trial changes, trial {n}, {name}: expected a positive factor, got {f!r}")
            checked[name] = float(f)
        out[n] = checked
    return out


def _check_count(n_drivers):
    if isinstance(n_drivers, bool) or not isinstance(n_drivers, (int, np.integer)) or n_drivers < 1:
        raise ParameterError(f"--drivers: expected a positive whole number of drivers, got {n_drivers!r}")
    return int(n_drivers)


def _check_seed(seed):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"--seed: expected a non-negative integer, got {seed!r}")
    return int(seed)


def _check_trials(trials, exp):
    try:
        numbers = list(trials)
    except TypeError:
        raise ParameterError(f"--trials: expected a list of trial numbers, got {trials!r}") from None
    if not numbers:
        raise ParameterError("--trials: no trial given")
    out = []
    for n in numbers:
        try:
            t = exp.trial(n)
            t.check_numeric_stds()
        except ParameterError as exc:
            raise ParameterError(f"--trials: {exc}") from None
        if t.number in out:
            raise ParameterError(f"--trials: trial {t.number} is given twice")
        out.append(t.number)
    return tuple(out)


def _resolve_spread(spread):
    out = dict(DEFAULT_SPREAD)
    if spread is None:
        return out
    if not isinstance(spread, dict):
        raise ParameterError(f"spread must be a dict of parameter name to number, got {type(spread).__name__}")
    for name, value in spread.items():
        if name not in DEFAULT_SPREAD:
            raise ParameterError(f"spread: '{name}' is not an identified parameter (known: {', '.join(IDENTIFIED)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ParameterError(f"spread: '{name}' must be a finite number >= 0, got {value!r}")
        out[name] = float(value)
    return out


def _draw_one(rng, base, spread, bounds):
    """One candidate driver: a standard-normal vector mapped onto the parameters."""
    z = rng.standard_normal(len(IDENTIFIED))  # always 11 numbers: streams stay aligned
    values = {}
    for zi, name in zip(z, IDENTIFIED):
        b = getattr(base, name)
        s = spread[name]
        if DISTRIBUTION[name] == "normal":
            v = b + s * zi
        else:
            v = b * math.exp(math.sqrt(math.log1p(s * s)) * zi)
        lo, hi = bounds[name]
        values[name] = float(min(max(v, lo), hi))
    return base.replace(**values)


def _instability(params, trials, changes=None):
    """'' if the closed loop is stable in every trial (Trial objects), else a one-line reason.

    ``changes``: ``trial -> {name: factor}`` applied in those trials (:func:`apply_trial_changes`).
    """
    for t in trials:
        try:
            model = DriverModel(apply_trial_changes(params, (changes or {}).get(t.number, {})), t)
        except SteerfeelError as exc:
            return f"trial {t.number}: {exc}"
        if not model.is_stable:
            return f"trial {t.number}: {model.reason}"
    return ""


def _experiment_and_base(experiment, base):
    exp = get_experiment(DEFAULT_EXPERIMENT if experiment is None else experiment)
    if base is None:
        return exp, exp.params()
    check_params_apparatus(base, exp, source="base")
    return exp, base


def draw_population(
    n_drivers: int,
    *,
    seed: int,
    base: DriverParams | None = None,
    spread: dict | None = None,
    trials=None,
    bounds: dict | None = None,
    max_redraws: int = 200,
    experiment=None,
    trial_changes=None,
) -> Population:
    """Draw a population of drivers, each with a stable closed loop in every trial.

    Parameters
    ----------
    n_drivers : int
        Number of drivers [-].
    seed : int
        Seed; the random stream is ``numpy.random.default_rng(SeedSequence([seed, 2]))``
        (independent of the disturbance and driver-noise streams of
        :func:`steerfeel.simulation.simulate`), so the same seed gives the
        same population.
    base : DriverParams, optional
        Centre of the population (default ``experiment.params()``: the
        default driver in the experiment's apparatus); its fixed fields must
        be the experiment's apparatus.
    spread : dict, optional
        Overrides of :data:`DEFAULT_SPREAD` (coefficient of variation [-],
        or standard deviation [s] for ``t_s``); 0 keeps a parameter at its
        base value.
    trials : sequence of int, optional
        Trials of the experiment in which every driver must have a stable
        closed loop (default the experiment's fit trials).
    bounds : dict, optional
        ``name -> (lower, upper)`` clipping bounds over the experiment's
        search bounds (:meth:`steerfeel.Experiment.search_bounds`).
    max_redraws : int
        Largest number of rejected draws in total before giving up.
    experiment : Experiment, str or os.PathLike, optional
        The experiment (default ``niu_cole_2024``).
    trial_changes : dict, optional
        ``trial -> {name: factor}``: drivers whose strategy differs between
        trials (e.g. ``{1: {"q_e": 10.0, "c_a": 1.5, "k_r": 1.5}}``, the
        paper's trial-1 finding, section 4.4).  In each listed trial every
        driver steers with its drawn set times the factors (not clipped),
        and must be stable with it.  The draws themselves do not change.

    Returns
    -------
    Population
        Drivers, parameters, number of redraws and their reasons.

    Raises
    ------
    ParameterError
        Bad count, seed, trial number or spread.
    SteerfeelError
        More than ``max_redraws`` unstable draws (the population is too
        wide or centred on an unstable driver).
    """
    n_drivers = _check_count(n_drivers)
    seed = _check_seed(seed)
    exp, base = _experiment_and_base(experiment, base)
    trials = _check_trials(exp.fit_trials if trials is None else trials, exp)
    trial_objs = [exp.trial(n) for n in trials]
    changes = check_trial_changes(trial_changes, trials)
    spread = _resolve_spread(spread)
    bounds = exp.search_bounds(**(bounds or {}))
    rng = np.random.default_rng(np.random.SeedSequence([seed, _SEED_STREAM]))
    drivers, params, reasons = [], [], []
    for i in range(1, n_drivers + 1):
        did = driver_id(i)
        attempt = 0
        while True:
            attempt += 1
            candidate = _draw_one(rng, base, spread, bounds)
            why = _instability(candidate, trial_objs, changes)
            if not why:
                break
            reasons.append(f"{did} draw {attempt}: {why}")
            if len(reasons) > max_redraws:
                raise SteerfeelError(
                    f"gave up after {len(reasons)} unstable draws (max_redraws={max_redraws}); last: {reasons[-1]}"
                )
        drivers.append(did)
        params.append(candidate)
    return Population(
        drivers=tuple(drivers),
        params=tuple(params),
        redraws=len(reasons),
        redraw_reasons=tuple(reasons),
        seed=seed,
        trials=trials,
        spread=spread,
        trial_changes=changes,
    )


# ----------------------------------------------------------------------------
# cohort
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Cohort:
    """What :func:`make_cohort` wrote.

    Attributes
    ----------
    out_dir : pathlib.Path
        The cohort directory.
    manifest : pathlib.Path
        ``manifest.json``.
    truth : pathlib.Path
        ``truth.csv``: one row per driver, its identified parameters [SI].
    files : tuple of pathlib.Path
        Trial records, driver-major (``driver_01_trial_1.csv``, ...).
    entries : tuple of dict
        ``{"file", "driver", "trial"}`` per record (file relative to ``out_dir``).
    params : dict of str to DriverParams
        True parameters per driver.
    redraws : int
        Unstable draws rejected while drawing the population.
    redraw_reasons : tuple of str
        One line per rejected draw.
    rms : dict
        ``(driver, trial) -> {signal: RMS}`` over the analysed part of each
        record (after the discarded first window), for :data:`SUMMARY_SIGNALS`.
    """

    out_dir: Path
    manifest: Path
    truth: Path
    files: tuple
    entries: tuple
    params: dict
    redraws: int
    redraw_reasons: tuple
    rms: dict

    def summary(self) -> dict:
        """Per trial, the RMS of :data:`SUMMARY_SIGNALS` averaged over the drivers."""
        return rms_summary(self.rms)


def _analysed(data):
    """Mask of the samples after the record's discard window (all if none)."""
    windows = data.metadata.get("windows") or {}
    start = windows["discard"][1] if "discard" in windows else data.time[0]
    return data.time >= start - 1e-6 * (data.dt or 0.0)


def rms_summary(rms: dict) -> dict:
    """Average per-record RMS values over drivers, per trial.

    Parameters
    ----------
    rms : dict
        ``(driver, trial) -> {signal: RMS}`` as in :attr:`Cohort.rms`.

    Returns
    -------
    dict
        ``trial -> {signal: mean RMS over the drivers}`` (units of the signal),
        trials in ascending order.
    """
    by_trial = {}
    for (_, n), values in rms.items():
        by_trial.setdefault(n, []).append(values)
    out = {}
    for n in sorted(by_trial):
        rows = by_trial[n]
        out[n] = {s: float(np.mean([r[s] for r in rows])) for s in rows[0]}
    return out


def rms_summary_lines(summary: dict, *, n_drivers: int, experiment) -> list:
    """Text lines of a cohort's RMS summary per trial (printed by ``steerfeel cohort`` and the demo).

    Parameters
    ----------
    summary : dict
        ``trial -> {signal: mean RMS}`` as returned by :func:`rms_summary`
        (e [m], theta_sw [rad], a_y [m/s^2]).
    n_drivers : int
        Drivers averaged [-].
    experiment : steerfeel.design.Experiment
        The experiment of the trials (their names; in ``niu_cole_2024`` the
        trial 2 vs trial 3 comparison with :data:`PAPER_RMS` is added).

    Returns
    -------
    list of str
    """
    lines = [
        f"RMS after the discard window (identification + validation windows), mean of {n_drivers} driver(s):",
        f"  {'trial':<6}{'e [m]':>9}{'theta_sw [rad]':>16}{'a_y [m/s^2]':>13}   description",
    ]
    for n, v in summary.items():
        lines.append(f"  {n:<6}{v['e']:>9.3f}{v['theta_sw']:>16.3f}{v['a_y']:>13.3f}   {experiment.trial(n).name}")
    if 2 in summary and 3 in summary and experiment.name == "niu_cole_2024":
        s2, s3 = summary[2], summary[3]
        lines.append("")
        lines.append("Trial 3 (trail d = 0.03 m: steering torque feedback) vs trial 2 (no trail):")
        for name, unit in (("e", "m"), ("theta_sw", "rad")):
            p2, p3 = PAPER_RMS[name]
            change, measured = 100 * (s3[name] / s2[name] - 1), 100 * (p3 / p2 - 1)
            lines.append(
                f"  RMS {name:<8} {s2[name]:.3f} -> {s3[name]:.3f} {unit:<3} ({change:+.1f} %); "
                f"measured group means {p2:.3f} -> {p3:.3f} {unit} ({measured:+.1f} %)"
            )
    return lines


def make_cohort(
    out_dir,
    *,
    n_drivers: int = 13,
    seed: int = 0,
    trials=None,
    noise: bool = True,
    base: DriverParams | None = None,
    spread: dict | None = None,
    overwrite: bool = False,
    progress=None,
    experiment=None,
    on_record=None,
    trial_changes=None,
) -> Cohort:
    """Simulate a synthetic cohort and write it to a directory.

    Writes, into ``out_dir``:

    * ``driver_XX_trial_N.csv``: one record per driver and trial, from
      :func:`steerfeel.simulation.simulate` with ``seed`` (the same
      disturbance histories for every driver) and ``driver="driver_XX"``
      (each driver its own noise);
    * ``driver_XX.toml``: the driver's full parameter set (:func:`steerfeel.save_params`);
    * ``truth.csv``: one row per driver, ``driver`` and the eleven identified
      parameters [SI] (written with ``repr``, so equal to the TOML values);
    * ``manifest.json``: seed, drivers, trials, population spread, redraw
      count and reasons, steerfeel version, the experiment (name, hash and
      TOML text: a fit of the cohort uses it) and one ``{file, driver,
      trial}`` entry per record;
    * with ``trial_changes``: ``driver_XX_trial_N.toml`` for each changed
      trial and ``truth_per_trial.csv`` (one row per driver and trial: the
      parameters that trial was simulated with); the manifest lists the
      changes.

    Everything is built in a temporary sibling directory that is renamed
    into place at the end, so ``out_dir`` never holds a partial cohort.

    Parameters
    ----------
    out_dir : str or os.PathLike
        Target directory; must not exist or be empty, unless ``overwrite``.
    n_drivers : int
        Number of drivers [-].
    seed : int
        Seed of the population, the disturbances and the driver noises.
    trials : sequence of int, optional
        Trials of the experiment to simulate (default its fit trials: 1, 2,
        3 in ``niu_cole_2024``, whose 4, 5 are the trial-3 variants).
    noise : bool
        Add the drivers' process and measurement noise.
    base, spread
        Population centre and spread (see :func:`draw_population`).
    overwrite : bool
        Replace an existing non-empty cohort directory (one holding a
        ``manifest.json``; any other non-empty directory is refused).
    progress : callable, optional
        Called as ``progress(step, total, text)`` before each simulation,
        ``step`` counting from 1, e.g. ``(3, 9, "driver_01 trial 3")``.
    experiment : Experiment, str or os.PathLike, optional
        The experiment (default ``niu_cole_2024``): apparatus, trials, and
        the bounds the drawn values are clipped into.
    on_record : callable, optional
        Called as ``on_record(driver, trial_number, record)`` with each
        simulated :class:`~steerfeel.io.TrialData` once it is written (e.g.
        to plot it without reading the file back).
    trial_changes : dict, optional
        ``trial -> {name: factor}``: strategies that differ between trials
        (see :func:`draw_population`).

    Returns
    -------
    Cohort
        Paths, parameters, redraws and RMS values.

    Raises
    ------
    SteerfeelError
        Bad options, an existing directory, too many unstable draws, or a
        write failure (nothing is left behind).
    """
    from steerfeel import __version__

    out_dir = Path(out_dir)
    check_output_directory(out_dir, overwrite=overwrite, marker=_MANIFEST)  # fail before any work
    exp, base = _experiment_and_base(experiment, base)
    pop = draw_population(
        n_drivers, seed=seed, base=base, spread=spread, trials=trials, experiment=exp, trial_changes=trial_changes
    )
    trial_objs = [exp.trial(n) for n in pop.trials]
    total = len(pop.drivers) * len(trial_objs)
    entries, rms = [], {}
    with atomic_directory(out_dir, overwrite=overwrite, marker=_MANIFEST) as tmp:
        step = 0
        for did, params in zip(pop.drivers, pop.params):
            save_params(params, tmp / f"{did}.toml", name=f"{did} (synthetic cohort, seed {pop.seed})")
            for t in trial_objs:
                step += 1
                if progress is not None:
                    progress(step, total, f"{did} trial {t.number}")
                p_t = pop.params_in(did, t.number)
                if t.number in pop.trial_changes:
                    save_params(
                        p_t,
                        tmp / f"{did}_trial_{t.number}.toml",
                        name=f"{did} in trial {t.number} (synthetic cohort, seed {pop.seed}, strategy changed)",
                    )
                data = simulate(p_t, t, seed=pop.seed, noise=noise, driver=did, experiment=exp)
                name = trial_file_name(did, t.number)
                data.to_csv(tmp / name)
                if on_record is not None:
                    on_record(did, t.number, data)
                mask = _analysed(data)
                rms[(did, t.number)] = {s: float(np.sqrt(np.mean(data[s][mask] ** 2))) for s in SUMMARY_SIGNALS}
                entries.append({"file": name, "driver": did, "trial": t.number})
        header = ["driver", *IDENTIFIED]
        lines = [",".join(header)]
        for did, params in zip(pop.drivers, pop.params):
            lines.append(",".join([did, *(format_csv_value(float(getattr(params, n))) for n in IDENTIFIED)]))
        (tmp / _TRUTH).write_text("\n".join(lines) + "\n", encoding="utf-8")
        if pop.trial_changes:
            lines = [",".join(["driver", "trial", *IDENTIFIED])]
            for did in pop.drivers:
                for t in trial_objs:
                    p_t = pop.params_in(did, t.number)
                    values = (format_csv_value(float(getattr(p_t, n))) for n in IDENTIFIED)
                    lines.append(",".join([did, str(t.number), *values]))
            (tmp / _TRUTH_PER_TRIAL).write_text("\n".join(lines) + "\n", encoding="utf-8")
        manifest = {
            "steerfeel_version": __version__,
            "kind": "steerfeel synthetic cohort",
            "seed": pop.seed,
            "n_drivers": len(pop.drivers),
            "trials": list(pop.trials),
            "noise": bool(noise),
            "drivers": [{"driver": did, "params": f"{did}.toml"} for did in pop.drivers],
            "truth": _TRUTH,
            "units": {n: parameter_info(n)["unit"] for n in IDENTIFIED},
            "population": {
                "base": {n: getattr(base, n) for n in IDENTIFIED},
                "distribution": dict(DISTRIBUTION),
                "spread": dict(pop.spread),
                "spread_meaning": "coefficient of variation [-] for lognormal (median = base), std [s] for normal; "
                "values clipped into the experiment's search bounds",
            },
            "experiment": exp.header(),
            "redraws": pop.redraws,
            "redraw_reasons": list(pop.redraw_reasons),
            "files": entries,
        }
        if pop.trial_changes:
            manifest["trial_changes"] = {str(n): dict(f) for n, f in pop.trial_changes.items()}
            manifest["truth_per_trial"] = _TRUTH_PER_TRIAL
        (tmp / _MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return Cohort(
        out_dir=out_dir,
        manifest=out_dir / _MANIFEST,
        truth=out_dir / _TRUTH,
        files=tuple(out_dir / e["file"] for e in entries),
        entries=tuple(dict(e) for e in entries),
        params=pop.as_dict(),
        redraws=pop.redraws,
        redraw_reasons=pop.redraw_reasons,
        rms=rms,
    )
