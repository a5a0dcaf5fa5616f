"""Driver models of the lane-change task: McRuer (2nd and 1st order) and Donges.

Each model maps the control error ``error`` = lane - y [m] (the papers' sign)
and, for the multiloop model, the heading ``psi`` [rad] to the steering-wheel
angle ``theta_sw`` [rad].  All are written as one MISO difference equation
with a common denominator, in powers of q = z^-1:

    A(q) theta_sw(k) = sum_j B_j(q) u_j(k)

which is the form the simulators of :mod:`steerfeel.lanechange.simulation` use.

``mcruer``  (000 eq. 2; discrete form 001 eq. 3)
    F_R(z) = b1 (1 - z^-1) / (1 - a1 z^-1 - a2 z^-2) z^-d_r
``mcruer1``  (first-order variant, 000 section 5)
    F_R(z) = b1 (1 - z^-1) / (1 - a1 z^-1) z^-d_r
``donges``  (first-order multiloop model, 000 Fig. 7)
    theta_sw = z^-d_r [ b_lat / (z - a_lat) error - K_psi psi ]

Continuous-time equivalents (:meth:`LaneChangeModel.continuous`):

* ``mcruer``: K_R s / (T_R^2 s^2 + 2 zeta T_R s + 1) e^(-tau s) (000 eq. 2).
  Its exact ZOH equivalent is K_R c1 (1 - z^-1) z^-1 / (1 - a1 z^-1 - a2 z^-2):
  the sampled impulse response of 1 / (T_R^2 s^2 + 2 zeta T_R s + 1) starts
  at 0 and has a single numerator coefficient c1.  So the identified form is
  exact: T_R and zeta follow from the discrete poles (z = exp(p T_S)), K_R =
  b1 / c1, and tau = (d_r - 1) T_S because the ZOH carries one step.
* ``mcruer1``: K_R s / (T_R s + 1) e^(-tau s), exact: a1 = exp(-T_S / T_R),
  b1 = K_R / T_R, tau = d_r T_S (the model is biproper).
* ``donges``: K_Y / (T s + 1) for b_lat / (z - a_lat) (000 eq. 4): a_lat =
  exp(-T_S / T), b_lat = K_Y (1 - a_lat); K_psi is static; tau = d_r T_S.

A discrete pole on the negative real axis (or at 0) has no continuous
equivalent; :meth:`continuous` then returns ``{"exists": False, "reason": ...}``
rather than a number.

References
----------
.. [1] Paper 000: "A Simple State-Space Model of Human Driver Applicable to
   Windy Conditions", eqs. 2 and 4, Figs. 7 and 8.
.. [2] Paper 001: "Comparison of Direct and Indirect Identification of a Human
   Driver Model", eq. 3.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from steerfeel.errors import ParameterError

__all__ = ["LaneChangeModel", "MODELS", "get_model", "DriverPolynomials"]


@dataclass(frozen=True)
class DriverPolynomials:
    """A MISO difference equation A(q) theta_sw = sum_j B_j(q) u_j, q = z^-1.

    Attributes
    ----------
    A : numpy.ndarray
        Denominator, ``A[0] == 1``.
    B : dict of str to numpy.ndarray
        Numerator per input name (``"error"``, ``"psi"``), delays included as
        leading zeros.
    """

    A: np.ndarray
    B: dict

    @property
    def inputs(self):
        return tuple(self.B)

    def numerator(self, name):
        return self.B.get(name, np.zeros(1))


@dataclass(frozen=True)
class LaneChangeModel:
    """One driver-model structure.

    Attributes
    ----------
    name : str
        ``"mcruer"``, ``"mcruer1"`` or ``"donges"``.
    param_names : tuple of str
        Names of the discrete coefficients (the ``params`` keys).
    inputs : tuple of str
        Signals the model feeds back (``error``, and ``psi`` for Donges).
    bounds : dict
        Search bounds of each coefficient (keep the filter poles inside the
        unit circle).
    description : str
    prior : dict
        A generic stable driver of this structure, in continuous parameters
        (:meth:`continuous`'s keys: gains [rad/m] or [-], time constants and
        ``tau`` [s]), with its crossover near 1 rad/s for the papers' plant:
        a second starting point of the indirect fit.
    """

    name: str
    param_names: tuple
    inputs: tuple
    bounds: dict
    description: str
    prior: dict

    # -- polynomials -----------------------------------------------------------

    def check_params(self, params) -> dict:
        """Validate a coefficient dict (names and finiteness); returns floats."""
        if not isinstance(params, dict):
            raise ParameterError(f"{self.name}: params must be a dict of {', '.join(self.param_names)}")
        unknown = sorted(set(params) - set(self.param_names))
        missing = [n for n in self.param_names if n not in params]
        if unknown or missing:
            raise ParameterError(
                f"{self.name}: params need exactly {', '.join(self.param_names)}"
                f"{' (unknown: ' + ', '.join(unknown) + ')' if unknown else ''}"
                f"{' (missing: ' + ', '.join(missing) + ')' if missing else ''}"
            )
        out = {}
        for n in self.param_names:
            v = float(params[n])
            if not math.isfinite(v):
                raise ParameterError(f"{self.name}: parameter {n} is not finite ({v!r})")
            out[n] = v
        return out

    @staticmethod
    def _check_delay(delay):
        if not (isinstance(delay, (int, np.integer)) and delay >= 0):
            raise ParameterError(f"driver delay must be an integer number of samples >= 0 (got {delay!r})")
        return int(delay)

    def polynomials(self, params, delay) -> DriverPolynomials:
        """The model as a MISO difference equation (see module docstring).

        Parameters
        ----------
        params : dict
            Discrete coefficients by name (:attr:`param_names`).
        delay : int
            Driver delay d_r [samples].
        """
        p = self.check_params(params)
        d = self._check_delay(delay)
        pad = np.zeros(d)
        if self.name == "mcruer":
            A = np.array([1.0, -p["a1"], -p["a2"]])
            return DriverPolynomials(A, {"error": np.concatenate([pad, [p["b1"], -p["b1"]]])})
        if self.name == "mcruer1":
            A = np.array([1.0, -p["a1"]])
            return DriverPolynomials(A, {"error": np.concatenate([pad, [p["b1"], -p["b1"]]])})
        # donges: (1 - a q) theta = q^d [ b q e - K_psi (1 - a q) psi ]
        a, b, k = p["a_lat"], p["b_lat"], p["K_psi"]
        A = np.array([1.0, -a])
        return DriverPolynomials(
            A, {"error": np.concatenate([pad, [0.0, b]]), "psi": np.concatenate([pad, [-k, a * k]])}
        )

    def poles(self, params):
        """Discrete poles of the model's filter [-] (roots in z)."""
        p = self.check_params(params)
        if self.name == "mcruer":
            return np.roots([1.0, -p["a1"], -p["a2"]])
        if self.name == "mcruer1":
            return np.array([p["a1"]])
        return np.array([p["a_lat"]])

    # -- continuous equivalents ------------------------------------------------

    def continuous(self, params, delay, Ts) -> dict:
        """Continuous-time equivalent of the identified discrete model.

        Parameters
        ----------
        params : dict
            Discrete coefficients.
        delay : int
            Driver delay d_r [samples].
        Ts : float
            Sample period [s].

        Returns
        -------
        dict
            ``exists`` (bool); if True the continuous parameters (``K_R``
            [rad/(m/s)], ``T_R`` [s], ``zeta`` [-], ``tau`` [s] for McRuer;
            ``K_Y`` [rad/m], ``T`` [s], ``K_psi`` [rad/rad], ``tau`` [s] for
            Donges); if False a ``reason``.
        """
        p = self.check_params(params)
        d = self._check_delay(delay)
        if not (math.isfinite(Ts) and Ts > 0):
            raise ParameterError(f"continuous: Ts must be > 0 (got {Ts!r})")
        if self.name in ("donges", "mcruer1"):
            pole = "a_lat" if self.name == "donges" else "a1"
            T, reason = _first_order_time_constant(pole, p[pole], Ts)
            if reason:
                return {"exists": False, "reason": reason}
            if self.name == "donges":
                return {
                    "exists": True,
                    "K_Y": p["b_lat"] / (1.0 - p["a_lat"]),
                    "T": T,
                    "K_psi": p["K_psi"],
                    "tau": d * Ts,
                }
            return {"exists": True, "K_R": p["b1"] * T, "T_R": T, "zeta": None, "tau": d * Ts}
        # second-order McRuer
        if d < 1:
            return {"exists": False, "reason": "d_r = 0: the exact ZOH equivalent carries one step, so tau < 0"}
        z = np.roots([1.0, -p["a1"], -p["a2"]])
        if np.any(np.abs(z) >= 1.0):
            return {
                "exists": False,
                "reason": f"pole(s) {', '.join(f'{v:.4g}' for v in z)} outside the unit circle (unstable filter)",
            }
        if np.all(np.abs(z.imag) < 1e-12 * np.maximum(1.0, np.abs(z.real))) and np.any(z.real <= 0.0):
            return {
                "exists": False,
                "reason": f"real pole(s) {', '.join(f'{v.real:.4g}' for v in z)} on the "
                "negative real axis or at 0 (no continuous equivalent)",
            }
        s = np.array([cmath.log(complex(v)) / Ts for v in z])
        wn2 = float((s[0] * s[1]).real)
        wn = math.sqrt(wn2)
        zeta = float(-(s[0] + s[1]).real / (2.0 * wn))
        T_R = 1.0 / wn
        return {
            "exists": True,
            "K_R": p["b1"] / _mcruer_zoh_gain(T_R, zeta, Ts),
            "T_R": T_R,
            "zeta": zeta,
            "tau": (d - 1) * Ts,
        }

    def equation_error_start(self, *, theta_sw, error, psi, delay, start, stop) -> dict:
        """Equation-error least-squares estimate of the coefficients at one delay.

        The model's difference equation with the measured handwheel angle on
        both sides, solved as a linear least-squares problem: the starting
        point of the direct fit (and of the indirect fit's SQP).

        Parameters
        ----------
        theta_sw, error, psi : numpy.ndarray
            Measured handwheel angle [rad], path error [m] and heading [rad]
            (``psi`` used by Donges only), one sample period apart.
        delay : int
            Driver delay d_r [samples].
        start, stop : int
            The samples of the segment fitted (``stop`` excluded).

        Returns
        -------
        dict of str to float
            The coefficients by :attr:`param_names`.
        """
        k = np.arange(max(start, delay + 3), stop)
        th, e = theta_sw, error
        if self.name in ("mcruer", "mcruer1"):
            de = e[k - delay] - e[k - delay - 1]
            cols = [de, th[k - 1]] + ([th[k - 2]] if self.name == "mcruer" else [])
            coef, *_ = np.linalg.lstsq(np.column_stack(cols), th[k], rcond=None)
            names = ["b1", "a1"] + (["a2"] if self.name == "mcruer" else [])
            x = dict(zip(names, coef))
        else:
            # theta(k) = a theta(k-1) + b e(k-d-1) - K psi(k-d) + a K psi(k-d-1): linear in (a, b, K, aK)
            X = np.column_stack([th[k - 1], e[k - delay - 1], -psi[k - delay], psi[k - delay - 1]])
            coef, *_ = np.linalg.lstsq(X, th[k], rcond=None)
            x = {"a_lat": coef[0], "b_lat": coef[1], "K_psi": coef[2]}
        return {n: float(v) for n, v in x.items()}

    def from_continuous(self, cont, Ts):
        """Discrete coefficients and delay of a continuous equivalent (inverse of :meth:`continuous`).

        ``continuous(from_continuous(c))`` returns ``c`` (tau to a whole sample).

        Returns
        -------
        (dict, int)
            ``params`` and ``delay`` [samples] (tau rounded to samples).
        """
        if self.name == "donges":
            a = math.exp(-Ts / cont["T"])
            return (
                {"a_lat": a, "b_lat": cont["K_Y"] * (1.0 - a), "K_psi": cont["K_psi"]},
                int(round(cont["tau"] / Ts)),
            )
        if self.name == "mcruer1":
            a1 = math.exp(-Ts / cont["T_R"])
            return {"a1": a1, "b1": cont["K_R"] / cont["T_R"]}, int(round(cont["tau"] / Ts))
        T_R, zeta = cont["T_R"], cont["zeta"]
        wn = 1.0 / T_R
        s = np.roots([1.0, 2.0 * zeta * wn, wn * wn]).astype(complex)
        z = np.exp(s * Ts)
        a1 = float((z[0] + z[1]).real)
        a2 = float(-(z[0] * z[1]).real)
        return {"b1": cont["K_R"] * _mcruer_zoh_gain(T_R, zeta, Ts), "a1": a1, "a2": a2}, int(
            round(cont["tau"] / Ts)
        ) + 1


def _first_order_time_constant(name, a, Ts):
    """(T, None) with a = exp(-Ts / T) for a pole a in (0, 1); else (None, the reason there is no T)."""
    if a <= 0.0:
        return None, f"pole {name} = {a:.4g} is on the negative real axis or at 0 (no continuous equivalent)"
    if a >= 1.0:
        return None, f"pole {name} = {a:.4g} is outside the unit circle (unstable filter)"
    return -Ts / math.log(a), None


def _mcruer_zoh_gain(T_R, zeta, Ts):
    """c1 of the exact ZOH of s / (T_R^2 s^2 + 2 zeta T_R s + 1) (K_R = 1).

    ZOH{G} = (1 - z^-1) Z{G / s} and G / s = 1 / (T_R^2 s^2 + 2 zeta T_R s + 1),
    whose impulse response g(t) = wn^2 (e^(s1 t) - e^(s2 t)) / (s1 - s2) has
    g(0) = 0 and z-transform c1 z^-1 / (1 - a1 z^-1 - a2 z^-2) with c1 = g(T_s).
    """
    wn = 1.0 / T_R
    s = np.roots([1.0, 2.0 * zeta * wn, wn * wn]).astype(complex)
    if abs(s[0] - s[1]) < 1e-9 * wn:  # repeated root: g(t) = wn^2 t e^(s t)
        return float((wn * wn * Ts * np.exp(s[0] * Ts)).real)
    return float((wn * wn * (np.exp(s[0] * Ts) - np.exp(s[1] * Ts)) / (s[0] - s[1])).real)


MODELS = {
    "mcruer": LaneChangeModel(
        "mcruer",
        ("b1", "a1", "a2"),
        ("error",),
        {"b1": (-5.0, 5.0), "a1": (-2.0, 2.0), "a2": (-1.0, 1.0)},
        "2nd-order McRuer model b1 (1 - z^-1) / (1 - a1 z^-1 - a2 z^-2) z^-d_r (001 eq. 3)",
        {"K_R": 0.005, "T_R": 0.4, "zeta": 0.7, "tau": 0.2},
    ),
    "mcruer1": LaneChangeModel(
        "mcruer1",
        ("b1", "a1"),
        ("error",),
        {"b1": (-5.0, 5.0), "a1": (-1.0, 1.0)},
        "1st-order McRuer model b1 (1 - z^-1) / (1 - a1 z^-1) z^-d_r (000 section 5)",
        {"K_R": 0.005, "T_R": 0.4, "tau": 0.2},
    ),
    "donges": LaneChangeModel(
        "donges",
        ("a_lat", "b_lat", "K_psi"),
        ("error", "psi"),
        {"a_lat": (-1.0, 1.0), "b_lat": (-1.0, 1.0), "K_psi": (-10.0, 10.0)},
        "first-order Donges model z^-d_r [b_lat / (z - a_lat) error - K_psi psi] (000 Fig. 7)",
        {"K_Y": 0.005, "T": 0.3, "K_psi": 0.4, "tau": 0.2},
    ),
}
"""dict of str to LaneChangeModel: the fitted lane-change driver models."""


def get_model(name) -> LaneChangeModel:
    """The driver model called ``name`` (``mcruer``, ``mcruer1``, ``donges``)."""
    try:
        return MODELS[name]
    except (KeyError, TypeError):
        raise ParameterError(
            f"--model: unknown lane-change driver model {name!r} (known: {', '.join(MODELS)})"
        ) from None
