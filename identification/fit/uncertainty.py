"""Standard errors, correlations, Cramér-Rao bounds and identifiability flags.

Two covariance matrices of the free parameters are computed at an optimum
from the sensitivities of the noise-free prediction ``theta_sw_sim`` (central
differences in the optimiser's search coordinates; the outputs are C1 in
every parameter, delays included):

* **reported standard errors** — the covariance of the weighted
  least-squares estimate.  The weighted residual of eq. (3) is low-passed
  after prewhitening, so it is not white: with ``J`` the Jacobian of the
  weighted residuals and ``Gamma`` their autocovariance (estimated from the
  residuals, Bartlett taper to ``max_lag`` samples), the sandwich

      cov = (J'J)^-1 J' Gamma J (J'J)^-1

  reduces to ``sigma^2 (J'J)^-1`` for white residuals and corrects it for
  the filtering otherwise;
* **Cramér-Rao bound** — the inverse Fisher information for Gaussian noise
  with the Box-Jenkins noise model of each trial:
  ``F = sum_trials J_w' J_w / sigma_BJ^2`` with ``J_w`` the prewhitened
  (``D/C``, not low-passed) sensitivities over the identification window.

A parameter is *unseen* by a fit when its Cramér-Rao bound exceeds its own
magnitude (or, for a parameter whose range includes 0 — ``k_r``, ``t_s`` —
half its bound width): it must not be reported as identified.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

__all__ = [
    "Sensitivities",
    "prediction_sensitivities",
    "sandwich_covariance",
    "fisher_information",
    "Polish",
    "polish",
    "PROFILE_RTOL",
    "criterion_thresholds",
    "ProfileInterval",
    "profile_interval",
    "Uncertainty",
    "assess_uncertainty",
]


@dataclass(frozen=True)
class Sensitivities:
    """d theta_sw_sim / d z_j per trial, over the full record.

    Attributes
    ----------
    names : tuple of str
        Free parameters (order of the columns).
    jac : tuple of ndarray
        Per trial, shape (N_i, p) [rad per unit of z].
    dx_dz : ndarray
        d(physical value)/d(search coordinate) per parameter.
    """

    names: tuple
    jac: tuple
    dx_dz: np.ndarray


def prediction_sensitivities(objective, problem, values, *, step=1e-4, engine=None) -> Sensitivities:
    """Central-difference sensitivities of the noise-free prediction.

    Parameters
    ----------
    objective : PredictionError
        Supplies the trials and fixed parameters.
    problem : identification.engine.problem.Problem
        Supplies the search transforms of the free parameters.
    values : dict
        Physical values of the free parameters at the optimum.
    step : float
        Step in search coordinates (relative step for log-transformed ones).
    engine : Engine, optional
        Parallel map for the ``2 p`` simulations.

    Returns
    -------
    Sensitivities
    """
    names = tuple(problem.names)
    z0 = np.asarray(problem.to_search(values), float)
    lo, hi = (np.asarray(b, float) for b in problem.search_bounds)
    points, steps = [], []
    for j in range(len(names)):
        h = step * max(1.0, abs(z0[j])) if problem.transforms[j] == "linear" else step
        zp, zm = z0.copy(), z0.copy()
        zp[j] = min(z0[j] + h, hi[j])
        zm[j] = max(z0[j] - h, lo[j])
        points += [problem.from_search(zp), problem.from_search(zm)]
        steps.append(zp[j] - zm[j])
    runner = map if engine is None else engine.map
    sims = list(runner(_Simulator(objective), points))
    if any(s is None for s in sims):
        raise ArithmeticError("a closed loop near the optimum is unstable: no sensitivities")
    jac = []
    for i in range(len(objective.targets)):
        cols = [(sims[2 * j][i] - sims[2 * j + 1][i]) / steps[j] for j in range(len(names))]
        jac.append(np.column_stack(cols))
    dx_dz = np.array([_dx_dz(problem.transforms[j], values[n]) for j, n in enumerate(names)])
    return Sensitivities(names=names, jac=tuple(jac), dx_dz=dx_dz)


class _Simulator:
    """Picklable map function: physical values -> list of theta_sw_sim per trial."""

    def __init__(self, objective):
        self.objective = objective

    def __call__(self, values):
        return self.objective.simulate(self.objective.params(values))


def _dx_dz(transform, x):
    if transform == "log":
        return x
    if transform == "log1p":
        return 1.0 + x
    return 1.0


def _autocovariance(x, max_lag):
    n = len(x)
    f = np.fft.rfft(x - x.mean(), 2 * n)
    return np.fft.irfft(f * np.conj(f))[: max_lag + 1] / n


def _toeplitz_apply(acov, X):
    """Gamma @ X for a symmetric Toeplitz Gamma given by its first column (FFT convolution)."""
    n = X.shape[0]
    m = len(acov) - 1
    kernel = np.concatenate([acov[::-1], acov[1:]])  # lags -m..m
    out = scipy.signal.fftconvolve(X, kernel[:, None], mode="full", axes=0)
    return out[m : m + n]


def sandwich_covariance(jacobians, residuals, *, max_lag=200):
    """Covariance of a least-squares estimate with correlated residuals.

    Parameters
    ----------
    jacobians : sequence of ndarray
        Per trial, Jacobian of the residuals, shape (n_i, p).
    residuals : sequence of ndarray
        Per trial, residuals at the optimum (same scaling).
    max_lag : int
        Largest lag of the autocovariance (Bartlett taper).

    Returns
    -------
    ndarray
        (p, p) covariance in the Jacobian's coordinates.
    """
    p = jacobians[0].shape[1]
    JtJ = np.zeros((p, p))
    meat = np.zeros((p, p))
    for J, r in zip(jacobians, residuals):
        lag = min(max_lag, len(r) - 1)
        acov = _autocovariance(np.asarray(r, float), lag) * (1.0 - np.arange(lag + 1) / (lag + 1))
        JtJ += J.T @ J
        meat += J.T @ _toeplitz_apply(acov, J)
    inv = np.linalg.pinv(JtJ)
    cov = inv @ meat @ inv
    return 0.5 * (cov + cov.T)


def fisher_information(objective, sens):
    """Fisher information of the free parameters (search coordinates), Box-Jenkins noise model."""
    p = len(sens.names)
    F = np.zeros((p, p))
    for tg, J in zip(objective.targets, sens.jac):
        Jw = J if tg.noise_model is None else np.column_stack([tg.noise_model.prewhiten(J[:, j]) for j in range(p)])
        k0, k1 = tg.window
        Jw = Jw[k0:k1]
        F += Jw.T @ Jw / tg.innovation_variance
    return F


def _search_covariances(objective, problem, values, *, step, max_lag, engine):
    """Sensitivities, the sandwich covariance, (J'J)^-1 (both in search coordinates) and the residuals.

    ``J`` is the Jacobian of the weighted residuals as the objective scales
    them (each trial divided by sqrt(n_window * innovation variance)), so
    the criterion near the optimum is ``S_min + dz' J'J dz``.
    """
    sens = prediction_sensitivities(objective, problem, values, step=step, engine=engine)
    res = objective.residuals(values)
    if res is None:
        raise ArithmeticError("the closed loop is unstable at the optimum")
    scale = [1.0 / math.sqrt(len(r) * tg.innovation_variance) for r, tg in zip(res, objective.targets)]
    jr = []
    for tg, J, s in zip(objective.targets, sens.jac, scale):
        jr.append(np.column_stack([tg.weight(J[:, j]) for j in range(J.shape[1])]) * s)
    cov_z = sandwich_covariance(jr, res, max_lag=max_lag)
    JtJ_inv = np.linalg.pinv(sum(J.T @ J for J in jr))
    return sens, cov_z, JtJ_inv, res


@dataclass(frozen=True)
class Uncertainty:
    """Uncertainty of the free parameters at an optimum (physical units).

    Attributes
    ----------
    names : tuple of str
    se : dict
        Reported standard error per parameter [its unit] (sandwich).
    crb : dict
        Cramér-Rao lower bound of the standard error per parameter.
    correlation : ndarray
        Correlation matrix of the estimates (order of ``names``).
    unseen : tuple of str
        Parameters the data cannot pin down (CRB above magnitude / half width).
    at_bound : tuple of str
        Parameters within 1e-3 of a search bound (relative to the box width).
    """

    names: tuple
    se: dict
    crb: dict
    correlation: np.ndarray
    unseen: tuple
    at_bound: tuple


def assess_uncertainty(objective, problem, values, *, step=1e-4, max_lag=200, engine=None) -> Uncertainty:
    """Standard errors, Cramér-Rao bounds, correlations and flags at an optimum.

    Parameters
    ----------
    objective : PredictionError
    problem : Problem
        The free parameters, their bounds and transforms.
    values : dict
        Physical values of the free parameters at the optimum.
    step, max_lag : see :func:`prediction_sensitivities`, :func:`sandwich_covariance`.
    engine : Engine, optional

    Returns
    -------
    Uncertainty
    """
    sens, cov_z, _, _ = _search_covariances(objective, problem, values, step=step, max_lag=max_lag, engine=engine)
    D = np.diag(sens.dx_dz)
    cov = D @ cov_z @ D
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    F = fisher_information(objective, sens)
    crb_cov = D @ np.linalg.pinv(F) @ D
    crb = np.sqrt(np.clip(np.diag(crb_cov), 0.0, None))
    names = sens.names
    lo, hi = problem.lower, problem.upper
    unseen, at_bound = [], []
    zlo, zhi = (np.asarray(b, float) for b in problem.search_bounds)
    z = np.asarray(problem.to_search(values), float)
    for j, n in enumerate(names):
        ref = 0.5 * (hi[j] - lo[j]) if lo[j] <= 0.0 else abs(values[n])
        if not np.isfinite(crb[j]) or crb[j] > ref:
            unseen.append(n)
        if min(z[j] - zlo[j], zhi[j] - z[j]) < 1e-3 * (zhi[j] - zlo[j]):
            at_bound.append(n)
    return Uncertainty(
        names=names,
        se=dict(zip(names, sd.tolist())),
        crb=dict(zip(names, crb.tolist())),
        correlation=corr,
        unseen=tuple(unseen),
        at_bound=tuple(at_bound),
    )


@dataclass(frozen=True)
class ProfileInterval:
    """A profile-likelihood confidence interval of one parameter.

    Attributes
    ----------
    name : str
    level : float
        Confidence level (e.g. 0.95).
    estimate : float
        The parameter at the criterion's minimum [its unit]: the given
        optimum polished (all free parameters re-minimised), or the lower
        point the profile met (see ``max_rebase``).
    lower, upper : float
        Interval ends [its unit]; the search bound on an open side.
    lower_open, upper_open : bool
        The criterion stays below the threshold up to the search bound on
        that side: the data do not bound the parameter there.
    linear_lower, linear_upper : float
        The linearised interval ``value -+ z se`` around the given value,
        with its sandwich standard error, for comparison [its unit].
    threshold : float
        Rise of the criterion that defines the interval.
    adjustment : float
        Ratio of the sandwich variance to the white-residual variance
        ``[(J'J)^-1]_jj`` of this parameter (search coordinates), which sets
        the threshold.
    min_rise : float
        Smallest criterion rise met while profiling (negative: the profile
        found a lower point than the polished optimum, so the interval is
        relative to a value that is not the minimum; see ``converged``).
    disjoint : bool
        The set where the profiled criterion stays below the threshold is
        not one interval (several basins along the profile, separated by a
        barrier above the threshold): ``lower`` and ``upper`` are the ends
        of its hull as far as the profile found it.
    points : tuple of (float, float)
        ``(value, rise)`` of every profile point evaluated.
    converged : bool
        Both ends located within ``rtol`` of the threshold (or open), and no
        lower minimum met.
    n_evaluations : int
        Criterion evaluations spent (residual vectors).
    optimum : dict
        Physical values of every free parameter at the criterion's minimum
        the interval refers to (``estimate`` is this point's value of
        ``name``).
    drop : float
        The criterion at the given values minus its value at ``optimum``:
        about 0 where the given values are the minimum (a polished
        estimate); above ``PROFILE_RTOL * threshold``, they were not
        (:func:`identification.fit.procedure.identify` then moves the
        estimate to ``optimum``).
    """

    name: str
    level: float
    estimate: float
    lower: float
    upper: float
    lower_open: bool
    upper_open: bool
    linear_lower: float
    linear_upper: float
    threshold: float
    adjustment: float
    min_rise: float
    disjoint: bool
    points: tuple
    converged: bool
    n_evaluations: int
    optimum: dict = dataclasses.field(default_factory=dict)
    drop: float = 0.0

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {**dataclasses.asdict(self), "points": [list(p) for p in self.points]}

    def covers(self, value) -> bool:
        """Whether ``value`` lies in the interval."""
        return self.lower <= value <= self.upper


class _Residuals:
    """Concatenated weighted residuals as a function of the search vector (finite everywhere)."""

    def __init__(self, objective, problem, penalty_residual):
        self.objective = objective
        self.problem = problem
        self.penalty_residual = penalty_residual
        self.n_evaluations = 0

    def __call__(self, z):
        self.n_evaluations += 1
        res = self.objective.residuals(self.problem.from_search(z))
        if res is None:  # unstable closed loop: a finite, much larger residual
            return self.penalty_residual
        r = np.concatenate(res)
        return r if np.all(np.isfinite(r)) else self.penalty_residual


def _minimise(resid, z_full, free, lo, hi, *, max_nfev):
    """Least squares over the ``free`` coordinates of ``z_full``, the others held; returns (S, z)."""
    import scipy.optimize

    z_full = np.asarray(z_full, float).copy()
    if not np.any(free):
        r = resid(z_full)
        return float(r @ r), z_full
    lo_f, hi_f = lo[free], hi[free]
    margin = 1e-9 * (hi_f - lo_f)
    x0 = np.clip(z_full[free], lo_f + margin, hi_f - margin)

    def fun(x):
        z = z_full.copy()
        z[free] = x
        return resid(z)

    def jac(x):  # forward differences with absolute steps (scipy's relative ones vanish at z = 0, i.e. a value 1)
        f0 = fun(x)
        cols = []
        for i in range(len(x)):
            h = 1e-6 * max(1.0, abs(x[i]))
            xh = x.copy()
            xh[i] = x[i] + h if x[i] + h <= hi_f[i] else x[i] - h
            cols.append((fun(xh) - f0) / (xh[i] - x[i]))
        return np.column_stack(cols)

    sol = scipy.optimize.least_squares(
        fun,
        x0,
        jac=jac,
        bounds=(lo_f, hi_f),
        method="trf",
        x_scale="jac",
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
        max_nfev=max_nfev,
    )
    z_full[free] = sol.x
    r = resid(z_full)
    return float(r @ r), z_full


@dataclass(frozen=True)
class Polish:
    """The end of a least-squares polish of the criterion (see :func:`polish`).

    Attributes
    ----------
    names : tuple of str
        The parameters polished.
    start, values : dict
        Physical values before and after [each parameter's unit];
        ``values`` is ``start`` where the polish found no lower point.
    fun_start, fun : float
        The criterion (sum of squared weighted residuals) at ``start`` and
        at ``values``.
    n_evaluations : int
        Criterion evaluations spent (residual vectors, Jacobians included).
    """

    names: tuple
    start: dict
    values: dict
    fun_start: float
    fun: float
    n_evaluations: int

    @property
    def moved(self) -> bool:
        """Whether the polish found a lower point than ``start``."""
        return self.fun < self.fun_start

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {**dataclasses.asdict(self), "names": list(self.names)}

    @classmethod
    def from_dict(cls, d) -> Polish:
        """Inverse of :meth:`to_dict`."""
        return cls(
            names=tuple(d["names"]),
            start=dict(d["start"]),
            values=dict(d["values"]),
            fun_start=float(d["fun_start"]),
            fun=float(d["fun"]),
            n_evaluations=int(d["n_evaluations"]),
        )


def polish(objective, problem, values, *, max_nfev=50) -> Polish:
    """Re-minimise the criterion over every free parameter by trust-region least squares.

    The genetic algorithm and SQP stop at their own tolerances, and the
    four steps of the paper's procedure hold some parameters fixed at
    earlier steps' values, so their end point need not be the criterion's
    minimum over the reported set: along a flat, correlated ridge (the
    ``tau_theta_a``/``V_theta_a`` pair, docs/validation.md) it can lie
    well above it.  The polish starts there and runs scipy's bounded
    trust-region reflective least squares on the weighted residual vector
    (forward-difference Jacobian, search coordinates), so the point whose
    standard errors and profile intervals are reported is a minimum.

    Parameters
    ----------
    objective : PredictionError
    problem : Problem
        Free parameters, bounds and transforms.
    values : dict
        Physical values of the free parameters to start from.
    max_nfev : int
        Residual evaluations of the least-squares solver at most (about
        one per iteration; each Jacobian costs one more per parameter).

    Returns
    -------
    Polish

    Raises
    ------
    ArithmeticError
        If the criterion is not finite at ``values`` (unstable closed loop).
    """
    start = {n: float(values[n]) for n in problem.names}
    z0 = np.asarray(problem.to_search(start), float)
    res = objective.residuals(problem.from_search(z0))
    r0 = None if res is None else np.concatenate(res)
    if r0 is None or not np.all(np.isfinite(r0)):
        raise ArithmeticError("the criterion is not finite at the start of the polish (unstable closed loop)")
    s0 = float(r0 @ r0)
    resid = _Residuals(objective, problem, 10.0 * np.abs(r0) + 10.0 * np.sqrt(np.mean(r0**2)))
    lo, hi = (np.asarray(b, float) for b in problem.search_bounds)
    s, z = _minimise(resid, z0, np.ones(len(z0), bool), lo, hi, max_nfev=max_nfev)
    if s < s0:
        out = {n: float(v) for n, v in problem.from_search(z).items()}
    else:
        s, out = s0, dict(start)
    return Polish(
        names=tuple(problem.names),
        start=start,
        values=out,
        fun_start=s0,
        fun=float(s),
        n_evaluations=resid.n_evaluations + 1,
    )


PROFILE_RTOL = 0.05
"""float: tolerance of profile intervals, relative to their threshold: an interval end is located within
it, and a point lower than the estimate by more than it is a lower minimum (:func:`profile_interval`)."""


def _adjustment(cov_z, jtj_inv, j) -> float:
    """Ratio of the sandwich variance to the white-residual variance of search coordinate ``j``."""
    return float(cov_z[j, j] / jtj_inv[j, j]) if jtj_inv[j, j] > 0 else float("nan")


def criterion_thresholds(objective, problem, values, *, level=0.95, step=1e-4, max_lag=200, engine=None) -> dict:
    """The rise of the criterion that ends each free parameter's profile interval.

    ``chi2_1(level)`` times the ratio of the parameter's sandwich variance
    to its white-residual variance, as in :func:`profile_interval`; nan for
    a parameter with zero sensitivity.  ``PROFILE_RTOL`` times it is the
    drop of the criterion that counts as a lower minimum.

    Parameters
    ----------
    objective, problem, values, level, step, max_lag, engine : see :func:`profile_interval`.

    Returns
    -------
    dict of str to float
        ``name -> threshold`` [criterion units].
    """
    import scipy.stats

    _, cov_z, jtj_inv, _ = _search_covariances(objective, problem, values, step=step, max_lag=max_lag, engine=engine)
    k = float(scipy.stats.chi2.ppf(level, 1))
    return {n: k * _adjustment(cov_z, jtj_inv, j) for j, n in enumerate(problem.names)}


def profile_interval(
    objective,
    problem,
    values,
    name,
    *,
    level=0.95,
    step=1e-4,
    max_lag=200,
    rtol=PROFILE_RTOL,
    max_points=12,
    max_nfev=100,
    max_rebase=2,
    engine=None,
) -> ProfileInterval:
    """Profile-likelihood confidence interval of one free parameter.

    The linearised interval ``estimate -+ z se`` fails where the criterion
    is far from quadratic over the interval (strongly correlated pairs such
    as ``tau_theta_a`` and ``V_theta_a``).  This interval holds the
    parameter at trial values, re-minimises the criterion over every other
    free parameter, and takes the values where the minimum has risen by the
    threshold ``chi2_1(level) * a``.  The factor ``a`` is the ratio of the
    sandwich variance of the parameter to its white-residual variance
    ``[(J'J)^-1]_jj`` (the weighted residual is low-passed, hence not white):
    for a criterion that is quadratic in the search coordinates, the
    interval is exactly the linearised one, and elsewhere it follows the
    criterion's shape (asymmetric, or open where the data do not bound the
    parameter).  This is the magnitude-adjusted profile of a misspecified
    (here: coloured-residual) likelihood [1]_.

    Parameters
    ----------
    objective : PredictionError
    problem : Problem
        Free parameters, bounds and transforms (the profile runs in search
        coordinates, log for positive parameters).
    values : dict
        Physical values of the free parameters at the optimum.
    name : str
        The parameter to profile (one of ``problem.names``).
    level : float
        Confidence level.
    step, max_lag : see :func:`assess_uncertainty`.
    rtol : float
        Relative tolerance on the threshold at each end.
    max_points : int
        Profile points per side at most.
    max_nfev : int
        Residual evaluations per inner least-squares solve at most (plus
        its Jacobians).
    max_rebase : int
        Where the profile meets a point below the polished optimum (a
        second basin of the criterion along the profile), the interval is
        re-based on that point and searched again, at most this many times.
    engine : Engine, optional
        Parallel map for the sensitivities.

    Returns
    -------
    ProfileInterval

    References
    ----------
    .. [1] Chandler, R. E. and Bate, S. (2007). Inference for clustered data
       using the independence loglikelihood. Biometrika 94(1), 167-183.
    .. [2] Venzon, D. J. and Moolgavkar, S. H. (1988). A method for computing
       profile-likelihood-based confidence intervals. Applied Statistics
       37(1), 87-94.
    """
    import scipy.stats

    if name not in problem.names:
        raise ValueError(f"cannot profile '{name}': not a free parameter ({', '.join(problem.names)})")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    j = list(problem.names).index(name)
    sens, cov_z, jtj_inv, res = _search_covariances(
        objective, problem, values, step=step, max_lag=max_lag, engine=engine
    )
    k = float(scipy.stats.chi2.ppf(level, 1))
    adjustment = _adjustment(cov_z, jtj_inv, j)
    if not (math.isfinite(adjustment) and adjustment > 0):
        raise ArithmeticError(f"cannot profile '{name}': its sensitivity is zero")
    threshold = k * adjustment
    lo, hi = (np.asarray(b, float) for b in problem.search_bounds)
    z_hat = np.asarray(problem.to_search(values), float)
    r0 = np.concatenate(res)
    resid = _Residuals(objective, problem, 10.0 * np.abs(r0) + 10.0 * np.sqrt(np.mean(r0**2)))
    all_free = np.ones(len(z_hat), bool)
    others = all_free.copy()
    others[j] = False
    value_of = lambda z: problem.from_search(z)[name]  # noqa: E731
    sd = math.sqrt(cov_z[j, j])
    points = []  # (value, criterion S, search vector)
    record = lambda z, s_: points.append((value_of(z), s_, z))  # noqa: E731

    def search_side(z_from, s_ref, side, delta0):
        # one end of the interval, searched out from z_from (criterion s_ref at the minimum)
        return _profile_side(
            resid,
            z_from,
            s_ref,
            j,
            side,
            others,
            lo,
            hi,
            threshold,
            delta0=delta0,
            rtol=rtol,
            max_points=max_points,
            max_nfev=max_nfev,
            record=record,
        )

    z_start = z_hat
    for _ in range(max_rebase + 1):
        s_min, z_min = _minimise(resid, z_start, all_free, lo, hi, max_nfev=4 * max_nfev)
        record(z_min, s_min)
        located, lowest = True, (s_min, z_min)
        ends, open_ = {}, {}
        for side in (-1, 1):
            end, is_open, ok, low = search_side(z_min, s_min, side, math.sqrt(k) * sd)
            located &= ok
            if low[0] < lowest[0]:
                lowest = low
            ends[side], open_[side] = z_min[j] + side * end, is_open
        if lowest[0] >= s_min - rtol * threshold:
            break
        z_start = lowest[1]  # a lower point on the profile: re-base the interval on it and search again
    # points of an earlier pass may lie inside the confidence set but beyond a barrier that rises above
    # the threshold: the set is then not one interval; report its hull, searched out from the outermost one
    disjoint = False
    for side in (-1, 1):
        beyond = [z for _, s_, z in points if s_ - s_min <= threshold and side * (z[j] - ends[side]) > 0]
        if not beyond:
            continue
        disjoint = True
        z_out = max(beyond, key=lambda z: side * z[j])
        end, is_open, ok, _ = search_side(z_out, s_min, side, 0.5 * math.sqrt(k) * sd)
        located &= ok
        ends[side], open_[side] = z_out[j] + side * end, is_open
    at = lambda zj: value_of(np.concatenate([z_min[:j], [zj], z_min[j + 1 :]]))  # noqa: E731
    estimate = value_of(z_min)
    min_rise = min(s_ for _, s_, _ in points) - s_min
    optimum = {n: float(v) for n, v in problem.from_search(z_min).items()}
    converged = located and min_rise >= -rtol * threshold
    se = sd * _dx_dz(problem.transforms[j], values[name])
    return ProfileInterval(
        name=name,
        level=level,
        estimate=estimate,
        lower=at(ends[-1]),
        upper=at(ends[1]),
        lower_open=open_[-1],
        upper_open=open_[1],
        linear_lower=values[name] - math.sqrt(k) * se,
        linear_upper=values[name] + math.sqrt(k) * se,
        threshold=threshold,
        adjustment=adjustment,
        min_rise=min_rise,
        disjoint=disjoint,
        points=tuple(sorted((v, s_ - s_min) for v, s_, _ in points)),
        converged=converged,
        n_evaluations=resid.n_evaluations,
        optimum=optimum,
        drop=float(r0 @ r0 - s_min),
    )


def _profile_side(
    resid, z_min, s_min, j, side, others, lo, hi, threshold, *, delta0, rtol, max_points, max_nfev, record
):
    """One end of a profile interval: ``(delta, open, located, (lowest S, its z))``.

    Steps out from ``z_min`` along coordinate ``j`` by a scaled-quadratic
    secant (``delta * sqrt(threshold / rise)``, at most 4x per step) until
    the rise brackets the threshold, then by safeguarded regula falsi
    inside the bracket.  Each point re-minimises the ``others``, warm-started
    from the nearest inner point.
    """
    limit = (hi[j] - z_min[j]) if side > 0 else (z_min[j] - lo[j])
    lowest = (math.inf, None)
    if limit <= 0.0:
        return 0.0, True, True, lowest
    delta = min(delta0, limit)
    inner, r_inner, outer, r_outer = 0.0, 0.0, math.inf, math.inf
    warm = z_min
    for _ in range(max_points):
        z = warm.copy()
        z[j] = z_min[j] + side * delta
        s, z_opt = _minimise(resid, z, others, lo, hi, max_nfev=max_nfev)
        record(z_opt, s)
        if s < lowest[0]:
            lowest = (s, z_opt)
        rise = s - s_min
        if abs(rise / threshold - 1.0) <= rtol:
            return delta, False, True, lowest
        if rise < threshold:
            inner, r_inner, warm = delta, rise, z_opt
            if delta >= limit:
                return limit, True, True, lowest
        else:
            outer, r_outer = delta, rise
        if math.isfinite(outer):  # bracketed: regula falsi, kept off the ends of the bracket
            width = outer - inner
            t = (threshold - r_inner) / (r_outer - r_inner) if r_outer > r_inner else 0.5
            delta = inner + min(max(t, 0.1), 0.9) * width
        else:
            new = 2.0 * delta if rise <= 0.0 else delta * math.sqrt(threshold / rise)
            delta = min(max(new, delta * 1.05), 4.0 * delta, limit)
    # not located within max_points: the outer end of the bracket (conservative), else the last point
    return (outer if math.isfinite(outer) else delta), False, False, lowest
