"""Global and local sensitivity of the driver model, and the identifiability of its parameters.

Issue 5, items 1 and 2.  Four tools share one set of model outputs:

* :class:`ModelOutputs`: the picklable evaluator ``{parameter: value} ->
  {output: value}`` for one or more trials (exact stationary RMS values,
  stability margin, identification cost against a data set);
* :func:`sobol_analysis`: Sobol' first- and total-order indices [2]_ [3]_
  from Saltelli sampling on a scrambled Sobol' sequence, with bootstrap
  confidence intervals (SALib [6]_);
* :func:`morris_analysis`: Morris elementary-effects screening [4]_ [5]_;
* :func:`local_sensitivities`: normalised derivatives at one parameter set
  by central differences, checked by Richardson extrapolation [9]_;
* :func:`identifiability`: eigen-analysis of the normalised Fisher
  information of the identification cost (which parameter combinations a
  data set cannot pin down) [10]_.

Outputs (per trial ``n``, named ``<quantity>_t<n>``)
-----------------------------------------------------
``rms_e`` [m], ``rms_theta_sw`` [rad], ``rms_T_a`` [N m]
    Stationary RMS of the path error ``e = y - r``, the handwheel angle and
    the muscle (activation) torque in the trial: the square root of the
    exact stationary variance of the closed loop driven by the trial's
    disturbance (its filtered white noise, [1]_ section 3.2, as in
    ``steerfeel.simulate``) *and* the driver's four noises (``W``, ``V_e``,
    ``V_psi``, ``V_theta_a``).  The two are independent, so the variances
    add.  Computed from one discrete Lyapunov equation of the closed loop
    augmented with the disturbance filter (Smith's doubling [8]_), no
    simulation, so the indices carry no Monte Carlo noise from the model.
    This is the long-run RMS that ``steerfeel simulate`` converges to (the
    calibration table of ``docs/model.md`` section 10 measures it over
    60-300 s).  ``component="forced"`` or ``"noise"`` keeps only one part.
``margin`` [-]
    Stability margin ``1 - spectral radius`` of the discrete closed loop
    (``steerfeel.DriverModel.spectral_radius``): positive for a stable loop,
    negative for an unstable one.  In the target-path trials the spectral
    radius is set by a slow mode (0.99988 at the defaults) that the reflex
    does not move, so the margin varies mainly where the reflex loop nears
    instability.
``cost`` [-]
    The identification cost (eq. 3 of [1]_,
    :class:`identification.fit.objective.PredictionError`) against a given
    data set (``targets``), summed over its trials.
``driver_mag`` [rad/m], named ``driver_mag_w<omega>_t<n>``
    ``|theta_sw/e|`` of the driver alone at the angular frequencies
    ``omega`` [rad/s]: the handwheel-angle response to the perceived path
    error with the visual loops cut
    (:func:`steerfeel.frequency.driver_response`).  Defined whenever the
    Riccati equations are solvable, also for an unstable closed loop.

An unstable closed loop has no stationary RMS and no finite cost: those
outputs are ``+inf`` for that sample (the margin stays finite; it is
``-inf`` only where a Riccati equation has no stabilising solution).
How the global analyses treat such samples is stated with the indices
(``unstable_rule``): ``"drop"`` (default) removes every Saltelli block /
Morris trajectory that contains a non-finite value of that output, since
the estimators need complete blocks; ``"clip"`` replaces ``+inf`` by the
largest and ``-inf`` by the smallest finite value of that output in the
sample.

Sampling
--------
Each varied parameter is sampled uniformly on its range, or log-uniformly
(``scale="log"``, the default for parameters searched in log coordinates
by the identification: the positive ones whose ranges span decades); ``k_r``
and ``t_s``, whose ranges include 0, are uniform.  The Sobol' indices refer
to that distribution.  The SALib design is drawn in the unit hypercube and
mapped onto the ranges, so Morris elementary effects are output changes per
whole range (per whole log range for log-scaled parameters).

Every random number derives from one user seed: the scrambling of the
Sobol' sequence, the Morris trajectories and the bootstrap resamples of
the intervals (``numpy.random.SeedSequence([seed, k])``; SALib ignores a
zero bootstrap seed, so the derived seeds are never 0).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024.
.. [2] A. Saltelli, P. Annoni, I. Azzini, F. Campolongo, M. Ratto and
   S. Tarantola, "Variance based sensitivity analysis of model output.
   Design and estimator for the total sensitivity index", Computer Physics
   Communications 181(2), 259-270, 2010.  doi:10.1016/j.cpc.2009.09.018
.. [3] A. Saltelli, M. Ratto, T. Andres, F. Campolongo, J. Cariboni,
   D. Gatelli, M. Saisana and S. Tarantola, *Global Sensitivity Analysis:
   The Primer*, Wiley, 2008.  doi:10.1002/9780470725184
.. [4] M. D. Morris, "Factorial sampling plans for preliminary computational
   experiments", Technometrics 33(2), 161-174, 1991.
   doi:10.1080/00401706.1991.10484804
.. [5] F. Campolongo, J. Cariboni and A. Saltelli, "An effective screening
   design for sensitivity analysis of large models", Environmental
   Modelling & Software 22(10), 1509-1518, 2007.
   doi:10.1016/j.envsoft.2006.10.004
.. [6] J. Herman and W. Usher, "SALib: An open-source Python library for
   sensitivity analysis", Journal of Open Source Software 2(9), 97, 2017.
   doi:10.21105/joss.00097
.. [7] T. Ishigami and T. Homma, "An importance quantification technique in
   uncertainty analysis for computer models", Proc. ISUMA '90, 398-403,
   1990.  doi:10.1109/ISUMA.1990.151285
.. [8] R. A. Smith, "Matrix equation XA + BX = C", SIAM J. Appl. Math.
   16(1), 198-201, 1968.  doi:10.1137/0116017
.. [9] L. F. Richardson, "The approximate arithmetical solution by finite
   differences of physical problems involving differential equations",
   Phil. Trans. R. Soc. A 210, 307-357, 1911.  doi:10.1098/rsta.1911.0009
.. [10] R. Brun, P. Reichert and H. R. Kuensch, "Practical identifiability
   analysis of large environmental simulation models", Water Resources
   Research 37(4), 1015-1030, 2001.  doi:10.1029/2000WR900350
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import steerfeel as sf
from identification.engine.parallel import SerialEngine
from identification.engine.problem import Problem
from identification.fit.objective import PredictionError, TrialTarget
from identification.fit.uncertainty import fisher_information, prediction_sensitivities
from steerfeel.files import atomic_write_bytes, atomic_write_json, to_jsonable, write_csv

__all__ = [
    "OUTPUT_QUANTITIES",
    "DEFAULT_OUTPUTS",
    "UNSTABLE_RULES",
    "MIN_SOBOL_N",
    "MIN_MORRIS_TRAJECTORIES",
    "MAX_CONF",
    "SensitivityWarning",
    "ModelOutputs",
    "FunctionOutputs",
    "stationary_rms",
    "parameter_space",
    "GlobalSensitivity",
    "sobol_analysis",
    "morris_analysis",
    "LocalSensitivity",
    "local_sensitivities",
    "Identifiability",
    "identifiability",
    "sensitivity_from_dict",
]

OUTPUT_QUANTITIES = {
    "rms_e": ("e", "m", "stationary RMS path error e = y - r"),
    "rms_theta_sw": ("theta_sw", "rad", "stationary RMS handwheel angle"),
    "rms_T_a": ("T_a", "N m", "stationary RMS muscle (activation) torque"),
    "margin": (None, "-", "stability margin 1 - spectral radius of the closed loop"),
    "cost": (None, "-", "identification cost (eq. 3 of Niu & Cole 2024) against the data set"),
    "driver_mag": (None, "rad/m", "|theta_sw/e| of the driver alone (visual loops cut) at the frequencies omega"),
}
"""dict: output quantity -> (closed-loop output or None, unit, meaning)."""

DEFAULT_OUTPUTS = ("rms_e", "rms_theta_sw", "rms_T_a", "margin")
"""tuple of str: the quantities evaluated by default (``cost`` needs a data set)."""

UNSTABLE_RULES = ("drop", "clip")
"""tuple of str: treatments of samples with a non-finite output (unstable loops)."""

MIN_SOBOL_N = 64
"""int: fewest complete Saltelli blocks (base samples) for which Sobol' intervals are trusted.

Below it the bootstrap intervals are themselves unreliable; a
:class:`SensitivityWarning` is issued.  Our choice (SALib's examples use
hundreds to thousands; [3]_ chapter 4 recommends N of several hundred).
"""

MIN_MORRIS_TRAJECTORIES = 10
"""int: fewest complete Morris trajectories for trusted intervals ([5]_ uses 10-20)."""

MAX_CONF = 0.1
"""float: largest acceptable half-width of a Sobol' index interval before a warning."""

_SOBOL_SAMPLING = "SALib.sample.sobol (scrambled)"
_MORRIS_EFFECTS = "output change per whole (log-)range of a parameter"
_MORRIS_INDICES = ("mu", "mu_star", "mu_star_conf", "sigma")
_DELAYS = ("tau_vi", "tau_theta_a")
_TINY = 1e-300


class SensitivityWarning(UserWarning):
    """The sample is too small for the confidence intervals of the indices."""


# ----------------------------------------------------------------------------
# exact stationary RMS values of the closed loop
# ----------------------------------------------------------------------------


def stationary_rms(model, *, outputs=("e", "theta_sw", "T_a"), component="total") -> dict:
    """Exact stationary RMS of closed-loop outputs in the model's trial.

    The square roots of the diagonal of
    :meth:`steerfeel.DriverModel.stationary_covariance` (``"forced"`` is its
    ``"disturbance"`` component), solved by Smith's doubling
    (``method="doubling"``), as the sensitivity studies always have been.

    Parameters
    ----------
    model : steerfeel.DriverModel
        A stable closed loop; its trial supplies the disturbance filters and
        their per-sample stds.
    outputs : sequence of str
        Closed-loop outputs (:data:`steerfeel.CLOSED_LOOP_OUTPUTS`).
    component : {"total", "forced", "noise"}
        ``"total"``: trial disturbance plus driver noises; ``"forced"``: the
        disturbance only (the noise-free response to it); ``"noise"``: the
        driver's noises only (equal to ``model.noise_covariance()``).

    Returns
    -------
    dict of str to float
        Output name -> stationary RMS [unit of the output].

    Raises
    ------
    UnstableClosedLoop
        If the loop is unstable (no stationary value).
    """
    if component not in ("total", "forced", "noise"):
        raise sf.ParameterError(f"component must be 'total', 'forced' or 'noise', got {component!r}")
    if not model.is_stable:
        raise sf.UnstableClosedLoop(f"trial {model.trial.number}: {model.reason}", model.spectral_radius)
    cov = model.stationary_covariance(
        outputs=tuple(outputs), component="disturbance" if component == "forced" else component, method="doubling"
    )
    return {name: float(math.sqrt(max(cov.var(name), 0.0))) for name in outputs}


# ----------------------------------------------------------------------------
# evaluators
# ----------------------------------------------------------------------------


def _as_trial(t):
    if isinstance(t, sf.Trial):
        return t
    return sf.trial(t)


def _targets_digest(targets):
    h = hashlib.sha256()
    for tg in targets:
        for arr in (tg.r, tg.T_d, tg.theta_sw):
            h.update(np.ascontiguousarray(np.asarray(arr, float)).tobytes())
        h.update(
            repr(
                (
                    tg.trial.number,
                    tg.trial.dt,
                    tuple(tg.window),
                    float(tg.innovation_variance),
                    float(tg.f_c),
                    tg.noise_model is not None,
                )
            ).encode()
        )
        nm = tg.noise_model
        for attr in ("C", "D"):
            if nm is not None and hasattr(nm, attr):
                h.update(np.asarray(getattr(nm, attr), float).tobytes())
    return h.hexdigest()[:16]


class ModelOutputs:
    """Picklable evaluator of the driver model's outputs for some parameter values.

    Calling it on ``{name: value}`` (physical values [SI] of some
    :class:`steerfeel.DriverParams` fields) returns ``{output: value}`` for
    every name of :attr:`output_names`; definitions in the module docstring.

    Parameters
    ----------
    trials : sequence of int or steerfeel.Trial
        Trials (default: trial 3).  Output names carry the trial number:
        ``rms_e_t3``.
    outputs : sequence of str
        Quantities of :data:`OUTPUT_QUANTITIES` (default :data:`DEFAULT_OUTPUTS`).
    base : steerfeel.DriverParams, optional
        Values of every parameter not varied (default ``DriverParams()``).
    targets : sequence of TrialTarget, optional
        The data set of the ``cost`` output.
    component : {"total", "forced", "noise"}
        Which part of the stationary variance the RMS outputs hold (see
        :func:`stationary_rms`).
    omega : sequence of float, optional
        Angular frequencies of the ``driver_mag`` output [rad/s].

    Attributes
    ----------
    output_names : tuple of str
    units : dict of str to str
    """

    def __init__(self, trials=(3,), *, outputs=DEFAULT_OUTPUTS, base=None, targets=None, component="total", omega=None):
        if isinstance(trials, (int, sf.Trial)):
            trials = (trials,)
        self.trials = tuple(_as_trial(t) for t in trials)
        if not self.trials:
            raise sf.ParameterError("trials: give at least one trial")
        numbers = [t.number for t in self.trials]
        if len(set(numbers)) != len(numbers):
            raise sf.ParameterError(f"trials: trial numbers must differ, got {numbers}")
        if isinstance(outputs, str):
            outputs = (outputs,)
        outputs = tuple(outputs)
        if not outputs:
            raise sf.ParameterError("outputs: give at least one output")
        for q in outputs:
            if q not in OUTPUT_QUANTITIES:
                raise sf.ParameterError(f"unknown output '{q}' (known: {', '.join(OUTPUT_QUANTITIES)})")
        if len(set(outputs)) != len(outputs):
            raise sf.ParameterError(f"outputs: an output is given twice in {list(outputs)}")
        if "cost" in outputs and not targets:
            raise sf.ParameterError("output 'cost' needs a data set (targets / --data)")
        if component not in ("total", "forced", "noise"):
            raise sf.ParameterError(f"component must be 'total', 'forced' or 'noise', got {component!r}")
        omega = () if omega is None else tuple(float(w) for w in np.atleast_1d(omega))
        if "driver_mag" in outputs:
            if not omega:
                raise sf.ParameterError("output 'driver_mag' needs frequencies (omega / --omega, in rad/s)")
            for w in omega:
                for t in self.trials:
                    if not (0.0 < w <= math.pi / t.dt):
                        raise sf.ParameterError(f"omega = {w:g} rad/s must lie in (0, pi/dt = {math.pi / t.dt:g}]")
        self.omega = omega
        self.outputs = outputs
        self.base = sf.DriverParams() if base is None else base
        self.targets = tuple(targets) if targets else ()
        self.component = component
        names, units = [], {}
        for q in outputs:
            if q == "cost":
                names.append("cost")
                units["cost"] = "-"
                continue
            for t in self.trials:
                if q == "driver_mag":
                    for w in omega:
                        names.append(f"driver_mag_w{w:g}_t{t.number}")
                        units[names[-1]] = "rad/m"
                    continue
                names.append(f"{q}_t{t.number}")
                units[names[-1]] = OUTPUT_QUANTITIES[q][1]
        self.output_names = tuple(names)
        self.units = units
        self._rms = [q for q in outputs if OUTPUT_QUANTITIES[q][0] is not None]

    default_names = sf.IDENTIFIED
    """Parameters varied when the analysis is not told which (the eleven identified ones)."""

    def params(self, values) -> sf.DriverParams:
        """The full parameter set for some values."""
        return self.base.replace(**values) if values else self.base

    def check_names(self, names) -> None:
        """Refuse a name that is not a :class:`steerfeel.DriverParams` field (one-line ParameterError)."""
        for name in names:
            sf.parameter_info(name)

    def check_ranges(self, ranges) -> None:
        """Refuse ranges whose ends are not valid parameter values (one-line ParameterError).

        Builds the closed loop at each end of each range (the other
        parameters at ``base``), so that a range the model refuses (a delay
        below two samples, a negative stiffness) fails before any sampling.
        """
        for name, (lo, hi) in ranges.items():
            sf.parameter_info(name)  # unknown name -> one line
            for v in (lo, hi):
                try:
                    p = self.base.replace(**{name: v})
                    for t in self.trials:
                        sf.DriverModel(p, t)
                except sf.ParameterError as exc:
                    raise sf.ParameterError(f"range of '{name}' [{lo:g}, {hi:g}]: {exc}") from None

    def __call__(self, values) -> dict:
        params = self.params(values)
        out = {}
        for t in self.trials:
            model = sf.DriverModel(params, t)
            if "margin" in self.outputs:
                m = 1.0 - model.spectral_radius
                out[f"margin_t{t.number}"] = m if math.isfinite(m) else -math.inf
            rms = {}
            if self._rms and model.is_stable:
                try:
                    rms = stationary_rms(
                        model, outputs=[OUTPUT_QUANTITIES[q][0] for q in self._rms], component=self.component
                    )
                except ArithmeticError:
                    rms = {}
            for q in self._rms:
                out[f"{q}_t{t.number}"] = rms.get(OUTPUT_QUANTITIES[q][0], math.inf)
            if "driver_mag" in self.outputs:
                mags = [math.inf] * len(self.omega)
                if model.status != "riccati_failed":
                    from steerfeel.frequency import driver_response

                    fr = driver_response(params, t, omega=self.omega, outputs=("theta_sw",), model=model)
                    mags = [float(v) if math.isfinite(v) else math.inf for v in np.abs(fr["theta_sw/e"])]
                for w, v in zip(self.omega, mags):
                    out[f"driver_mag_w{w:g}_t{t.number}"] = v
        if "cost" in self.outputs:
            res = PredictionError(self.targets, base=params).residuals({})
            cost = math.inf if res is None else float(sum(np.dot(e, e) for e in res))
            out["cost"] = cost if math.isfinite(cost) else math.inf
        return {k: out[k] for k in self.output_names}

    def spec(self) -> dict:
        """A JSON description (the checkpoint of a global analysis is tied to it)."""
        return {
            "evaluator": "ModelOutputs",
            "trials": [[t.number, t.dt, t.duration, t.d] for t in self.trials],
            "outputs": list(self.output_names),
            "component": self.component,
            "omega": list(self.omega),
            "base": {k: float(v) for k, v in self.base.as_dict().items()},
            "data": _targets_digest(self.targets) if self.targets else None,
        }

    def __repr__(self):
        return f"ModelOutputs(trials={[t.number for t in self.trials]}, outputs={list(self.outputs)})"


class FunctionOutputs:
    """Picklable evaluator wrapping a plain function of named values.

    Parameters
    ----------
    fn : callable
        ``fn(values: dict) -> float`` (or a dict of outputs); a module-level
        function, so that it pickles for process engines.
    outputs : sequence of str
        Output names (``fn`` returning a float gives the first).
    """

    def __init__(self, fn, *, outputs=("y",)):
        if isinstance(outputs, str):
            outputs = (outputs,)
        self.fn = fn
        self.output_names = tuple(outputs)
        self.units = {n: "" for n in self.output_names}

    default_names = None

    def __call__(self, values) -> dict:
        r = self.fn(values)
        if isinstance(r, dict):
            return {n: float(r[n]) for n in self.output_names}
        return {self.output_names[0]: float(r)}

    def spec(self) -> dict:
        return {
            "evaluator": "FunctionOutputs",
            "function": f"{getattr(self.fn, '__module__', '?')}.{getattr(self.fn, '__qualname__', repr(self.fn))}",
            "outputs": list(self.output_names),
        }


# ----------------------------------------------------------------------------
# the sampled parameter space
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class _Space:
    names: tuple
    lower: tuple
    upper: tuple
    scales: tuple

    def physical(self, U) -> list:
        """Unit-hypercube rows -> list of ``{name: physical value}``."""
        U = np.asarray(U, float)
        X = np.empty_like(U)
        for j, (lo, hi, sc) in enumerate(zip(self.lower, self.upper, self.scales)):
            if sc == "log":
                X[:, j] = np.exp(math.log(lo) + U[:, j] * (math.log(hi) - math.log(lo)))
            else:
                X[:, j] = lo + U[:, j] * (hi - lo)
        return [{n: float(v) for n, v in zip(self.names, row)} for row in X]

    def problem(self) -> dict:
        return {"num_vars": len(self.names), "names": list(self.names), "bounds": [[0.0, 1.0]] * len(self.names)}

    def ranges(self) -> dict:
        return {n: [lo, hi] for n, lo, hi in zip(self.names, self.lower, self.upper)}


def _default_scale(name):
    try:
        info = sf.parameter_info(name)
    except sf.ParameterError:
        return "linear"
    return "log" if info.get("transform") == "log" else "linear"


def parameter_space(names=None, *, ranges=None, scales=None, default_names=None) -> _Space:
    """The sampled box: names, ranges [SI] and scales (``"linear"`` or ``"log"``).

    Parameters
    ----------
    names : sequence of str, optional
        Varied parameters.  Default: ``default_names`` plus any other name
        given a range.
    ranges : mapping of str to (float, float), optional
        ``name -> (lower, upper)``; names without one take
        :func:`steerfeel.default_bounds`.
    scales : mapping of str to str, optional
        ``name -> "linear" | "log"``; default log for the parameters the
        identification searches in log coordinates, linear otherwise.
    default_names : sequence of str, optional

    Raises
    ------
    ParameterError
        An unknown or repeated name, a range not ``lower < upper``, a log
        scale on a range that includes 0, or a name with no range.
    """
    ranges = dict(ranges or {})
    scales = dict(scales or {})
    if names is None:
        names = tuple(default_names or ()) + tuple(n for n in ranges if n not in (default_names or ()))
    if isinstance(names, str):
        names = tuple(n.strip() for n in names.split(",") if n.strip())
    names = tuple(names)
    if not names:
        raise sf.ParameterError("give at least one parameter to vary (names / --params)")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise sf.ParameterError(f"parameter '{dup}' is given twice")
    for key, where in ((ranges, "range"), (scales, "scale")):
        extra = [n for n in key if n not in names]
        if extra:
            raise sf.ParameterError(
                f"{where} given for '{extra[0]}', which is not among the varied parameters ({', '.join(names)})"
            )
    defaults = sf.default_bounds()
    lower, upper, scs = [], [], []
    for n in names:
        if n in ranges:
            try:
                lo, hi = (float(v) for v in ranges[n])
            except (TypeError, ValueError):
                raise sf.ParameterError(f"range of '{n}' must be a pair (lower, upper), got {ranges[n]!r}") from None
        elif n in defaults:
            lo, hi = defaults[n]
        else:
            raise sf.ParameterError(f"no range for '{n}': it has no default bounds, give one (--range {n}=LO:HI)")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise sf.ParameterError(f"range of '{n}' must satisfy lower < upper (finite), got ({lo:g}, {hi:g})")
        sc = scales.get(n, _default_scale(n))
        if sc not in ("linear", "log"):
            raise sf.ParameterError(f"scale of '{n}' must be 'linear' or 'log', got {sc!r}")
        if sc == "log" and lo <= 0.0:
            sc = "linear" if n not in scales else sc
            if sc == "log":
                raise sf.ParameterError(f"scale of '{n}' is log but its range [{lo:g}, {hi:g}] includes 0")
        lower.append(lo)
        upper.append(hi)
        scs.append(sc)
    return _Space(names, tuple(lower), tuple(upper), tuple(scs))


# ----------------------------------------------------------------------------
# checkpointed evaluation
# ----------------------------------------------------------------------------


def _derived_seed(seed, k):
    """A nonzero 32-bit seed derived from the user seed (SALib ignores a zero bootstrap seed)."""
    return int(np.random.SeedSequence([int(seed), int(k)]).generate_state(1)[0]) + 1


def _salib_version():
    try:
        from importlib.metadata import version

        return version("SALib")
    except Exception:  # pragma: no cover - metadata missing
        return "unknown"


class _Row:
    """Picklable map function: physical values -> output vector (in ``names`` order)."""

    def __init__(self, evaluator, names):
        self.evaluator = evaluator
        self.names = tuple(names)

    def __call__(self, values):
        out = self.evaluator(values)
        return np.array([out.get(n, math.nan) for n in self.names], float)


def _evaluate(evaluator, space, U, *, engine, checkpoint, resume, spec, block_rows, progress):
    """Outputs of every row of the unit design U, block by block, each block saved atomically."""
    names = tuple(evaluator.output_names)
    n_rows = U.shape[0]
    Y = np.full((n_rows, len(names)), np.nan)
    done = np.zeros(n_rows, bool)
    blocks = [(s, min(s + block_rows, n_rows)) for s in range(0, n_rows, block_rows)]
    ck = None
    if checkpoint is not None:
        ck = Path(checkpoint)
        spec_path = ck / "spec.json"
        if spec_path.exists():
            if not resume:
                raise sf.ParameterError(
                    f"{ck}: holds an analysis already: resume it (resume=True, --resume) or use another directory"
                )
            try:
                old = json.loads(spec_path.read_text())
            except (OSError, ValueError):
                raise sf.DataError(f"{spec_path}: not readable JSON") from None
            new = to_jsonable(spec, nonfinite="null")
            if old != new:
                diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                raise sf.ParameterError(
                    f"{ck}: the checkpoint is of a different analysis (differs in: "
                    f"{', '.join(diff)}); use another directory"
                )
        else:
            try:
                ck.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise sf.SteerfeelError(f"{ck}: cannot create the checkpoint directory ({exc.strerror})") from None
            atomic_write_json(spec_path, to_jsonable(spec, nonfinite="null"), allow_nan=False)
        for i, (s, e) in enumerate(blocks):
            path = ck / f"block_{i:05d}.npz"
            if not path.exists():
                continue
            try:
                with np.load(path) as z:
                    u, y, start = z["U"], z["Y"], int(z["start"])
            except (OSError, ValueError, KeyError):
                continue  # unreadable (should not happen: blocks are written atomically): evaluate again
            if (
                start != s
                or u.shape != (e - s, U.shape[1])
                or not np.array_equal(u, U[s:e])
                or y.shape != (e - s, len(names))
            ):
                raise sf.DataError(f"{path}: block does not match this analysis' sample; use another directory")
            Y[s:e] = y
            done[s:e] = True
    fn = _Row(evaluator, names)
    engine = SerialEngine() if engine is None else engine
    n_done = int(done.sum())
    if progress:
        progress(n_done, n_rows)
    for i, (s, e) in enumerate(blocks):
        if done[s:e].all():
            continue
        rows = space.physical(U[s:e])
        y = np.vstack(engine.map(fn, rows))
        Y[s:e] = y
        if ck is not None:
            block = {"U": U[s:e], "Y": y, "start": np.int64(s)}
            buf = io.BytesIO()
            np.savez(buf, **block)
            atomic_write_bytes(ck / f"block_{i:05d}.npz", buf.getvalue())
        n_done += e - s
        if progress:
            progress(n_done, n_rows)
    return Y


def _evaluate_design(
    evaluator, space, U, *, method, group, n, seed, options, engine, checkpoint, resume, block_rows, progress
):
    """Evaluate the unit design ``U`` of a Sobol' or Morris analysis: ``(Y, spec)``.

    ``spec`` describes the analysis (``method``, the space, ``n``, ``seed``,
    the method's ``options``, ``block_rows``, evaluator, SALib version) and is
    what a checkpoint must match; ``block_rows`` defaults to whole groups of
    ``group`` rows (Saltelli blocks, Morris trajectories), about 256 rows.
    """
    block_rows = group * max(1, math.ceil(256 / group)) if block_rows is None else int(block_rows)
    spec = {
        "method": method,
        "names": list(space.names),
        "ranges": space.ranges(),
        "scales": list(space.scales),
        "n": n,
        "seed": int(seed),
        **options,
        "block_rows": block_rows,
        "evaluator": evaluator.spec() if hasattr(evaluator, "spec") else repr(evaluator),
        "salib": _salib_version(),
    }
    Y = _evaluate(
        evaluator,
        space,
        U,
        engine=engine,
        checkpoint=checkpoint,
        resume=resume,
        spec=spec,
        block_rows=block_rows,
        progress=progress,
    )
    return Y, spec


def _global_analysis(
    method,
    evaluator,
    space,
    U,
    analyse,
    *,
    group,
    n,
    seed,
    unstable,
    conf_level,
    num_resamples,
    min_n,
    options,
    limits,
    note,
    run,
):
    """Evaluate the unit design ``U`` of a Sobol' or Morris analysis and collect its :class:`GlobalSensitivity`.

    Parameters
    ----------
    method : {"sobol", "morris"}
        The analysis.
    evaluator, space, U
        The outputs' evaluator, the sampled box and its unit design.
    analyse : callable
        ``analyse(output, y, n_used, keep) -> (indices, messages)``: the
        indices of one output from its treated values ``y`` (``n_used``
        usable groups, ``keep`` the mask of the groups kept).
    group : int
        Rows per Saltelli block or Morris trajectory.
    n, seed, unstable, conf_level, num_resamples, min_n
        As given to :func:`sobol_analysis` or :func:`morris_analysis`.
    options : dict
        The method's design options (part of the checkpoint's spec and of the settings).
    limits, note : dict
        The method's further warning limits and its note on the sampling, in the settings.
    run : dict
        ``engine``, ``checkpoint``, ``resume``, ``block_rows`` and ``progress``.

    Returns
    -------
    GlobalSensitivity
    """
    Y, spec = _evaluate_design(evaluator, space, U, method=method, group=group, n=n, seed=seed, options=options, **run)
    outputs = tuple(evaluator.output_names)
    indices, per_out, messages = {}, {}, []
    for k, o in enumerate(outputs):
        y, n_used, n_bad, n_drop, keep = _treat(Y[:, k], group, unstable)
        per_out[o] = {"n_rows_nonfinite": n_bad, "n_dropped": n_drop, "n_used": n_used}
        ind, notes = analyse(o, y, n_used, keep)
        indices[o] = {"n_used": n_used, **ind}
        messages += notes
    messages = list(dict.fromkeys(messages))
    _warn(messages)
    unst = {
        "rule": _rule_text(unstable, group, method),
        "rule_name": unstable,
        "n_rows_nonfinite": int(np.sum(~np.all(np.isfinite(Y), axis=1))),
        "per_output": per_out,
    }
    settings = {
        "conf_level": conf_level,
        "num_resamples": int(num_resamples),
        **options,
        "min_n": int(min_n),
        **limits,
        "evaluator": spec["evaluator"],
        "salib": spec["salib"],
        **note,
    }
    return GlobalSensitivity(
        method=method,
        names=space.names,
        ranges=space.ranges(),
        scales=dict(zip(space.names, space.scales)),
        outputs=outputs,
        units=dict(getattr(evaluator, "units", {})),
        n=n,
        n_evaluations=int(U.shape[0]),
        seed=int(seed),
        indices=indices,
        unstable=unst,
        warnings=tuple(messages),
        settings=settings,
    )


def _treat(y, group, rule):
    """Apply the unstable rule to one output: (values used, n groups kept, n rows non-finite, n groups dropped)."""
    bad = ~np.isfinite(y)
    n_bad = int(bad.sum())
    G = y.reshape(-1, group)
    if rule == "drop":
        keep = np.all(np.isfinite(G), axis=1)
        return G[keep].ravel(), int(keep.sum()), n_bad, int((~keep).sum()), keep
    fin = y[~bad]
    if fin.size == 0:
        return y[:0], 0, n_bad, G.shape[0], np.zeros(G.shape[0], bool)
    yc = y.copy()
    yc[np.isneginf(y)] = fin.min()
    yc[bad & ~np.isneginf(y)] = fin.max()
    return yc, G.shape[0], n_bad, 0, np.ones(G.shape[0], bool)


def _rule_text(rule, group, method):
    unit = "Saltelli block" if method == "sobol" else "Morris trajectory"
    if rule == "drop":
        return (
            f"drop: every {unit} ({group} rows) containing a non-finite value of an output (an unstable closed "
            f"loop) is left out of that output's indices; the indices then describe the retained samples "
            f"(approximately the stable part of the box)"
        )
    return (
        f"clip: non-finite values of an output (an unstable closed loop) are replaced by the largest finite "
        f"value of that output in the sample (-inf by the smallest); every {unit} is kept"
    )


def _check_common(n, seed, unstable, conf_level, num_resamples):
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise sf.ParameterError(f"n: expected an integer >= 2, got {n!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise sf.ParameterError(f"seed: expected a non-negative integer, got {seed!r}")
    if unstable not in UNSTABLE_RULES:
        raise sf.ParameterError(f"unstable: expected one of {', '.join(UNSTABLE_RULES)}, got {unstable!r}")
    if not 0.0 < conf_level < 1.0:
        raise sf.ParameterError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    if isinstance(num_resamples, bool) or not isinstance(num_resamples, (int, np.integer)) or num_resamples < 10:
        raise sf.ParameterError(f"num_resamples: expected an integer >= 10, got {num_resamples!r}")


def _space_for(evaluator, names, ranges, scales):
    check_names = getattr(evaluator, "check_names", None)
    if check_names is not None:
        given = (names.split(",") if isinstance(names, str) else list(names or ())) + list(ranges or {})
        check_names([n.strip() for n in given if n.strip()])
    space = parameter_space(
        names, ranges=ranges, scales=scales, default_names=getattr(evaluator, "default_names", None)
    )
    check = getattr(evaluator, "check_ranges", None)
    if check is not None:
        check(dict(zip(space.names, zip(space.lower, space.upper))))
    return space


# ----------------------------------------------------------------------------
# global results
# ----------------------------------------------------------------------------


def _nan_for_none(value):
    """``value`` (a number or nested lists of them, as JSON holds them) with ``None`` as NaN."""
    if value is None:
        return math.nan
    if isinstance(value, (list, tuple)):
        return [_nan_for_none(v) for v in value]
    return value


def _result_fields(data, required, kind):
    if not isinstance(data, dict):
        raise sf.DataError(f"{kind} sensitivity result: expected a dict, got {type(data).__name__}")
    missing = [k for k in required if k not in data]
    if missing:
        raise sf.DataError(f"{kind} sensitivity result: field '{missing[0]}' missing")
    return data


def sensitivity_from_dict(data):
    """The typed result of a ``sensitivity.json``: Sobol'/Morris, local or identifiability.

    Parameters
    ----------
    data : dict
        What :meth:`GlobalSensitivity.to_dict`, :meth:`LocalSensitivity.to_dict`
        or :meth:`Identifiability.to_dict` wrote.

    Returns
    -------
    GlobalSensitivity or LocalSensitivity or Identifiability

    Raises
    ------
    steerfeel.DataError
        If it is none of them.
    """
    if not isinstance(data, dict):
        raise sf.DataError(f"sensitivity result: expected a dict, got {type(data).__name__}")
    if "method" in data:
        return GlobalSensitivity.from_dict(data)
    if "eigenvectors" in data:
        return Identifiability.from_dict(data)
    if "sensitivity" in data:
        return LocalSensitivity.from_dict(data)
    raise sf.DataError("not a sensitivity result (no Sobol', Morris, local or identifiability fields)")


@dataclass(frozen=True)
class GlobalSensitivity:
    """Result of :func:`sobol_analysis` or :func:`morris_analysis`.

    Attributes
    ----------
    method : str
        ``"sobol"`` or ``"morris"``.
    names : tuple of str
        Varied parameters.
    ranges : dict
        ``name -> [lower, upper]`` [SI].
    scales : dict
        ``name -> "linear" | "log"`` (uniform or log-uniform sampling).
    outputs : tuple of str
    units : dict
        Output -> unit.
    n : int
        Base samples (Sobol') or trajectories (Morris) requested.
    n_evaluations : int
        Model evaluations (rows of the design).
    seed : int
    indices : dict
        Output -> ``{"S1", "S1_conf", "ST", "ST_conf"[, "S2", "S2_conf"],
        "sum_S1", "sum_S1_conf", "n_used"}`` (Sobol') or ``{"mu", "mu_star",
        "mu_star_conf", "sigma", "n_used"}`` (Morris); lists in the order of
        ``names``; ``n_used`` counts the blocks / trajectories used.
    unstable : dict
        ``rule`` (the rule, stated), ``n_rows_nonfinite`` (rows with any
        non-finite output), and per output ``n_rows_nonfinite`` and
        ``n_dropped`` (blocks / trajectories left out).
    warnings : tuple of str
        Why the sample is too small for the intervals (empty if it is not).
    settings : dict
        ``conf_level``, ``num_resamples``, ``second_order`` / ``num_levels``,
        the evaluator's description and the SALib version.
    """

    method: str
    names: tuple
    ranges: dict
    scales: dict
    outputs: tuple
    units: dict
    n: int
    n_evaluations: int
    seed: int
    indices: dict
    unstable: dict
    warnings: tuple = ()
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (non-finite numbers as None)."""
        return to_jsonable(
            {
                "method": self.method,
                "names": list(self.names),
                "ranges": self.ranges,
                "scales": self.scales,
                "outputs": list(self.outputs),
                "units": self.units,
                "n": self.n,
                "n_evaluations": self.n_evaluations,
                "seed": self.seed,
                "indices": self.indices,
                "unstable": self.unstable,
                "warnings": list(self.warnings),
                "settings": self.settings,
            },
            nonfinite="null",
        )

    @classmethod
    def from_dict(cls, data) -> GlobalSensitivity:
        """The result of a :meth:`to_dict` (a ``sensitivity.json``); ``None`` numbers become NaN.

        Raises
        ------
        steerfeel.DataError
            If a field is missing or the method is not ``sobol``/``morris``.
        """
        d = _result_fields(data, ("method", "names", "ranges", "scales", "outputs", "n", "indices"), "global")
        if d["method"] not in ("sobol", "morris"):
            raise sf.DataError(f"global sensitivity result: unknown method {d['method']!r}")
        return cls(
            method=str(d["method"]),
            names=tuple(d["names"]),
            ranges={k: list(v) for k, v in d["ranges"].items()},
            scales=dict(d["scales"]),
            outputs=tuple(d["outputs"]),
            units=dict(d.get("units") or {}),
            n=int(d["n"]),
            n_evaluations=int(d.get("n_evaluations") or 0),
            seed=d.get("seed"),
            indices={o: {k: _nan_for_none(v) for k, v in ind.items()} for o, ind in d["indices"].items()},
            unstable=dict(d.get("unstable") or {}),
            warnings=tuple(d.get("warnings") or ()),
            settings=dict(d.get("settings") or {}),
        )

    def write_json(self, path) -> None:
        """Write :meth:`to_dict` as JSON, atomically."""
        atomic_write_json(path, to_jsonable(self.to_dict(), nonfinite="null"), allow_nan=False)

    def _columns(self):
        if self.method == "sobol":
            return ("S1", "S1_conf", "ST", "ST_conf")
        return _MORRIS_INDICES

    def csv_rows(self) -> list:
        """Rows ``output, parameter, <indices...>, n_used`` (header first)."""
        cols = self._columns()
        rows = [("output", "parameter") + cols + ("n_used",)]
        for o in self.outputs:
            ind = self.indices[o]
            for j, n in enumerate(self.names):
                rows.append((o, n) + tuple(ind[c][j] for c in cols) + (ind["n_used"],))
        return rows

    def write_csv(self, path) -> None:
        """Write :meth:`csv_rows` as CSV, atomically (empty fields for undefined values)."""
        rows = [[v if isinstance(v, str) else float(v) for v in r] for r in self.csv_rows()]
        write_csv(path, rows[0], rows[1:], nonfinite="")

    def table(self, *, with_warnings: bool = True) -> str:
        """Short plain-text table of the indices per output, with the unstable count and rule (and the warnings)."""
        lines = []
        w = max(len(n) for n in self.names)
        for o in self.outputs:
            ind = self.indices[o]
            unit = self.units.get(o, "")
            lines.append(
                f"{o}"
                + (f" [{unit}]" if unit and unit != "-" else "")
                + f": {ind['n_used']} of {self.n} {'blocks' if self.method == 'sobol' else 'trajectories'} used"
            )
            if self.method == "sobol":
                lines.append(f"  {'parameter'.ljust(w)}  {'S1':>16}  {'ST':>16}")
                for j, n in enumerate(self.names):
                    lines.append(
                        f"  {n.ljust(w)}  {_pm(ind['S1'][j], ind['S1_conf'][j]):>16}  "
                        f"{_pm(ind['ST'][j], ind['ST_conf'][j]):>16}"
                    )
                lines.append(f"  {'sum S1'.ljust(w)}  {_pm(ind['sum_S1'], ind['sum_S1_conf']):>16}")
            else:
                lines.append(f"  {'parameter'.ljust(w)}  {'mu*':>20}  {'sigma':>10}  {'mu':>10}")
                for j, n in enumerate(self.names):
                    lines.append(
                        f"  {n.ljust(w)}  {_pm(ind['mu_star'][j], ind['mu_star_conf'][j], 4):>20}  "
                        f"{_g(ind['sigma'][j]):>10}  {_g(ind['mu'][j]):>10}"
                    )
        lines.append(
            f"unstable samples: {self.unstable['n_rows_nonfinite']} of {self.n_evaluations} rows; "
            f"rule: {self.unstable['rule'].split(':')[0]}"
        )
        if with_warnings:
            lines += [f"warning: {wmsg}" for wmsg in self.warnings]
        elif self.warnings:
            lines.append(f"{len(self.warnings)} warning(s) on the sample size (stderr, and 'warnings' in the JSON)")
        return "\n".join(lines)


def _g(v, digits=4):
    return "nan" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def _pm(v, c, digits=None):
    """``v ± c``: fixed 3 decimals (indices in [0, 1]) or, with ``digits``, that many significant figures."""
    if v is None or not math.isfinite(v):
        return "nan"
    return f"{v:.3f} ± {c:.3f}" if digits is None else f"{_g(v, digits)} ± {_g(c, 2)}"


def _warn(messages):
    for m in messages:
        warnings.warn(m, SensitivityWarning, stacklevel=3)


def _salib_quiet(fn, *args, **kwargs):
    """Call SALib, turning its warnings (e.g. a constant output) into strings."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    return out, [" ".join(str(w.message).split()) for w in caught]


def sobol_analysis(
    evaluator,
    *,
    names=None,
    ranges=None,
    scales=None,
    n=256,
    seed=0,
    second_order=False,
    unstable="drop",
    conf_level=0.95,
    num_resamples=200,
    engine=None,
    checkpoint=None,
    resume=False,
    block_rows=None,
    progress=None,
    min_n=MIN_SOBOL_N,
    max_conf=MAX_CONF,
) -> GlobalSensitivity:
    """Sobol' first- and total-order indices with bootstrap intervals, from Saltelli sampling.

    The design is SALib's Saltelli extension of a scrambled Sobol' sequence
    (``N (D + 2)`` rows, ``N (2 D + 2)`` with second order), the estimators
    those of Saltelli et al. 2010 [2]_ as implemented by SALib [6]_, the
    intervals bootstrap percentiles over base samples at ``conf_level``.
    The bootstrap of ``sum S1`` resamples the base samples exactly as SALib
    does for each index.

    Parameters
    ----------
    evaluator : ModelOutputs or FunctionOutputs
        Picklable map ``{name: value} -> {output: value}`` with
        ``output_names`` (and ``spec()`` for checkpoints).
    names, ranges, scales
        The sampled box, see :func:`parameter_space`.
    n : int
        Base samples N, a power of 2 (balance of the Sobol' sequence).
    seed : int
        The one user seed (sequence scrambling and bootstrap).
    second_order : bool
        Also second-order indices ``S2`` (twice the evaluations).
    unstable : {"drop", "clip"}
        Treatment of non-finite outputs (module docstring).
    conf_level : float
        Level of the intervals (default 0.95).
    num_resamples : int
        Bootstrap resamples.
    engine : identification.engine.parallel.Engine, optional
        Parallel map (default serial in this process).
    checkpoint : path, optional
        Directory of the evaluated blocks (``block_#####.npz``, written
        atomically) and ``spec.json``.
    resume : bool
        Continue from the blocks in ``checkpoint``; the indices equal those of
        an uninterrupted run.
    block_rows : int, optional
        Rows per saved block (default: whole Saltelli blocks, about 256 rows).
    progress : callable, optional
        ``progress(rows_done, rows_total)``.
    min_n, max_conf : int, float
        Warning rules: fewer than ``min_n`` usable blocks for an output, an
        interval half-width above ``max_conf``, or an interval of the
        largest total index wider than the index itself.

    Returns
    -------
    GlobalSensitivity
    """
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    _check_common(n, seed, unstable, conf_level, num_resamples)
    n = int(n)
    if n & (n - 1):
        raise sf.ParameterError(f"n: the Sobol' sequence needs a power of 2, got {n} (e.g. {1 << n.bit_length()})")
    space = _space_for(evaluator, names, ranges, scales)
    D = len(space.names)
    group = 2 * D + 2 if second_order else D + 2
    problem = space.problem()
    U, _ = _salib_quiet(
        sobol_sample.sample,
        problem,
        n,
        calc_second_order=bool(second_order),
        scramble=True,
        seed=_derived_seed(seed, 1),
    )
    boot_seed = _derived_seed(seed, 2)

    def analyse(o, y, n_used, keep):
        nan = [math.nan] * D
        if n_used < 2 or np.ptp(y) <= 0.0:
            ind = dict(S1=nan, S1_conf=nan, ST=nan, ST_conf=nan, sum_S1=math.nan, sum_S1_conf=math.nan)
            if second_order:
                ind.update(S2=[nan] * D, S2_conf=[nan] * D)
            return ind, [f"{o}: no indices ({n_used} usable blocks" + (", constant output)" if n_used >= 2 else ")")]
        Si, notes = _salib_quiet(
            sobol_analyze.analyze,
            problem,
            y,
            calc_second_order=bool(second_order),
            num_resamples=int(num_resamples),
            conf_level=float(conf_level),
            seed=boot_seed,
        )
        ind = dict(
            S1=[float(v) for v in Si["S1"]],
            S1_conf=[float(v) for v in Si["S1_conf"]],
            ST=[float(v) for v in Si["ST"]],
            ST_conf=[float(v) for v in Si["ST_conf"]],
        )
        if second_order:
            ind.update(S2=np.asarray(Si["S2"], float).tolist(), S2_conf=np.asarray(Si["S2_conf"], float).tolist())
        s, c = _sum_s1(y, D, n_used, second_order, int(num_resamples), float(conf_level), boot_seed)
        ind.update(sum_S1=s, sum_S1_conf=c)
        return ind, [f"{o}: SALib: {m}" for m in notes] + _sobol_too_small(o, ind, n_used, min_n, max_conf)

    run = dict(engine=engine, checkpoint=checkpoint, resume=resume, block_rows=block_rows, progress=progress)
    common = dict(n=n, seed=seed, unstable=unstable, conf_level=conf_level, num_resamples=num_resamples, min_n=min_n)
    options, limits = {"second_order": bool(second_order)}, {"max_conf": float(max_conf)}
    note = {"sampling": _SOBOL_SAMPLING}
    return _global_analysis(
        "sobol", evaluator, space, U, analyse, group=group, options=options, limits=limits, note=note, run=run, **common
    )


def _sum_s1(y, D, N, second_order, num_resamples, conf_level, seed):
    """sum_j S1_j and its bootstrap interval, resampling base samples exactly as SALib's analyze."""
    from SALib.analyze.sobol import first_order, separate_output_values
    from scipy.stats import norm

    y = (y - y.mean()) / y.std()
    A, B, AB, _ = separate_output_values(y, D, N, second_order)
    total = float(sum(first_order(A, AB[:, j], B) for j in range(D)))
    r = np.random.default_rng(seed).integers(N, size=(N, num_resamples))
    boot = sum(first_order(A[r], AB[r, j], B[r]) for j in range(D))
    return total, float(norm.ppf(0.5 + conf_level / 2) * np.std(boot, ddof=1))


def _sobol_too_small(o, ind, n_used, min_n, max_conf):
    out = []
    if n_used < min_n:
        out.append(f"{o}: only {n_used} usable Saltelli blocks (< {min_n}): the intervals are unreliable; increase n")
    widest = max(max(ind["S1_conf"]), max(ind["ST_conf"]))
    if widest > max_conf:
        out.append(f"{o}: an index interval is ±{widest:.3f} wide (> ±{max_conf:g}): increase n")
    j = int(np.nanargmax(ind["ST"]))
    if ind["ST_conf"][j] >= abs(ind["ST"][j]):
        out.append(
            f"{o}: the largest total index ({ind['ST'][j]:.3f}) is smaller than its interval "
            f"(±{ind['ST_conf'][j]:.3f}): increase n"
        )
    return out


def morris_analysis(
    evaluator,
    *,
    names=None,
    ranges=None,
    scales=None,
    n=20,
    num_levels=4,
    seed=0,
    unstable="drop",
    conf_level=0.95,
    num_resamples=200,
    engine=None,
    checkpoint=None,
    resume=False,
    block_rows=None,
    progress=None,
    min_n=MIN_MORRIS_TRAJECTORIES,
) -> GlobalSensitivity:
    """Morris elementary-effects screening [4]_ with ``mu*`` [5]_ and bootstrap intervals on ``mu*``.

    ``n`` trajectories of ``D + 1`` rows on a ``num_levels`` grid of the unit
    hypercube (SALib's sampler, seeded), mapped onto the ranges: the
    elementary effects are output changes per whole range of a parameter
    (whole log range for log-scaled ones), in the output's unit.

    Parameters
    ----------
    evaluator, names, ranges, scales, seed, unstable, conf_level, num_resamples, engine, checkpoint, resume,
    block_rows, progress
        As for :func:`sobol_analysis` (a trajectory takes the place of a
        Saltelli block).
    n : int
        Number of trajectories.
    num_levels : int
        Grid levels (even; default 4).
    min_n : int
        Fewer usable trajectories for an output than this gives a warning;
        so does an interval on the largest ``mu*`` wider than ``mu*`` itself.

    Returns
    -------
    GlobalSensitivity
    """
    from SALib.analyze import morris as morris_analyze
    from SALib.sample import morris as morris_sample

    _check_common(n, seed, unstable, conf_level, num_resamples)
    if (
        isinstance(num_levels, bool)
        or not isinstance(num_levels, (int, np.integer))
        or num_levels < 2
        or num_levels % 2
    ):
        raise sf.ParameterError(f"num_levels: expected an even integer >= 2, got {num_levels!r}")
    n = int(n)
    space = _space_for(evaluator, names, ranges, scales)
    D = len(space.names)
    group = D + 1
    problem = space.problem()
    U, _ = _salib_quiet(morris_sample.sample, problem, n, num_levels=int(num_levels), seed=_derived_seed(seed, 3))
    boot_seed = _derived_seed(seed, 4)

    def analyse(o, y, n_used, keep):
        if n_used < 2:
            return {c: [math.nan] * D for c in _MORRIS_INDICES}, [f"{o}: no indices ({n_used} usable trajectories)"]
        X = U.reshape(-1, group, D)[keep].reshape(-1, D)
        Si, notes = _salib_quiet(
            morris_analyze.analyze,
            problem,
            X,
            y,
            num_resamples=int(num_resamples),
            conf_level=float(conf_level),
            num_levels=int(num_levels),
            seed=boot_seed,
        )
        messages = [f"{o}: SALib: {m}" for m in notes]
        ind = {c: [float(v) for v in np.asarray(Si[c], float)] for c in _MORRIS_INDICES}
        if n_used < min_n:
            messages.append(
                f"{o}: only {n_used} usable trajectories (< {min_n}): the intervals are unreliable; increase n"
            )
        j = int(np.nanargmax(ind["mu_star"]))
        if ind["mu_star_conf"][j] >= ind["mu_star"][j] > 0:
            messages.append(
                f"{o}: the largest mu* ({_g(ind['mu_star'][j])}) is smaller than its interval "
                f"(±{_g(ind['mu_star_conf'][j])}): increase n"
            )
        return ind, messages

    run = dict(engine=engine, checkpoint=checkpoint, resume=resume, block_rows=block_rows, progress=progress)
    common = dict(n=n, seed=seed, unstable=unstable, conf_level=conf_level, num_resamples=num_resamples, min_n=min_n)
    options, note = {"num_levels": int(num_levels)}, {"effects": _MORRIS_EFFECTS}
    return _global_analysis(
        "morris", evaluator, space, U, analyse, group=group, options=options, limits={}, note=note, run=run, **common
    )


# ----------------------------------------------------------------------------
# local sensitivities
# ----------------------------------------------------------------------------


def _normalisation(name, value, bounds):
    """("log", None) for a positive parameter, ("width", w) for one whose range includes 0."""
    if name == "tau_r":
        raise sf.ParameterError(
            "tau_r is rounded to whole samples: the outputs are piecewise constant in it (no derivative)"
        )
    lo_hi = bounds.get(name) if bounds else None
    if lo_hi is None:
        lo_hi = sf.default_bounds().get(name)
    if lo_hi is not None and float(lo_hi[0]) <= 0.0:
        w = float(lo_hi[1]) - float(lo_hi[0])
        if not w > 0:
            raise sf.ParameterError(f"bounds of '{name}' must satisfy lower < upper, got {tuple(lo_hi)}")
        return "width", w
    if not value > 0:
        raise sf.ParameterError(
            f"parameter '{name}' = {value!r}: log normalisation needs a positive value (give bounds that include 0)"
        )
    return "log", None


def _domain(name, value, norm, width, trials):
    """Interval (a, b) of the normalised coordinate s around 0 on which the outputs are smooth."""
    a, b = -math.inf, math.inf
    if name in _DELAYS:  # Catmull-Rom pieces between multiples of dt: smooth inside one piece
        for t in trials:
            k = math.floor(value / t.dt + 1e-9)
            lo_x, hi_x = k * t.dt, (k + 1) * t.dt
            if norm == "log":
                a, b = max(a, math.log(lo_x / value)), min(b, math.log(hi_x / value))
            else:
                a, b = max(a, (lo_x - value) / width), min(b, (hi_x - value) / width)
    if norm == "width" and name != "t_s":  # k_r >= 0; any other parameter > 0
        a = max(a, -value / width * (1.0 if name == "k_r" else 0.999))
    return min(a, 0.0), max(b, 0.0)


def _point(name, value, norm, width, s):
    return value * math.exp(s) if norm == "log" else value + s * width


@dataclass(frozen=True)
class LocalSensitivity:
    """Normalised local derivatives at one parameter set (:func:`local_sensitivities`).

    Attributes
    ----------
    names : tuple of str
        Parameters (rows).
    outputs : tuple of str
        Outputs (columns).
    values : dict
        Parameter values [SI] at the point.
    output_values : dict
        Outputs at the point.
    normalisation : dict
        ``name -> "log"`` (derivative with respect to ``log x``: output
        change per relative change) or ``"width W"`` (derivative times the
        bound width W: output change across the whole range, linearised).
    sensitivity : ndarray, shape (n_names, n_outputs)
        The Richardson-extrapolated normalised derivative [output unit].
    coarse, fine : ndarray
        The two difference quotients (steps ``h`` and ``h/2``).
    agreement : ndarray
        ``|coarse - fine| / |sensitivity|``.
    steps : dict
        ``name -> (h, h/2)`` in the normalised coordinate.
    stencil : dict
        ``name -> "central" | "forward" | "backward"``.
    significant : ndarray of bool
        ``|sensitivity| >= 1e-3 * max over parameters`` per output (and every
        non-finite one, e.g. next to an unstable loop).
    """

    names: tuple
    outputs: tuple
    values: dict
    output_values: dict
    normalisation: dict
    sensitivity: np.ndarray
    coarse: np.ndarray
    fine: np.ndarray
    agreement: np.ndarray
    steps: dict
    stencil: dict
    significant: np.ndarray
    units: dict = field(default_factory=dict)

    @property
    def max_disagreement(self) -> float:
        """Largest relative step-size disagreement over the significant sensitivities."""
        a = self.agreement[self.significant]
        return float(np.max(a)) if a.size else 0.0

    def to_dict(self) -> dict:
        """Plain JSON-ready dict."""
        return to_jsonable(
            {
                "names": list(self.names),
                "outputs": list(self.outputs),
                "values": self.values,
                "output_values": self.output_values,
                "normalisation": self.normalisation,
                "units": self.units,
                "sensitivity": self.sensitivity,
                "coarse": self.coarse,
                "fine": self.fine,
                "agreement": self.agreement,
                "steps": self.steps,
                "stencil": self.stencil,
                "significant": self.significant,
                "max_disagreement": self.max_disagreement,
            },
            nonfinite="null",
        )

    @classmethod
    def from_dict(cls, data) -> LocalSensitivity:
        """The result of a :meth:`to_dict` (a ``sensitivity.json``); ``None`` numbers become NaN.

        Raises
        ------
        steerfeel.DataError
            If a field is missing.
        """
        d = _result_fields(data, ("names", "outputs", "normalisation", "sensitivity"), "local")
        shape = (len(d["names"]), len(d["outputs"]))

        def matrix(key):
            return np.array(_nan_for_none(d.get(key) or np.full(shape, math.nan).tolist()), float).reshape(shape)

        return cls(
            names=tuple(d["names"]),
            outputs=tuple(d["outputs"]),
            values=dict(d.get("values") or {}),
            output_values={k: _nan_for_none(v) for k, v in (d.get("output_values") or {}).items()},
            normalisation=dict(d["normalisation"]),
            sensitivity=matrix("sensitivity"),
            coarse=matrix("coarse"),
            fine=matrix("fine"),
            agreement=matrix("agreement"),
            steps={k: tuple(v) for k, v in (d.get("steps") or {}).items()},
            stencil=dict(d.get("stencil") or {}),
            significant=np.array(d.get("significant") or np.zeros(shape, bool).tolist(), bool).reshape(shape),
            units=dict(d.get("units") or {}),
        )

    def write_json(self, path) -> None:
        atomic_write_json(path, to_jsonable(self.to_dict(), nonfinite="null"), allow_nan=False)

    def write_csv(self, path) -> None:
        """Long CSV: parameter, normalisation, output, sensitivity, coarse, fine, agreement, h."""
        header = ["parameter", "normalisation", "output", "sensitivity", "coarse", "fine", "agreement", "step"]
        rows = [
            [
                n,
                self.normalisation[n],
                o,
                *(
                    float(v)
                    for v in (
                        self.sensitivity[i, k],
                        self.coarse[i, k],
                        self.fine[i, k],
                        self.agreement[i, k],
                        self.steps[n][0],
                    )
                ),
            ]
            for i, n in enumerate(self.names)
            for k, o in enumerate(self.outputs)
        ]
        write_csv(path, header, rows, nonfinite="")

    def table(self) -> str:
        """Plain-text table: sensitivities per parameter and output (agreement in brackets)."""
        w = max(len(n) for n in self.names)
        head = f"  {'parameter'.ljust(w)}  {'norm.':>9}  " + "  ".join(f"{o:>22}" for o in self.outputs)
        lines = [head]
        for i, n in enumerate(self.names):
            cells = [f"{self.sensitivity[i, k]: .4e} ({self.agreement[i, k]:.0e})" for k in range(len(self.outputs))]
            lines.append(
                f"  {n.ljust(w)}  {self.normalisation[n].split()[0]:>9}  " + "  ".join(f"{c:>22}" for c in cells)
            )
        lines.append(f"largest step-size disagreement of the significant sensitivities: {self.max_disagreement:.1e}")
        return "\n".join(lines)


def local_sensitivities(
    params,
    trial,
    *,
    outputs=DEFAULT_OUTPUTS,
    names=None,
    bounds=None,
    targets=None,
    component="total",
    omega=None,
    step=0.005,
    n_steps=4,
    max_steps=12,
    rtol=1e-5,
    engine=None,
) -> LocalSensitivity:
    """Normalised derivatives of the outputs at one parameter set, with a Richardson check.

    For a positive parameter the derivative is taken with respect to
    ``log x`` (``x d/dx``: output change per relative change); for a
    parameter whose bounds include 0 (``k_r``, ``t_s`` with
    :func:`steerfeel.default_bounds`) it is ``d/dx`` times the bound width.
    Each is a second-order difference quotient (central; one-sided
    three-point where the parameter sits at the edge of its domain, e.g.
    ``k_r = 0``) at steps ``h_k = step / 2^k`` in that normalised
    coordinate, first for ``k < n_steps``.  Per parameter the pair of
    consecutive steps ``(h, h/2)`` whose quotients agree best (worst case
    over the significant outputs) is kept; while that best agreement is
    worse than ``rtol`` and still improving at the smallest pair, the step
    is halved again (up to ``max_steps`` sizes): the truncation error
    falls as ``h^2`` until rounding takes over.  The result is the
    Richardson extrapolation ``(4 D(h/2) - D(h)) / 3`` [9]_ and
    ``agreement`` the relative difference of the two quotients.  Steps of
    the delays ``tau_vi``, ``tau_theta_a`` stay inside one Catmull-Rom
    piece (between multiples of ``dt``), where the model is smooth;
    ``tau_r`` (whole samples) has no derivative.

    A sensitivity is *significant* when it is at least 1e-3 of the largest
    one of its output (over the parameters).

    Parameters
    ----------
    params : steerfeel.DriverParams
        The point.
    trial : int, steerfeel.Trial or sequence of them
    outputs : sequence of str
        Quantities of :data:`OUTPUT_QUANTITIES`.
    names : sequence of str, optional
        Parameters (default the eleven identified ones).
    bounds : mapping, optional
        Ranges deciding the normalisation (default
        :func:`steerfeel.default_bounds`).
    targets : sequence of TrialTarget, optional
        Data set of the ``cost`` output.
    component : {"total", "forced", "noise"}
    omega : sequence of float, optional
        Frequencies of the ``driver_mag`` output [rad/s].
    step : float
        Largest step in the normalised coordinate (default 0.005).
    n_steps : int
        Step sizes tried first (>= 2; default 4: 0.005 ... 0.000625).
    max_steps : int
        Most step sizes per parameter (default 12: down to about 2.4e-6).
    rtol : float
        Agreement below which no smaller step is tried (default 1e-5).
    engine : Engine, optional
        Parallel map of the model evaluations.

    Returns
    -------
    LocalSensitivity

    Raises
    ------
    UnstableClosedLoop
        If the loop is unstable at ``params`` (no derivative of a stationary value).
    """
    trials = (trial,) if isinstance(trial, (int, sf.Trial)) else tuple(trial)
    ev = ModelOutputs(trials, outputs=outputs, base=params, targets=targets, component=component, omega=omega)
    names = tuple(sf.IDENTIFIED if names is None else ((names,) if isinstance(names, str) else names))
    if not names:
        raise sf.ParameterError("names: give at least one parameter")
    if not (isinstance(n_steps, int) and isinstance(max_steps, int) and 2 <= n_steps <= max_steps):
        raise sf.ParameterError(
            f"n_steps, max_steps: expected integers 2 <= n_steps <= max_steps, got {n_steps!r}, {max_steps!r}"
        )
    if not (0.0 < step <= 0.5):
        raise sf.ParameterError(f"step must lie in (0, 0.5], got {step!r}")
    for n in names:
        sf.parameter_info(n)
    values = {n: float(getattr(params, n)) for n in names}
    base_out = ev({})
    if not all(math.isfinite(base_out[o]) for o in ev.output_names if not o.startswith("margin")):
        raise sf.UnstableClosedLoop("local sensitivities: the closed loop is unstable at the given parameters")
    f0 = np.array([base_out[o] for o in ev.output_names])
    no = len(ev.output_names)
    runner = SerialEngine() if engine is None else engine
    row = _Row(ev, ev.output_names)
    norms, plan = {}, {}
    for n in names:
        norm, width = _normalisation(n, values[n], bounds)
        norms[n] = (norm, width)
        a, b = _domain(n, values[n], norm, width, ev.trials)
        room = min(-a, b)
        if room >= step / 4:
            h0, kind = min(step, room), "central"
        else:
            kind = "forward" if b >= -a else "backward"
            h0 = min(step, (b if kind == "forward" else -a) / 2.0)
            if not h0 > 0:
                raise sf.ParameterError(f"parameter '{n}' = {values[n]!r}: no room for a difference step")
        plan[n] = {"kind": kind, "norm": norm, "width": width, "hs": [h0 / 2**k for k in range(n_steps)], "f": {}}

    def offsets(pl, h):
        if pl["kind"] == "central":
            return (h, -h)
        sg = 1.0 if pl["kind"] == "forward" else -1.0
        return (sg * h, sg * 2 * h)

    def evaluate_missing():
        jobs = []
        for n in names:
            pl = plan[n]
            for h in pl["hs"]:
                for off in offsets(pl, h):
                    if off not in pl["f"]:
                        pl["f"][off] = None
                        jobs.append((n, off))
        if jobs:
            res = runner.map(
                row, [{n: _point(n, values[n], plan[n]["norm"], plan[n]["width"], off)} for n, off in jobs]
            )
            for (n, off), y in zip(jobs, res):
                plan[n]["f"][off] = y

    def quotients(pl):
        Dq = np.empty((len(pl["hs"]), no))
        for k, h in enumerate(pl["hs"]):
            a, b = offsets(pl, h)
            if pl["kind"] == "central":
                Dq[k] = (pl["f"][a] - pl["f"][b]) / (2 * h)
            else:
                sg = 1.0 if pl["kind"] == "forward" else -1.0
                Dq[k] = sg * (-3 * f0 + 4 * pl["f"][a] - pl["f"][b]) / (2 * h)
        with np.errstate(invalid="ignore", divide="ignore"):
            R = (4 * Dq[1:] - Dq[:-1]) / 3.0
            agree = np.abs(Dq[:-1] - Dq[1:]) / np.maximum(np.abs(R), _TINY)
        return Dq, R, agree

    while True:
        evaluate_missing()
        q = {n: quotients(plan[n]) for n in names}
        with np.errstate(invalid="ignore"):
            rough = np.array([np.abs(q[n][0][1]) for n in names])  # quotient at the second step
            scale = np.nanmax(rough, axis=0)
            sig_rough = rough >= 1e-3 * scale
        choice, refine = {}, False
        for i, n in enumerate(names):
            mask = sig_rough[i] if sig_rough[i].any() else np.ones(no, bool)
            worst = []
            for k in range(q[n][2].shape[0]):
                vals = q[n][2][k][mask]
                worst.append(float(np.max(vals)) if np.all(np.isfinite(vals)) else math.inf)
            k = int(np.argmin(worst))
            choice[n] = k
            last = len(worst) - 1
            if worst[k] > rtol and k == last and len(plan[n]["hs"]) < max_steps and math.isfinite(worst[k]):
                plan[n]["hs"].append(plan[n]["hs"][-1] / 2.0)
                refine = True
        if not refine:
            break
    sens = np.full((len(names), no), np.nan)
    coarse, fine, agreement = sens.copy(), sens.copy(), sens.copy()
    steps, stencil = {}, {}
    for i, n in enumerate(names):
        Dq, R, agree = q[n]
        k = choice[n]
        sens[i], coarse[i], fine[i], agreement[i] = R[k], Dq[k], Dq[k + 1], agree[k]
        steps[n] = (plan[n]["hs"][k], plan[n]["hs"][k + 1])
        stencil[n] = plan[n]["kind"]
    with np.errstate(invalid="ignore"):
        big = np.nanmax(np.abs(sens), axis=0)
        # a non-finite derivative (an unstable neighbour) counts as significant, so that it shows
        significant = (np.abs(sens) >= 1e-3 * big) | ~np.isfinite(sens)
    normalisation = {n: ("log" if norms[n][0] == "log" else f"width {norms[n][1]:g}") for n in names}
    return LocalSensitivity(
        names=names,
        outputs=ev.output_names,
        values=values,
        output_values=base_out,
        normalisation=normalisation,
        sensitivity=sens,
        coarse=coarse,
        fine=fine,
        agreement=agreement,
        steps=steps,
        stencil=stencil,
        significant=significant,
        units=dict(ev.units),
    )


# ----------------------------------------------------------------------------
# identifiability
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Identifiability:
    """Eigen-analysis of the normalised Fisher information (:func:`identifiability`).

    Attributes
    ----------
    names : tuple of str
    values : dict
        Parameter values [SI].
    normalisation : dict
        ``name -> "log"`` or ``"width W"`` (coordinates of the information).
    fisher : ndarray
        Normalised Fisher information ``F`` (p x p) [1 / normalised unit^2].
    eigenvalues : ndarray
        Ascending.
    eigenvectors : ndarray
        Columns, unit length, each signed so its largest component is positive.
    crb : dict
        Cramér-Rao bound of each parameter in its normalised coordinate
        (``sqrt(diag(pinv F))``; for ``log``, about a relative standard error).
    """

    names: tuple
    values: dict
    normalisation: dict
    fisher: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    crb: dict

    @property
    def condition_number(self) -> float:
        """``lambda_max / lambda_min`` (inf for a singular information)."""
        lo = self.eigenvalues[0]
        return float(self.eigenvalues[-1] / lo) if lo > 0 else math.inf

    def combination(self, k: int, *, threshold: float = 0.05) -> list:
        """Dominant parameters of eigenvector ``k``: ``[(name, weight), ...]`` with weight^2 >= threshold."""
        v = self.eigenvectors[:, k]
        order = np.argsort(-np.abs(v))
        return [(self.names[j], float(v[j])) for j in order if v[j] ** 2 >= threshold]

    def ranking(self, *, threshold: float = 0.05) -> list:
        """Parameter combinations from the least to the best identifiable.

        Returns
        -------
        list of dict
            ``rank``, ``eigenvalue``, ``std`` (``1/sqrt(eigenvalue)``: the
            Cramér-Rao standard deviation along the combination, in
            normalised units), ``combination`` (dominant parameters).
        """
        out = []
        for k, lam in enumerate(self.eigenvalues):
            out.append(
                {
                    "rank": k + 1,
                    "eigenvalue": float(lam),
                    "std": float(1.0 / math.sqrt(lam)) if lam > 0 else math.inf,
                    "combination": self.combination(k, threshold=threshold),
                }
            )
        return out

    def table_markdown(self, *, threshold: float = 0.05, rows: int | None = None) -> str:
        """The ranking as a markdown table (poorest first)."""
        lines = ["| rank | eigenvalue | std along it | dominant parameters (weights) |", "|---:|---:|---:|---|"]
        for r in self.ranking(threshold=threshold)[:rows]:
            comb = " ".join(f"{w:+.2f} {n}" for n, w in r["combination"])
            lines.append(f"| {r['rank']} | {r['eigenvalue']:.3g} | {r['std']:.3g} | {comb} |")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return to_jsonable(
            {
                "names": list(self.names),
                "values": self.values,
                "normalisation": self.normalisation,
                "fisher": self.fisher,
                "eigenvalues": self.eigenvalues,
                "eigenvectors": self.eigenvectors,
                "crb": self.crb,
                "condition_number": self.condition_number,
                "ranking": self.ranking(),
            },
            nonfinite="null",
        )

    @classmethod
    def from_dict(cls, data) -> Identifiability:
        """The result of a :meth:`to_dict` (a ``sensitivity.json``); ``None`` numbers become NaN.

        Raises
        ------
        steerfeel.DataError
            If a field is missing.
        """
        d = _result_fields(data, ("names", "normalisation", "fisher", "eigenvalues", "eigenvectors"), "identifiability")
        return cls(
            names=tuple(d["names"]),
            values=dict(d.get("values") or {}),
            normalisation=dict(d["normalisation"]),
            fisher=np.array(_nan_for_none(d["fisher"]), float),
            eigenvalues=np.array(_nan_for_none(d["eigenvalues"]), float),
            eigenvectors=np.array(_nan_for_none(d["eigenvectors"]), float),
            crb={k: _nan_for_none(v) for k, v in (d.get("crb") or {}).items()},
        )

    def write_json(self, path) -> None:
        atomic_write_json(path, to_jsonable(self.to_dict(), nonfinite="null"), allow_nan=False)


def identifiability(
    objective_or_targets, params, *, names=None, bounds=None, step=1e-4, engine=None
) -> Identifiability:
    """Which parameter combinations a data set pins down: the normalised Fisher information.

    The Fisher information of the identification cost (Gaussian noise with
    each trial's Box-Jenkins noise model, prewhitened sensitivities over
    the identification window:
    :func:`identification.fit.uncertainty.fisher_information`) from central
    differences of the noise-free prediction
    (:func:`identification.fit.uncertainty.prediction_sensitivities`), in
    normalised coordinates: ``log x`` for positive parameters, ``x / W``
    (W the bound width) for those whose bounds include 0.  Small
    eigenvalues are poorly identifiable combinations, their eigenvectors
    name the parameters that trade off [10]_.

    Parameters
    ----------
    objective_or_targets : PredictionError, TrialTarget or sequence of TrialTarget
        The data set (an objective's own base parameters are replaced by ``params``).
    params : steerfeel.DriverParams
        Where to evaluate (e.g. the identified set).
    names : sequence of str, optional
        Parameters (default the eleven identified ones; any field but ``tau_r``).
    bounds : mapping, optional
        Ranges deciding the normalisation (default ``steerfeel.default_bounds()``).
    step : float
        Central-difference step in the normalised coordinate.
    engine : Engine, optional

    Returns
    -------
    Identifiability
    """
    if isinstance(objective_or_targets, PredictionError):
        targets = objective_or_targets.targets
    elif isinstance(objective_or_targets, TrialTarget):
        targets = (objective_or_targets,)
    else:
        targets = tuple(objective_or_targets)
    if not targets or not all(isinstance(t, TrialTarget) for t in targets):
        raise sf.ParameterError("identifiability needs a PredictionError or TrialTarget data set")
    objective = PredictionError(targets, base=params)
    names = tuple(sf.IDENTIFIED if names is None else ((names,) if isinstance(names, str) else names))
    if not names:
        raise sf.ParameterError("names: give at least one parameter")
    values, norms, lower, upper, transforms, scale = {}, {}, [], [], [], []
    for n in names:
        sf.parameter_info(n)
        x = float(getattr(params, n))
        norm, width = _normalisation(n, x, bounds)
        values[n] = x
        norms[n] = "log" if norm == "log" else f"width {width:g}"
        if norm == "log":
            lower.append(x * math.exp(-1.0))
            upper.append(x * math.exp(1.0))
            transforms.append("log")
            scale.append(1.0)  # d/dlog x is the search coordinate itself
        else:
            lo = 0.0 if n == "k_r" else x - width
            lower.append(min(lo, x))
            upper.append(x + width)
            transforms.append("linear")
            scale.append(width)
    problem = Problem(names, lower, upper, transforms=transforms, objective=objective)
    h = step
    try:
        sens = prediction_sensitivities(objective, problem, values, step=h, engine=engine)
    except ArithmeticError as exc:
        raise sf.UnstableClosedLoop(f"identifiability: {exc}") from None
    Fz = fisher_information(objective, sens)
    # search coordinates: log x (scale 1) or x (scale W: d/d(x/W) = W d/dx)
    Dm = np.diag(np.asarray(scale, float))
    F = Dm @ Fz @ Dm
    F = 0.5 * (F + F.T)
    lam, V = np.linalg.eigh(F)
    for k in range(V.shape[1]):
        j = int(np.argmax(np.abs(V[:, k])))
        if V[j, k] < 0:
            V[:, k] = -V[:, k]
    crb = np.sqrt(np.clip(np.diag(np.linalg.pinv(F)), 0.0, None))
    return Identifiability(
        names=names,
        values=values,
        normalisation=norms,
        fisher=F,
        eigenvalues=lam,
        eigenvectors=V,
        crb=dict(zip(names, crb.tolist())),
    )
