"""Tests of the exact blocked ("lifted") simulation (steerfeel.lifted).

Reference: ``scipy.signal.dlsim`` (sample-by-sample state recursion
x(k+1) = A x(k) + B u(k), y(k) = C x(k) + D u(k)) and the package's own
``recursive_response``.  Lifting reorders the same sums, so results agree to
rounding for stable systems.
"""

import numpy as np
import pytest
import scipy.signal

from steerfeel.lifted import _matrix_power, lifted_response, recursive_response


def random_stable_system(n, m, p, seed, rho=0.97):
    """Random (A, B, C, D) with spectral radius rho (seeded)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= rho / np.max(np.abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("n,m,p", [(1, 1, 1), (7, 2, 3), (40, 3, 2)])
@pytest.mark.parametrize("N,block", [(1000, 64), (1001, 64), (997, 50), (333, 1), (50, 64), (64, 64), (129, 64)])
@pytest.mark.parametrize("with_x0", [False, True])
def test_lifted_equals_recursion_and_dlsim(n, m, p, N, block, with_x0):
    """lifted_response == recursive_response == scipy.signal.dlsim to 1e-10 relative
    (N not a multiple of the block, block 1, block longer than N, with and without x0)."""
    seed = 1000 * n + N + block
    A, B, C, D = random_stable_system(n, m, p, seed)
    rng = np.random.default_rng(seed + 1)
    U = rng.standard_normal((N, m))
    x0 = rng.standard_normal(n) * 3.0 if with_x0 else None
    Y = lifted_response(A, B, C, D, U, x0=x0, block=block)
    Yr = recursive_response(A, B, C, D, U, x0=x0)
    _, Yd, _ = scipy.signal.dlsim((A, B, C, D, 1.0), U, x0=x0)
    Yd = np.asarray(Yd).reshape(N, p)
    assert Y.shape == (N, p)
    assert rel(Yr, Yd) < 1e-12
    assert rel(Y, Yd) < 1e-10
    assert rel(Y, Yr) < 1e-10


def test_one_dimensional_input_and_free_response():
    """A 1-D input array is one input channel; zero input with x0 gives C A^k x0 exactly."""
    A, B, C, D = random_stable_system(6, 1, 2, 5)
    x0 = np.arange(6.0)
    N = 200
    Y = lifted_response(A, B, C, D, np.zeros(N), x0=x0, block=16)
    ref = np.array([C @ np.linalg.matrix_power(A, k) @ x0 for k in range(N)])
    assert rel(Y, ref) < 1e-10
    u = np.random.default_rng(9).standard_normal(N)
    assert rel(lifted_response(A, B, C, D, u, block=16), lifted_response(A, B, C, D, u[:, None], block=16)) == 0.0


@pytest.mark.parametrize("L", [1, 2, 3, 17, 64, 100])
def test_matrix_power(L):
    """Repeated squaring equals numpy.linalg.matrix_power."""
    A = random_stable_system(8, 1, 1, L)[0]
    assert rel(_matrix_power(A, L), np.linalg.matrix_power(A, L)) < 1e-12


def test_long_record_lightly_damped():
    """A lightly damped mode (|z| = 0.9999, like the path-filter modes of trials 2-3) over
    30,000 samples stays exact to 1e-10 relative."""
    th = 0.01
    r = 0.9999
    A = r * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, -2.0]])
    D = np.zeros((1, 1))
    U = np.random.default_rng(3).standard_normal((30_000, 1))
    Y = lifted_response(A, B, C, D, U)
    _, Yd, _ = scipy.signal.dlsim((A, B, C, D, 1.0), U)
    assert rel(Y, np.asarray(Yd).reshape(-1, 1)) < 1e-10
