"""Tests of the discrete Riccati solver (steerfeel.riccati).

Reference: ``scipy.linalg.solve_discrete_are`` (Schur / generalised eigenvalue
method, Arnold & Laub 1984) for the DARE
X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q, and python-control ``dlqr`` for the
LQR gain K = (R + B'XB)^-1 B'XA.  The stabilising solution is unique when
(A, B) is stabilisable and (A, Q^1/2) detectable, so any two correct solvers
must agree to rounding.
"""

import warnings

import control
import numpy as np
import pytest
import scipy.linalg

import steerfeel.riccati as ric
from steerfeel.riccati import RiccatiError, dare_residual, kalman_filter_gain, lqr_gain, solve_dare


def random_problem(n, seed):
    """A random stabilisable problem with some unstable open-loop modes (seeded).

    A: Gaussian scaled to spectral radius 1.15 (unstable); B full column rank
    (generically controllable); Q = C'C/n + 1e-3 I > 0; R symmetric positive definite.
    """
    rng = np.random.default_rng(seed)
    m = max(1, n // 5)
    A = rng.standard_normal((n, n))
    A *= 1.15 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((n, n))
    Q = C.T @ C / n + 1e-3 * np.eye(n)
    M = rng.standard_normal((m, m))
    R = np.eye(m) + 0.1 * M @ M.T
    return A, B, Q, R


@pytest.mark.parametrize("n", [5, 20, 60])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_solve_dare_matches_scipy(n, seed):
    """SDA solution equals scipy's to 1e-8 relative, is stabilising, and SDA itself converged."""
    A, B, Q, R = random_problem(n, seed)
    assert np.max(np.abs(np.linalg.eigvals(A))) > 1.0  # a genuinely unstable plant
    X = solve_dare(A, B, Q, R)
    Xs = scipy.linalg.solve_discrete_are(A, B, Q, R)
    assert np.linalg.norm(X - Xs) / np.linalg.norm(Xs) < 1e-8
    np.testing.assert_allclose(X, X.T, rtol=0, atol=1e-10 * np.abs(X).max())
    assert dare_residual(A, B, Q, R, X) < 1e-10
    K = np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0
    # the primary path (doubling) produced it, not the fallback
    Xsda = ric._sda(A, B, Q, R)
    assert Xsda is not None
    assert np.linalg.norm(Xsda - Xs) / np.linalg.norm(Xs) < 1e-8


@pytest.mark.parametrize("n", [5, 20])
def test_lqr_gain_matches_control_dlqr(n):
    """lqr_gain equals python-control dlqr (gain and Riccati solution) to 1e-8 relative."""
    A, B, Q, R = random_problem(n, 7)
    K, X = lqr_gain(A, B, Q, R)
    Kc, Xc, _ = control.dlqr(A, B, Q, R)
    assert np.linalg.norm(K - Kc) / np.linalg.norm(Kc) < 1e-8
    assert np.linalg.norm(X - Xc) / np.linalg.norm(Xc) < 1e-8


def test_kalman_filter_gain_is_filter_form():
    """L = P C'(C P C' + RN)^-1 with P the a-priori covariance of the dual DARE (filter form,
    e.g. Simon, *Optimal State Estimation*, 2006, eq. 7.25), P from scipy independently."""
    A, B, Q, R = random_problem(20, 11)
    C = B.T  # 4 x 20 measurement matrix
    QN = Q
    RN = R
    L, P = kalman_filter_gain(A, C, QN, RN)
    Ps = scipy.linalg.solve_discrete_are(A.T, C.T, QN, RN)
    Ls = Ps @ C.T @ np.linalg.inv(C @ Ps @ C.T + RN)
    assert np.linalg.norm(P - Ps) / np.linalg.norm(Ps) < 1e-8
    assert np.linalg.norm(L - Ls) / np.linalg.norm(Ls) < 1e-8
    # the a-posteriori error dynamics (I - L C) A are stable
    assert np.max(np.abs(np.linalg.eigvals((np.eye(20) - L @ C) @ A))) < 1.0


@pytest.mark.parametrize("bad", ["none", "wrong"])
def test_fallback_path(monkeypatch, bad):
    """If the doubling iteration fails (returns None) or its result fails the residual check,
    solve_dare falls back to scipy and still returns the stabilising solution."""
    A, B, Q, R = random_problem(20, 3)
    Xs = scipy.linalg.solve_discrete_are(A, B, Q, R)
    calls = []

    def broken_sda(*args, **kwargs):
        calls.append(1)
        return None if bad == "none" else 1.5 * Xs

    monkeypatch.setattr(ric, "_sda", broken_sda)
    X = solve_dare(A, B, Q, R)
    assert calls == [1]
    assert np.linalg.norm(X - Xs) / np.linalg.norm(Xs) < 1e-12
    assert dare_residual(A, B, Q, R, 1.5 * Xs) > 1e-3  # the wrong candidate really is rejected


def test_unstabilisable_problem_raises_riccati_error():
    """An unstable mode that the input cannot reach (z = 2, B = [0, 1]') and that Q sees has no
    stabilising solution: RiccatiError with a one-line message, not NaN or a LinAlgError."""
    A = np.diag([2.0, 0.5])
    B = np.array([[0.0], [1.0]])
    Q = np.eye(2)
    R = np.eye(1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # the divergence must stay silent
        with pytest.raises(RiccatiError) as exc:
            solve_dare(A, B, Q, R)
        with pytest.raises(RiccatiError):
            lqr_gain(A, B, Q, R)
    assert "\n" not in str(exc.value)
    assert isinstance(exc.value, ArithmeticError)


def test_residual_definition():
    """dare_residual is 0 for scipy's solution and O(1) for a perturbed one."""
    A, B, Q, R = random_problem(5, 5)
    Xs = scipy.linalg.solve_discrete_are(A, B, Q, R)
    assert dare_residual(A, B, Q, R, Xs) < 1e-12
    assert dare_residual(A, B, Q, R, Xs + np.eye(5)) > 1e-2
