"""Signal-dependent driver noise: the estimated muscle torque T_a(exp) and Figure 8 of Niu & Cole [1]_.

Section 4.5 of [1]_ compares each driver's identified process-noise std
``W`` with the RMS of the muscle activation torque ``T_a`` in the
experiment, and the identified measurement-noise stds ``V_e``, ``V_psi``,
``V_theta_a`` of the trial-3 variants with the RMS of the signals they
corrupt.  ``T_a`` is not measured; it is estimated here as ``T_a(exp)``,
the model's ``T_a`` when the identified closed loop is driven by the
measured inputs (``r``, ``T_d``) and by the driver-noise sequences that
best explain the measured handwheel angle ``theta_sw``.

Method: a steady-state fixed-interval smoother
----------------------------------------------
The closed loop of :class:`steerfeel.DriverModel` is linear,

    X(k+1) = A X(k) + B_d d(k) + G n(k),    theta_sw(k) = Z X(k) + D_d d(k) + H n(k) + eps(k),

with the measured inputs ``d = (r, T_d[, F_y, M_z])`` and the four driver
noises ``n = (w, v_e, v_psi, v_theta_a)``, white and Gaussian with the
identified per-sample variances ``Q = diag(W^2, V_e^2, V_psi^2,
V_theta_a^2)``.  The response to ``d`` from zero initial state (the
deterministic part, exactly the record's start) is subtracted; what is left
of ``theta_sw`` is the response to the noises, and the conditional mean of
the state and of the noises given the whole record follows from a
fixed-interval (Rauch-Tung-Striebel) smoother, here in the equivalent
disturbance-smoother form of de Jong and Durbin & Koopman [2]_:

* forward Kalman filter with the steady-state predictive gain
  ``K = (A P Z' + G Q H') F^-1``, ``F = Z P Z' + H Q H' + R``:
  ``a(k+1) = A a(k) + K v(k)``, innovations ``v(k) = y(k) - Z a(k)``;
* backward pass ``r(k-1) = Z' F^-1 v(k) + L' r(k)``, ``L = A - K Z``,
  ``r(N-1) = 0``;
* smoothed state ``a(k) + P r(k-1)``, smoothed noise
  ``Q (G' r(k) + H' (F^-1 v(k) - K' r(k)))``, and any closed-loop output
  (``T_a``, ``e``, ``psi``, ``theta_a``...) is the deterministic part plus
  its ``C`` times the smoothed state plus its ``D`` times the smoothed noise
  (the smoothed state obeys the closed-loop dynamics driven by the smoothed
  noises, so this *is* the model's response to them).

The steady-state covariance ``P`` solves the filter Riccati equation once
per record, by the structure-preserving doubling algorithm [3]_ (about 18
doublings, 0.05 s at 132 states), with steerfeel's own solver
``steerfeel.solve_dare`` (residual-checked, ``scipy.linalg.solve_discrete_are``
as the fallback), on the decorrelated form of the equation.  Doubling is the
primary route because scipy's QZ-based solver fails ("too far from
generalized Schur form") at the small measurement noise used here for most
drivers in trial 1 (5 of 6 drawn from the cohort population), while
doubling converges to a residual of 1e-16 and agrees with scipy to 1e-8
where both work.  Both passes are LTI recursions, evaluated exactly by
blocking (lifting): only one matrix-vector step per block of 64 samples is
sequential, and only the projections of the state that are needed are
formed, so a 300 s record (30,000 samples, 132 states) takes about 0.12 s
in all, Riccati included.

Why the smoother and not a regularised least-squares deconvolution: with
Gaussian noises, minimising ``sum w^2/W^2 + sum v^2/V^2 + sum
(theta_sw - theta_sw_model)^2/R`` over the noise sequences (the
regularised deconvolution, Tikhonov weights set by the identified stds) has
exactly the smoother's answer, because the smoothed mean is the MAP estimate
of that Gaussian problem.  The smoother reaches it in O(N n^2) with the
regularisation set by the model itself rather than by a tuning parameter,
and it also gives the posterior variance.  All four noises are estimated,
not ``w`` alone: the measurement noises move ``T_a`` too (through the Kalman
filter of the driver), and forcing them to zero would attribute their
effect to ``w``.

The measurement noise ``eps``
-----------------------------
In the model ``theta_sw`` is a noise-free plant output (``H = 0``), so the
Riccati equation needs a small measurement noise ``R = measurement_std^2``
to be well posed.  The default, ``measurement_std = None``, is
:data:`MEASUREMENT_NOISE_FRACTION` (1e-3) times the model's own stationary
``theta_sw`` noise std (about 6.5e-5 rad at the defaults): the estimate is
then practically the exact conditional mean (on simulated trial-3 data its
error is 3 % of the RMS of ``T_a``, 0.1 % on the RMS itself), and the
Riccati solution is accurate to rounding.  For measured data the std of the
angle sensor (its resolution over sqrt(12)) is a physically better value;
a larger ``measurement_std`` trusts the record less and smooths ``T_a(exp)``
towards the deterministic response.  The deterministic response alone
(``method="deterministic"``) misses the noise-driven part: on the same
simulated data its RMS is 12-19 % low and its correlation with the true
``T_a`` 0.80-0.87 (trials 1-3), against 0.9995 for the smoother.

The filter starts at the steady-state prior covariance rather than the zero
covariance of the simulated record's start; this only affects the first
seconds, far from the identification window (60-240 s).

RMS values
----------
``RMS(T_a(exp))`` is the RMS of the smoothed mean over the identification
windows, pooled over trials (sum of squares over total samples).  The
smoothed mean has slightly less power than ``T_a`` itself (by the
posterior variance, see :attr:`SmoothedRecord.posterior_std`; about 0.1 % of
the mean square at the default ``measurement_std``); ``add_posterior_variance``
adds it back.  For the measurement noises (:func:`measurement_noise_vs_signal`)
the RMS of ``e``, ``psi``, ``theta_a`` is by default also from the smoothed
response (``method="smoother"``); ``method="model"`` uses the model's own
closed-loop response as in the SNR parameterisation of
:mod:`identification.fit.snr`, ``RMS^2 = mean(x_det^2) + var_noise(x)``.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, section 4.5 and Figure 8.
.. [2] J. Durbin and S. J. Koopman, "Time Series Analysis by State Space
   Methods", 2nd ed., Oxford University Press, 2012, sections 4.4-4.5
   (state and disturbance smoothing).
.. [3] E. K.-W. Chu, H.-Y. Fan, W.-W. Lin and C.-S. Wang, "Structure-preserving
   algorithms for periodic discrete-time algebraic Riccati equations",
   Int. J. Control 77(8), 767-788, 2004.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

import steerfeel as sf
from identification.fit.objective import identification_window, record_inputs, trial_for_record

__all__ = [
    "MEASUREMENT_NOISE_FRACTION",
    "NOISE_INPUTS",
    "SmoothedRecord",
    "smooth_record",
    "estimate_activation_torque",
    "rms_activation_torque",
    "OriginLine",
    "fit_origin_line",
    "DriverNoise",
    "SignalDependentNoise",
    "signal_dependent_noise",
    "TrialNoise",
    "MeasurementNoiseSignal",
    "measurement_noise_vs_signal",
]

MEASUREMENT_NOISE_FRACTION = 1e-3
"""float: default std of the conditioning noise on theta_sw, relative to the model's theta_sw noise std [-]."""

NOISE_INPUTS = ("w", "v_e", "v_psi", "v_theta_a")
"""tuple of str: the driver noises the smoother estimates (closed-loop inputs)."""

_STD_OF = {"w": "W", "v_e": "V_e", "v_psi": "V_psi", "v_theta_a": "V_theta_a"}
_MEASURED = ("r", "T_d", "F_y", "M_z")
_CHANNEL_STD = {"e": "V_e", "psi": "V_psi", "theta_a": "V_theta_a"}
_METHODS = ("smoother", "deterministic")
_RMS_METHODS = ("smoother", "model")


# ---------------------------------------------------------------------------
# helpers


def _state_sequence(M, b, u, C=None, *, block=64):
    """States (or outputs) of ``x(k+1) = M x(k) + b u(k)``, ``x(0) = 0``, for ``k = 0..N``, by blocking.

    Exact (the sums of the recursion in another order): within each block
    of ``block`` samples the response is a matrix product, and only the
    block-start states are propagated sequentially.

    Parameters
    ----------
    M : ndarray, shape (n, n)
        State matrix.
    b : ndarray, shape (n,)
        Input vector.
    u : ndarray, shape (N,)
        Scalar input sequence.
    C : ndarray, shape (p, n), optional
        Output matrix; default the identity (the states themselves).
    block : int
        Block length [samples].

    Returns
    -------
    ndarray, shape (N + 1, p)
        ``C x(k)``, ``k = 0..N``.
    """
    M = np.asarray(M, float)
    b = np.asarray(b, float)
    u = np.asarray(u, float)
    n = M.shape[0]
    C = np.eye(n) if C is None else np.atleast_2d(np.asarray(C, float))
    p = C.shape[0]
    N = u.size
    L = int(max(1, min(block, N + 1)))
    nb = -(-(N + 1) // L)
    CM = np.empty((L + 1, p, n))  # C M^j, j = 0..L
    h = np.empty((L, n))  # M^i b, i = 0..L-1
    CM[0] = C
    h[0] = b
    for j in range(1, L + 1):
        CM[j] = CM[j - 1] @ M
        if j < L:
            h[j] = M @ h[j - 1]
    ML = np.linalg.matrix_power(M, L)
    markov = np.einsum("jpn,n->jp", CM[:L], b)  # C M^j b
    # forced output at offset j of a block: sum_{i<j} C M^(j-1-i) b u_i, j = 0..L-1
    T = np.zeros((L, L, p))
    for j in range(1, L):
        T[:j, j] = markov[j - 1 :: -1]
    T = T.reshape(L, L * p)
    up = np.zeros(nb * L)
    up[:N] = u
    U = up.reshape(nb, L)
    gamma = U @ h[::-1]  # forced state at the end of each block
    starts = np.empty((nb, n))
    x = np.zeros(n)
    for k in range(nb):
        starts[k] = x
        x = ML @ x + gamma[k]
    Y = starts @ CM[:L].transpose(2, 0, 1).reshape(n, L * p) + U @ T
    return Y.reshape(nb * L, p)[: N + 1]


def _filter_riccati(A, z, Qx, Ry, s, measurement_std):
    """Steady-state predicted covariance P of the filter on ``theta_sw``.

    ``P = A P A' + Qx - (A P z' + s)(z P z' + Ry)^-1 (A P z' + s)'``,
    solved by ``steerfeel.solve_dare`` (doubling, scipy fallback) on the
    decorrelated form (``A - s z / Ry``, ``Qx - s s' / Ry``); the residual of
    the original equation is checked.
    """
    Abar = A - np.outer(s, z) / Ry
    Qbar = Qx - np.outer(s, s) / Ry
    Qbar = 0.5 * (Qbar + Qbar.T)
    try:  # steerfeel's doubling solver, with its residual check and scipy fallback
        P = sf.solve_dare(Abar.T, z[:, None], Qbar, np.array([[Ry]]))
    except sf.RiccatiError as exc:
        raise sf.ParameterError(
            f"smoother Riccati equation not solvable at measurement_std = "
            f"{measurement_std:g} rad ({str(exc).splitlines()[0]}); try a larger one"
        ) from None
    P = 0.5 * (P + P.T)
    F = float(z @ P @ z) + Ry
    g = A @ P @ z + s
    resid = Qx + A @ P @ A.T - P - np.outer(g, g) / F
    if not np.all(np.isfinite(P)) or np.max(np.abs(resid)) > 1e-8 * max(np.max(np.abs(P)), 1e-300):
        raise sf.ParameterError(
            f"smoother Riccati solution inaccurate at measurement_std = {measurement_std:g} rad; try a larger one"
        )
    return P


def _check_finite(record, names):
    for name in names:
        x = np.asarray(record[name], float)
        if not np.all(np.isfinite(x)):
            where = int(np.flatnonzero(~np.isfinite(x))[0])
            raise sf.DataError(
                f"{record.metadata.get('file', '<record>')}: column {name!r} has a non-finite value at sample {where}"
            )


def _measured_inputs(record, trial):
    inputs = record_inputs(record, trial)
    _check_finite(record, [*inputs, "theta_sw"])
    return inputs


def _window_slice(record, window):
    """Sample slice of a named window or a (start, end) [s] pair of a record."""
    if not isinstance(window, str):
        try:
            window = tuple(float(v) for v in window)
            start, end = window
        except (TypeError, ValueError):
            raise sf.ParameterError(f"window must be a window name or (start, end) in s, got {window!r}") from None
    k0, k1 = identification_window(record, window)
    if not 0 <= k0 < k1 <= record.n_samples:
        raise sf.DataError(
            f"{record.metadata.get('file', '<record>')}: window {window!r} holds no samples of the "
            f"record ({record.n_samples} samples)"
        )
    return slice(k0, k1)


def _records_of(value, where):
    """A TrialData, a mapping of them or a sequence of them as a list."""
    if isinstance(value, sf.TrialData):
        return [value]
    if isinstance(value, Mapping):
        recs = [value[k] for k in sorted(value)]
    else:
        try:
            recs = list(value)
        except TypeError:
            raise sf.ParameterError(f"{where}: expected TrialData records, got {type(value).__name__}") from None
    if not recs or not all(isinstance(r, sf.TrialData) for r in recs):
        raise sf.ParameterError(f"{where}: expected one or more TrialData records")
    return recs


def _check_method(method, known):
    if method not in known:
        raise sf.ParameterError(f"method must be one of {', '.join(map(repr, known))}, got {method!r}")


# ---------------------------------------------------------------------------
# the smoother


@dataclass(frozen=True)
class SmoothedRecord:
    """Smoothed closed-loop response of one record (:func:`smooth_record`).

    Attributes
    ----------
    outputs : dict of str to ndarray
        Smoothed mean of each requested closed-loop output over the record,
        in its unit ([N m] for ``T_a``).
    deterministic : dict of str to ndarray
        The same outputs' response to the measured inputs alone (no noise).
    noise : dict of str to ndarray
        Smoothed driver noises ``w`` [N m], ``v_e`` [m], ``v_psi`` [rad],
        ``v_theta_a`` [rad].
    posterior_std : dict of str to float
        Steady-state (mid-record) posterior std of each output [its unit];
        only filled when asked for, and ``nan`` for outputs with direct
        noise feedthrough (``u``...).  It assumes the steady-state prior at
        the start; for a record that starts from a known state (a
        simulation from rest) the actual error is smaller, for slow,
        weakly observable modes much smaller.
    measurement_std : float
        Std of the conditioning noise on ``theta_sw`` used [rad].
    theta_sw_misfit : float
        RMS of measured minus smoothed ``theta_sw`` over the record [rad].
    """

    outputs: dict
    deterministic: dict
    noise: dict
    posterior_std: dict = field(default_factory=dict)
    measurement_std: float = float("nan")
    theta_sw_misfit: float = float("nan")

    def to_dict(self) -> dict:
        """Plain-Python copy (arrays as lists)."""
        return {
            "outputs": {k: v.tolist() for k, v in self.outputs.items()},
            "deterministic": {k: v.tolist() for k, v in self.deterministic.items()},
            "noise": {k: v.tolist() for k, v in self.noise.items()},
            "posterior_std": dict(self.posterior_std),
            "measurement_std": self.measurement_std,
            "theta_sw_misfit": self.theta_sw_misfit,
        }


def smooth_record(params, record, *, outputs=("T_a",), measurement_std=None, posterior=False, model=None):
    """Fixed-interval smoothing of the closed loop on a measured handwheel angle.

    Parameters
    ----------
    params : DriverParams
        The identified driver (its noise stds set the noise variances).
    record : TrialData
        Measured trial: ``r`` [m], ``T_d`` [N m], ``theta_sw`` [rad] (and
        ``F_y``, ``M_z`` if the trial excites them), trial number and ``dt``
        in the metadata.
    outputs : sequence of str
        Closed-loop outputs to estimate (:data:`steerfeel.CLOSED_LOOP_OUTPUTS`).
    measurement_std : float, optional
        Std of the measurement noise on ``theta_sw`` [rad], > 0; default
        :data:`MEASUREMENT_NOISE_FRACTION` times the model's stationary
        ``theta_sw`` noise std (see the module notes).
    posterior : bool
        Also compute the steady-state posterior std of the outputs (one
        more Lyapunov equation).
    model : DriverModel, optional
        The closed loop of ``params`` in the record's trial, if already built.

    Returns
    -------
    SmoothedRecord

    Raises
    ------
    steerfeel.UnstableClosedLoop
        If the closed loop is unstable.
    steerfeel.DataError
        For non-finite samples or a missing excited input.
    steerfeel.ParameterError
        For an unknown output, a non-positive ``measurement_std`` or a
        Riccati equation that cannot be solved at it.
    """
    outputs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
    unknown = [o for o in outputs if o not in sf.CLOSED_LOOP_OUTPUTS]
    if unknown:
        raise sf.ParameterError(f"unknown output {unknown[0]!r} (known: {', '.join(sf.CLOSED_LOOP_OUTPUTS)})")
    trial = trial_for_record(record)
    inputs = _measured_inputs(record, trial)
    if model is None:
        model = sf.DriverModel(params, trial)
    elif model.trial.number != trial.number or not math.isclose(model.trial.dt, trial.dt, rel_tol=1e-9):
        raise sf.ParameterError(
            f"model is for trial {model.trial.number} at dt = {model.trial.dt:g} s, the record "
            f"is trial {trial.number} at dt = {trial.dt:g} s"
        )
    names = tuple(dict.fromkeys(("theta_sw", *outputs)))
    det = model.response(inputs, outputs=names)  # raises UnstableClosedLoop
    A, B, C, D = model.matrices()
    cols = [sf.CLOSED_LOOP_INPUTS.index(nm) for nm in NOISE_INPUTS]
    q = np.array([getattr(params, _STD_OF[nm]) ** 2 for nm in NOISE_INPUTS])
    ith = sf.CLOSED_LOOP_OUTPUTS.index("theta_sw")
    G = B[:, cols]
    z = C[ith]
    h = D[ith, cols]
    GQ = G * q
    Qx = GQ @ G.T
    if measurement_std is None:
        theta_var = model.noise_covariance(outputs=("theta_sw",)).var("theta_sw")
        measurement_std = MEASUREMENT_NOISE_FRACTION * math.sqrt(max(theta_var, 0.0))
    measurement_std = float(measurement_std)
    if not (measurement_std > 0 and math.isfinite(measurement_std)):
        raise sf.ParameterError(f"measurement_std must be a finite std > 0 [rad], got {measurement_std!r}")
    Ry = float(h**2 @ q) + measurement_std**2
    S = GQ @ h  # cross-covariance of process and measurement noise
    P = _filter_riccati(A, z, Qx, Ry, S, measurement_std)
    F = float(z @ P @ z) + Ry
    K = (A @ P @ z + S) / F  # steady-state predictive gain
    Lm = A - np.outer(K, z)

    rows = [sf.CLOSED_LOOP_OUTPUTS.index(o) for o in names]
    Co, Do = C[rows], D[np.ix_(rows, cols)]
    no, nn = len(rows), len(cols)
    y = np.asarray(record.theta_sw, float) - det["theta_sw"]
    N = y.size
    # forward filter a(k+1) = L a(k) + K y(k): only C_o a(k) is needed (C_o includes theta_sw's z)
    Ca = _state_sequence(Lm, K, y, Co)[:N]
    v = y - Ca[:, 0]  # innovations (names[0] is theta_sw)
    # backward pass s(j+1) = L' s(j) + z v(N-1-j)/F, s(j) = r(N-1-j): project on C_o P, G', K'
    proj = np.vstack([Co @ P, G.T, K[None, :]])
    Rs = _state_sequence(Lm.T, z / F, v[::-1], proj)
    r_prev = Rs[:0:-1]  # projections of r(k-1), k = 0..N-1
    r_k = Rs[N - 1 :: -1]  # projections of r(k)
    noise_hat = (r_k[:, no : no + nn] + np.outer(v / F - r_k[:, no + nn], h)) * q
    Y = np.column_stack([det[o] for o in names]) + Ca + r_prev[:, :no] + noise_hat @ Do.T
    smoothed = {o: Y[:, i] for i, o in enumerate(names)}
    post = {}
    if posterior:
        Nm = scipy.linalg.solve_discrete_lyapunov(Lm.T, np.outer(z, z) / F)
        V = P - P @ Nm @ P
        for _i, o in enumerate(outputs):
            j = names.index(o)
            post[o] = math.sqrt(max(float(Co[j] @ V @ Co[j]), 0.0)) if not np.any(Do[j]) else float("nan")
    misfit = float(np.sqrt(np.mean((smoothed["theta_sw"] - np.asarray(record.theta_sw, float)) ** 2)))
    return SmoothedRecord(
        outputs={o: smoothed[o] for o in outputs},
        deterministic={o: det[o] for o in outputs},
        noise={nm: noise_hat[:, i] for i, nm in enumerate(NOISE_INPUTS)},
        posterior_std=post,
        measurement_std=measurement_std,
        theta_sw_misfit=misfit,
    )


def estimate_activation_torque(params, record, *, method="smoother", measurement_std=None):
    """The estimated muscle activation torque T_a(exp) of a measured trial.

    Parameters
    ----------
    params : DriverParams
        The identified driver.
    record : TrialData
        Measured trial (``r``, ``T_d``, ``theta_sw``).
    method : {"smoother", "deterministic"}
        ``"smoother"`` (default): the smoothed mean of the model's ``T_a``
        given the record (:func:`smooth_record`).  ``"deterministic"``: the
        model's noise-free response to ``r`` and ``T_d`` only (which misses
        the noise-driven part; for comparison).
    measurement_std : float, optional
        Conditioning noise on ``theta_sw`` [rad] (smoother only).

    Returns
    -------
    ndarray
        T_a(exp) [N m], one value per sample of the record.
    """
    _check_method(method, _METHODS)
    if method == "deterministic":
        trial = trial_for_record(record)
        return sf.DriverModel(params, trial).response(_measured_inputs(record, trial), outputs=("T_a",))["T_a"]
    return smooth_record(params, record, outputs=("T_a",), measurement_std=measurement_std).outputs["T_a"]


def _sum_squares(params, record, window, *, method, measurement_std, add_posterior_variance):
    """(sum of T_a(exp)^2 over the window [N^2 m^2], number of samples)."""
    sl = _window_slice(record, window)
    if method == "smoother":
        sm = smooth_record(
            params, record, outputs=("T_a",), measurement_std=measurement_std, posterior=add_posterior_variance
        )
        x = sm.outputs["T_a"][sl]
        extra = sm.posterior_std["T_a"] ** 2 if add_posterior_variance else 0.0
    else:
        x = estimate_activation_torque(params, record, method=method)[sl]
        extra = 0.0
    return float(np.dot(x, x)) + extra * x.size, x.size


def rms_activation_torque(
    params, record, *, window="identification", method="smoother", measurement_std=None, add_posterior_variance=False
) -> float:
    """RMS of T_a(exp) over a window of a record.

    Parameters
    ----------
    params : DriverParams
        The identified driver.
    record : TrialData
        Measured trial.
    window : str or (float, float)
        A window named in the record's metadata (default the identification
        window) or ``(start, end)`` [s] from the start of the record.
    method : {"smoother", "deterministic"}
        As :func:`estimate_activation_torque`.
    measurement_std : float, optional
        Conditioning noise on ``theta_sw`` [rad].
    add_posterior_variance : bool
        Add the smoother's steady-state posterior variance of ``T_a`` to the
        mean square (an unbiased mean square of ``T_a`` itself rather than
        of its smoothed mean; smoother only).

    Returns
    -------
    float
        RMS [N m].
    """
    _check_method(method, _METHODS)
    ss, n = _sum_squares(
        params,
        record,
        window,
        method=method,
        measurement_std=measurement_std,
        add_posterior_variance=add_posterior_variance and method == "smoother",
    )
    return math.sqrt(ss / n)


# ---------------------------------------------------------------------------
# lines through the origin


@dataclass(frozen=True)
class OriginLine:
    """Least-squares line through the origin, ``y = slope x``.

    Attributes
    ----------
    slope : float
        ``sum x y / sum x^2`` [unit of y / unit of x].
    slope_se : float
        Its standard error, ``s / sqrt(sum x^2)`` with ``s^2`` the residual
        sum of squares over ``n - 1`` (nan for one point).
    r_squared : float
        Coefficient of determination about the origin,
        ``1 - sum (y - slope x)^2 / sum y^2`` [-] (uncentred, as fits
        without an intercept are judged).
    n : int
        Number of points.
    """

    slope: float
    slope_se: float
    r_squared: float
    n: int

    def predict(self, x):
        """``slope * x``."""
        return self.slope * np.asarray(x, float)

    def to_dict(self) -> dict:
        """Plain-Python copy."""
        return {"slope": self.slope, "slope_se": self.slope_se, "r_squared": self.r_squared, "n": self.n}


def fit_origin_line(x, y) -> OriginLine:
    """Fit ``y = k x`` by least squares.

    Parameters
    ----------
    x, y : array_like
        Abscissae and ordinates (same length, at least one point, ``x`` not
        all zero, all finite).

    Returns
    -------
    OriginLine
    """
    x = np.asarray(x, float).ravel()
    y = np.asarray(y, float).ravel()
    if x.shape != y.shape or x.size == 0:
        raise sf.ParameterError(f"need equally many x and y values (at least one), got {x.size} and {y.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise sf.ParameterError("line through the origin: non-finite values")
    sxx = float(x @ x)
    if sxx == 0.0:
        raise sf.ParameterError("line through the origin: every x is zero")
    k = float(x @ y) / sxx
    res = y - k * x
    sse = float(res @ res)
    se = math.sqrt(sse / (x.size - 1) / sxx) if x.size > 1 else float("nan")
    syy = float(y @ y)
    r2 = 1.0 - sse / syy if syy > 0 else float("nan")
    return OriginLine(slope=k, slope_se=se, r_squared=r2, n=int(x.size))


# ---------------------------------------------------------------------------
# process noise against RMS T_a(exp): Figure 8(a), (b)


@dataclass(frozen=True)
class DriverNoise:
    """One driver's process noise and estimated muscle torque.

    Attributes
    ----------
    driver : str
        Driver id.
    W : float
        Identified process-noise std [N m].
    rms_T_a : float
        RMS of T_a(exp) over the trials' windows, pooled [N m].
    snr : float
        ``rms_T_a / W`` [-].
    rms_by_trial : dict of int to float
        RMS of T_a(exp) per trial (records of the same trial pooled) [N m].
    n_samples : int
        Samples pooled.
    """

    driver: str
    W: float
    rms_T_a: float
    snr: float
    rms_by_trial: dict
    n_samples: int

    def to_dict(self) -> dict:
        """Plain-Python copy."""
        return {
            "driver": self.driver,
            "W": self.W,
            "rms_T_a": self.rms_T_a,
            "snr": self.snr,
            "rms_by_trial": {int(k): v for k, v in self.rms_by_trial.items()},
            "n_samples": self.n_samples,
        }


@dataclass(frozen=True)
class SignalDependentNoise:
    """W against RMS T_a(exp) over drivers ([1]_ Figure 8 a, b).

    Attributes
    ----------
    drivers : tuple of DriverNoise
        Per driver, in the order given.
    line : OriginLine
        ``W = slope * RMS(T_a(exp))`` over the drivers (slope [-]).
    mean_snr : float
        Mean over drivers of ``RMS(T_a(exp)) / W`` [-] (0.47 in [1]_).
    snr_std : float
        Sample std of the per-driver SNRs [-] (nan for one driver).
    method : str
        How T_a(exp) was estimated.
    window : str or tuple
        The window the RMS values are taken over.
    """

    drivers: tuple
    line: OriginLine
    mean_snr: float
    snr_std: float
    method: str = "smoother"
    window: object = "identification"

    @property
    def snr(self) -> dict:
        """dict of str to float: SNR per driver [-]."""
        return {d.driver: d.snr for d in self.drivers}

    @property
    def line_snr(self) -> float:
        """``1 / slope``: the single SNR of the fitted line [-]."""
        return 1.0 / self.line.slope if self.line.slope != 0 else float("inf")

    def to_dict(self) -> dict:
        """Plain-Python copy."""
        return {
            "drivers": [d.to_dict() for d in self.drivers],
            "line": self.line.to_dict(),
            "line_snr": self.line_snr,
            "mean_snr": self.mean_snr,
            "snr_std": self.snr_std,
            "method": self.method,
            "window": self.window if isinstance(self.window, str) else list(self.window),
        }


def signal_dependent_noise(
    results, *, window="identification", method="smoother", measurement_std=None
) -> SignalDependentNoise:
    """Process noise W against the RMS of T_a(exp), per driver, with a line through the origin.

    Parameters
    ----------
    results : mapping
        ``driver -> (params, records)``: the driver's identified
        :class:`steerfeel.DriverParams` (one set for all its trials) and
        its records, a mapping ``trial -> TrialData`` (or a sequence of
        records).
    window : str or (float, float)
        Window of each record the RMS is taken over (default the
        identification window).
    method : {"smoother", "deterministic"}
        How T_a(exp) is estimated (:func:`estimate_activation_torque`).
    measurement_std : float, optional
        Conditioning noise on ``theta_sw`` [rad] (default relative, see
        :func:`smooth_record`).

    Returns
    -------
    SignalDependentNoise
    """
    _check_method(method, _METHODS)
    if not isinstance(results, Mapping) or not results:
        raise sf.ParameterError("results must be a non-empty mapping driver -> (params, records)")
    drivers = []
    for driver, entry in results.items():
        try:
            params, records = entry
        except (TypeError, ValueError):
            raise sf.ParameterError(f"driver {driver}: expected (params, records)") from None
        recs = _records_of(records, f"driver {driver}")
        per_trial = {}  # trial -> [sum of squares, samples]
        for rec in recs:
            ss, n = _sum_squares(
                params, rec, window, method=method, measurement_std=measurement_std, add_posterior_variance=False
            )
            acc = per_trial.setdefault(rec.metadata.get("trial"), [0.0, 0])
            acc[0] += ss
            acc[1] += n
        by_trial = {k: math.sqrt(ss / n) for k, (ss, n) in per_trial.items()}
        count = sum(n for _, n in per_trial.values())
        rms = math.sqrt(sum(ss for ss, _ in per_trial.values()) / count)
        W = float(params.W)
        drivers.append(
            DriverNoise(driver=str(driver), W=W, rms_T_a=rms, snr=rms / W, rms_by_trial=by_trial, n_samples=count)
        )
    snrs = np.array([d.snr for d in drivers])
    line = fit_origin_line([d.rms_T_a for d in drivers], [d.W for d in drivers])
    return SignalDependentNoise(
        drivers=tuple(drivers),
        line=line,
        mean_snr=float(snrs.mean()),
        snr_std=float(snrs.std(ddof=1)) if snrs.size > 1 else float("nan"),
        method=method,
        window=window,
    )


# ---------------------------------------------------------------------------
# measurement noise against RMS signal: Figure 8(c)


@dataclass(frozen=True)
class TrialNoise:
    """One trial's identified measurement-noise stds and signal RMS values.

    Attributes
    ----------
    trial : int
        Trial number (3, 4, 5 in [1]_ section 4.5).
    target_std : float
        The trial's per-sample target-path white-noise std [m].
    stds : dict of str to float
        Identified ``V_e`` [m], ``V_psi`` [rad], ``V_theta_a`` [rad].
    rms : dict of str to float
        RMS of ``e`` [m], ``psi`` [rad], ``theta_a`` [rad] over the windows.
    """

    trial: int
    target_std: float
    stds: dict
    rms: dict

    @property
    def snr(self) -> dict:
        """dict of str to float: ``RMS(x) / V_x`` per channel [-]."""
        return {c: self.rms[c] / self.stds[_CHANNEL_STD[c]] for c in _CHANNEL_STD}

    def to_dict(self) -> dict:
        """Plain-Python copy."""
        return {
            "trial": self.trial,
            "target_std": self.target_std,
            "stds": dict(self.stds),
            "rms": dict(self.rms),
            "snr": self.snr,
        }


@dataclass(frozen=True)
class MeasurementNoiseSignal:
    """Measurement-noise stds against RMS signal over trials ([1]_ Figure 8 c).

    Attributes
    ----------
    trials : tuple of TrialNoise
        Per trial, by trial number.
    lines : dict of str to OriginLine
        Per channel (``e``, ``psi``, ``theta_a``), ``V_x = slope RMS(x)``.
    method : str
        How the RMS values were computed (``"smoother"`` or ``"model"``).
    window : str or tuple
        The window they are taken over.
    """

    trials: tuple
    lines: dict
    method: str = "smoother"
    window: object = "identification"

    def to_dict(self) -> dict:
        """Plain-Python copy."""
        return {
            "trials": [t.to_dict() for t in self.trials],
            "lines": {c: ln.to_dict() for c, ln in self.lines.items()},
            "method": self.method,
            "window": self.window if isinstance(self.window, str) else list(self.window),
        }


def measurement_noise_vs_signal(
    entries, *, window="identification", method="smoother", measurement_std=None
) -> MeasurementNoiseSignal:
    """Measurement-noise stds against the RMS of the signals they corrupt, over trials.

    Parameters
    ----------
    entries : mapping
        ``trial -> (params, records)``: the parameters identified on that
        trial (their ``V_e``, ``V_psi``, ``V_theta_a`` are the stds compared)
        and its record(s) (a TrialData, or a sequence or mapping of them,
        pooled), typically the averaged driver of trials 3, 4 and 5.
    window : str or (float, float)
        Window of each record the RMS is taken over.
    method : {"smoother", "model"}
        ``"smoother"`` (default): RMS of the smoothed ``e``, ``psi``,
        ``theta_a`` given the measured ``theta_sw`` (:func:`smooth_record`).
        ``"model"``: the model's own response, ``RMS^2 = mean(x_det^2) +
        var_noise(x)`` (deterministic response to the measured inputs plus
        the stationary noise variance, as in :mod:`identification.fit.snr`).
    measurement_std : float, optional
        Conditioning noise on ``theta_sw`` [rad] (smoother only).

    Returns
    -------
    MeasurementNoiseSignal
    """
    _check_method(method, _RMS_METHODS)
    if not isinstance(entries, Mapping) or not entries:
        raise sf.ParameterError("entries must be a non-empty mapping trial -> (params, records)")
    channels = tuple(_CHANNEL_STD)
    out = []
    for number in sorted(entries, key=int):
        try:
            params, records = entries[number]
        except (TypeError, ValueError):
            raise sf.ParameterError(f"trial {number}: expected (params, records)") from None
        recs = _records_of(records, f"trial {number}")
        sums = dict.fromkeys(channels, 0.0)
        count = 0
        for rec in recs:
            sl = _window_slice(rec, window)
            if method == "smoother":
                sig = smooth_record(params, rec, outputs=channels, measurement_std=measurement_std).outputs
                for c in channels:
                    sums[c] += float(np.dot(sig[c][sl], sig[c][sl]))
            else:
                trial = trial_for_record(rec)
                model = sf.DriverModel(params, trial)
                det = model.response(_measured_inputs(rec, trial), outputs=channels)
                cov = model.noise_covariance(outputs=channels)
                for c in channels:
                    x = det[c][sl]
                    sums[c] += float(np.dot(x, x)) + cov.var(c) * x.size
            count += sl.stop - sl.start
        trial_number = int(number)
        out.append(
            TrialNoise(
                trial=trial_number,
                target_std=float(trial_for_record(recs[0]).std("r")),
                stds={s: float(getattr(params, s)) for s in _CHANNEL_STD.values()},
                rms={c: math.sqrt(sums[c] / count) for c in channels},
            )
        )
    lines = {c: fit_origin_line([t.rms[c] for t in out], [t.stds[_CHANNEL_STD[c]] for t in out]) for c in channels}
    return MeasurementNoiseSignal(trials=tuple(out), lines=lines, method=method, window=window)
