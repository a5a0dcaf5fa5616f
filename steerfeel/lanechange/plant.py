"""The lane-change vehicle: a delayed double integrator (paper 001 eq. 1).

    F_S(z) = K_S T_S^2 z^-2 / (1 - z^-1)^2 z^(-d_S)

realised sample by sample as

    u_p(k) = theta_sw(k) + wind(k)          plant input [rad]
    u_d(k) = u_p(k - d_S)                   the simulator's transport delay
    h(k+1) = h(k) + K_S T_S u_d(k)          lateral velocity [m/s]
    y(k+1) = y(k) + T_S h(k)                lateral position [m]
    psi(k) = h(k) / U                       heading [rad]

with K_S = 73 m/s^2 per rad of steering-wheel angle, d_S = 40 samples and
U = 25 m/s (90 km/h).  The sample period T_S is the data's (about 7 ms in
the papers; paper 000's "0.07 ms" is a typo for the same).  The wind
disturbance enters at the plant input (the front wheels).

References
----------
.. [1] Paper 001: "Comparison of Direct and Indirect Identification of a Human
   Driver Model", section III-A, eq. 1.
.. [2] Paper 000: "A Simple State-Space Model of Human Driver Applicable to
   Windy Conditions", section 4 (K_c = 73, delay 40 steps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from steerfeel.errors import DataError, ParameterError

__all__ = ["LaneChangePlant", "K_S", "D_S", "U"]

K_S = 73.0
"""float: plant gain [m/s^2 per rad of steering-wheel angle] (001 eq. 1)."""
D_S = 40
"""int: plant transport delay [samples] (001 eq. 1)."""
U = 25.0
"""float: forward speed [m/s] (90 km/h, 000 section 4)."""


@dataclass(frozen=True)
class LaneChangePlant:
    """The known vehicle of the lane-change task.

    Parameters
    ----------
    Ts : float
        Sample period T_S [s] (the mean time step of the data).
    K_S : float
        Gain [m/s^2/rad] (default 73, [1]).
    d_S : int
        Transport delay [samples] (default 40, [1]).
    U : float
        Forward speed [m/s] (default 25), only used for the heading psi = h/U.
    """

    Ts: float
    K_S: float = K_S
    d_S: int = D_S
    U: float = U

    def __post_init__(self):
        for name in ("Ts", "K_S", "U"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"LaneChangePlant: {name} must be a finite number > 0 (got {v!r})")
        if not (isinstance(self.d_S, (int, np.integer)) and self.d_S >= 0):
            raise ParameterError(f"LaneChangePlant: d_S must be an integer >= 0 (got {self.d_S!r})")

    # -- polynomial forms (in q = z^-1) -----------------------------------------

    @property
    def loop_delay(self) -> int:
        """Samples from the plant input to the first effect on psi [samples]: d_S + 1."""
        return self.d_S + 1

    def position_polynomials(self):
        """``(num, den)`` in powers of z^-1 of u_p -> y: K_S T_S^2 z^-(2+d_S) / (1 - z^-1)^2."""
        num = np.zeros(self.d_S + 3)
        num[-1] = self.K_S * self.Ts**2
        return num, np.array([1.0, -2.0, 1.0])

    def heading_polynomials(self):
        """``(num, den)`` in powers of z^-1 of u_p -> psi: (K_S T_S / U) z^-(1+d_S) / (1 - z^-1)."""
        num = np.zeros(self.d_S + 2)
        num[-1] = self.K_S * self.Ts / self.U
        return num, np.array([1.0, -1.0])

    def transfer_function(self) -> control.TransferFunction:
        """F_S(z), u_p [rad] -> y [m], as a discrete ``control.TransferFunction``."""
        num, den = self.position_polynomials()
        # z^-n polynomials -> positive powers of z: multiply by z^(d_S + 2)
        return control.tf(num, np.concatenate([den, np.zeros(len(num) - len(den))]), self.Ts, inputs="u_p", outputs="y")

    # -- time response -------------------------------------------------------

    def response(self, u_p, *, y0=0.0, h0=0.0, history=None):
        """Plant response to an input sequence, vectorised.

        Parameters
        ----------
        u_p : array_like
            Plant input u_p(k) = theta_sw(k) + wind(k) [rad], k = 0..N-1.
        y0, h0 : float
            Lateral position [m] and velocity [m/s] at k = 0.
        history : array_like, optional
            The d_S plant inputs before k = 0 [rad] (oldest first), the
            content of the delay line; zeros if not given.

        Returns
        -------
        dict
            ``y`` [m], ``h`` [m/s], ``psi`` [rad], each of length N, and the
            state after the last sample: ``y_end``, ``h_end``, ``history_end``.
        """
        u = np.asarray(u_p, dtype=float)
        d = self.d_S
        past = np.zeros(d) if history is None else np.asarray(history, dtype=float)
        if past.shape != (d,):
            raise DataError(f"LaneChangePlant.response: history must have {d} values (got {past.shape})")
        full = np.concatenate([past, u])
        u_d = full[: u.size]  # u_d(k) = u_p(k - d_S)
        dh = self.K_S * self.Ts * u_d
        h = h0 + np.concatenate([[0.0], np.cumsum(dh)])  # h(0..N)
        y = y0 + np.concatenate([[0.0], np.cumsum(self.Ts * h[:-1])])  # y(0..N)
        return {
            "y": y[:-1],
            "h": h[:-1],
            "psi": h[:-1] / self.U,
            "y_end": float(y[-1]),
            "h_end": float(h[-1]),
            "history_end": full[u.size :].copy(),
        }

    def reconstruct(self, u_p, y_measured, *, stop):
        """Plant state at sample ``stop`` from the measured plant input since k = 0.

        The plant is run from the start of the record on the measured
        u_p = theta_sw + wind (zero input before the record); its initial
        position and velocity are the least-squares fit of the reconstructed
        position to the measured one (lane - error) over samples 0..stop-1
        (just the first measured position when ``stop`` < 2).

        Parameters
        ----------
        u_p : array_like
            Measured plant input [rad] over the whole record.
        y_measured : array_like
            Measured lateral position lane - error [m] over the whole record.
        stop : int
            Sample at which the state is wanted (only data before it are used).

        Returns
        -------
        dict
            ``y0``, ``h0`` (fitted state at k = 0), ``y``, ``h``, ``psi``
            (reconstructed trajectory over 0..stop-1) and ``state`` =
            ``(y(stop), h(stop), history)`` for :meth:`response`.
        """
        u = np.asarray(u_p, dtype=float)[:stop]
        ym = np.asarray(y_measured, dtype=float)[:stop]
        base = self.response(u)
        if stop >= 2:
            k = np.arange(stop, dtype=float)
            X = np.column_stack([np.ones(stop), self.Ts * k])
            coef, *_ = np.linalg.lstsq(X, ym - base["y"], rcond=None)
            y0, h0 = float(coef[0]), float(coef[1])
        else:
            y0, h0 = (float(ym[0]) if stop == 1 else 0.0), 0.0
        out = self.response(u, y0=y0, h0=h0)
        return {
            "y0": y0,
            "h0": h0,
            "y": out["y"],
            "h": out["h"],
            "psi": out["psi"],
            "state": (out["y_end"], out["h_end"], out["history_end"]),
        }
