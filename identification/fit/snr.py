"""Noise as signal-to-noise ratios: the SNR fixed point and the re-identification of section 5 [1]_.

Section 5 of Niu & Cole [1]_ (eq. 5) parameterises the driver's process and
measurement noise by signal-to-noise ratios,

    SNR_W = RMS(T_a)/W,  SNR_e = RMS(e)/V_e,  SNR_psi = RMS(psi)/V_psi,
    SNR_theta_a = RMS(theta_a)/V_theta_a,

with the RMS values of each trial taken over its identification window from
the model's own closed-loop response:

    RMS(x)^2 = mean(x_det^2) + var_noise(x),

``x_det`` the deterministic response to the trial's measured ``r`` and
``T_d`` (from the start of the record, cut to the window) and ``var_noise``
the stationary variance due to all four driver noises.  Both depend on the
stds ``s = (W, V_e, V_psi, V_theta_a)`` (through the Kalman gain, and
``var_noise`` through the noise itself), so for given SNRs the stds of a
trial solve a fixed point, :func:`snr_fixed_point`.  One shared SNR set
therefore gives each trial its own stds.

The fixed point
---------------
Write ``q = s**2`` and ``var_noise(x) = sum_j V_xj(s) q_j``, where
``V_xj`` is the variance of channel ``x`` per unit variance of noise source
``j`` (the closed loop's state-space matrices, one discrete Lyapunov
equation per source, sharing one Schur decomposition; their sum is exactly
:meth:`steerfeel.DriverModel.noise_covariance`).  ``V`` and the
deterministic mean squares ``D_x`` depend on ``s`` only through the Kalman
gain, which depends only on the ratios of the stds.  With the gain frozen,
the fixed point is linear in ``q``:

    (diag(SNR^2) - V_ff) q_f = D_f + V_fk q_k        (f: channels given an SNR, k: kept stds),

which has a positive solution exactly when the spectral radius ``rho`` of
``diag(SNR^-2) V_ff`` is below 1 (an M-matrix).  :func:`snr_fixed_point`
iterates this frozen-gain solve (rebuilding the model at each new ``s``),
with Anderson acceleration near the solution; it converges linearly with a
small ratio (about 0.03 at the defaults).  When ``rho >= 1`` the noise feeds itself faster than it grows:
no solution exists at that gain, and the stds are stepped up by 10 along the
Perron vector; where ``rho`` stays above 1 as the stds grow (its remaining
drift smaller than its excess over 1), no fixed point exists.

Existence: the SNR limits
-------------------------
For one channel with the other stds fixed, ``h(s_x) = RMS(x)/s_x`` tends to
infinity as ``s_x -> 0`` (the deterministic part) and, as ``s_x -> inf``, to
``sqrt(V_xx)`` at the limiting Kalman gain — the std of ``x`` due to its own
noise source alone per unit of that std — because the deterministic part
and the other noises become negligible.  By continuity a fixed point exists
for every ``SNR_x`` above that limit (:func:`snr_limits`).  For the process
noise it is the T_a noise that ``w`` itself causes: 0.3108 W at the
defaults in trial 3, falling to 0.3063 W as ``W -> inf`` (the filter then
trusts the measurements fully); ``h`` decreases monotonically at the
defaults, so below 0.3063 there is no fixed point.  For the measurement
noises the limit is 0: a channel whose noise grows is ignored by the filter,
so its own noise contributes less and less (``RMS(e)/V_e`` falls like
``V_e^-1/2``).  With several SNRs given jointly the stds grow together and
the other channels' noise also feeds ``x``; the joint limit is then higher
(the spectral-radius condition above), and the solver detects it.  At the
defaults (trial 3, the other SNRs at the values the defaults imply): 0.30635
with V_theta_a kept (the section-5 setting), 0.30897 with all four SNRs
given; in trial 2 (no trail: no torque feedback) 0.31427 alone, 0.31428 and
0.31814.

Cost
----
One fixed point takes 5-7 model builds from the defaults' stds (up to about
15 near a limit), each about 24 ms at the defaults (closed loop 6 ms,
deterministic response 4 ms, the four Lyapunov solves 14 ms), so one
evaluation of :class:`SNRPredictionError` over trials 2 and 3 (300 s records)
costs about 12 builds, 0.3 s, against 0.03 s for the plain prediction error.
The four unit variances of each build are solved on the 81-state
plant/estimation-error loop (:meth:`steerfeel.DriverModel.unit_noise_covariances`),
about 5x faster than one Lyapunov equation of the whole loop per source.
The points of an SQP finite-difference stencil are evaluated by
:meth:`SNRPredictionError.near` of the stencil's centre: their fixed points
start from the centre's solution and take 3 builds instead of 5-7
(docs/performance.md).

Identifiability
---------------
The prediction error depends on the stds only through the Kalman gain, i.e.
through their ratios, so it hardly sees the common scale of the SNRs: with
SNR_W free its standard error is hundreds of times its value.  As in the
paper (which reports the scaled SNR_W), :func:`identify_snr` therefore fixes
SNR_W during the fit and then scales it to the measured noise
(:func:`scale_snr_W`: the noise-variance equation of the single-set
procedure, each trial at its own fixed point).

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, section 5, eq. (5).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

import steerfeel as sf
from identification.engine.optimize import FitResult, minimize
from identification.engine.problem import Problem
from identification.fit.checkpoint import Checkpoint, derived_seed, fingerprint
from identification.fit.noise import noise_balance, sample_variance_se
from identification.fit.objective import PredictionError, TrialTarget, identification_window
from identification.fit.validation import validation_table
from steerfeel.files import json_default

__all__ = [
    "SNR_NAMES",
    "STD_NAMES",
    "CHANNELS",
    "SNR_BOUNDS",
    "SNRSolution",
    "snr_fixed_point",
    "implied_snr",
    "snr_limits",
    "snr_bounds",
    "SNRPredictionError",
    "snr_problem",
    "scale_snr_W",
    "SNRResult",
    "identify_snr",
]

SNR_NAMES = ("SNR_W", "SNR_e", "SNR_psi", "SNR_theta_a")
"""tuple of str: the SNR parameters of [1]_ eq. (5), in the order of :data:`STD_NAMES`."""
STD_NAMES = ("W", "V_e", "V_psi", "V_theta_a")
"""tuple of str: the noise stds each SNR replaces."""
CHANNELS = ("T_a", "e", "psi", "theta_a")
"""tuple of str: the signal of each SNR (muscle torque [N m], path error [m], heading [rad], muscle angle [rad])."""
_NOISE_INPUTS = ("w", "v_e", "v_psi", "v_theta_a")
_STD_OF = dict(zip(SNR_NAMES, STD_NAMES))
_SNR_OF = dict(zip(STD_NAMES, SNR_NAMES))

SNR_BOUNDS = {"SNR_W": (0.05, 100.0), "SNR_e": (0.05, 1000.0), "SNR_psi": (0.05, 1000.0), "SNR_theta_a": (0.05, 1000.0)}
"""dict of str to tuple: floor of the lower bound and the upper bound of each SNR [-].

The lower bound used by :func:`snr_bounds` is the larger of the floor and
``lower_margin`` times the computed limit.  At the defaults the SNRs the
parameters imply are 0.60 (W), 12.8 (e), 5.9 (psi), 42 (theta_a) in trial 3,
and the paper's drivers have SNR_W near 0.47; an SNR of 1000 makes a noise
negligible and one of 0.05 puts its std at 20 times its signal's RMS.
"""

ROUNDOFF_FLOOR = 1e-7
"""float: relative std error accepted when the solver stalls above ``tol`` (model round-off, 1e-9 to 1e-8
in ill-conditioned corners such as SNR_psi near 0.1, where the heading is nearly ignored)."""

SCREENING_TOL = 1e-6
"""float: the fixed-point tolerance (on log std) of :meth:`SNRPredictionError.screening`, the GA's ranking."""

LIMIT_FACTOR = 1e6
"""float: the factor by which :func:`snr_limits` multiplies a std to reach its limit regime."""


# ---------------------------------------------------------------------------
# one evaluation of the channels at some stds


@dataclass(frozen=True)
class _Point:
    stds: np.ndarray  # (4,) [W, V_e, V_psi, V_theta_a]
    mean_square: np.ndarray  # (4,) mean(x_det^2) over the window per channel
    unit_var: np.ndarray  # (4, 4) variance of channel x per unit variance of source j
    theta_sw: np.ndarray = None  # noise-free theta_sw [rad] from the record's start to the window's end

    @property
    def noise_var(self):
        return self.unit_var @ self.stds**2

    @property
    def rms(self):
        return np.sqrt(self.mean_square + self.noise_var)


def _unit_variances(model):
    """(4, 4) array: stationary variance of each channel per unit variance of each noise source.

    Column ``j`` is the diagonal of the covariance per unit variance of
    source ``j`` alone (:meth:`steerfeel.DriverModel.unit_noise_covariances`:
    the four sources share one Schur factorisation of the closed loop).
    """
    covs = model.unit_noise_covariances(outputs=CHANNELS)
    out = np.empty((len(CHANNELS), len(_NOISE_INPUTS)))
    for j, source in enumerate(_NOISE_INPUTS):
        out[:, j] = np.diag(covs[source].matrix)
    return out


def _check_target(target):
    k0, k1 = (int(k) for k in target.window)
    n = len(target.r)
    if not 0 <= k0 < k1 <= n:
        raise sf.DataError(
            f"trial {target.trial.number}: identification window {target.window} is not inside "
            f"the record of {n} samples"
        )
    return k0, k1


def _with_stds(params, stds):
    return params.replace(**{n: float(v) for n, v in zip(STD_NAMES, stds)})


def _evaluate(params, target, stds):
    """The channels at some stds: a :class:`_Point`, or a one-line reason the loop is unusable."""
    _check_target(target)
    return _point_of(sf.DriverModel(_with_stds(params, stds), target.trial), target, stds)


def _point_of(model, target, stds):
    """The channels of a built loop at its stds ``stds``: a :class:`_Point`, or a one-line reason.

    The response covers every measured input of the trial up to the
    window's end, and includes the noise-free theta_sw for the objective.
    """
    k0, k1 = _check_target(target)
    if not model.is_stable:
        return model.reason or model.status
    inputs = {name: np.asarray(u)[:k1] for name, u in target.inputs().items()}
    y = model.response(inputs, outputs=CHANNELS + ("theta_sw",))
    ms = np.array([float(np.mean(y[c][k0:k1] ** 2)) for c in CHANNELS])
    try:
        uv = _unit_variances(model)
    except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
        return f"noise variance not computable ({exc})"
    if not (np.all(np.isfinite(ms)) and np.all(np.isfinite(uv))):
        return "non-finite response or noise variance"
    return _Point(
        stds=np.asarray(stds, float).copy(),
        mean_square=ms,
        unit_var=np.clip(uv, 0.0, None),
        theta_sw=y["theta_sw"],
    )


def _stds_of(params):
    return np.array([getattr(params, n) for n in STD_NAMES], float)


def _check_snr(snr):
    if not isinstance(snr, Mapping):
        raise sf.ParameterError(f"snr must be a dict of {', '.join(SNR_NAMES)}, got {snr!r}")
    out = {}
    for name, value in snr.items():
        if name not in SNR_NAMES:
            raise sf.ParameterError(f"unknown SNR '{name}' (known: {', '.join(SNR_NAMES)})")
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float, np.integer, np.floating))
            or not math.isfinite(float(value))
            or float(value) <= 0.0
        ):
            raise sf.ParameterError(f"{name} must be a positive finite number, got {value!r}")
        out[name] = float(value)
    return out


def _fmt_stds(stds):
    return ", ".join(f"{n} = {v:.4g}" for n, v in zip(STD_NAMES, stds))


# ---------------------------------------------------------------------------
# the fixed point


@dataclass(frozen=True)
class SNRSolution:
    """Outcome of :func:`snr_fixed_point` for one trial.

    Attributes
    ----------
    stds : dict of str to float
        ``W`` [N m], ``V_e`` [m], ``V_psi`` [rad], ``V_theta_a`` [rad]: the
        fixed point if ``converged``, else the best usable iterate (always
        finite and positive; the starting stds if the loop is unusable there).
    converged : bool
        Whether the fixed point was found to ``tol``.
    message : str
        One line: how it converged, or why not (no fixed point below the
        SNR limit, an unstable closed loop, too many iterations).
    rms : dict of str to float
        ``T_a`` [N m], ``e`` [m], ``psi`` [rad], ``theta_a`` [rad] at ``stds``
        over the identification window (deterministic part plus noise).
    snr : dict of str to float
        The SNRs achieved at ``stds`` (``rms / std``), for all four channels:
        the requested ones (to ``tol``) and those implied by the kept stds.
    n_iter : int
        Iterations (each builds one :class:`steerfeel.DriverModel`).
    n_models : int
        DriverModel builds (equal to ``n_iter``).
    residual : float
        Largest ``|log(std) - log(RMS/SNR)|`` over the requested channels at
        ``stds`` (relative error of the stds).
    """

    stds: dict
    converged: bool
    message: str
    rms: dict
    snr: dict
    n_iter: int
    n_models: int = 0
    residual: float = float("nan")

    def params(self, base) -> sf.DriverParams:
        """``base`` with these stds."""
        return base.replace(**self.stds)


def _solution(point, converged, message, it, resid):
    rms = point.rms
    return SNRSolution(
        stds={n: float(v) for n, v in zip(STD_NAMES, point.stds)},
        converged=bool(converged),
        message=message,
        rms={c: float(v) for c, v in zip(CHANNELS, rms)},
        snr={n: float(r / s) for n, r, s in zip(SNR_NAMES, rms, point.stds)},
        n_iter=int(it),
        n_models=int(it),
        residual=float(resid),
    )


def _perron(K):
    w, vecs = np.linalg.eig(K)
    i = int(np.argmax(np.abs(w)))
    v = np.abs(np.real(vecs[:, i]))
    return float(np.abs(w[i])), v / max(np.linalg.norm(v), 1e-300)


def snr_fixed_point(params, target, snr, *, tol: float = 1e-8, max_iter: int = 100, start=None) -> SNRSolution:
    """The noise stds of one trial that realise given SNRs ([1]_ eq. 5).

    Parameters
    ----------
    params : steerfeel.DriverParams
        Every other parameter; its stds are the starting point, and the stds
        of channels not in ``snr`` are kept.
    target : TrialTarget
        The trial: ``trial``, measured ``r`` [m] and ``T_d`` [N m] from the
        start of the record, identification ``window`` (samples).
    snr : dict of str to float
        Some of ``SNR_W``, ``SNR_e``, ``SNR_psi``, ``SNR_theta_a`` [-].
    tol : float, optional
        Convergence when every requested channel has
        ``|log(std) - log(RMS/SNR)| <= tol`` (relative error of the stds).
    max_iter : int, optional
        Largest number of iterations (each builds one DriverModel).
    start : dict of str to float, optional
        Starting stds (default: those of ``params``); kept channels always
        take ``params``' values.

    Returns
    -------
    SNRSolution
        Never raises for a missing fixed point or an unstable loop: those
        give ``converged=False`` and a one-line ``message``, with finite stds.

    Raises
    ------
    steerfeel.ParameterError
        For an unknown SNR name, a non-positive SNR, or bad options.
    steerfeel.DataError
        If the window is not inside the record.

    Notes
    -----
    Frozen-gain linear solves with Anderson acceleration (see the module
    notes); where they stop making progress — close to the SNR limit the
    Kalman gain's dependence on the stds dominates and the frozen map
    oscillates — MINPACK's hybrid Powell method (``scipy.optimize.root``,
    ``'hybr'``) takes over on ``log(std) - log(RMS/SNR)`` from the best
    point so far, within the remaining iterations.  Where it stalls above
    ``tol`` but within :data:`ROUNDOFF_FLOOR` (the model's round-off, in
    ill-conditioned corners) the solution counts as converged and says so.
    """
    return _solve_fixed_point(params, target, snr, tol=tol, max_iter=max_iter, start=start)[0]


def _solve_fixed_point(params, target, snr, *, tol, max_iter, start):
    """:func:`snr_fixed_point`, and the :class:`_Point` of its solution (None if the start is unusable)."""
    snr = _check_snr(snr)
    if not (isinstance(tol, (int, float)) and not isinstance(tol, bool) and tol > 0):
        raise sf.ParameterError(f"tol must be > 0, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise sf.ParameterError(f"max_iter must be a whole number >= 1, got {max_iter!r}")
    _check_target(target)
    s = _stds_of(params)
    if start is not None:
        for n, v in dict(start).items():
            if n not in STD_NAMES:
                raise sf.ParameterError(f"start: unknown std '{n}' (known: {', '.join(STD_NAMES)})")
            if (
                isinstance(v, bool)
                or not isinstance(v, (int, float, np.integer, np.floating))
                or not (math.isfinite(float(v)) and float(v) > 0)
            ):
                raise sf.ParameterError(f"start: {n} must be positive and finite, got {v!r}")
            if _SNR_OF[n] in snr:
                s[STD_NAMES.index(n)] = float(v)
    fp = _FixedPoint(params, target, snr, tol, int(max_iter))
    sol = fp.solve(s)
    return sol, fp.final


class _FixedPoint:
    """State of one fixed-point solve (evaluations counted, best point kept)."""

    def __init__(self, params, target, snr, tol, max_iter):
        self.params, self.target, self.tol, self.max_iter = params, target, tol, max_iter
        self.f = np.array([n in snr for n in SNR_NAMES])
        self.snr = np.array([snr.get(n, np.nan) for n in SNR_NAMES])
        self.n_models = 0
        self.best = None  # (resid, point, G)
        self.like = None  # the first DriverModel built: the others share its noise-free parts
        self.final = None  # the point of the returned solution
        self.trial = target.trial.number

    # -- evaluations ------------------------------------------------------
    def evaluate(self, s):
        """(point or reason, G or None); counts the build, keeps the best point."""
        self.n_models += 1
        if self.like is None:
            self.like = sf.DriverModel(_with_stds(self.params, s), self.target.trial)
            model = self.like
        else:  # the same loop at other stds: only the Kalman filter and the closed loop are rebuilt
            model = self.like.renoised(**{n: float(v) for n, v in zip(STD_NAMES, s)})
        point = _point_of(model, self.target, s)
        if isinstance(point, str):
            return point, None
        G = np.log(point.stds[self.f]) - np.log(point.rms[self.f] / self.snr[self.f])
        resid = float(np.max(np.abs(G))) if G.size else 0.0
        if self.best is None or resid < self.best[0]:
            self.best = (resid, point, G)
        return point, G

    def done(self, converged, message, point=None):
        """The solution at ``point`` (default: the best point so far)."""
        point = self.best[1] if point is None else point
        self.final = point
        if self.f.any():
            G = np.log(point.stds[self.f]) - np.log(point.rms[self.f] / self.snr[self.f])
            resid = float(np.max(np.abs(G)))
        else:
            resid = 0.0
        return _solution(point, converged, f"trial {self.trial}: {message}", self.n_models, resid)

    def converged(self):
        resid = self.best[0]
        return self.done(
            True, f"SNR fixed point found with {self.n_models} models (max relative std error {resid:.1e})"
        )

    # -- the solve ------------------------------------------------------------
    def solve(self, s):
        f = self.f
        point, G = self.evaluate(s)
        if isinstance(point, str):
            return SNRSolution(
                stds={n: float(v) for n, v in zip(STD_NAMES, s)},
                converged=False,
                message=f"trial {self.trial}: closed loop unusable at the starting stds {_fmt_stds(s)} ({point})",
                rms={c: float("nan") for c in CHANNELS},
                snr={n: float("nan") for n in SNR_NAMES},
                n_iter=1,
                n_models=1,
            )
        if not f.any():
            return self.done(True, "no SNR given, stds kept")
        s_first = s.copy()
        hist_u, hist_r, rho_up, resids = [], [], [], []
        last_good = point
        backtracks = 0
        while True:
            if isinstance(point, str):
                if backtracks >= 4 or self.n_models >= self.max_iter:
                    return self.done(
                        False, f"closed loop unusable during the SNR fixed point at {_fmt_stds(s)} ({point})"
                    )
                backtracks += 1
                s = np.exp(0.5 * (np.log(s) + np.log(last_good.stds)))
                hist_u.clear()
                hist_r.clear()
                point, G = self.evaluate(s)
                continue
            backtracks = 0
            last_good = point
            resid = float(np.max(np.abs(G)))
            if resid <= self.tol:
                return self.converged()
            if self.n_models >= self.max_iter:
                return self.done(
                    False,
                    f"SNR fixed point not converged in {self.max_iter} iterations "
                    f"(max relative std error {self.best[0]:.2e})",
                )
            resids.append(resid)
            sn2 = self.snr[f] ** 2
            V = point.unit_var
            K = V[np.ix_(f, f)] / sn2[:, None]
            rhs = (point.mean_square[f] + V[np.ix_(f, ~f)] @ point.stds[~f] ** 2) / sn2
            rho, v = _perron(K)
            u = np.log(point.stds[f])
            if rho < 1.0 - 1e-9:
                rho_up.clear()
                if len(resids) >= 4 and min(resids[-3:]) > 0.5 * min(resids[:-3]):
                    return self.robust()  # no progress in three iterations
                q = np.linalg.solve(np.eye(int(f.sum())) - K, rhs)
                if not (np.all(np.isfinite(q)) and np.all(q > 0)):
                    return self.done(
                        False, "no SNR fixed point: the signals have no deterministic part to scale the noise on", point
                    )
                u_plain = 0.5 * np.log(q)
                r = u_plain - u
                hist_u.append(u)
                hist_r.append(r)
                if len(hist_u) > 4:
                    hist_u.pop(0)
                    hist_r.pop(0)
                u_next = u_plain
                if len(hist_u) >= 2 and np.max(np.abs(r)) < 0.2:
                    dU = np.column_stack([hist_u[i + 1] - hist_u[i] for i in range(len(hist_u) - 1)])
                    dR = np.column_stack([hist_r[i + 1] - hist_r[i] for i in range(len(hist_r) - 1)])
                    gamma, *_ = np.linalg.lstsq(dR, r, rcond=None)
                    u_acc = u + r - (dU + dR) @ gamma
                    if np.all(np.isfinite(u_acc)) and np.max(np.abs(u_acc - u_plain)) < 2.0 * np.max(np.abs(r)):
                        u_next = u_acc
                s = point.stds.copy()
                s[f] = np.exp(u_next)
            else:
                # no solution at this Kalman gain: the noise feeds itself; grow along the Perron vector
                hist_u.clear()
                hist_r.clear()
                rho_up.append(rho)
                grown = float(np.max(point.stds[f] / s_first[f]))
                if (len(rho_up) >= 2 and rho - 1.0 > abs(rho_up[-1] - rho_up[-2])) or grown > 1e12:
                    return self.no_fixed_point(point, G, rho)
                q = point.stds[f] ** 2
                s = point.stds.copy()
                s[f] = np.sqrt(q + 99.0 * np.linalg.norm(q) * v)
            point, G = self.evaluate(s)

    def no_fixed_point(self, point, G, rho):
        f = self.f
        idx = np.flatnonzero(f)
        rms = point.rms
        if idx.size == 1:
            i = int(idx[0])
            self.n_models += 1
            try:
                lim = snr_limits(
                    self.params.replace(**{n: float(v) for n, v in zip(STD_NAMES, point.stds) if n != STD_NAMES[i]}),
                    self.target,
                    names=(SNR_NAMES[i],),
                )[SNR_NAMES[i]]
                what = f"its limit {lim:.4g}"
            except sf.SteerfeelError:
                what = (
                    f"RMS({CHANNELS[i]})/{STD_NAMES[i]} = {rms[i] / point.stds[i]:.4g} at "
                    f"{STD_NAMES[i]} = {point.stds[i]:.4g}"
                )
            return self.done(
                False,
                f"no SNR fixed point: {SNR_NAMES[i]} = {self.snr[i]:.4g} is below {what} "
                f"(RMS({CHANNELS[i]})/{STD_NAMES[i]} as {STD_NAMES[i]} -> inf: the {CHANNELS[i]} "
                f"noise that {_NOISE_INPUTS[i]} alone causes per unit {STD_NAMES[i]})",
                point,
            )
        parts = [
            f"{SNR_NAMES[i]} = {self.snr[i]:.4g} vs RMS({CHANNELS[i]})/{STD_NAMES[i]} -> {rms[i] / point.stds[i]:.4g}"
            for k, i in enumerate(idx)
            if G[k] < 0
        ] or [f"{SNR_NAMES[i]} = {self.snr[i]:.4g}" for i in idx]
        return self.done(
            False,
            f"no SNR fixed point: the noise alone outgrows the signal as the stds grow "
            f"(spectral radius {rho:.4f} >= 1; {'; '.join(parts)})",
            point,
        )

    def robust(self):
        """Hybrid Powell on G(u) from the best point, within the remaining budget."""
        f = self.f
        _, best, _ = self.best
        base = best.stds.copy()
        u0 = np.log(base[f])
        offset = 10.0  # keeps the iterates away from 0 for MINPACK's relative tests

        def fun(x):
            s = base.copy()
            s[f] = np.exp(np.clip(x - offset + u0, -700.0, 700.0))
            if self.n_models >= self.max_iter:
                raise _Budget()
            point, G = self.evaluate(s)
            if isinstance(point, str):
                return np.full(int(f.sum()), 10.0)
            if self.best[0] <= self.tol:
                raise _Done()
            return G

        x0 = np.full(int(f.sum()), offset)
        stalled = False
        try:
            scipy.optimize.root(
                fun,
                x0,
                method="hybr",
                options={
                    "xtol": self.tol / (10.0 * offset),
                    "factor": 0.1,
                    "maxfev": max(self.max_iter - self.n_models, 1),
                },
            )
            stalled = True
        except (_Done, _Budget):
            pass
        if self.best[0] <= self.tol:
            return self.converged()
        if stalled and self.best[0] <= ROUNDOFF_FLOOR:
            return self.done(
                True,
                f"SNR fixed point found with {self.n_models} models to the round-off floor of "
                f"the model (max relative std error {self.best[0]:.1e} > tol {self.tol:.1e})",
            )
        return self.done(
            False,
            f"SNR fixed point not converged in {self.n_models} iterations "
            f"(max relative std error {self.best[0]:.2e}; close to the SNR limit?)",
        )


class _Done(Exception):
    pass


class _Budget(Exception):
    pass


def implied_snr(params, target) -> dict:
    """The SNRs that ``params``' own stds imply in one trial (``RMS(x)/std``, all four).

    Raises
    ------
    steerfeel.UnstableClosedLoop
        If the closed loop is unstable.
    """
    point = _evaluate(params, target, _stds_of(params))
    if isinstance(point, str):
        raise sf.UnstableClosedLoop(f"trial {target.trial.number}: {point}")
    return {n: float(r / s) for n, r, s in zip(SNR_NAMES, point.rms, point.stds)}


def snr_limits(params, target, *, names=SNR_NAMES, factor: float = LIMIT_FACTOR) -> dict:
    """Lower limit of each SNR above which its fixed point exists (the other stds kept).

    For channel ``x`` the limit is ``lim RMS(x)/s_x`` as ``s_x -> inf`` with
    the other stds at ``params``' values: the std of ``x`` due to its own
    noise source alone per unit of that std, at the Kalman gain of that
    limit.  It is evaluated at ``s_x = factor * params.s_x`` (the ratio
    converges like ``1/factor`` for W: 0.306346 at 1e4, 0.306343 at 1e5 and
    1e6 at the defaults).  For the measurement noises the limit is 0 and the
    value returned (1e-4 or less at the defaults) is an upper estimate.

    Parameters
    ----------
    params : steerfeel.DriverParams
    target : TrialTarget
    names : sequence of str, optional
        The SNRs wanted (default all four).
    factor : float, optional
        How far the std is pushed (default :data:`LIMIT_FACTOR`); smaller
        factors are tried if the closed loop cannot be built there.

    Returns
    -------
    dict of str to float
        ``SNR_x -> limit`` [-].

    Raises
    ------
    steerfeel.UnstableClosedLoop
        If no closed loop can be built at any factor down to 10.
    """
    out = {}
    for name in names:
        if name not in SNR_NAMES:
            raise sf.ParameterError(f"unknown SNR '{name}' (known: {', '.join(SNR_NAMES)})")
        i = SNR_NAMES.index(name)
        fac = float(factor)
        while True:
            s = _stds_of(params)
            s[i] *= fac
            point = _evaluate(params, target, s)
            if not isinstance(point, str):
                out[name] = float(math.sqrt(point.unit_var[i, i]))
                break
            fac /= 10.0
            if fac < 10.0:
                raise sf.UnstableClosedLoop(
                    f"trial {target.trial.number}: the limit of {name} is not computable ({point})"
                )
    return out


def snr_bounds(params, targets, *, lower_margin: float = 1.05, upper=None, names=SNR_NAMES) -> dict:
    """Search bounds of the SNRs, starting above their computed limits.

    Parameters
    ----------
    params : steerfeel.DriverParams
        The parameters the limits are computed at (e.g. the start of a fit).
    targets : sequence of TrialTarget
        The trials; the limit of each SNR is the largest over them.
    lower_margin : float, optional
        Lower bound = max(floor of :data:`SNR_BOUNDS`, ``lower_margin`` x limit).
    upper : dict of str to float, optional
        Upper bounds replacing those of :data:`SNR_BOUNDS`.
    names : sequence of str, optional
        The SNRs wanted (default all four).

    Returns
    -------
    dict of str to tuple
        ``SNR_x -> (lower, upper)`` [-].
    """
    if not (isinstance(lower_margin, (int, float)) and lower_margin >= 1.0):
        raise sf.ParameterError(f"lower_margin must be >= 1, got {lower_margin!r}")
    upper = {} if upper is None else dict(upper)
    unknown = sorted(set(upper) - set(SNR_NAMES))
    if unknown:
        raise sf.ParameterError(f"upper: unknown SNR '{unknown[0]}' (known: {', '.join(SNR_NAMES)})")
    names = tuple(names)
    limits = {n: 0.0 for n in names}
    for tg in targets:
        for n, v in snr_limits(params, tg, names=names).items():
            limits[n] = max(limits[n], v)
    out = {}
    for n in names:
        floor, hi = SNR_BOUNDS[n]
        hi = float(upper.get(n, hi))
        lo = max(floor, float(lower_margin) * limits[n])
        if not lo < hi:
            raise sf.ParameterError(
                f"{n}: lower bound {lo:.4g} (limit {limits[n]:.4g} x {lower_margin:g}) is not "
                f"below the upper bound {hi:.4g}"
            )
        out[n] = (float(lo), hi)
    return out


# ---------------------------------------------------------------------------
# the objective


class SNRPredictionError:
    """Weighted prediction error (eq. 3) with the noise given as SNRs, over trials.

    For each trial the stds are solved from the shared SNRs
    (:func:`snr_fixed_point`, from ``base``'s stds), then the trial's cost is
    :class:`~identification.fit.objective.PredictionError` of that trial at
    those stds; the costs are summed.  Nothing is cached across calls, so
    the value is a deterministic function of the values, and the object is
    picklable.

    Parameters
    ----------
    targets : sequence of TrialTarget
        The trials.
    base : steerfeel.DriverParams
        Every parameter not being fitted; its stds start each fixed point
        and are kept for channels without an SNR.
    snr : dict of str to float, optional
        SNRs that are fixed (not free), e.g. ``SNR_W`` while it is scaled
        separately; free values of the same name override them.
    starts : sequence of dict, optional
        Per trial, the stds each fixed point starts from (default: ``base``'s);
        e.g. the fixed points at the start of a fit, which saves about two
        model builds per trial near it.  Fixed at construction, so the
        objective stays a pure function of its values.
    tol, max_iter : see :func:`snr_fixed_point` (default tol 1e-9: well
        below the optimiser's finite-difference steps and above the
        round-off floor of the fixed point, about 1e-10).

    Notes
    -----
    Called on a dict of physical values of the free parameters: any of
    ``SNR_W``, ``SNR_e``, ``SNR_psi``, ``SNR_theta_a`` (not together with the
    std it replaces) and any other parameter of ``base``.  No fixed point or
    an unstable loop in a trial raises :class:`steerfeel.UnstableClosedLoop`
    with the fixed point's message, which
    :class:`~identification.engine.problem.Problem` turns into its finite penalty
    (counted).  ``params``, ``simulate``, ``residuals`` and ``targets``
    follow :class:`PredictionError`'s interface (with one parameter set per
    trial), so :func:`identification.fit.uncertainty.assess_uncertainty` works
    on this objective too.
    """

    def __init__(self, targets, *, base, snr=None, starts=None, tol: float = 1e-9, max_iter: int = 100):
        self.targets = tuple(targets)
        if not self.targets:
            raise sf.ParameterError("SNRPredictionError needs at least one trial")
        if starts is None:
            self.starts = (None,) * len(self.targets)
        else:
            self.starts = tuple(None if s is None else {k: float(v) for k, v in dict(s).items()} for s in starts)
            if len(self.starts) != len(self.targets):
                raise sf.ParameterError(f"starts: expected one per trial ({len(self.targets)}), got {len(self.starts)}")
        self.base = base
        self.snr = _check_snr({} if snr is None else snr)
        self.tol = float(tol)
        self.max_iter = int(max_iter)

    def split(self, values):
        """``(snr, physical)``: the SNRs (fixed ones included) and the other values."""
        values = dict(values or {})
        snr = dict(self.snr)
        phys = {}
        for name, v in values.items():
            if name in SNR_NAMES:
                snr[name] = v
            else:
                phys[name] = v
        for name in snr:
            if _STD_OF[name] in phys:
                raise sf.ParameterError(f"{name} and {_STD_OF[name]} cannot both be given")
        return _check_snr(snr), phys

    def solutions(self, values) -> list:
        """The fixed point of each trial (:class:`SNRSolution`) at some values."""
        snr, phys = self.split(values)
        base = self.base.replace(**phys) if phys else self.base
        return [
            snr_fixed_point(base, tg, snr, tol=self.tol, max_iter=self.max_iter, start=st)
            for tg, st in zip(self.targets, self.starts)
        ]

    def _solved(self, values):
        """``(params, point)`` per trial at ``values``; raises if a trial has no fixed point."""
        snr, phys = self.split(values)
        base = self.base.replace(**phys) if phys else self.base
        out = []
        for tg, st in zip(self.targets, self.starts):
            sol, point = _solve_fixed_point(base, tg, snr, tol=self.tol, max_iter=self.max_iter, start=st)
            if not sol.converged:
                raise sf.UnstableClosedLoop(sol.message)
            out.append((sol.params(base), point))
        return out

    def trial_params(self, values) -> list:
        """One ``DriverParams`` per trial (its stds from its fixed point).

        Raises
        ------
        steerfeel.UnstableClosedLoop
            If a trial has no fixed point or an unstable loop.
        """
        return [p for p, _ in self._solved(values)]

    def params(self, values):
        """Per-trial parameter sets (tuple), or None where a fixed point fails (for the uncertainty analysis)."""
        try:
            return tuple(self.trial_params(values))
        except (sf.SteerfeelError, ArithmeticError):
            return None

    def simulate(self, params):
        """Noise-free theta_sw per trial for per-trial parameter sets, or None."""
        if params is None:
            return None
        out = []
        for tg, p in zip(self.targets, params):
            sims = PredictionError([tg], base=p).simulate(p)
            if sims is None:
                return None
            out.append(sims[0])
        return out

    def residuals(self, values):
        """Weighted residuals per trial (as :meth:`PredictionError.residuals`), or None.

        Each trial's residual comes from the prediction of the fixed point's
        last loop (the loop at the solution's stds), not from a rebuild.
        """
        try:
            solved = self._solved(values)
            return [tg.residual(point.theta_sw) for tg, (_, point) in zip(self.targets, solved)]
        except (sf.SteerfeelError, ArithmeticError):
            return None

    def __call__(self, values) -> float:
        solved = self._solved(values)
        cost = float(
            sum(float(np.dot(e, e)) for e in (tg.residual(pt.theta_sw) for tg, (_, pt) in zip(self.targets, solved)))
        )
        if not math.isfinite(cost):
            raise sf.UnstableClosedLoop("non-finite cost in one of the trials")
        return cost

    def screening(self):
        """This objective with its fixed points solved to :data:`SCREENING_TOL` (for ranking a GA's population).

        A GA only ranks its individuals: a relative error of 1e-6 in the
        stds moves the cost by about that much, far below the differences
        between individuals, and saves about one of the six to seven closed
        loops a fixed point builds from a cold start at GA-like points
        (benchmarks/bench_snr_objective.py: 6.00 against 7.05 per fixed
        point).  The SQP and every reported value use the 1e-9 of this objective
        (:meth:`identification.engine.problem.Problem.screening_objective`).
        """
        return SNRPredictionError(
            self.targets,
            base=self.base,
            snr=self.snr,
            starts=None if all(s is None for s in self.starts) else self.starts,
            tol=max(self.tol, SCREENING_TOL),
            max_iter=self.max_iter,
        )

    def near(self, values):
        """This objective with each trial's fixed point started from its solution at ``values``.

        For the points of a finite-difference stencil around ``values``
        (:meth:`identification.engine.problem.Problem.near_objective`): the
        same values to the fixed point's tolerance, in about half the model
        builds (2-3 instead of 5-7 per trial), and the same numbers on any
        number of workers, since the starts depend only on ``values``.
        None if a trial has no fixed point at ``values``.
        """
        solutions = self.solutions(values)
        if not all(sol.converged for sol in solutions):
            return None
        return SNRPredictionError(
            self.targets,
            base=self.base,
            snr=self.snr,
            starts=[sol.stds for sol in solutions],
            tol=self.tol,
            max_iter=self.max_iter,
        )


def snr_problem(free, *, targets, base, bounds=None, snr=None, starts=None, tol: float = 1e-9) -> Problem:
    """A :class:`~identification.engine.problem.Problem` over SNRs and other parameters.

    Parameters
    ----------
    free : sequence of str
        Free parameters: SNR names (searched in log) and identified
        parameters (transform from ``sf.parameter_info``).
    targets : sequence of TrialTarget
    base : steerfeel.DriverParams
    bounds : dict of str to tuple, optional
        Bounds overriding the defaults: :func:`snr_bounds` at ``base`` for
        the SNRs, ``sf.default_bounds()`` for the rest.
    snr : dict, optional
        Fixed SNRs (see :class:`SNRPredictionError`).
    starts : sequence of dict, optional
        Per-trial starting stds of the fixed points (see :class:`SNRPredictionError`).
    tol : float, optional
        Fixed-point tolerance of the objective.

    Returns
    -------
    Problem
    """
    if isinstance(free, str):
        raise sf.ParameterError(f"free must be a sequence of names, got {free!r}")
    free = tuple(free)
    bounds = {} if bounds is None else {k: tuple(float(x) for x in v) for k, v in dict(bounds).items()}
    for n in free:
        if n not in SNR_NAMES and n not in sf.IDENTIFIED:
            raise sf.ParameterError(f"unknown free parameter '{n}' (known: {', '.join(SNR_NAMES + sf.IDENTIFIED)})")
        if n in SNR_NAMES and _STD_OF[n] in free:
            raise sf.ParameterError(f"{n} and {_STD_OF[n]} cannot both be free")
    need = [n for n in free if n in SNR_NAMES and n not in bounds]
    table = dict(snr_bounds(base, targets, names=need)) if need else {}
    defaults = sf.default_bounds(**{k: v for k, v in bounds.items() if k in sf.IDENTIFIED})
    table.update({k: v for k, v in bounds.items() if k in SNR_NAMES})
    lower, upper, transforms = [], [], []
    for n in free:
        lo, hi = table[n] if n in SNR_NAMES else defaults[n]
        lower.append(lo)
        upper.append(hi)
        transforms.append("log" if n in SNR_NAMES else sf.parameter_info(n)["transform"])
    objective = SNRPredictionError(
        targets, base=base, snr={k: v for k, v in (snr or {}).items() if k not in free}, starts=starts, tol=tol
    )
    return Problem(free, lower, upper, transforms=transforms, objective=objective)


# ---------------------------------------------------------------------------
# scaling SNR_W to the measured noise


def scale_snr_W(targets, params, snr, *, bounds, rtol: float = 1e-6, tol: float = 1e-9, starts=None) -> dict:
    """Solve the noise-variance equation (issue item 4) for SNR_W, the other SNRs fixed.

    ``g(SNR_W) = sum_i sigma^2_model,i - sum_i var(theta_sw_sim,i - theta_sw_exp,i) = 0`` with each
    trial's stds from its fixed point at the SNR set (so ``W`` and the SNR-given measurement stds
    move together).  ``g`` falls as SNR_W grows (less noise); the root is bracketed in ``bounds``.

    Returns
    -------
    dict
        ``SNR_W``, ``se`` (delta method, nan at a bound), ``bracketed``,
        ``message``, ``model_variance``, ``residual_variance`` [rad^2].
    """
    snr = _check_snr({k: v for k, v in snr.items() if k != "SNR_W"})
    lo, hi = (float(b) for b in bounds)
    starts = (None,) * len(targets) if starts is None else tuple(starts)

    def balance(x):
        s = dict(snr, SNR_W=x)
        mv = rv = 0.0
        residuals = []
        for tg, st in zip(targets, starts):
            sol = snr_fixed_point(params, tg, s, tol=tol, start=st)
            if not sol.converged:
                return None
            out = noise_balance([tg], sol.params(params))
            if out is None:
                return None
            mv += out[0]
            rv += out[1]
            residuals += out[2]
        return mv, rv, residuals

    def g(lx):
        out = balance(math.exp(lx))
        return float("nan") if out is None else out[0] - out[1]

    zl, zu = math.log(lo), math.log(hi)
    g_lo = g(zl)
    k = 0
    while not math.isfinite(g_lo) and k < 8:  # the limit may have moved with the other parameters
        k += 1
        zl = zl + 0.1 * (zu - zl)
        g_lo = g(zl)
    g_hi = g(zu)
    nan = float("nan")
    if not (math.isfinite(g_lo) and math.isfinite(g_hi)):
        return {
            "SNR_W": nan,
            "se": nan,
            "bracketed": False,
            "model_variance": nan,
            "residual_variance": nan,
            "message": "SNR_W not scaled: no fixed point at a bound of SNR_W",
        }

    def kept_at(bound, message):
        # no root in [exp(zl), exp(zu)]: SNR_W stays at the bound, with the variances there
        mv, rv, _ = balance(bound)
        return {
            "SNR_W": bound,
            "se": nan,
            "bracketed": False,
            "model_variance": mv,
            "residual_variance": rv,
            "message": message,
        }

    if g_hi > 0:
        return kept_at(
            math.exp(zu),
            f"no root: the model's noise exceeds the prediction-error variance even at the upper bound "
            f"SNR_W = {math.exp(zu):.4g} (measurement noise alone explains the residual); SNR_W kept at "
            f"the bound",
        )
    if g_lo < 0:
        return kept_at(
            math.exp(zl),
            f"no root: the prediction-error variance exceeds the model's noise even at the lower bound "
            f"SNR_W = {math.exp(zl):.4g}; SNR_W kept at the bound",
        )
    z = scipy.optimize.brentq(g, zl, zu, rtol=rtol, xtol=1e-12)
    x = math.exp(z)
    mv, rv, residuals = balance(x)
    h = 1e-3
    dg = (g(z + h) - g(z - h)) / (2 * h) / x  # d g / d SNR_W
    se_r = math.sqrt(sum(sample_variance_se(r) ** 2 for r in residuals))
    se = se_r / abs(dg) if dg != 0 and math.isfinite(dg) else float("inf")
    return {
        "SNR_W": x,
        "se": se,
        "bracketed": True,
        "model_variance": mv,
        "residual_variance": rv,
        "message": f"SNR_W scaled to {x:.4g} (model and prediction-error variances balanced)",
    }


# ---------------------------------------------------------------------------
# the section-5 re-identification


@dataclass
class SNRResult:
    """Outcome of :func:`identify_snr`: one SNR parameter set for several trials.

    Attributes
    ----------
    snr : dict of str to float
        The shared SNRs [-] (identified, scaled or kept; not those of unseen noises).
    params : dict of int to steerfeel.DriverParams
        Per trial, the parameters with the stds the SNRs imply there.
    implied_snr : dict of int to dict
        Per trial, all four SNRs at its stds (for an unseen noise: the SNR
        its kept std implies).
    rms : dict of int to dict
        Per trial, ``RMS(T_a)`` [N m], ``RMS(e)`` [m], ``RMS(psi)`` [rad],
        ``RMS(theta_a)`` [rad] over the identification window.
    vaf : dict of int to dict
        Per trial, :func:`identification.fit.validation.validation_table`'s row.
    se, crb : dict
        Standard error and Cramér-Rao bound of the free parameters (SNR_W:
        from its noise equation when scaled).
    fit : dict
        :meth:`identification.engine.optimize.FitResult.to_dict` of the fit.
    flags : dict
        ``unseen`` (kept, not identified), ``kept`` (their values),
        ``kept_stds``, ``snr_W`` (how SNR_W was set), ``at_bound``,
        ``uncertainty``.
    start : dict
        The SNRs the single set implies (geometric mean over the trials).
    trials : list of int
    fixed_point : dict of int to dict
        Per trial at the result: ``n_iter``, ``message``.
    cost : dict
        ``models_per_evaluation`` (DriverModel builds of one objective
        evaluation at the result) and ``seconds_per_evaluation``.
    config : dict
    seed : int
    """

    snr: dict
    params: dict
    implied_snr: dict
    rms: dict
    vaf: dict
    se: dict
    crb: dict
    fit: dict
    flags: dict
    start: dict
    trials: list
    fixed_point: dict = field(default_factory=dict)
    cost: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    seed: int = 0

    def to_dict(self) -> dict:
        """JSON-serialisable dict (trial keys as strings, params as dicts of every field)."""
        out = {
            k: getattr(self, k)
            for k in ("snr", "se", "crb", "fit", "flags", "start", "trials", "cost", "config", "seed")
        }
        out["params"] = {str(n): p.as_dict() for n, p in self.params.items()}
        for k in ("implied_snr", "rms", "vaf", "fixed_point"):
            out[k] = {str(n): v for n, v in getattr(self, k).items()}
        return json.loads(json.dumps(out, default=json_default))

    @classmethod
    def from_dict(cls, d) -> SNRResult:
        """Inverse of :meth:`to_dict`."""
        per = {k: {int(n): v for n, v in d.get(k, {}).items()} for k in ("implied_snr", "rms", "vaf", "fixed_point")}
        return cls(
            snr=d["snr"],
            params={int(n): sf.DriverParams(**v) for n, v in d["params"].items()},
            implied_snr=per["implied_snr"],
            rms=per["rms"],
            vaf=per["vaf"],
            se=d["se"],
            crb=d["crb"],
            fit=d["fit"],
            flags=d["flags"],
            start=d["start"],
            trials=list(d["trials"]),
            fixed_point=per["fixed_point"],
            cost=d.get("cost", {}),
            config=d.get("config", {}),
            seed=d.get("seed", 0),
        )


def _normalise_records(records):
    if isinstance(records, Mapping):
        return {int(n): r for n, r in records.items()}
    out = {}
    for rec in records:
        n = rec.metadata.get("trial")
        if n is None:
            raise sf.DataError(f"{rec.metadata.get('file', '<record>')}: the record has no trial number")
        out[int(n)] = rec
    return out


def _geomean(xs):
    return float(math.exp(sum(math.log(x) for x in xs) / len(xs)))


def identify_snr(
    records,
    params,
    *,
    trials=(2, 3),
    unseen=("k_r", "tau_theta_a", "V_theta_a"),
    fixed=(),
    targets=None,
    bj_summaries=None,
    snr_W: str = "scaled",
    config=None,
    seed: int = 0,
    engine=None,
    checkpoint=None,
    uncertainty: bool = True,
    progress=None,
) -> SNRResult:
    """Re-identify one driver with SNR noise parameters from some trials ([1]_ section 5).

    Parameters
    ----------
    records : dict or sequence of steerfeel.TrialData
        The driver's records (``trial -> TrialData`` or a list), with
        identification (and validation) windows in their metadata.
    params : steerfeel.DriverParams
        The single set from all trials (:attr:`IdentificationResult.params`):
        the start, and the values of everything not identified here.
    trials : sequence of int, optional
        Trials fitted (default 2 and 3, the target-path trials).
    unseen : sequence of str, optional
        Parameters these trials cannot see (issue item 6): kept at
        ``params``' values and flagged.  For a noise std (e.g.
        ``V_theta_a``, or its ``SNR_theta_a``) it is the std that is kept,
        and the SNR it implies in each trial is reported.
    fixed : sequence of str, optional
        Further parameters kept at ``params``' values without being flagged
        unseen (an SNR name: that SNR kept at its start value; a std name:
        that std kept).
    targets : dict of int to TrialTarget, optional
        The weighted targets of the trials, e.g. with the Box-Jenkins noise
        models of :func:`identification.fit.procedure.identify` (the paper's
        weighting).  Default: from the records, low-passed at
        ``config.cutoff``, not prewhitened, each normalised by the variance
        of its prediction error at ``params`` (the Cramér-Rao bounds then
        assume that error white).
    bj_summaries : dict, optional
        Box-Jenkins summaries per trial (VAF upper bound in the VAF table).
    snr_W : {"scaled", "free", "kept"}, optional
        ``"scaled"`` (default, as the paper): SNR_W is fixed at its start
        value during the fit and then scaled to the measured noise
        (:func:`scale_snr_W`); the prediction error hardly sees the common
        scale of the noise, only the ratios of the stds.  ``"free"``:
        identified with the rest.  ``"kept"``: left at its start value.
    config : FitConfig, optional
        ``optimizer`` and ``later_n_gen`` set the GA+SQP (default: the
        ``paper`` profile); ``bounds`` override parameter bounds.
    seed : int
    engine : identification.engine.parallel.Engine, optional
    checkpoint : str or os.PathLike, optional
        Directory for the stage checkpoints (``snr_fit``, ``snr_W``,
        ``snr_uncertainty``).
    uncertainty : bool, optional
        Compute standard errors and Cramér-Rao bounds of the free parameters.
    progress : callable, optional
        Called with a dict at the start and end of each stage.

    Returns
    -------
    SNRResult
    """
    import time

    from identification.fit.config import PROFILES
    from identification.fit.uncertainty import assess_uncertainty

    config = PROFILES["paper"] if config is None else config
    if snr_W not in ("scaled", "free", "kept"):
        raise sf.ParameterError(f"snr_W: expected 'scaled', 'free' or 'kept', got {snr_W!r}")
    if not isinstance(params, sf.DriverParams):
        raise sf.ParameterError(f"params must be a DriverParams, got {type(params).__name__}")
    records = _normalise_records(records)
    trials = tuple(int(n) for n in trials)
    if not trials:
        raise sf.ParameterError("trials: at least one trial is needed")
    missing = [n for n in trials if n not in records]
    if missing:
        raise sf.DataError(f"trial {missing[0]} missing (needed: {list(trials)})")
    records = {n: records[n] for n in trials}
    for rec in records.values():
        identification_window(rec)
    unseen_std, unseen_other = [], []
    for name in unseen:
        if name in SNR_NAMES:
            name = _STD_OF[name]
        if name not in sf.IDENTIFIED:
            raise sf.ParameterError(f"unseen: unknown parameter '{name}' (known: {', '.join(sf.IDENTIFIED)})")
        (unseen_std if name in STD_NAMES else unseen_other).append(name)
    fixed_names = []
    for name in fixed:
        if name not in sf.IDENTIFIED and name not in SNR_NAMES:
            raise sf.ParameterError(
                f"fixed: unknown parameter '{name}' (known: {', '.join(sf.IDENTIFIED + SNR_NAMES)})"
            )
        fixed_names.append(name)
    kept_std = unseen_std + [n for n in fixed_names if n in STD_NAMES]
    if targets is None:
        targets = {}
        for n, rec in records.items():
            tg = TrialTarget.from_record(rec, f_c=config.cutoff.get(n))
            sims = PredictionError([tg], base=params).simulate(params)
            if sims is None:
                raise sf.UnstableClosedLoop(f"trial {n}: the closed loop of the starting parameters is unstable")
            k0, k1 = tg.window
            var = float(np.var(sims[0][k0:k1] - tg.theta_sw[k0:k1]))
            targets[n] = TrialTarget.from_record(
                rec, f_c=config.cutoff.get(n), innovation_variance=var if var > 0 else 1.0
            )
    else:
        targets = {int(n): tg for n, tg in dict(targets).items()}
        missing = [n for n in trials if n not in targets]
        if missing:
            raise sf.DataError(f"targets: trial {missing[0]} missing")
    tlist = [targets[n] for n in trials]

    seen_snr = [n for n, s in zip(SNR_NAMES, STD_NAMES) if s not in kept_std]
    implied = {n: implied_snr(params, targets[n]) for n in trials}
    start = {k: _geomean([implied[n][k] for n in trials]) for k in seen_snr}
    snr_free = [k for k in seen_snr if (k != "SNR_W" or snr_W == "free") and k not in fixed_names]
    other_free = [n for n in sf.IDENTIFIED if n not in STD_NAMES and n not in unseen_other and n not in fixed_names]
    free = snr_free + other_free
    if not free and not (snr_W == "scaled" and "SNR_W" in seen_snr):
        raise sf.ParameterError("identify_snr: nothing to identify (every parameter is unseen or fixed)")
    bounds = {**sf.default_bounds(**config.bounds)}
    bounds.update(snr_bounds(params, tlist, names=seen_snr))
    start = {k: min(max(v, bounds[k][0]), bounds[k][1]) for k, v in start.items()}
    fixed_snr = {k: start[k] for k in seen_snr if k not in snr_free}
    # each trial's fixed point at the start: where the objective's fixed points start
    starts = []
    for tg in tlist:
        sol = snr_fixed_point(params, tg, start, tol=1e-9)
        starts.append(sol.stds if sol.converged else None)

    h = hashlib.sha256(fingerprint(records, config, seed).encode())
    h.update(
        json.dumps(
            {
                "params": params.as_dict(),
                "trials": trials,
                "unseen": list(unseen),
                "fixed": fixed_names,
                "snr_W": snr_W,
                "uncertainty": bool(uncertainty),
                "innovation": [tg.innovation_variance for tg in tlist],
            },
            sort_keys=True,
        ).encode()
    )
    ckpt = Checkpoint(checkpoint, h.hexdigest())

    # the fit
    if free:
        problem = snr_problem(
            free, targets=tlist, base=params, bounds={n: bounds[n] for n in free}, snr=fixed_snr, starts=starts
        )
    saved = ckpt.load("snr_fit") if free else None
    if not free:
        fit = None
    elif saved is not None:
        fit = FitResult.from_dict(saved)
    else:
        if progress:
            progress({"stage": "snr_fit", "event": "start", "free": list(free)})
        x0 = {n: start[n] if n in SNR_NAMES else min(max(getattr(params, n), bounds[n][0]), bounds[n][1]) for n in free}
        initial = [x0]
        for n in trials:  # each trial's own implied SNRs as further starting points
            xi = dict(x0)
            xi.update({k: min(max(implied[n][k], bounds[k][0]), bounds[k][1]) for k in snr_free})
            if xi != x0:
                initial.append(xi)
        fit = minimize(
            problem,
            seed=derived_seed(seed, 30),
            config=config.optimizer,
            n_gen=config.later_n_gen,
            initial=initial,
            engine=engine,
        )
        ckpt.save("snr_fit", fit.to_dict())
    if progress and fit is not None:
        progress({"stage": "snr_fit", "event": "done", "fun": fit.fun})
    shared = {} if fit is None else dict(fit.x)
    snr = {**fixed_snr, **{k: v for k, v in shared.items() if k in SNR_NAMES}}
    phys = {k: v for k, v in shared.items() if k not in SNR_NAMES}
    base = params.replace(**phys) if phys else params

    # SNR_W
    se, crb = {}, {}
    if snr_W == "scaled" and "SNR_W" in snr:
        saved = ckpt.load("snr_W")
        if saved is None:
            if progress:
                progress({"stage": "snr_W", "event": "start"})
            saved = scale_snr_W(tlist, base, snr, bounds=bounds["SNR_W"], starts=starts)
            ckpt.save("snr_W", saved)
        if math.isfinite(saved["SNR_W"]):
            snr["SNR_W"] = saved["SNR_W"]
        se["SNR_W"] = saved["se"]
        crb["SNR_W"] = float("nan")
        w_message = saved["message"]
    elif "SNR_W" not in snr:
        w_message = "W kept (unseen): the SNR_W it implies is reported per trial"
    else:
        w_message = (
            "SNR_W identified with the other parameters"
            if snr_W == "free"
            else f"SNR_W kept at the value the single set implies ({snr['SNR_W']:.4g})"
        )

    # per-trial parameter sets at the result
    objective = SNRPredictionError(tlist, base=base, snr=snr, starts=starts)
    sols = objective.solutions({})
    per_params, implied_out, rms, vaf, fixed_point = {}, {}, {}, {}, {}
    for n, sol in zip(trials, sols):
        per_params[n] = sol.params(base)
        implied_out[n] = sol.snr
        rms[n] = sol.rms
        fixed_point[n] = {"converged": sol.converged, "n_models": sol.n_models, "message": sol.message}
        vaf[n] = validation_table(per_params[n], {n: records[n]}, bj_summaries)[n]
    ok = all(sol.converged for sol in sols)
    t0 = time.perf_counter()
    if ok:
        objective({})
    cost = {
        "models_per_evaluation": int(sum(s.n_models for s in sols) + len(trials)),
        "seconds_per_evaluation": time.perf_counter() - t0 if ok else float("nan"),
    }

    flags = {
        "unseen": list(unseen_other) + list(unseen_std),
        "fixed": list(fixed_names),
        "kept": {
            n: getattr(params, n) for n in unseen_other + [n for n in fixed_names if n in sf.IDENTIFIED] + unseen_std
        },
        "kept_stds": {n: getattr(params, n) for n in kept_std},
        "snr_W": w_message,
        "at_bound": [],
        "poorly_identified": [],
        "uncertainty": "not computed",
    }
    if uncertainty and ok and free:
        saved = ckpt.load("snr_uncertainty")
        if saved is None:
            if progress:
                progress({"stage": "snr_uncertainty", "event": "start"})
            unc_obj = SNRPredictionError(
                tlist, base=base, snr={k: v for k, v in snr.items() if k not in free}, starts=starts
            )
            unc_problem = Problem(
                free,
                [bounds[n][0] for n in free],
                [bounds[n][1] for n in free],
                transforms=problem.transforms,
                objective=unc_obj,
            )
            values = {n: (snr[n] if n in SNR_NAMES else getattr(base, n)) for n in free}
            try:
                unc = assess_uncertainty(unc_obj, unc_problem, values, step=config.sensitivity_step, engine=engine)
                saved = {
                    "se": unc.se,
                    "crb": unc.crb,
                    "at_bound": list(unc.at_bound),
                    "unseen": list(unc.unseen),
                    "message": "",
                }
            except (ArithmeticError, sf.SteerfeelError) as exc:
                saved = {"se": {}, "crb": {}, "at_bound": [], "unseen": [], "message": f"not computed: {exc}"}
            ckpt.save("snr_uncertainty", saved)
        se.update(saved["se"])
        crb.update(saved["crb"])
        flags["at_bound"] = saved["at_bound"]
        flags["poorly_identified"] = saved["unseen"]
        flags["uncertainty"] = saved["message"] or "sandwich standard errors and Cramér-Rao bounds"
    return SNRResult(
        snr=snr,
        params=per_params,
        implied_snr=implied_out,
        rms=rms,
        vaf=vaf,
        se=se,
        crb=crb,
        fit={} if fit is None else fit.to_dict(),
        flags=flags,
        start=start,
        trials=list(trials),
        fixed_point=fixed_point,
        cost=cost,
        config=config.to_dict(),
        seed=int(seed),
    )
