"""Fractional sensory delays by cubic-Hermite (Catmull-Rom) interpolation.

A delay ``tau = (n + f) dt`` with ``n = floor(tau/dt + 1e-9) >= 2`` and
``0 <= f < 1`` is realised on a tap line of the undelayed signal as

    z_d(k) = c0 z(k-n+1) + c1 z(k-n) + c2 z(k-n-1) + c3 z(k-n-2),

    c0 = (-f + 2 f^2 - f^3)/2,   c1 = (2 - 5 f^2 + 3 f^3)/2,
    c2 = (f + 4 f^2 - 3 f^3)/2,  c3 = (f^3 - f^2)/2.

At ``f = 0`` this is ``z(k-n)``, as ``f -> 1`` it tends to ``z(k-n-1)``, and
the coefficients have continuous first derivatives in ``tau`` across the
grid, so model outputs (and costs built on them) are C1 in the delays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from steerfeel.errors import ParameterError

__all__ = ["FractionalDelay", "fractional_delay", "catmull_rom_coefficients"]


def catmull_rom_coefficients(f):
    """The four Catmull-Rom weights ``(c0, c1, c2, c3)`` at fraction ``f`` in [0, 1)."""
    f2, f3 = f * f, f * f * f
    return np.array([(-f + 2 * f2 - f3) / 2, (2 - 5 * f2 + 3 * f3) / 2, (f + 4 * f2 - 3 * f3) / 2, (f3 - f2) / 2])


@dataclass(frozen=True)
class FractionalDelay:
    """A delay split as ``tau = (n + f) dt`` with its tap weights.

    Attributes
    ----------
    tau : float
        Delay [s].
    n : int
        Whole samples (>= 2).
    f : float
        Fraction of a sample, 0 <= f < 1.
    coefficients : ndarray
        Weights of ``z(k-n+1) ... z(k-n-2)``.
    n_taps : int
        Length of the tap line ``z(k-1) ... z(k-n-2)``: ``n + 2``.
    """

    tau: float
    n: int
    f: float
    coefficients: np.ndarray

    @property
    def n_taps(self) -> int:
        return self.n + 2

    def tap_weights(self) -> np.ndarray:
        """Weights over the tap line ``z(k-1) ... z(k-n-2)`` (length ``n_taps``)."""
        w = np.zeros(self.n_taps)
        w[self.n - 2 : self.n + 2] = self.coefficients
        return w


def fractional_delay(tau, dt, *, name="delay"):
    """Split a delay [s] at sample period ``dt`` [s] into whole samples and a fraction.

    Raises
    ------
    ParameterError
        If ``tau`` is shorter than two samples.
    """
    tau = float(tau)
    if not math.isfinite(tau):
        raise ParameterError(f"{name} = {tau!r} s must be finite")
    ratio = tau / dt
    n = math.floor(ratio + 1e-9)
    if n < 2:
        raise ParameterError(f"{name} = {tau!r} s is shorter than 2 samples (2 dt = {2 * dt!r} s)")
    f = min(max(ratio - n, 0.0), 1.0 - 1e-12)
    return FractionalDelay(tau=tau, n=n, f=f, coefficients=catmull_rom_coefficients(f))
