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

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal


__all__ = ["Sensitivities", "prediction_sensitivities", "sandwich_covariance", "fisher_information",
           "Uncertainty", "assess_uncertainty"]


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
    problem : identification.problem.Problem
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
    return np.fft.irfft(f * np.conj(f))[:max_lag + 1] / n


def _toeplitz_apply(acov, X):
    """Gamma @ X for a symmetric Toeplitz Gamma given by its first column (FFT convolution)."""
    n = X.shape[0]
    m = len(acov) - 1
    kernel = np.concatenate([acov[::-1], acov[1:]])  # lags -m..m
    out = scipy.signal.fftconvolve(X, kernel[:, None], mode="full", axes=0)
    return out[m:m + n]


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
    sens = prediction_sensitivities(objective, problem, values, step=step, engine=engine)
    res = objective.residuals(values)
    if res is None:
        raise ArithmeticError("the closed loop is unstable at the optimum")
    scale = [1.0 / math.sqrt(len(r) * tg.innovation_variance) for r, tg in zip(res, objective.targets)]
    jr = []
    for tg, J, s in zip(objective.targets, sens.jac, scale):
        jr.append(np.column_stack([tg.weight(J[:, j]) for j in range(J.shape[1])]) * s)
    cov_z = sandwich_covariance(jr, res, max_lag=max_lag)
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
    return Uncertainty(names=names, se=dict(zip(names, sd.tolist())), crb=dict(zip(names, crb.tolist())),
                       correlation=corr, unseen=tuple(unseen), at_bound=tuple(at_bound))
