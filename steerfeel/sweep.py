"""Parameter sweeps: RMS metrics of the closed loop against one parameter, per trial.

:func:`sweep` varies one parameter -- a driver parameter, a fixed
vehicle/steering/neuromuscular parameter of :class:`steerfeel.DriverParams`
(speed ``U``, steering ratio ``G``, torsion bar ``k_t``...) or the trail
``d`` of the trials -- and computes, per value and trial, the RMS of

* the path error ``e`` [m],
* the handwheel angle ``theta_sw`` [rad],
* the muscle activation torque ``T_a`` [N m] (the "RMS muscle activation
  torque" of [1]_ section 4.5, Figure 8),
* the lateral acceleration ``a_y`` [m/s^2].

Two definitions of the RMS are offered (``method``):

``"simulation"`` (default)
    Exactly as the rest of steerfeel computes it (``steerfeel cohort``,
    ``steerfeel simulate`` and the calibration table of docs/model.md
    section 10): :func:`steerfeel.simulate` with driver noise for each seed
    ``seed, seed + 1, ..., seed + n_seeds - 1``, the RMS over the samples
    after the trial's discard window (60-300 s of a 300 s record, as
    :func:`steerfeel.cohort.make_cohort`), averaged over the seeds.  Every
    sweep point sees the same disturbance histories and, per trial, the same
    driver-noise histories (common random numbers), so the curves are smooth
    in the parameter even for one seed.
``"stationary"``
    The exact expectation of the same quantity: the steady-state RMS of the
    closed loop driven by the trial's disturbance filters and the four driver
    noises, from one discrete Lyapunov equation (no Monte Carlo error, no
    seed).  It differs from a seeded simulation by the simulation's
    sampling error and by the start-up transient left after the discard
    window.

An unstable closed loop (or one whose Riccati equations have no stabilising
solution) is a legal outcome of a sweep: the point is reported with its
status, reason and spectral radius and NaN metrics; nothing is raised.

This module does no I/O; :mod:`steerfeel.plots.sweep` writes the CSV file
and draws the figure, and :mod:`steerfeel.plots.sweep_output` writes both
into a sweep's output directory (what ``steerfeel sweep`` calls).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

import builtins
import dataclasses
import math
import numbers
from dataclasses import dataclass

import numpy as np

from steerfeel.design import experiment as get_experiment
from steerfeel.driver import DriverModel
from steerfeel.errors import ParameterError, UnstableClosedLoop
from steerfeel.parameters import FIXED, IDENTIFIED, DriverParams, parameter_info
from steerfeel.signals import SIGNAL_UNITS
from steerfeel.simulation import RECORDED, simulate
from steerfeel.trials import Trial
from steerfeel.trials import trial as get_trial

__all__ = [
    "METRICS",
    "METHODS",
    "SWEEP_PARAMETERS",
    "TRIAL_PARAMETERS",
    "SweepPoint",
    "SweepResult",
    "rms_metrics",
    "sweep",
    "sweep_parameter_info",
]

METRICS = ("e", "theta_sw", "T_a", "a_y")
"""tuple of str: signals whose RMS a sweep reports by default (path error, handwheel angle, muscle
activation torque, lateral acceleration)."""

METHODS = ("simulation", "stationary")
"""tuple of str: the RMS definitions of :func:`sweep` (see the module docstring)."""

TRIAL_PARAMETERS = {"d": ("m", "mechanical trail of the trial (0 in trials 1, 2; 0.03 in trials 3-5)")}
"""dict: sweepable trial properties, name -> (unit, meaning); the value replaces it in every swept trial."""

SWEEP_PARAMETERS = tuple(f.name for f in dataclasses.fields(DriverParams)) + tuple(TRIAL_PARAMETERS)
"""tuple of str: every name :func:`sweep` accepts: the fields of DriverParams, then the trial's ``d``."""

_DISCARD_TOL = 1e-6  # as steerfeel.cohort._analysed: t >= end of discard - 1e-6 dt


def sweep_parameter_info(name: str) -> dict:
    """Unit, meaning and kind of a sweepable parameter.

    Parameters
    ----------
    name : str
        One of :data:`SWEEP_PARAMETERS`.

    Returns
    -------
    dict
        ``unit``, ``description`` and ``kind``: ``"identified"`` (one of the
        eleven driver parameters), ``"fixed"`` (vehicle, steering or fixed
        neuromuscular parameter) or ``"trial"``.

    Raises
    ------
    ParameterError
        Unknown name (one line listing the known names).
    """
    if name in TRIAL_PARAMETERS:
        unit, description = TRIAL_PARAMETERS[name]
        return {"unit": unit, "description": description, "kind": "trial"}
    if name in IDENTIFIED or name in FIXED:
        info = parameter_info(name)
        return {
            "unit": info["unit"],
            "description": info["description"],
            "kind": "identified" if name in IDENTIFIED else "fixed",
        }
    raise ParameterError(f"unknown sweep parameter {name!r} (known: {', '.join(SWEEP_PARAMETERS)})")


# ----------------------------------------------------------------------------
# metrics of one parameter set in one trial
# ----------------------------------------------------------------------------


def _check_outputs(outputs):
    outputs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    if not outputs:
        raise ParameterError("outputs: expected at least one signal name")
    for name in outputs:
        if name not in RECORDED:
            raise ParameterError(f"outputs: unknown signal {name!r} (known: {', '.join(RECORDED)})")
    return outputs


def _analysed_mask(data):
    """Samples after the record's discard window (the definition of steerfeel.cohort)."""
    windows = data.metadata.get("windows") or {}
    start = windows["discard"][1] if "discard" in windows else data.time[0]
    return data.time >= start - _DISCARD_TOL * (data.dt or 0.0)


def _simulated_rms(model, seeds, outputs):
    """Mean over seeds of the RMS after the discard window of noisy simulated records."""
    values = []
    for s in seeds:
        data = simulate(model.params, model.trial, seed=s, noise=True, model=model)
        mask = _analysed_mask(data)
        values.append([math.sqrt(float(np.mean(np.square(data[n][mask])))) for n in outputs])
    mean = np.mean(np.asarray(values, float), axis=0)
    return {n: float(v) for n, v in zip(outputs, mean)}


def _stationary_rms(model, outputs):
    """Steady-state RMS due to the trial's disturbances and the driver noises.

    The square roots of the diagonal of
    :meth:`steerfeel.DriverModel.stationary_covariance` (``component="total"``:
    the closed loop augmented with the trial's disturbance filters, one
    discrete Lyapunov equation).
    """
    cov = model.stationary_covariance(outputs=tuple(outputs), component="total")
    return {name: math.sqrt(max(cov.var(name), 0.0)) for name in outputs}


def rms_metrics(
    params, trial, *, method: str = "simulation", seeds=(0,), outputs=METRICS, model: DriverModel | None = None
) -> dict:
    """RMS of closed-loop signals of one parameter set in one trial.

    Parameters
    ----------
    params : DriverParams
        Model parameters.
    trial : Trial
        The trial (its trail ``d``, disturbances, duration and windows).
    method : {"simulation", "stationary"}
        ``"simulation"``: mean over ``seeds`` of the RMS after the discard
        window of :func:`steerfeel.simulate` records with driver noise (as
        ``steerfeel cohort`` and docs/model.md section 10); ``"stationary"``:
        the exact steady-state RMS (discrete Lyapunov equation), ``seeds``
        unused.
    seeds : sequence of int
        Simulation seeds (disturbances and driver noise).
    outputs : sequence of str
        Signals of :data:`steerfeel.simulation.RECORDED` (default
        :data:`METRICS`).
    model : DriverModel, optional
        An already built closed loop for ``params`` and ``trial``.

    Returns
    -------
    dict of str to float
        Signal -> RMS, in the signal's unit ([m], [rad], [N m], [m/s^2]).

    Raises
    ------
    UnstableClosedLoop
        If the closed loop is unstable or its Riccati equations have no
        stabilising solution (one line with the reason).
    ParameterError
        Unknown method or output, no seeds.
    """
    if method not in METHODS:
        raise ParameterError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    outputs = _check_outputs(outputs)
    seeds = tuple(int(s) for s in seeds)
    if method == "simulation" and not seeds:
        raise ParameterError("seeds: the simulation method needs at least one seed")
    model = DriverModel(params, trial) if model is None else model
    if not model.is_stable:
        raise UnstableClosedLoop(f"trial {trial.number}: {model.reason}", model.spectral_radius)
    if method == "stationary":
        return _stationary_rms(model, outputs)
    return _simulated_rms(model, seeds, outputs)


# ----------------------------------------------------------------------------
# the sweep
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepPoint:
    """One parameter value in one trial.

    Attributes
    ----------
    value : float
        The swept parameter's value [its unit].
    trial : int
        Trial number.
    d : float
        The trial's trail at this point [m].
    status : str
        ``"stable"``, ``"unstable"`` or ``"riccati_failed"`` (as
        :attr:`steerfeel.DriverModel.status`).
    reason : str
        One line explaining an unstable point ('' when stable).
    spectral_radius : float
        Largest closed-loop pole magnitude (``inf`` if a Riccati equation failed).
    rms : dict of str to float
        Signal -> RMS [its unit]; NaN for every signal when not stable.
    """

    value: float
    trial: int
    d: float
    status: str
    reason: str
    spectral_radius: float
    rms: dict

    @property
    def stable(self) -> bool:
        """Whether the closed loop is stable at this point."""
        return self.status == "stable"


@dataclass(frozen=True)
class SweepResult:
    """Outcome of :func:`sweep`.

    Attributes
    ----------
    param : str
        The swept parameter.
    unit : str
        Its unit.
    values : tuple of float
        Its values, in the order given.
    trials : tuple of int
        Trial numbers.
    method : str
        ``"simulation"`` or ``"stationary"``.
    seeds : tuple of int
        Simulation seeds (empty for ``"stationary"``).
    outputs : tuple of str
        Signals whose RMS is reported.
    points : tuple of SweepPoint
        Value-major: every trial of the first value, then of the next.
    base : DriverParams
        The parameter set the values were substituted into.
    """

    param: str
    unit: str
    values: tuple
    trials: tuple
    method: str
    seeds: tuple
    outputs: tuple
    points: tuple
    base: DriverParams

    def point(self, value_index: int, trial: int) -> SweepPoint:
        """The point of ``values[value_index]`` in one trial."""
        if trial not in self.trials:
            raise ParameterError(f"trial {trial!r} is not in this sweep (trials: {', '.join(map(str, self.trials))})")
        return self.points[value_index * len(self.trials) + self.trials.index(trial)]

    def metric(self, name: str, trial: int) -> np.ndarray:
        """RMS of one signal against the parameter in one trial (NaN where not stable) [its unit]."""
        if name not in self.outputs:
            raise ParameterError(f"signal {name!r} is not in this sweep (outputs: {', '.join(self.outputs)})")
        return np.array([self.point(i, trial).rms[name] for i in range(len(self.values))])

    def stable(self, trial: int) -> np.ndarray:
        """Boolean array over the values: stable closed loop in one trial."""
        return np.array([self.point(i, trial).stable for i in range(len(self.values))])

    @property
    def n_unstable(self) -> int:
        """Number of (value, trial) points that are not stable."""
        return sum(not pt.stable for pt in self.points)

    def rows(self) -> list:
        """One dict per point (the columns of :func:`steerfeel.plots.sweep.write_sweep_csv`)."""
        out = []
        for pt in self.points:
            row = {
                "parameter": self.param,
                "unit": self.unit,
                "value": pt.value,
                "trial": pt.trial,
                "d": pt.d,
                "status": pt.status,
                "spectral_radius": pt.spectral_radius,
            }
            row.update({f"rms_{n}": pt.rms[n] for n in self.outputs})
            row.update({"method": self.method, "seeds": " ".join(map(str, self.seeds)), "reason": pt.reason})
            out.append(row)
        return out

    def table(self) -> str:
        """Plain-text table: one line per value and trial, unstable points marked."""
        how = (
            f"simulation, seeds {self.seeds[0]}..{self.seeds[-1]}, RMS after the discard window, mean over seeds"
            if self.method == "simulation" and len(self.seeds) > 1
            else f"simulation, seed {self.seeds[0]}, RMS after the discard window"
            if self.method == "simulation"
            else "stationary (exact steady-state RMS)"
        )
        heads = [f"{self.param} [{self.unit}]", "trial", "status"] + [f"{n} [{SIGNAL_UNITS[n]}]" for n in self.outputs]
        rows = []
        for pt in self.points:
            cells = [f"{pt.value:.6g}", str(pt.trial), pt.status]
            cells += [f"{pt.rms[n]:.4g}" if pt.stable else "-" for n in self.outputs]
            rows.append(cells)
        widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(heads)]
        lines = [
            f"RMS against {self.param}: {how}",
            "  ".join(h.rjust(w) for h, w in zip(heads, widths)),
            "  ".join("-" * w for w in widths),
        ]
        lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
        if self.n_unstable:
            lines.append(f"{self.n_unstable} point(s) not stable: metrics left out (NaN in the CSV)")
        return "\n".join(lines)


def _evaluate_point(item):
    """Evaluate one sweep point; module level so that process engines can pickle it.

    ``item`` is ``(param, value, params, trial, method, seeds, outputs)``.
    """
    param, value, params, trial, method, seeds, outputs = item
    try:
        model = DriverModel(params, trial)
    except ParameterError as exc:
        raise ParameterError(f"{param} = {value:g}, trial {trial.number}: {exc}") from None
    if not model.is_stable:
        return SweepPoint(
            value,
            trial.number,
            trial.d,
            model.status,
            model.reason,
            model.spectral_radius,
            {n: math.nan for n in outputs},
        )
    rms = rms_metrics(params, trial, method=method, seeds=seeds, outputs=outputs, model=model)
    return SweepPoint(value, trial.number, trial.d, "stable", "", model.spectral_radius, rms)


def _check_values(values, param):
    if isinstance(values, (str, bytes)):
        raise ParameterError(f"values of {param!r}: expected a sequence of numbers, got {values!r}")
    try:
        vals = [v for v in values]
    except TypeError:
        raise ParameterError(f"values of {param!r}: expected a sequence of numbers, got {values!r}") from None
    if not vals:
        raise ParameterError(f"values of {param!r}: expected at least one value")
    out = []
    for v in vals:
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
            raise ParameterError(f"values of {param!r}: expected finite numbers, got {v!r}")
        out.append(float(v))
    return tuple(out)


def _check_trials(trials, exp=None):
    if isinstance(trials, (int, Trial)):
        trials = (trials,)
    objs = []
    for t in trials:
        objs.append(t if isinstance(t, Trial) else get_trial(t) if exp is None else exp.trial(t))
    for t in objs:
        t.check_numeric_stds()
    if not objs:
        raise ParameterError("trials: expected at least one trial")
    numbers_ = [t.number for t in objs]
    if len(set(numbers_)) != len(numbers_):
        raise ParameterError(f"trials: each trial at most once, got {', '.join(map(str, numbers_))}")
    return tuple(objs)


def sweep(
    param: str,
    values,
    *,
    params: DriverParams | None = None,
    trials=(1, 2, 3),
    method: str = "simulation",
    seed: int = 0,
    n_seeds: int = 1,
    outputs=METRICS,
    map=None,
    experiment=None,
) -> SweepResult:
    """RMS metrics against one parameter, per trial.

    Parameters
    ----------
    param : str
        One of :data:`SWEEP_PARAMETERS`: a field of DriverParams (driver,
        vehicle, steering or neuromuscular parameter) or ``"d"``, the trail of
        the trials [m] (replacing each swept trial's own trail).
    values : sequence of float
        Values of ``param`` [its unit, SI], in the order to report them.
    params : DriverParams, optional
        The parameter set the values are substituted into (default
        ``DriverParams()``, or ``experiment.params()``).
    trials : sequence of int or Trial
        Trials (default 1, 2, 3; 4, 5 are the trial-3 variants); numbers
        are trials of ``experiment`` when given.
    method : {"simulation", "stationary"}
        The RMS definition (module docstring); default ``"simulation"``,
        the one used by ``steerfeel cohort`` and docs/model.md.
    seed : int
        First simulation seed; seeds ``seed ... seed + n_seeds - 1`` are
        used (disturbances and driver noise, as :func:`steerfeel.simulate`).
    n_seeds : int
        Number of seeds averaged (simulation method).
    outputs : sequence of str
        Signals whose RMS is reported (default :data:`METRICS`).
    map : callable, optional
        ``map(fn, items)`` returning the results in input order, e.g. the
        ``map`` method of an :mod:`identification.engine.parallel` engine for
        parallel evaluation (``fn`` is a picklable module-level function).
        Default: the builtin serial ``map``.
    experiment : Experiment, str or os.PathLike, optional
        The experiment whose trials and apparatus are meant (default the
        paper's, ``niu_cole_2024``).

    Returns
    -------
    SweepResult
        Unstable points have their status, reason and spectral radius, and
        NaN metrics.

    Raises
    ------
    ParameterError
        Unknown parameter, trial, method or output; a value the parameter
        cannot take (e.g. ``U <= 0``, a delay below 2 dt).
    """
    info = sweep_parameter_info(param)
    vals = _check_values(values, param)
    exp = None if experiment is None else get_experiment(experiment)
    trial_objs = _check_trials(trials, exp)
    if method not in METHODS:
        raise ParameterError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    outputs = _check_outputs(outputs)
    for name, v, lo in (("seed", seed, 0), ("n_seeds", n_seeds, 1)):
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
            raise ParameterError(f"{name}: expected an integer >= {lo}, got {v!r}")
    seeds = tuple(range(int(seed), int(seed) + int(n_seeds))) if method == "simulation" else ()
    base = (DriverParams() if exp is None else exp.params()) if params is None else params
    if not isinstance(base, DriverParams):
        raise ParameterError(f"params: expected a DriverParams, got {type(base).__name__}")
    items = []
    for v in vals:
        if info["kind"] == "trial":
            p, ts = base, [t.replace(**{param: v}) for t in trial_objs]
        else:
            try:
                p = base.replace(**{param: v})
            except ParameterError as exc:
                raise ParameterError(f"{param} = {v:g}: {exc}") from None
            ts = trial_objs
        items.extend((param, v, p, t, method, seeds, outputs) for t in ts)
    mapper = builtins.map if map is None else map
    points = tuple(mapper(_evaluate_point, items))
    if len(points) != len(items):
        raise ParameterError(f"map: returned {len(points)} results for {len(items)} points")
    return SweepResult(
        param=param,
        unit=info["unit"],
        values=vals,
        trials=tuple(t.number for t in trial_objs),
        method=method,
        seeds=seeds,
        outputs=outputs,
        points=points,
        base=base,
    )
