"""Discrete algebraic Riccati equations for the LQR and the Kalman filter.

The solver is the structure-preserving doubling algorithm (SDA) of Chu, Fan
and Lin [1]_, which converges quadratically in about ten iterations of
dense linear algebra; its result is checked by the Riccati residual and, if
that check fails, the equation is solved again by scipy's Schur-based
``solve_discrete_are``.  If both fail, :class:`RiccatiError` is raised.

References
----------
.. [1] E. K.-W. Chu, H.-Y. Fan, W.-W. Lin and C.-S. Wang, "Structure-preserving
   algorithms for periodic discrete-time algebraic Riccati equations",
   Int. J. Control 77(8), 767-788, 2004.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgetrf as _getrf
from scipy.linalg.lapack import dgetri as _getri

__all__ = ["RiccatiError", "solve_dare", "dare_residual", "lqr_gain", "kalman_filter_gain"]


class RiccatiError(ArithmeticError):
    """No stabilising solution of the Riccati equation was found."""


def dare_residual(A, B, Q, R, X):
    """Relative residual of ``X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q``."""
    AtXB = A.T @ X @ B
    res = A.T @ X @ A - X - AtXB @ np.linalg.solve(R + B.T @ X @ B, AtXB.T) + Q
    scale = max(np.linalg.norm(X, 1), np.linalg.norm(Q, 1), 1e-300)
    return float(np.linalg.norm(res, 1) / scale)


def _sda(A, B, Q, R, *, tol=1e-13, max_iter=60):
    n = A.shape[0]
    Ak = A.copy()
    Gk = B @ np.linalg.solve(R, B.T)
    Gk = 0.5 * (Gk + Gk.T)
    Hk = 0.5 * (Q + Q.T)
    eye = np.eye(n)
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        # explicit inverse by getrf + getri: for these small dense matrices it is
        # several times faster than triangular solves with 2n right-hand sides
        lu, piv, info = _getrf(W)
        if info != 0:
            return None
        Winv, info = _getri(lu, piv)
        if info != 0:
            return None
        V1 = Winv @ Ak
        V2 = Winv @ Gk
        Gn = Gk + Ak @ V2 @ Ak.T
        Hn = Hk + Ak.T @ Hk @ V1
        Ak = Ak @ V1
        Gk = 0.5 * (Gn + Gn.T)
        Hn = 0.5 * (Hn + Hn.T)
        if not np.all(np.isfinite(Hn)):
            return None
        delta = np.linalg.norm(Hn - Hk, 1)
        Hk = Hn
        if delta <= tol * max(np.linalg.norm(Hk, 1), 1e-300):
            return Hk
    return None


def solve_dare(A, B, Q, R, *, rtol=1e-8):
    """Stabilising solution of the discrete algebraic Riccati equation.

    ``X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q`` by SDA, with scipy's
    ``solve_discrete_are`` as a fallback.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    Q : ndarray, shape (n, n), symmetric positive semi-definite
    R : ndarray, shape (m, m), symmetric positive definite
    rtol : float
        Accepted relative Riccati residual.

    Returns
    -------
    ndarray, shape (n, n)

    Raises
    ------
    RiccatiError
        If neither method finds a solution with a small residual.
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    Q = np.asarray(Q, float)
    R = np.atleast_2d(np.asarray(R, float))
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # divergence (no stabilising solution) shows as non-finite iterates,
        # which _sda detects and reports as None
        X = _sda(A, B, Q, R)
    if X is not None and dare_residual(A, B, Q, R, X) <= rtol:
        return X
    try:
        X = scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise RiccatiError(f"Riccati equation not solved: {exc}") from None
    if not np.all(np.isfinite(X)) or dare_residual(A, B, Q, R, X) > rtol:
        raise RiccatiError("Riccati equation not solved to the required residual")
    return X


def lqr_gain(A, B, Q, R):
    """Discrete LQR gain ``K = (R + B'XB)^-1 B'XA`` and Riccati solution ``X``.

    The control ``u(k) = -K x(k)`` minimises ``sum x'Qx + u'Ru``.
    """
    X = solve_dare(A, B, Q, R)
    K = np.linalg.solve(np.atleast_2d(R) + B.T @ X @ B, B.T @ X @ A)
    return K, X


def kalman_filter_gain(A, C, QN, RN):
    """Steady-state Kalman gain in filter (a-posteriori) form.

    For ``x(k+1) = A x(k) + w(k)``, ``cov w = QN``, ``z(k) = C x(k) + v(k)``,
    ``cov v = RN``: the a-priori covariance ``P`` solves the dual Riccati
    equation and ``L = P C' (C P C' + RN)^-1``, so that
    ``xhat(k) = x-(k) + L (z(k) - C x-(k))``.

    Returns
    -------
    tuple of ndarray
        ``(L, P)``.
    """
    P = solve_dare(A.T, C.T, QN, RN)
    S = C @ P @ C.T + RN
    L = np.linalg.solve(S.T, (P @ C.T).T).T
    return L, P
