"""The toolkit's one BLAS-thread policy.

Every command of the command line runs inside :func:`blas_limits` (one BLAS
thread unless ``--blas-threads`` says otherwise), as do
:func:`identification.identify` and :func:`identification.fit_cohort`, and
the workers of a Dask engine get the same limit.  The limit is applied at
run time with threadpoolctl, so it holds whatever ``OPENBLAS_NUM_THREADS``
and its kin say in the user's shell: the same seed gives the same numbers
with one worker, N workers or a scheduler (floating-point sums in a
multi-threaded BLAS depend on the number of threads).
"""

from __future__ import annotations

import contextlib

from steerfeel.errors import ParameterError

__all__ = ["BLAS_VARS", "DEFAULT_BLAS_THREADS", "blas_limits", "check_blas_threads"]

BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""tuple of str: the environment variables of the BLAS/OpenMP thread pools (set for worker processes)."""

DEFAULT_BLAS_THREADS = 1
"""int: BLAS threads per process unless ``--blas-threads`` says otherwise."""


def check_blas_threads(n) -> int:
    """A valid thread count (a whole number >= 1), or one ParameterError naming ``--blas-threads``."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"--blas-threads: expected a whole number >= 1, got {n!r}")
    return n


def blas_limits(n: int = DEFAULT_BLAS_THREADS):
    """A context manager limiting the BLAS/OpenMP thread pools of this process to ``n`` (threadpoolctl)."""
    n = check_blas_threads(n)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a declared dependency
        return contextlib.nullcontext()
    return threadpool_limits(limits=n)
