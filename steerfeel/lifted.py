"""Exact blocked ("lifted") simulation of a discrete LTI system.

For ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k) + D u(k)`` and a block
length ``L``, the lifted system over blocks ``b`` is

    x_{b+1} = A^L x_b + Gamma u_b,      y_b = O x_b + T u_b,

with ``Gamma = [A^{L-1} B ... A B  B]``, ``O = [C; C A; ...; C A^{L-1}]``
and ``T`` the block-Toeplitz matrix of Markov parameters ``D, C B, C A B ...``.
Only ``N / L`` matrix-vector steps are sequential; everything else is
matrix-matrix work, which is why this is an order of magnitude faster than a
sample-by-sample loop (see ``docs/performance.md``).  It is exact: it
computes the same sums as the recursion, in a different order, so results
agree to rounding (about 1e-12 relative for stable systems).  It is meant
for stable systems; callers check stability first.
"""

from __future__ import annotations

import numpy as np

__all__ = ["lifted_response", "recursive_response"]


def lifted_response(A, B, C, D, U, *, x0=None, block=64):
    """Response of a discrete LTI system to an input sequence, by lifting.

    Parameters
    ----------
    A, B, C, D : ndarray
        System matrices, shapes (n, n), (n, m), (p, n), (p, m).
    U : ndarray
        Inputs, shape (N, m) (or (N,) when m == 1).
    x0 : ndarray, optional
        Initial state (default zero).
    block : int
        Block length L.

    Returns
    -------
    ndarray
        Outputs, shape (N, p).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    C = np.asarray(C, float)
    D = np.asarray(D, float)
    U = np.asarray(U, float)
    if U.ndim == 1:
        U = U[:, None]
    N, m = U.shape
    n = A.shape[0]
    p = C.shape[0]
    L = int(max(1, min(block, N)))
    nb = -(-N // L)
    # observability rows O_j = C A^j and controllability columns A^j B, j < L
    O = np.empty((L, p, n))
    AB = np.empty((L, n, m))
    O[0] = C
    AB[0] = B
    for j in range(1, L):
        O[j] = O[j - 1] @ A
        AB[j] = A @ AB[j - 1]
    AL = _matrix_power(A, L)
    # Gamma = [A^{L-1}B, ..., B] acting on u_b = [u(0); ...; u(L-1)]
    Gamma = AB[::-1].transpose(1, 0, 2).reshape(n, L * m)
    # Markov parameters h_0 = D, h_j = C A^{j-1} B
    H = np.empty((L, p, m))
    H[0] = D
    if L > 1:
        H[1:] = np.einsum("jpn,nm->jpm", O[:-1], B)
    lag = np.arange(L)[:, None] - np.arange(L)[None, :]
    T = np.where((lag >= 0)[:, :, None, None], H[np.clip(lag, 0, None)], 0.0)  # (L, L, p, m)
    T = T.transpose(0, 2, 1, 3).reshape(L * p, L * m)
    Ob = O.reshape(L * p, n)
    Upad = np.zeros((nb * L, m))
    Upad[:N] = U
    Ub = Upad.reshape(nb, L * m)
    G = Ub @ Gamma.T
    X = np.empty((nb, n))
    x = np.zeros(n) if x0 is None else np.asarray(x0, float).copy()
    for b in range(nb):
        X[b] = x
        x = AL @ x + G[b]
    Y = X @ Ob.T + Ub @ T.T
    return Y.reshape(nb * L, p)[:N]


def _matrix_power(A, L):
    """A**L by repeated squaring."""
    result = None
    base = A
    k = int(L)
    while k:
        if k & 1:
            result = base if result is None else result @ base
        k >>= 1
        if k:
            base = base @ base
    return np.eye(A.shape[0]) if result is None else result


def recursive_response(A, B, C, D, U, *, x0=None):
    """Reference sample-by-sample recursion (for tests and benchmarks)."""
    U = np.asarray(U, float)
    if U.ndim == 1:
        U = U[:, None]
    x = np.zeros(A.shape[0]) if x0 is None else np.asarray(x0, float).copy()
    Y = np.empty((U.shape[0], C.shape[0]))
    for k in range(U.shape[0]):
        Y[k] = C @ x + D @ U[k]
        x = A @ x + B @ U[k]
    return Y
