"""The LQG driver with efference copy and stretch reflex, closed around the plant.

:class:`DriverModel` builds the discrete closed loop of Niu & Cole [1]_
(figure 2) for one parameter set and trial, following the conventions of
``docs/model.md`` exactly:

* plant and internal model discretised by ZOH at ``trial.dt``;
* visual channels ``e``, ``psi`` delayed by ``tau_vi``, ``theta_a`` by
  ``tau_theta_a``, each by Catmull-Rom interpolation on a tap line
  (:mod:`steerfeel.delays`), measurement noise added after the delay;
* LQR on the delay-free internal model, weight ``q_e`` on ``e_ts**2`` and 1
  on ``alpha**2``;
* steady-state Kalman filter in a-posteriori form on the internal model
  augmented with the tap lines, process noise ``W`` on the muscle command
  plus the trial's disturbance noises, time update driven by the efference
  copy ``alpha`` only;
* reflex ``alpha_r(k) = k_r (C_theta_a xhat(k) - theta_a(k))``, delayed by
  ``round(tau_r/dt)`` samples; ``u = alpha + alpha_rd + w``.

The closed loop is LTI.  Its poles are computed from a block-triangular
decomposition (controlled plant, tap lines, estimation error with reflex),
which is exact and much cheaper than an eigen-decomposition of the full
matrix; tests check it against the full one.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from steerfeel.contract import register_driver_model
from steerfeel.delays import fractional_delay
from steerfeel.errors import ParameterError, UnstableClosedLoop
from steerfeel.lifted import lifted_response
from steerfeel.plant import INPUTS, OUTPUTS, STATES, discrete_plant, internal_model_matrices
from steerfeel.riccati import RiccatiError, kalman_filter_gain, lqr_gain

__all__ = [
    "DriverModel",
    "OutputCovariance",
    "CLOSED_LOOP_INPUTS",
    "CLOSED_LOOP_OUTPUTS",
    "MEASURED_CHANNELS",
    "STATIONARY_COMPONENTS",
    "LYAPUNOV_METHODS",
    "discrete_lyapunov",
]

CLOSED_LOOP_INPUTS = ("r", "T_d", "w", "v_e", "v_psi", "v_theta_a", "F_y", "M_z")
"""tuple of str: inputs of the closed loop (physical units: m, N m, N m, m, rad, rad, N, N m)."""

CLOSED_LOOP_OUTPUTS = OUTPUTS + ("alpha", "alpha_rd", "u", "gamma")
"""tuple of str: outputs of the closed loop (plant outputs plus driver signals)."""

MEASURED_CHANNELS = ("e", "psi", "theta_a")
"""tuple of str: the driver's sensory channels, in the order of v and R_v."""

_NOISE_INPUTS = ("w", "v_e", "v_psi", "v_theta_a")
_NOISE_STDS = ("W", "V_e", "V_psi", "V_theta_a")

STATIONARY_COMPONENTS = ("total", "disturbance", "noise") + _NOISE_INPUTS
"""tuple of str: the sources of :meth:`DriverModel.stationary_covariance`.

``"total"``: the trial's disturbances plus the four driver noises;
``"disturbance"``: the trial's disturbances only (the noise-free response);
``"noise"``: the four driver noises only; ``"w"``, ``"v_e"``, ``"v_psi"``,
``"v_theta_a"``: one driver noise alone.
"""

_TINY = 1e-300


LYAPUNOV_METHODS = ("bilinear", "doubling")
"""tuple of str: the methods of :func:`discrete_lyapunov`."""


def _bilinear_many(A, Qs, *, refine: int = 0) -> list:
    """scipy's bilinear route for several right-hand sides with one Schur factorisation.

    The same operations, in the same order, as
    ``scipy.linalg.solve_discrete_lyapunov(A, Q, method="bilinear")`` for
    each ``Q`` (so the same numbers), with the transformed matrix and its
    real Schur form computed once.  ``refine`` steps of iterative
    refinement then solve for the residual ``A S A' + Q - S`` with the same
    factorisation and add the correction (each step about doubles the cost
    per right-hand side; one step takes the error of the bilinear route near
    a pole at ``|z| = 0.9999``, up to ~1e-8 relative, to ~1e-11).
    """
    eye = np.eye(A.shape[0])
    aH = A.conj().transpose()
    aHI_inv = scipy.linalg.inv(aH + eye)
    b = np.dot(aH - eye, aHI_inv)
    a_inv = scipy.linalg.inv(A + eye)
    r, u = scipy.linalg.schur(b.conj().transpose(), output="real")
    (trsyl,) = scipy.linalg.get_lapack_funcs(("trsyl",), (r, r))

    def solve(Q):
        c = 2 * np.dot(np.dot(a_inv, Q), aHI_inv)
        f = u.conj().T.dot((-c).dot(u))
        y, scale, info = trsyl(r, r, f, tranb="T")
        if info < 0:
            raise ArithmeticError(f"stationary covariance: Lyapunov solve failed (trsyl info {info})")
        y *= scale
        return u.dot(y).dot(u.conj().T)

    out = []
    for Q in Qs:
        S = solve(Q)
        for _ in range(refine):
            S = S + solve(A @ S @ A.T + Q - S)
        out.append(S)
    return out


def discrete_lyapunov(A, Q, *, method: str = "bilinear", max_iter: int = 64, refine: int = 0) -> np.ndarray:
    """Solve the discrete Lyapunov equation ``S = A S A' + Q`` for a stable ``A``.

    The toolkit's one Lyapunov solver for stationary covariances.
    ``method="bilinear"`` (default) is the bilinear route of
    ``scipy.linalg.solve_discrete_lyapunov``: the route the fit's W scaling,
    the sweep and the SNR fixed point use, so their numbers are those of the
    fits made before it was shared.  ``method="doubling"`` is Smith's
    doubling (below), used by the sensitivity studies.

    ``S_{k+1} = S_k + A_k S_k A_k'``, ``A_{k+1} = A_k^2`` sums ``2^k``
    terms of ``sum_j A^j Q A'^j`` per step.  More accurate than the bilinear
    route of ``scipy.linalg.solve_discrete_lyapunov`` when poles are near
    the unit circle (that route loses ~1e-9 relative at a spectral radius of
    0.9999; this one leaves a relative residual below 1e-14), and about
    twice as fast at the closed loop's size.

    Parameters
    ----------
    A : ndarray, shape (n, n)
        A stable (Schur) matrix.
    Q : ndarray, shape (n, n), or list of them
        Symmetric positive semi-definite right-hand side [unit^2]; a list
        of them gives a list of solutions (with ``"bilinear"``, one Schur
        factorisation shared by all, each solution the same as alone).
    method : {"bilinear", "doubling"}, optional
        The solver (:data:`LYAPUNOV_METHODS`).
    max_iter : int, optional
        Largest number of doubling steps (``2^max_iter`` terms; doubling only).
    refine : int, optional
        Steps of iterative refinement after the bilinear solve (bilinear
        only; default 0: scipy's numbers).

    Returns
    -------
    ndarray, shape (n, n), or list of them
        The symmetric solution ``S`` [unit^2] (one per ``Q`` for a list).

    Raises
    ------
    ArithmeticError
        If the doubling does not converge (``A`` not stable, or so close to
        instability that the sum overflows).
    ParameterError
        For an unknown ``method``.
    """
    if method == "bilinear":
        if isinstance(Q, (list, tuple)):
            return _bilinear_many(np.asarray(A, float), Q, refine=refine)
        if refine:
            return _bilinear_many(np.asarray(A, float), [Q], refine=refine)[0]
        return scipy.linalg.solve_discrete_lyapunov(A, Q)
    if isinstance(Q, (list, tuple)):
        return [discrete_lyapunov(A, q, method=method, max_iter=max_iter) for q in Q]
    if method != "doubling":
        raise ParameterError(f"method must be one of {', '.join(LYAPUNOV_METHODS)}, got {method!r}")
    S = np.array(Q, float)
    Ak = np.array(A, float)
    for _ in range(max_iter):
        dS = Ak @ S @ Ak.T
        S = S + dS
        if not np.all(np.isfinite(S)):
            break
        Ak = Ak @ Ak
        if np.max(np.abs(dS)) <= 1e-17 * max(np.max(np.abs(S)), _TINY) and np.max(np.abs(Ak)) < 0.5:
            return 0.5 * (S + S.T)
    raise ArithmeticError("stationary covariance: the Lyapunov doubling did not converge (loop near instability)")


@dataclass(frozen=True)
class OutputCovariance:
    """Steady-state covariance of closed-loop outputs due to some white sources.

    Attributes
    ----------
    names : tuple of str
        Output names, in the order of ``matrix``.
    matrix : ndarray
        Covariance [unit_i unit_j].
    component : str
        The sources it is due to (one of :data:`STATIONARY_COMPONENTS`;
        ``"noise"``, all four driver noises, for :meth:`DriverModel.noise_covariance`).
    per_unit_variance : bool
        True if ``matrix`` is per unit variance of its one source
        [unit_i unit_j / source unit^2] rather than at the source's std.
    """

    names: tuple
    matrix: np.ndarray
    component: str = "noise"
    per_unit_variance: bool = False

    def var(self, name: str) -> float:
        """Variance of one output [unit^2]."""
        i = self.names.index(name)
        return float(self.matrix[i, i])

    def std(self, name: str) -> float:
        """Standard deviation of one output [unit]."""
        return float(np.sqrt(self.var(name)))


def _scipy_gains(Aa, Ba, Ca, Ga, Rv, c_ts, q_e, ni):
    """Reference gains: scipy's Schur solver at full augmented size for both equations."""
    na = Aa.shape[0]
    ca_ts = np.zeros((1, na))
    ca_ts[:, :ni] = c_ts
    try:
        X = scipy.linalg.solve_discrete_are(Aa, Ba, q_e * (ca_ts.T @ ca_ts), np.eye(1))
        Ka = np.linalg.solve(np.eye(1) + Ba.T @ X @ Ba, Ba.T @ X @ Aa)
        P = scipy.linalg.solve_discrete_are(Aa.T, Ca.T, Ga @ Ga.T, Rv)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise RiccatiError(str(exc)) from None
    L = np.linalg.solve((Ca @ P @ Ca.T + Rv).T, (P @ Ca.T).T).T
    return Ka[:, :ni], L, P


class DriverModel:
    """The closed driver-steering-vehicle loop for one parameter set and trial.

    Parameters
    ----------
    params : DriverParams
        Model parameters.
    trial : Trial
        Trial (sample period, trail ``d``, excited disturbances).
    solver : {"sda", "scipy"}
        Riccati route.  ``"sda"`` (default): LQR on the delay-free internal
        model and Kalman filter on the augmented model, both by doubling
        (:mod:`steerfeel.riccati`, scipy fallback).  ``"scipy"``: the
        straightforward reference, ``scipy.linalg.solve_discrete_are`` for
        both equations at full augmented size (the LQR gain on the tap
        states is then zero to rounding); used by tests and benchmarks.

    Attributes
    ----------
    is_stable : bool
        Whether the closed loop is asymptotically stable (and both Riccati
        equations were solved).
    spectral_radius : float
        Largest closed-loop pole magnitude (``inf`` if a Riccati equation
        has no stabilising solution).
    status : str
        ``"stable"``, ``"unstable"``, ``"riccati_failed"`` or ``"invalid"``
        (a matrix or Riccati solution that is not finite: the model is never
        reported stable then).
    reason : str
        One line explaining an unstable or failed model ('' when stable).
    lqr_gain : ndarray, shape (1, n_i)
        LQR gain on the internal-model state (``alpha = -K xhat``).
    kalman_gain : ndarray, shape (n_a, 3)
        Kalman gain (filter form) on the augmented internal-model state.

    Notes
    -----
    Noise stds are per sample at ``trial.dt``; their spectral densities are
    ``std**2 * dt``, so the same numbers mean different noise at another dt.
    """

    input_names = ("r", "T_d", "F_y", "M_z")
    """tuple of str: the inputs of :meth:`predict` (the driver-model contract, :mod:`steerfeel.contract`)."""
    output_names = CLOSED_LOOP_OUTPUTS
    """tuple of str: the outputs :meth:`predict` can return (:data:`CLOSED_LOOP_OUTPUTS`)."""

    def __init__(self, params, trial, *, solver="sda"):
        if solver not in ("sda", "scipy"):
            raise ParameterError(f"solver must be 'sda' or 'scipy', got {solver!r}")
        self.params = params
        self.trial = trial
        self.solver = solver
        self._build()

    def renoised(self, **stds) -> DriverModel:
        """This loop with other noise stds: the same model as ``DriverModel(params.replace(**stds), trial)``.

        The plant, the internal model, the tap lines, the LQR gain and the
        controlled-plant poles do not depend on the noise stds; they are
        taken from this model, and only the Kalman filter, the closed loop
        and the estimation-error poles are recomputed (what the SNR fixed
        point needs at each iteration).  The numbers are those of a fresh
        build, bit for bit (the same operations on the same inputs).

        Parameters
        ----------
        **stds : float
            Any of ``W`` [N m], ``V_e`` [m], ``V_psi`` [rad], ``V_theta_a``
            [rad] (per sample at ``trial.dt``).

        Returns
        -------
        DriverModel

        Raises
        ------
        ParameterError
            For a name that is not a noise std (or an invalid value, as
            :meth:`DriverParams.replace` checks it).
        """
        unknown = sorted(set(stds) - set(_NOISE_STDS))
        if unknown:
            raise ParameterError(f"renoised: {', '.join(unknown)} not a noise std (known: {', '.join(_NOISE_STDS)})")
        params = self.params.replace(**stds)
        if self.solver != "sda":
            return type(self)(params, self.trial, solver=self.solver)
        new = object.__new__(type(self))
        new.__dict__.update({k: self.__dict__[k] for k in self._fixed_keys})
        new.params = params
        new._build_loop()
        return new

    # ------------------------------------------------------------------
    def _build(self):
        self._build_fixed()
        self._build_loop()

    def _build_fixed(self):
        """The parts that do not depend on the noise stds: delays, plant, internal model, tap lines."""
        p, trial = self.params, self.trial
        dt = trial.dt
        self.delays = {
            "e": fractional_delay(p.tau_vi, dt, name="tau_vi"),
            "psi": fractional_delay(p.tau_vi, dt, name="tau_vi"),
            "theta_a": fractional_delay(p.tau_theta_a, dt, name="tau_theta_a"),
        }
        self.n_reflex = int(round(p.tau_r / dt))
        if self.n_reflex < 0:
            raise ParameterError(f"tau_r must be >= 0, got {p.tau_r!r}")

        Ap, Bp, Cp, Dp = discrete_plant(p, trial)
        im = internal_model_matrices(p, trial, plant_discrete=(Ap, Bp, Cp, Dp))
        self._Ap, self._Bp, self._Cp, self._Dp = Ap, Bp, Cp, Dp
        self._im = im
        Ai, Bu, Ci = im["A"], im["B_u"], im["C"]
        ni = Ai.shape[0]
        out_idx = {name: i for i, name in enumerate(OUTPUTS)}
        zrows = [out_idx[c] for c in MEASURED_CHANNELS]

        # tap lines: s_j(k) = z(k - j), j = 1..n+2 per channel
        sizes = [self.delays[c].n_taps for c in MEASURED_CHANNELS]
        nch = sum(sizes)
        S = np.zeros((nch, nch))
        Gam = np.zeros((nch, 3))
        Mw = np.zeros((3, nch))
        j = 0
        for ci, c in enumerate(MEASURED_CHANNELS):
            k = sizes[ci]
            S[j + 1 : j + k, j : j + k - 1] = np.eye(k - 1)
            Gam[j, ci] = 1.0
            Mw[ci, j : j + k] = self.delays[c].tap_weights()
            j += k
        self._S, self._Gam, self._M = S, Gam, Mw

        # augmented internal model for the Kalman filter
        na = ni + nch
        Aa = np.zeros((na, na))
        Aa[:ni, :ni] = Ai
        Aa[ni:, :ni] = Gam @ Ci[zrows]
        Aa[ni:, ni:] = S
        Ba = np.zeros((na, 1))
        Ba[:ni] = Bu
        Ca = np.zeros((3, na))
        Ca[:, ni:] = Mw
        self._Aa, self._Ba, self._Ca = Aa, Ba, Ca
        self.n_internal = ni
        self.n_augmented = na
        # the LQR gain and the controlled-plant poles depend on neither W nor V: solved once, shared by
        # every model :meth:`renoised` makes from this one
        self._noise_free = {}
        self._fixed_keys = tuple(self.__dict__) + ("_fixed_keys",)

    def _build_loop(self):
        """Kalman filter, closed loop and poles: the parts that depend on the noise stds."""
        p = self.params
        Ap, Bp, Cp, Dp = self._Ap, self._Bp, self._Cp, self._Dp
        Ai, Bu, Bw, Ci = self._im["A"], self._im["B_u"], self._im["B_w"], self._im["C"]
        Aa, Ba, Ca = self._Aa, self._Ba, self._Ca
        S, Gam, Mw = self._S, self._Gam, self._M
        ni, na = self.n_internal, self.n_augmented
        npl = Ap.shape[0]
        nch = S.shape[0]
        out_idx = {name: i for i, name in enumerate(OUTPUTS)}
        zrows = [out_idx[c] for c in MEASURED_CHANNELS]
        Ga = np.zeros((na, 1 + Bw.shape[1]))
        Ga[:ni, 0] = Bu[:, 0] * p.W
        Ga[:ni, 1:] = Bw
        Rv = np.diag([p.V_e**2, p.V_psi**2, p.V_theta_a**2])
        self._Ga, self._Rv = Ga, Rv

        self.status = "stable"
        self.reason = ""
        if not all(np.isfinite(M).all() for M in (Ap, Bp, Cp, Dp, Aa, Ga, Rv)):
            self._refuse(
                "invalid", "non-finite plant or internal-model matrices (parameter values at the edge of their range)"
            )
            return
        try:
            c_ts = Ci[out_idx["e_ts"]][None, :]
            if self.solver == "sda":
                if "K" not in self._noise_free:
                    self._noise_free["K"] = lqr_gain(Ai, Bu, p.q_e * (c_ts.T @ c_ts), np.eye(1))[0]
                K = self._noise_free["K"]
                L, P = kalman_filter_gain(Aa, Ca, Ga @ Ga.T, Rv)
            else:
                K, L, P = _scipy_gains(Aa, Ba, Ca, Ga, Rv, c_ts, p.q_e, ni)
        except RiccatiError as exc:
            self._refuse("riccati_failed", f"no stabilising Riccati solution ({exc})")
            return
        if not (np.isfinite(K).all() and np.isfinite(L).all() and np.isfinite(P).all()):
            self._refuse("invalid", "non-finite Riccati solution (parameter values at the edge of their range)")
            return
        self.lqr_gain = K
        self.kalman_gain = L
        self._P = P
        Ka = np.zeros((1, na))
        Ka[:, :ni] = K
        self._Ka = Ka

        # ---------------- closed loop: X = [x_p, s, x-, q] ----------------
        nr = self.n_reflex
        n = npl + nch + na + nr
        ip = slice(0, npl)
        is_ = slice(npl, npl + nch)
        im_ = slice(npl + nch, npl + nch + na)
        iq = slice(npl + nch + na, n)
        nin = len(CLOSED_LOOP_INPUTS)
        jr, jT, jw, jF, jM = 0, 1, 2, 6, 7
        jv = slice(3, 6)
        # xhat = Ex X + L v
        Ex = np.zeros((na, n))
        Ex[:, is_] = L @ Mw
        Ex[:, im_] = np.eye(na) - L @ Ca
        Ev = L
        a_x = -(Ka @ Ex)
        a_v = -(Ka @ Ev)
        c_theta_i = np.zeros((1, na))
        c_theta_i[0, :ni] = Ci[out_idx["theta_a"]]
        c_theta_p = np.zeros((1, n))
        c_theta_p[0, ip] = Cp[out_idx["theta_a"]]
        ar_x = p.k_r * (c_theta_i @ Ex - c_theta_p)
        ar_v = p.k_r * (c_theta_i @ Ev)
        if nr > 0:
            ard_x = np.zeros((1, n))
            ard_x[0, n - 1] = 1.0
            ard_v = np.zeros((1, 3))
        else:
            ard_x, ard_v = ar_x, ar_v
        u_x = a_x + ard_x
        u_v = a_v + ard_v

        A = np.zeros((n, n))
        B = np.zeros((n, nin))
        bu = Bp[:, INPUTS.index("u")][:, None]
        A[ip, ip] = Ap
        A[ip, :] += bu @ u_x
        B[ip, jv] = bu @ u_v
        B[ip, jw] = bu[:, 0]
        B[ip, jT] = Bp[:, INPUTS.index("T_d")]
        B[ip, jF] = Bp[:, INPUTS.index("F_y")]
        B[ip, jM] = Bp[:, INPUTS.index("M_z")]
        A[is_, ip] = Gam @ Cp[zrows]
        A[is_, is_] = S
        B[is_, jr] = Gam @ Dp[zrows, INPUTS.index("r")]
        F = Aa - Ba @ Ka
        A[im_, :] = F @ Ex
        B[im_, jv] = F @ Ev
        if nr > 0:
            A[iq.start, :] = ar_x[0]
            B[iq.start, jv] = ar_v[0]
            for q in range(1, nr):
                A[iq.start + q, iq.start + q - 1] = 1.0

        C = np.zeros((len(CLOSED_LOOP_OUTPUTS), n))
        D = np.zeros((len(CLOSED_LOOP_OUTPUTS), nin))
        C[: len(OUTPUTS), ip] = Cp
        D[: len(OUTPUTS), jr] = Dp[:, INPUTS.index("r")]
        D[: len(OUTPUTS), jT] = Dp[:, INPUTS.index("T_d")]
        D[: len(OUTPUTS), jF] = Dp[:, INPUTS.index("F_y")]
        D[: len(OUTPUTS), jM] = Dp[:, INPUTS.index("M_z")]
        ia = len(OUTPUTS)
        C[ia] = a_x[0]
        D[ia, jv] = a_v[0]
        C[ia + 1] = ard_x[0]
        D[ia + 1, jv] = ard_v[0]
        C[ia + 2] = u_x[0]
        D[ia + 2, jv] = u_v[0]
        D[ia + 2, jw] = 1.0
        C[ia + 3] = (c_theta_i @ Ex)[0]
        D[ia + 3, jv] = (c_theta_i @ Ev)[0]
        if not all(np.isfinite(M).all() for M in (A, B, C, D)):
            self._refuse("invalid", "non-finite closed-loop matrices (parameter values at the edge of their range)")
            return
        self._A, self._B, self._C, self._D = A, B, C, D
        # the driver alone (states [s, x-, q]): what it takes from the plant is z = (e, psi, theta_a); its
        # outputs alpha, alpha_rd, u, gamma (the rows ia.. of C); the undelayed reflex (tau_r < dt / 2) takes
        # theta_a straight through to alpha_rd and u
        nd = n - npl
        Bz = np.zeros((nd, 3))
        Bz[:nch] = Gam
        rows = slice(ia, ia + 4)
        Dz = np.zeros((4, 3))
        if nr > 0:
            Bz[iq.start - npl, 2] = -p.k_r
        else:
            Dz[1, 2] = Dz[2, 2] = -p.k_r
        self._driver_parts = (A[npl:, npl:], Bz, B[npl:, jv], C[rows, npl:], Dz, D[rows, jv], D[rows, jw][:, None])
        self._slices = {"plant": ip, "taps": is_, "estimate": im_, "reflex": iq}

        # ---------------- poles by block-triangular decomposition ----------------
        # controlled plant: A_p - B_p K_p (the disturbance-filter modes of the
        # internal model are not poles of the loop: r and T_d are inputs here)
        if "poles_control" not in self._noise_free or self.solver != "sda":
            Kp = K[:, :npl]
            self._noise_free["poles_control"] = scipy.linalg.eigvals(Ap - bu @ Kp, check_finite=False)
        self._poles_control = self._noise_free["poles_control"]
        # estimation error e = xi - x-, with the reflex line q (efference copy
        # excludes the reflex, so the reflex drives the error dynamics):
        #   e+ = Aa (I - L Ca) e + Ba q_last,  alpha_r = -k_r c_theta (I - L Ca) e
        ILC = np.eye(na) - L @ Ca
        Aerr = np.zeros((na + nr, na + nr))
        Aerr[:na, :na] = Aa @ ILC
        if nr > 0:
            Aerr[:na, na + nr - 1] = Ba[:, 0]
            Aerr[na, :na] = -p.k_r * (c_theta_i @ ILC)[0]
            for q in range(1, nr):
                Aerr[na + q, na + q - 1] = 1.0
        else:
            Aerr[:na, :na] += Ba @ (-p.k_r * (c_theta_i @ ILC))
        self._poles_error = scipy.linalg.eigvals(Aerr, check_finite=False)
        rho = max(np.max(np.abs(self._poles_control)), np.max(np.abs(self._poles_error)))
        self.spectral_radius = float(rho) if np.isfinite(rho) else float("inf")
        self.is_stable = bool(self.spectral_radius < 1.0)
        if not self.is_stable:
            self.status = "unstable"
            self.reason = (
                f"closed loop unstable: spectral radius {self.spectral_radius:.6f} >= 1 "
                f"(largest error/reflex pole {np.max(np.abs(self._poles_error)):.6f}, "
                f"largest controlled-plant pole {np.max(np.abs(self._poles_control)):.6f})"
            )

    def _refuse(self, status, reason):
        """Mark the model as not usable: no closed loop, not stable, infinite spectral radius."""
        self.status = status
        self.reason = reason
        self.lqr_gain = None
        self.kalman_gain = None
        self.spectral_radius = float("inf")
        self.is_stable = False
        self._A = None

    # ------------------------------------------------------------------
    def _require_built(self):
        if self._A is None:
            raise UnstableClosedLoop(f"trial {self.trial.number}: {self.reason}", self.spectral_radius)

    def _require_stable(self):
        self._require_built()
        if not self.is_stable:
            raise UnstableClosedLoop(f"trial {self.trial.number}: {self.reason}", self.spectral_radius)

    def poles(self) -> np.ndarray:
        """Closed-loop poles from the block decomposition (tap-line zeros included)."""
        self._require_built()
        ntaps = self._S.shape[0]
        return np.concatenate([self._poles_control, np.zeros(ntaps), self._poles_error])

    def closed_loop(self) -> control.StateSpace:
        """The discrete closed loop as a named ``control.StateSpace`` at ``trial.dt``.

        Inputs ``r`` [m], ``T_d`` [N m], ``w`` [N m], ``v_e`` [m], ``v_psi``
        [rad], ``v_theta_a`` [rad], ``F_y`` [N], ``M_z`` [N m] in physical
        units (``F_y``, ``M_z`` are zero in the paper's trials); outputs
        :data:`CLOSED_LOOP_OUTPUTS`.  Available for unstable loops too.
        """
        self._require_built()
        states = (
            [f"plant.{s}" for s in STATES]
            + [f"tap.{c}[{j + 1}]" for c in MEASURED_CHANNELS for j in range(self.delays[c].n_taps)]
            + [f"prior.{s}" for s in self._im["states"]]
            + [f"prior.tap.{c}[{j + 1}]" for c in MEASURED_CHANNELS for j in range(self.delays[c].n_taps)]
            + [f"reflex[{q + 1}]" for q in range(self.n_reflex)]
        )
        return control.ss(
            self._A,
            self._B,
            self._C,
            self._D,
            self.trial.dt,
            inputs=list(CLOSED_LOOP_INPUTS),
            outputs=list(CLOSED_LOOP_OUTPUTS),
            states=states,
            name="closed_loop",
        )

    @property
    def kalman_covariance(self) -> np.ndarray:
        """The a-priori estimation-error covariance ``P`` of the augmented internal model (the Kalman DARE's solution).

        Shape ``(n_a, n_a)``, in the units of the augmented state squared;
        ``kalman_gain = P C_a' (C_a P C_a' + R_v)^-1`` (:meth:`riccati_problems`).
        """
        self._require_built()
        return self._P.copy()

    def riccati_problems(self, *, full_size: bool = True) -> dict:
        """The loop's two Riccati equations, for solvers outside steerfeel (benchmarks, other tools).

        Each as ``(A, B, Q, R)`` of ``X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q``
        (the form of ``scipy.linalg.solve_discrete_are``, MATLAB's and
        Octave's ``dare``/``dlqr``).

        Parameters
        ----------
        full_size : bool, optional
            ``True`` (default): the LQR on the augmented internal model
            (tap states with zero weight; its gain on the taps is zero, the
            rest is :attr:`lqr_gain`), as the straightforward route solves it.
            ``False``: on the delay-free internal model, as steerfeel does.

        Returns
        -------
        dict
            ``"lqr"``: ``(A, B, q_e c_ts' c_ts, 1)`` on the model ``full_size``
            chooses, whose gain ``(R + B'XB)^-1 B'XA`` is :attr:`lqr_gain` (on
            its first ``n_internal`` columns at full size); ``"kalman"``: the
            dual problem ``(A_a', C_a', G_a G_a', R_v)``, whose solution is the
            a-priori estimation-error covariance ``P``, with the filter gain
            :attr:`kalman_gain` ``= P C_a' (C_a P C_a' + R_v)^-1``.
        """
        out_idx = {name: i for i, name in enumerate(OUTPUTS)}
        Ai, Bu, Ci = self._im["A"], self._im["B_u"], self._im["C"]
        c_ts = Ci[out_idx["e_ts"]][None, :]
        if full_size:
            na = self.n_augmented
            c = np.zeros((1, na))
            c[:, : self.n_internal] = c_ts
            lqr = (self._Aa.copy(), self._Ba.copy(), self.params.q_e * (c.T @ c), np.eye(1))
        else:
            lqr = (Ai.copy(), Bu.copy(), self.params.q_e * (c_ts.T @ c_ts), np.eye(1))
        kalman = (self._Aa.T.copy(), self._Ca.T.copy(), self._Ga @ self._Ga.T, self._Rv.copy())
        return {"lqr": lqr, "kalman": kalman}

    def driver_system(self) -> control.StateSpace:
        """The driver alone, as a discrete LTI system around a plant that need not be this one.

        The closed loop of :meth:`closed_loop` is this system fed back
        through the discrete plant: states ``[s, x-, q]`` (physical tap
        lines, a-priori estimate, reflex line), inputs the plant's sensed
        outputs ``e`` [m], ``psi`` [rad], ``theta_a`` [rad] at the current
        sample (the tap lines delay them; the stretch reflex takes
        ``theta_a`` undelayed) and the noises ``v_e`` [m], ``v_psi`` [rad],
        ``v_theta_a`` [rad], ``w`` [N m]; output the muscle command ``u``
        [N m] (``alpha + alpha_rd + w``).  With another plant in its place
        (a nonlinear vehicle, :mod:`steerfeel.nonlinear`) the driver keeps
        its linear internal model: the mismatch is the point.

        Returns
        -------
        control.StateSpace
            At ``trial.dt``; inputs ``e``, ``psi``, ``theta_a``, ``v_e``,
            ``v_psi``, ``v_theta_a``, ``w``; outputs ``alpha``, ``alpha_rd``,
            ``u``, ``gamma``.
        """
        self._require_built()
        Ad, Bz, Bv, Cd, Dz, Dv, Dw = self._driver_parts
        B = np.hstack([Bz, Bv, np.zeros((Ad.shape[0], 1))])
        D = np.hstack([Dz, Dv, Dw])
        return control.ss(
            Ad,
            B,
            Cd,
            D,
            self.trial.dt,
            inputs=["e", "psi", "theta_a", "v_e", "v_psi", "v_theta_a", "w"],
            outputs=list(CLOSED_LOOP_OUTPUTS[len(OUTPUTS) :]),
            name="driver",
        )

    def matrices(self):
        """Closed-loop (A, B, C, D) arrays (inputs/outputs as :meth:`closed_loop`)."""
        self._require_built()
        return self._A, self._B, self._C, self._D

    def _output_rows(self, outputs):
        if outputs is None:
            outputs = CLOSED_LOOP_OUTPUTS
        elif isinstance(outputs, str):
            outputs = (outputs,)
        rows = []
        for name in outputs:
            if name not in CLOSED_LOOP_OUTPUTS:
                raise ParameterError(f"unknown output '{name}' (known: {', '.join(CLOSED_LOOP_OUTPUTS)})")
            rows.append(CLOSED_LOOP_OUTPUTS.index(name))
        return tuple(outputs), rows

    def response(self, inputs, *, outputs=None):
        """Response from zero initial state to given input histories.

        Parameters
        ----------
        inputs : dict of str to ndarray
            Histories of some of :data:`CLOSED_LOOP_INPUTS` (missing ones are
            zero), all the same length N, in physical units.
        outputs : sequence of str, optional
            Outputs to return (default all).

        Returns
        -------
        dict of str to ndarray
            Output histories.

        Raises
        ------
        UnstableClosedLoop
            If the loop is unstable: its response would grow without bound.
        """
        self._require_stable()
        unknown = sorted(set(inputs) - set(CLOSED_LOOP_INPUTS))
        if unknown:
            raise ParameterError(f"unknown input '{unknown[0]}' (known: {', '.join(CLOSED_LOOP_INPUTS)})")
        names, rows = self._output_rows(outputs)
        used = [i for i, nm in enumerate(CLOSED_LOOP_INPUTS) if nm in inputs]
        lengths = {len(np.asarray(inputs[CLOSED_LOOP_INPUTS[i]])) for i in used}
        if len(lengths) != 1:
            raise ParameterError("all input histories must have the same length")
        U = np.column_stack([np.asarray(inputs[CLOSED_LOOP_INPUTS[i]], float) for i in used])
        Y = lifted_response(self._A, self._B[:, used], self._C[rows], self._D[np.ix_(rows, used)], U)
        return {nm: Y[:, i] for i, nm in enumerate(names)}

    def predict(self, r, T_d, *, F_y=None, M_z=None, outputs=("theta_sw",)):
        """Noise-free response to the target path and torque disturbance.

        Parameters
        ----------
        r : ndarray
            Target path lateral position [m], one value per sample.
        T_d : ndarray
            Column torque disturbance [N m].
        F_y, M_z : ndarray, optional
            Lateral-force [N] and yaw-moment [N m] disturbances, for trials
            that excite them (default zero).
        outputs : sequence of str
            Outputs to return (default ``theta_sw`` only; ``None`` for all).

        Returns
        -------
        dict of str to ndarray
            From zero initial state at the start of the record.
        """
        inputs = {"r": r, "T_d": T_d}
        inputs.update({k: v for k, v in (("F_y", F_y), ("M_z", M_z)) if v is not None})
        return self.response(inputs, outputs=outputs)

    def noise_covariance(self, *, outputs=None) -> OutputCovariance:
        """Steady-state output covariance due to all driver noises.

        The discrete Lyapunov equation ``S = A S A' + B_n N B_n'`` with
        ``N = diag(W^2, V_e^2, V_psi^2, V_theta_a^2)`` (per-sample
        variances), returned as ``C S C' + D_n N D_n'``: exactly
        ``stationary_covariance(outputs=outputs, component="noise")``.
        """
        return self.stationary_covariance(outputs=outputs, component="noise")

    def stationary_covariance(
        self, *, outputs=None, component: str = "total", per_unit_variance: bool = False, method: str = "bilinear"
    ) -> OutputCovariance:
        """Exact stationary covariance of closed-loop outputs in the model's trial.

        The closed loop ``X(k+1) = A X + B u`` is augmented with the trial's
        ZOH disturbance filters ``x_f(k+1) = A_f x_f + B_f w_f``, input
        ``std C_f x_f`` (docs/model.md section 2), all white noises
        independent with unit variance (``w_f``) or the driver's per-sample
        variances (``W^2, V_e^2, V_psi^2, V_theta_a^2``); the augmented
        Lyapunov equation is solved by :func:`discrete_lyapunov` (``method``).
        This is the one computation of a stationary variance of the loop:
        :meth:`noise_covariance`, the stationary RMS of
        :func:`steerfeel.sweep.rms_metrics` and of the sensitivity studies
        (``method="doubling"``), and the unit variances of the SNR fixed
        point all use it.

        Parameters
        ----------
        outputs : sequence of str, optional
            Closed-loop outputs (:data:`CLOSED_LOOP_OUTPUTS`; default all).
        component : str, optional
            The sources (:data:`STATIONARY_COMPONENTS`): ``"total"``
            (default: trial disturbances plus driver noises),
            ``"disturbance"`` (the trial disturbances only), ``"noise"`` (the
            four driver noises only), or one driver noise ``"w"``, ``"v_e"``,
            ``"v_psi"``, ``"v_theta_a"`` alone.
        per_unit_variance : bool, optional
            With one driver noise as ``component``: the covariance per unit
            variance of that source instead of at its std (the derivative of
            the covariance with respect to the source's variance).
        method : {"bilinear", "doubling"}, optional
            The Lyapunov solver (:func:`discrete_lyapunov`).

        Returns
        -------
        OutputCovariance
            Named covariance [unit_i unit_j] (per source unit^2 with
            ``per_unit_variance``).

        Raises
        ------
        UnstableClosedLoop
            If the loop is unstable (no stationary value).
        ParameterError
            For an unknown output or component, or ``per_unit_variance``
            with a component other than one driver noise.
        ArithmeticError
            If the Lyapunov doubling does not converge (a loop at the edge
            of stability).
        """
        if component not in STATIONARY_COMPONENTS:
            raise ParameterError(f"component must be one of {', '.join(STATIONARY_COMPONENTS)}, got {component!r}")
        if per_unit_variance and component not in _NOISE_INPUTS:
            raise ParameterError(
                f"per_unit_variance needs one driver noise as component ({', '.join(_NOISE_INPUTS)}), got {component!r}"
            )
        self._require_stable()
        names, rows = self._output_rows(outputs)
        A, B, C, D = self._A, self._B, self._C, self._D
        n = A.shape[0]
        filters = self.trial.discrete_filters() if component in ("total", "disturbance") else []
        nf = sum(f["A"].shape[0] for f in filters)
        Aa = np.zeros((n + nf, n + nf))
        Aa[:n, :n] = A
        Ca = np.zeros((len(rows), n + nf))
        Ca[:, :n] = C[rows]
        G = [np.zeros((n + nf, 0))]
        j = n
        for f in filters:
            k = f["A"].shape[0]
            col = CLOSED_LOOP_INPUTS.index(f["input"])
            Aa[:n, j : j + k] = f["std"] * np.outer(B[:, col], f["C"][0])
            Aa[j : j + k, j : j + k] = f["A"]
            Ca[:, j : j + k] = f["std"] * np.outer(D[rows, col], f["C"][0])
            g = np.zeros((n + nf, 1))
            g[j : j + k] = f["B"]
            G.append(g)
            j += k
        if component == "disturbance":
            noises = ()
        elif component in ("total", "noise"):
            noises = _NOISE_INPUTS
        else:
            noises = (component,)
        cols = [CLOSED_LOOP_INPUTS.index(nm) for nm in noises]
        p = self.params
        sd = np.array(
            [1.0 if per_unit_variance else getattr(p, _NOISE_STDS[_NOISE_INPUTS.index(nm)]) for nm in noises], float
        )
        g = np.zeros((n + nf, len(cols)))
        g[:n] = B[:, cols] * sd
        G.append(g)
        Dn = D[np.ix_(rows, cols)] * sd
        G = np.hstack(G)
        S = discrete_lyapunov(Aa, G @ G.T, method=method)
        cov = Ca @ S @ Ca.T + Dn @ Dn.T
        return OutputCovariance(
            names=names, matrix=0.5 * (cov + cov.T), component=component, per_unit_variance=bool(per_unit_variance)
        )

    def unit_noise_covariances(self, *, outputs=None) -> dict:
        """Stationary output covariance per unit variance of each driver noise, all four at once.

        What ``stationary_covariance(outputs=outputs, component=name,
        per_unit_variance=True)`` computes for each of ``"w"``, ``"v_e"``,
        ``"v_psi"``, ``"v_theta_a"``, faster and more accurately (the SNR
        fixed point needs all four at every evaluation): one Schur
        factorisation shared by the four, one step of iterative refinement
        (:func:`discrete_lyapunov`, ``refine=1``), and, when every output is
        a plant output, the Lyapunov equation of the loop in the states
        ``[x_p, eps, q]`` only (81 states instead of 132 at the defaults; the
        tap lines do not drive the plant once the estimation error is a
        state).  Against Smith doubling (``method="doubling"``, residual
        below 1e-14) it agrees to about 1e-11 relative, where the plain
        bilinear route of :meth:`stationary_covariance` is off by up to
        ~1e-8 near the loop's slow pole (``|z| = 0.99988``).

        Parameters
        ----------
        outputs : sequence of str, optional
            Closed-loop outputs (:data:`CLOSED_LOOP_OUTPUTS`; default all).

        Returns
        -------
        dict of str to OutputCovariance
            Noise input name -> covariance [unit_i unit_j / source unit^2].

        Raises
        ------
        UnstableClosedLoop
            If the loop is unstable (no stationary value).
        ParameterError
            For an unknown output.
        """
        self._require_stable()
        names, rows = self._output_rows(outputs)
        cols = [CLOSED_LOOP_INPUTS.index(nm) for nm in _NOISE_INPUTS]
        if all(r < len(OUTPUTS) for r in rows):
            # plant outputs only: the loop of the plant, the estimation error and the reflex line
            A, B, C = self._plant_error_loop()
            D = np.zeros((len(CLOSED_LOOP_OUTPUTS), B.shape[1]))
        else:
            A, B, C, D = self._A, self._B, self._C, self._D
        Ss = discrete_lyapunov(A, [np.outer(B[:, j], B[:, j]) for j in cols], method="bilinear", refine=1)
        out = {}
        for nm, j, S in zip(_NOISE_INPUTS, cols, Ss):
            Dn = D[np.ix_(rows, [j])]
            cov = C[rows] @ S @ C[rows].T + Dn @ Dn.T
            out[nm] = OutputCovariance(names=names, matrix=0.5 * (cov + cov.T), component=nm, per_unit_variance=True)
        return out

    def _plant_error_loop(self):
        """``(A, B, C)`` of the closed loop in the states ``[x_p, eps, q]``, for the plant outputs.

        With ``eps = xi - x-`` (docs/model.md, "Poles and stability": the
        a-priori estimation error, the truth's disturbance-filter states 0),
        the similarity transform ``T`` (``[x_p, s, x-, q] -> [x_p, s, eps,
        q]``, its own inverse) makes the loop block triangular: the error and
        the reflex line evolve on their own, the plant is driven by them,
        and the physical tap lines ``s`` are driven by the plant but drive
        nothing the plant outputs depend on (the LQR gain is zero on taps).
        The plant outputs (``C`` on ``x_p`` only, no noise feed-through)
        therefore depend only on ``[x_p, eps, q]``: 81 states instead of
        132 at the defaults, the same stationary variances (to rounding).
        ``B`` has every closed-loop input column; ``C`` every closed-loop
        output row, valid for the plant outputs only.
        """
        sl = self._slices
        ip, is_, im_, iq = sl["plant"], sl["taps"], sl["estimate"], sl["reflex"]
        npl, ni = ip.stop - ip.start, self.n_internal
        A, B, C = self._A, self._B, self._C

        def error_rows(M):  # the rows of T M for eps: E_p M[x_p] + E_s M[s] - M[x-]
            E = -M[im_]
            E[:npl] += M[ip]
            E[ni:] += M[is_]
            return E

        TA = A.copy()
        TA[im_] = error_rows(A)
        keep = np.r_[np.arange(ip.start, ip.stop), np.arange(im_.start, im_.stop), np.arange(iq.start, iq.stop)]
        # columns of (T A) T for x_p, eps and q
        cols = np.hstack([TA[:, ip] + TA[:, im_][:, :npl], -TA[:, im_], TA[:, iq]])
        TB = B.copy()
        TB[im_] = error_rows(B)
        Cr = np.zeros((C.shape[0], keep.size))
        Cr[: len(OUTPUTS), :npl] = C[: len(OUTPUTS), ip]
        return cols[keep], TB[keep], Cr

    def __repr__(self):
        return (
            f"DriverModel(trial={self.trial.number}, status={self.status!r}, "
            f"spectral_radius={self.spectral_radius:.6f}, n_states={0 if self._A is None else self._A.shape[0]})"
        )


register_driver_model("lqg", DriverModel)
