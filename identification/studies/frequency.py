"""Frequency responses of an identified driver: uncertainty bands and the Box-Jenkins model.

* :func:`parameter_covariance`: the covariance of an
  :class:`~identification.fit.procedure.IdentificationResult`'s estimates from
  its standard errors and correlation matrix.
* :func:`band_from_covariance` / :func:`response_band`: uncertainty bands of
  the model's frequency responses (``steerfeel.frequency``: closed loop
  ``theta_sw/r``, ``theta_sw/T_d``, or the driver alone), by one of two
  methods:

  - ``"delta"``: first-order propagation [1]_ of the parameter
    covariance to ``log|G|`` and to the phase, per frequency, with the
    derivatives by central differences in the parameters: in ``log x`` for
    the positive parameters (those searched on a log scale), in ``x`` for
    ``k_r`` and ``t_s`` (whose ranges include 0), step ``step`` in the log
    and ``step`` times the default bound width otherwise.  The band is
    ``|G| exp(+-z s_log|G|)`` and ``angle G +- z s_phase``, ``z`` the normal
    quantile of ``level``; its median is the nominal response.
    Deterministic; ``2 p + 1`` model evaluations.
  - ``"monte_carlo"`` (default): ``n_draws`` seeded draws of the parameters from a
    normal distribution in the same coordinates (log-normal for the
    positive ones), one closed loop per draw; the band is the
    ``(1 -+ level)/2`` quantiles of ``|G|`` and of the phase (relative to
    the nominal one, ``angle(G/G_nominal)``), the median their median.
    Draws whose closed loop is unstable (or has no Riccati solution) and
    draws outside the parameter domain (``k_r < 0``, a delay below
    ``2 dt``) are counted (``n_unstable``, ``n_invalid``) and left out; they
    never raise.

  The delta method is exact as the standard errors go to zero and cheap,
  but identified drivers usually have parameters the data hardly see
  (``V_theta_a``, ``tau_theta_a``, ``k_r`` in trials 2 and 3, with relative
  standard errors of 50-600 %), and there the linearisation misstates the
  band badly (on a demo fit, at 300 rad/s, a 95 % delta band spanning 18
  decades where the Monte Carlo band spans a factor of 3): the delta method
  flags such standard errors in ``notes``, and Monte Carlo, which
  propagates the covariance without linearising, is the default.
* :func:`box_jenkins_response`: the frequency response ``B_j q^-nk_j / F_j``
  of the Box-Jenkins model of one trial, from the summary stored in the
  result (``result.box_jenkins[trial]``), for the same driver and trial.
* :func:`frequency_views`: both, per trial, ready for
  :func:`steerfeel.plots.frequency.plot_frequency_responses`.

Covariance conventions.  The result stores the correlation of the ten
parameters other than ``W`` (estimated jointly) and standard errors of all
eleven; ``W``'s comes from its noise equation and is taken as uncorrelated
with the others.  Parameters without a finite standard error are held at
their estimate (listed in ``notes``).  Per-trial sets store no
correlations: their covariance is diagonal (also noted).

References
----------
.. [1] JCGM 100:2008, *Evaluation of measurement data -- Guide to the
   expression of uncertainty in measurement* (GUM), section 5.2 (law of
   propagation of uncertainty, correlated input quantities); JCGM
   101:2008, Supplement 1 (propagation of distributions by Monte Carlo).
.. [2] L. Ljung, *System Identification: Theory for the User*, 2nd ed.,
   Prentice Hall, 1999, section 9.4 (variance of frequency-response
   estimates from the parameter covariance).
.. [3] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, section 4.1, eq. (2) (Box-Jenkins model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.stats

import steerfeel as sf
from steerfeel.frequency import (
    BandValues,
    FrequencyBand,
    FrequencyResponse,
    closed_loop_response,
    driver_response,
    frequency_grid,
)

__all__ = [
    "ParameterCovariance",
    "parameter_covariance",
    "band_from_covariance",
    "response_band",
    "box_jenkins_response",
    "bj_summary_response",
    "frequency_views",
    "DEFAULT_KEYS",
    "METHODS",
]

DEFAULT_KEYS = {"closed_loop": ("theta_sw/r", "theta_sw/T_d"), "driver": ("theta_sw/e", "theta_sw/psi")}
"""dict: transfers a band covers by default, per kind of response."""

METHODS = ("delta", "monte_carlo")
"""tuple of str: the propagation methods of :func:`band_from_covariance`."""

_LARGE_RELATIVE_SE = 0.3  # delta method: flag coordinates with a standard error above this


@dataclass(frozen=True, eq=False)
class ParameterCovariance:
    """Covariance of estimated parameters, in physical units.

    Attributes
    ----------
    names : tuple of str
        Parameters carried (the others are held at their estimate).
    values : ndarray
        Estimates [their units].
    covariance : ndarray, shape (p, p)
        Covariance [unit_i unit_j].
    log : tuple of bool
        Per parameter: propagated in ``log x`` (positive parameters) or in
        ``x`` (``k_r``, ``t_s``).
    notes : tuple of str
        One line per caveat.
    """

    names: tuple
    values: np.ndarray
    covariance: np.ndarray
    log: tuple
    notes: tuple = ()

    @classmethod
    def from_se(cls, params, se, *, correlation=None, notes=()) -> ParameterCovariance:
        """Build from standard errors and (optionally) a correlation matrix.

        Parameters
        ----------
        params : DriverParams
            The estimate.
        se : dict of str to float
            Standard error per parameter [its unit]; non-finite ones are
            held fixed (noted).
        correlation : dict, optional
            ``{"names": [...], "matrix": [[...]]}``; parameters not in it are
            uncorrelated with the rest.
        notes : sequence of str
            Notes to carry along.

        Returns
        -------
        ParameterCovariance
        """
        notes = list(notes)
        names, held = [], []
        for n in sf.IDENTIFIED:
            if n not in se:
                continue
            s = float(se[n]) if se[n] is not None else float("nan")
            (names if math.isfinite(s) and s >= 0.0 else held).append(n)
        extra = sorted(set(se) - set(sf.IDENTIFIED))
        if extra:
            raise sf.ParameterError(f"standard error of '{extra[0]}', which is not an identified parameter")
        if held:
            notes.append(f"held at the estimate (no finite standard error): {', '.join(held)}")
        sd = np.array([float(se[n]) for n in names])
        corr = np.eye(len(names))
        if correlation and len(correlation.get("matrix") or []):
            cn = list(correlation["names"])
            cm = np.asarray(correlation["matrix"], float)
            if cm.shape != (len(cn), len(cn)):
                raise sf.ParameterError(f"correlation matrix is {cm.shape}, expected {len(cn)} x {len(cn)}")
            for i, a in enumerate(names):
                for j, b in enumerate(names):
                    if i != j and a in cn and b in cn:
                        v = cm[cn.index(a), cn.index(b)]
                        corr[i, j] = v if math.isfinite(v) else 0.0
            outside = [n for n in names if n not in cn]
            if outside:
                notes.append(
                    f"not in the correlation matrix, taken as uncorrelated with the others: {', '.join(outside)}"
                )
        else:
            notes.append("no correlation matrix: parameters taken as uncorrelated")
        cov = corr * np.outer(sd, sd)
        values = np.array([getattr(params, n) for n in names])
        log = tuple(sf.parameter_info(n).get("transform") == "log" for n in names)
        return cls(names=tuple(names), values=values, covariance=0.5 * (cov + cov.T), log=log, notes=tuple(notes))

    def scaled(self, factor: float) -> ParameterCovariance:
        """The same estimate with every standard error multiplied by ``factor``."""
        return ParameterCovariance(
            names=self.names, values=self.values, covariance=self.covariance * factor**2, log=self.log, notes=self.notes
        )

    def coordinate_covariance(self) -> np.ndarray:
        """Covariance in the propagation coordinates (``log x`` or ``x``), to first order."""
        J = np.array([1.0 / v if lg else 1.0 for v, lg in zip(self.values, self.log)])
        return self.covariance * np.outer(J, J)


def parameter_covariance(result, *, parameter_set="single", trial=None, exclude=()) -> ParameterCovariance:
    """Covariance of an identification result's estimates.

    Parameters
    ----------
    result : IdentificationResult
        A fitted driver (``se`` and ``correlation``; per-trial sets in
        ``per_trial``).
    parameter_set : {"single", "per_trial"}
        The single set (default) or the per-trial set of ``trial``.
    trial : int, optional
        Trial number (needed for ``per_trial``).
    exclude : sequence of str
        Parameters to hold at the estimate.

    Returns
    -------
    ParameterCovariance
    """
    if parameter_set == "single":
        params, se, corr = result.params, dict(result.se), result.correlation
        notes = []
    elif parameter_set == "per_trial":
        if trial not in result.per_trial:
            raise sf.ParameterError(
                f"driver {result.driver}: no per-trial set for trial {trial!r} (have: {sorted(result.per_trial)})"
            )
        entry = result.per_trial[trial]
        params, se, corr = entry["params"], dict(entry["se"]), None
        notes = [f"per-trial set of trial {trial}: no correlations stored, covariance diagonal"]
    else:
        raise sf.ParameterError(f"parameter_set must be 'single' or 'per_trial', got {parameter_set!r}")
    for n in exclude:
        if n not in sf.IDENTIFIED:
            raise sf.ParameterError(f"exclude: '{n}' is not an identified parameter")
        se.pop(n, None)
    if exclude:
        notes.append(f"held at the estimate on request: {', '.join(exclude)}")
    return ParameterCovariance.from_se(params, se, correlation=corr, notes=notes)


# --------------------------------------------------------------------------- evaluation of one parameter set


class _Responses:
    """Picklable map function: parameter changes -> (status, complex responses)."""

    def __init__(self, params, trial, omega, kind, keys):
        self.params = params
        self.trial = trial
        self.omega = np.asarray(omega, float)
        self.kind = kind
        self.keys = tuple(keys)

    def __call__(self, changes):
        try:
            p = self.params.replace(**changes)
            model = sf.DriverModel(p, self.trial)
        except sf.ParameterError as exc:
            return "invalid", str(exc)
        if not model.is_stable:
            return "unstable", model.reason
        resp = self.evaluate(p, model)
        return "ok", np.array([resp[k] for k in self.keys])

    def evaluate(self, p, model):
        outs = tuple(dict.fromkeys(k.split("/")[0] for k in self.keys))
        if self.kind == "closed_loop":
            ins = tuple(dict.fromkeys(k.split("/")[1] for k in self.keys))
            return closed_loop_response(p, self.trial, omega=self.omega, outputs=outs, inputs=ins, model=model)
        return driver_response(p, self.trial, omega=self.omega, outputs=outs, model=model)


def _changes(cov, delta):
    """Parameter values at a displacement ``delta`` in the propagation coordinates (exact at 0)."""
    out = {}
    for name, x0, d, lg in zip(cov.names, cov.values, delta, cov.log):
        out[name] = float(x0 * math.exp(d)) if lg else float(x0 + d)
    return out


def _psd_sqrt(S):
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def _as_trial(trial):
    return sf.trial(trial) if isinstance(trial, (int, np.integer)) and not isinstance(trial, bool) else trial


def _keys(kind, keys):
    if kind not in DEFAULT_KEYS:
        raise sf.ParameterError(f"kind must be one of {', '.join(DEFAULT_KEYS)}, got {kind!r}")
    keys = DEFAULT_KEYS[kind] if keys is None else ((keys,) if isinstance(keys, str) else tuple(keys))
    for k in keys:
        if not isinstance(k, str) or k.count("/") != 1:
            raise sf.ParameterError(f"response key must be 'output/input', got {k!r}")
    return keys


def band_from_covariance(
    params,
    trial,
    covariance: ParameterCovariance,
    *,
    omega,
    kind="closed_loop",
    keys=None,
    method="monte_carlo",
    level=0.95,
    n_draws=200,
    seed=0,
    step=1e-3,
    engine=None,
) -> FrequencyBand:
    """Uncertainty band of the model's frequency responses from a parameter covariance.

    Parameters
    ----------
    params : DriverParams
        The estimate (parameters not in ``covariance`` stay at these values).
    trial : Trial or int
        Trial of the responses.
    covariance : ParameterCovariance
        Covariance of the estimate (:func:`parameter_covariance` or
        :meth:`ParameterCovariance.from_se`).
    omega : array_like
        Angular frequencies, ``0 < omega <= pi/dt`` [rad/s].
    kind : {"closed_loop", "driver"}
        :func:`steerfeel.frequency.closed_loop_response` or
        :func:`steerfeel.frequency.driver_response`.
    keys : sequence of str, optional
        Transfers ``"output/input"`` (default :data:`DEFAULT_KEYS` of the kind).
    method : {"monte_carlo", "delta"}
        Propagation (see the module docstring); Monte Carlo by default.
    level : float
        Coverage of the band, in (0, 1).
    n_draws : int
        Monte Carlo draws.
    seed : int
        Seed of the Monte Carlo draws (``numpy.random.default_rng``): the same
        seed gives the same band.
    step : float
        Delta method: central-difference step in ``log x`` (and ``step`` times
        the default bound width in ``x``).
    engine : identification.engine.parallel.Engine, optional
        Parallel map for the model evaluations (default serial).

    Returns
    -------
    FrequencyBand

    Raises
    ------
    steerfeel.UnstableClosedLoop
        If the closed loop at the estimate itself is unstable.
    steerfeel.ParameterError
        For a bad option or response key.
    """
    trial = _as_trial(trial)
    keys = _keys(kind, keys)
    if method not in METHODS:
        raise sf.ParameterError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if not 0.0 < float(level) < 1.0:
        raise sf.ParameterError(f"level must be in (0, 1), got {level!r}")
    for name, value in zip(covariance.names, covariance.values):
        if not math.isclose(getattr(params, name), float(value), rel_tol=1e-12, abs_tol=0.0):
            raise sf.ParameterError(
                f"covariance was built around {name} = {value!r}, but params has {getattr(params, name)!r}"
            )
    evaluator = _Responses(params, trial, omega, kind, keys)
    model = sf.DriverModel(params, trial)
    if not model.is_stable:
        raise sf.UnstableClosedLoop(f"trial {trial.number}: estimate itself: {model.reason}", model.spectral_radius)
    nominal = evaluator.evaluate(params, model)
    G0 = np.array([nominal[k] for k in keys])
    runner = map if engine is None else engine.map
    Sc = covariance.coordinate_covariance()
    notes = list(covariance.notes)
    if method == "delta":
        mag, ph, extra = _delta(evaluator, covariance, Sc, G0, level, step, runner)
        notes += extra
        n_draws = n_unstable = n_invalid = 0
        seed_out = None
    else:
        n_draws = int(n_draws)
        if n_draws < 2:
            raise sf.ParameterError(f"n_draws must be >= 2, got {n_draws!r}")
        mag, ph, n_unstable, n_invalid, extra = _monte_carlo(
            evaluator, covariance, Sc, G0, level, n_draws, int(seed), runner
        )
        notes += extra
        seed_out = int(seed)
    phase0 = {k: np.unwrap(np.angle(G0[i])) for i, k in enumerate(keys)}
    nom = FrequencyResponse(
        omega=nominal.omega,
        outputs=tuple(dict.fromkeys(k.split("/")[0] for k in keys)),
        inputs=tuple(dict.fromkeys(k.split("/")[1] for k in keys)),
        values=_grid(nominal, keys),
        dt=trial.dt,
        system=nominal.system,
        trial=trial.number,
        n_unstable_poles=nominal.n_unstable_poles,
    )
    return FrequencyBand(
        nominal=nom,
        magnitude={k: BandValues(*mag[i]) for i, k in enumerate(keys)},
        phase={k: BandValues(*(phase0[k] + ph[i])) for i, k in enumerate(keys)},
        level=float(level),
        method=method,
        n_draws=n_draws,
        n_unstable=n_unstable,
        n_invalid=n_invalid,
        seed=seed_out,
        names=covariance.names,
        notes=tuple(notes),
    )


def _grid(resp, keys):
    outs = tuple(dict.fromkeys(k.split("/")[0] for k in keys))
    ins = tuple(dict.fromkeys(k.split("/")[1] for k in keys))
    return np.array([[resp[f"{o}/{i}"] for i in ins] for o in outs])


def _delta(evaluator, cov, Sc, G0, level, step, runner):
    """Delta method: (magnitude rows, phase offset rows, notes)."""
    p = len(cov.names)
    bounds = sf.default_bounds()
    h = np.array([step if lg else step * (bounds[n][1] - bounds[n][0]) for n, lg in zip(cov.names, cov.log)])
    points = []
    for j in range(p):
        for sgn in (1.0, -1.0):
            d = np.zeros(p)
            d[j] = sgn * h[j]
            points.append(_changes(cov, d))
    out = list(runner(evaluator, points))
    notes = []
    Jm = np.zeros(G0.shape + (p,))
    Jp = np.zeros(G0.shape + (p,))
    for j in range(p):
        (sp, Gp), (sm, Gm) = out[2 * j], out[2 * j + 1]
        if sp == "ok" and sm == "ok":
            Jm[..., j] = (np.log(np.abs(Gp)) - np.log(np.abs(Gm))) / (2 * h[j])
            Jp[..., j] = np.angle(Gp / Gm) / (2 * h[j])
        elif sp == "ok" or sm == "ok":
            Gs, sgn = (Gp, 1.0) if sp == "ok" else (Gm, -1.0)
            Jm[..., j] = sgn * (np.log(np.abs(Gs)) - np.log(np.abs(G0))) / h[j]
            Jp[..., j] = sgn * np.angle(Gs / G0) / h[j]
            notes.append(f"{cov.names[j]}: one-sided difference (the other side is {sm if sp == 'ok' else sp})")
        else:
            raise sf.UnstableClosedLoop(
                f"delta method: both neighbours of the estimate in '{cov.names[j]}' fail ({sp}, {sm})"
            )
    var_m = np.einsum("...i,ij,...j->...", Jm, Sc, Jm)
    var_p = np.einsum("...i,ij,...j->...", Jp, Sc, Jp)
    z = float(scipy.stats.norm.ppf(0.5 + level / 2.0))
    sm_, sp_ = np.sqrt(np.clip(var_m, 0.0, None)), np.sqrt(np.clip(var_p, 0.0, None))
    a0 = np.abs(G0)
    mag = np.stack([a0, a0 * np.exp(-z * sm_), a0 * np.exp(z * sm_)], axis=1)
    ph = np.stack([np.zeros_like(sp_), -z * sp_, z * sp_], axis=1)
    sd = np.sqrt(np.diag(Sc))
    big = [
        f"{n} {100 * s:.0f} %" if lg else f"{n} {s:.3g}"
        for n, s, lg in zip(cov.names, sd, cov.log)
        if (s > _LARGE_RELATIVE_SE if lg else s > _LARGE_RELATIVE_SE * abs(cov.values[cov.names.index(n)]))
    ]
    if big:
        notes.append(
            "delta method with large relative standard errors (" + ", ".join(big) + "): the "
            "linearisation may misstate the band; method='monte_carlo' does not linearise"
        )
    return mag, ph, notes


def _monte_carlo(evaluator, cov, Sc, G0, level, n_draws, seed, runner):
    """Monte Carlo: (magnitude rows, phase offset rows, n_unstable, n_invalid, notes)."""
    rng = np.random.default_rng(seed)
    Z = rng.standard_normal((n_draws, len(cov.names)))
    draws = Z @ _psd_sqrt(Sc).T
    out = list(runner(evaluator, [_changes(cov, d) for d in draws]))
    ok = [G for s, G in out if s == "ok"]
    n_unstable = sum(s == "unstable" for s, _ in out)
    n_invalid = sum(s == "invalid" for s, _ in out)
    notes = []
    if n_unstable or n_invalid:
        notes.append(
            f"{n_unstable} of {n_draws} draws unstable ({100 * n_unstable / n_draws:.1f} %), "
            f"{n_invalid} outside the parameter domain: left out of the band"
        )
    lo_q, hi_q = 0.5 - level / 2.0, 0.5 + level / 2.0
    if not ok:
        notes.append("no stable draw: the band is undefined (NaN)")
        nan = np.full((G0.shape[0], 3, G0.shape[1]), np.nan)
        return nan, nan.copy(), n_unstable, n_invalid, notes
    S = np.array(ok)
    mags = np.abs(S)
    dph = np.angle(S / G0)
    q = (0.5, lo_q, hi_q)
    mag = np.moveaxis(np.quantile(mags, q, axis=0), 0, 1)
    ph = np.moveaxis(np.quantile(dph, q, axis=0), 0, 1)
    if len(ok) < 40:
        notes.append(f"only {len(ok)} usable draws: the {100 * level:.0f} % quantiles are rough")
    return mag, ph, n_unstable, n_invalid, notes


def response_band(
    result,
    trial,
    *,
    omega,
    kind="closed_loop",
    keys=None,
    method="monte_carlo",
    level=0.95,
    n_draws=200,
    seed=0,
    step=1e-3,
    parameter_set="single",
    exclude=(),
    engine=None,
) -> FrequencyBand:
    """Uncertainty band of an identified driver's frequency responses.

    :func:`parameter_covariance` of ``result`` (single set, or the
    per-trial set of ``trial``), then :func:`band_from_covariance`.

    Parameters
    ----------
    result : IdentificationResult
    trial : Trial or int
        Trial of the responses (an int means ``steerfeel.trial(n)``; pass the
        Trial of the records if they used another ``dt``).
    omega, kind, keys, method, level, n_draws, seed, step, engine
        As :func:`band_from_covariance`.
    parameter_set : {"single", "per_trial"}
    exclude : sequence of str
        Parameters held at the estimate.

    Returns
    -------
    FrequencyBand
    """
    trial = _as_trial(trial)
    n = trial.number
    cov = parameter_covariance(result, parameter_set=parameter_set, trial=n, exclude=exclude)
    params = result.params if parameter_set == "single" else result.per_trial[n]["params"]
    return band_from_covariance(
        params,
        trial,
        cov,
        omega=omega,
        kind=kind,
        keys=keys,
        method=method,
        level=level,
        n_draws=n_draws,
        seed=seed,
        step=step,
        engine=engine,
    )


# --------------------------------------------------------------------------- Box-Jenkins


def bj_summary_response(summary, *, omega, dt, trial=None) -> FrequencyResponse:
    """Frequency response of a stored Box-Jenkins model's input transfer.

    ``G_j(z) = z^-nk_j B_j(z^-1) / F_j(z^-1)`` with ``B_j = b_1 + b_2 z^-1 +
    ...`` and ``F_j = 1 + f_1 z^-1 + ...`` (MATLAB ``bj`` conventions,
    :mod:`identification.estimator.boxjenkins`), at ``z = exp(j omega dt)``.

    Parameters
    ----------
    summary : dict
        A trial's entry of ``IdentificationResult.box_jenkins``: ``input``
        (``r`` or ``T_d``), ``B``, ``F``, ``delays``.
    omega : array_like
        Angular frequencies, ``0 < omega <= pi/dt`` [rad/s].
    dt : float
        Sample period of the fitted data [s].
    trial : int, optional
        Trial number, recorded in the result.

    Returns
    -------
    FrequencyResponse
        One key, ``"theta_sw/<input>"`` [rad per unit of input].
    """
    try:
        B, F, nk = summary["B"], summary["F"], summary["delays"]
        inputs = summary["input"]
    except (KeyError, TypeError):
        raise sf.DataError("Box-Jenkins summary needs 'input', 'B', 'F' and 'delays'") from None
    if isinstance(inputs, str):
        inputs = (inputs,)
    if not (len(B) == len(F) == len(nk) == len(inputs)):
        raise sf.DataError(f"Box-Jenkins summary: {len(B)} B, {len(F)} F, {len(nk)} delays, {len(inputs)} inputs")
    w = np.atleast_1d(np.asarray(omega, float))
    nyq = math.pi / float(dt)
    if w.ndim != 1 or not np.all(np.isfinite(w)) or np.any(w <= 0) or np.any(w > nyq * (1 + 1e-12)):
        raise sf.ParameterError(f"omega must be finite and in (0, pi/dt] = (0, {nyq:.6g}] rad/s")
    q = np.exp(-1j * w * dt)
    vals = []
    for b, f, k in zip(B, F, nk):
        b = np.asarray(b, float)
        f = np.asarray(f, float)
        num = np.polyval(b[::-1], q) * q ** int(k)
        den = np.polyval(f[::-1], q)
        vals.append(num / den)
    values = np.array(vals)[None, :, :]
    return FrequencyResponse(
        omega=w,
        outputs=("theta_sw",),
        inputs=tuple(inputs),
        values=values,
        dt=float(dt),
        system="Box-Jenkins model",
        trial=trial,
        n_unstable_poles=0,
    )


def box_jenkins_response(result, trial, *, omega) -> FrequencyResponse:
    """Frequency response of a result's Box-Jenkins model of one trial.

    Parameters
    ----------
    result : IdentificationResult
    trial : Trial or int
        The trial (``dt`` from it; an int means ``steerfeel.trial(n)``).
    omega : array_like
        Angular frequencies [rad/s].

    Returns
    -------
    FrequencyResponse
        ``"theta_sw/r"`` (trials 2-5) or ``"theta_sw/T_d"`` (trial 1): the
        input that trial excites.
    """
    trial = _as_trial(trial)
    summ = result.box_jenkins.get(trial.number)
    if summ is None:
        raise sf.DataError(
            f"driver {result.driver}: no Box-Jenkins model of trial {trial.number} (have: {sorted(result.box_jenkins)})"
        )
    return bj_summary_response(summ, omega=omega, dt=trial.dt, trial=trial.number)


def frequency_views(
    result,
    *,
    omega=None,
    trials=None,
    method="monte_carlo",
    level=0.95,
    n_draws=200,
    seed=0,
    parameter_set="single",
    engine=None,
) -> dict:
    """Model band beside the Box-Jenkins response, per trial, for the trial's excited input.

    Parameters
    ----------
    result : IdentificationResult
    omega : array_like, optional
        Angular frequencies [rad/s] (default 200 log-spaced from 0.05 rad/s,
        the target-path filter's lower corner, to ``2 pi 10`` rad/s, the
        torque filter's corner: above it no trial excites the driver, and
        the Box-Jenkins model is not determined by the data there).
    trials : sequence of int, optional
        Trials of the result's experiment (default every trial with a
        Box-Jenkins model).
    method, level, n_draws, seed, parameter_set, engine
        As :func:`response_band`.

    Returns
    -------
    dict of int to dict
        ``trial -> {"band": FrequencyBand, "box_jenkins": FrequencyResponse}``,
        both for ``theta_sw/<excited input>``; pass
        ``[v["band"] for v in views.values()]`` and the Box-Jenkins responses
        to :func:`steerfeel.plots.frequency.plot_frequency_responses`.
    """
    trials = sorted(result.box_jenkins) if trials is None else list(trials)
    exp = result.rebuild_experiment()
    out = {}
    for n in trials:
        t = n if isinstance(n, sf.Trial) else exp.trial(n)
        w = (
            frequency_grid(t, n=200, omega_min=0.05, omega_max=min(2 * math.pi * 10.0, math.pi / t.dt))
            if omega is None
            else omega
        )
        bj = box_jenkins_response(result, t, omega=w)
        band = response_band(
            result,
            t,
            omega=w,
            kind="closed_loop",
            keys=bj.keys(),
            method=method,
            level=level,
            n_draws=n_draws,
            seed=seed,
            parameter_set=parameter_set,
            engine=engine,
        )
        out[t.number] = {"band": band, "box_jenkins": bj}
    return out
