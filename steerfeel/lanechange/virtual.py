"""Virtual ("true") lane-change drivers for synthetic studies.

The fitted models of :mod:`steerfeel.lanechange.models` are deliberately
simple (three parameters and a delay).  To re-run the experiments of [1]_
(12 drivers) and [2]_ (23 drivers) on synthetic cohorts, this module
provides two richer families of *true* drivers, each with a neuromuscular
lag, a transport delay and a coloured remnant, and a population from which
per-driver parameters are drawn:

``single`` -- single loop, McRuer crossover-model-like; feeds back only the
control error e = lane - y [m]:

    theta_sw = K_p (T_L s + 1) / ((T_I s + 1)(T_N s + 1)) e^(-tau s) e + n_r

``multiloop`` -- Donges-like, with heading feedback (psi = h / U [rad]):

    theta_sw = e^(-tau s) / (T_N s + 1) [ K_Y / (T s + 1) e - K_psi psi ] + n_r

The remnant n_r [rad] is white noise through the low pass
1 / (T_rem s + 1), of RMS ``remnant_rms`` [rad]; it is added to the linear
response (the driver's output), so it circulates in the loop.

Parameters (``VirtualDriver.params``), SI units and rad:

=========== ======= ===================================================
name        unit    meaning
=========== ======= ===================================================
K_p         rad/m   single: gain
T_L         s       single: lead time constant
T_I         s       single: lag time constant
K_Y         rad/m   multiloop: lateral-error gain
T           s       multiloop: lateral-error filter time constant
K_psi       rad/rad multiloop: heading gain
T_N         s       neuromuscular lag
tau         s       transport delay (a multiple of Ts for drawn drivers)
remnant_rms rad     RMS of the remnant
T_rem       s       remnant filter time constant
=========== ======= ===================================================

Discrete form (:meth:`VirtualDriver.polynomials`): the exact zero-order-hold
equivalent of each input channel (without the delay), all channels over one
common denominator, the delay ``round(tau / Ts)`` samples as leading zeros
of every numerator -- the MISO difference equation
A(q) theta_sw = sum_j B_j(q) u_j (q = z^-1) that
:func:`steerfeel.lanechange.simulation.closed_loop` simulates.

Population (:data:`POPULATIONS`): each drawn quantity is uniform or
log-uniform on a range; two model parameters are derived from drawn
quantities with a physical meaning,

* single: ``K_p = omega_c / (K_S T_L)``: the crossover model's adjustment
  rule.  With the lead dominant at crossover (omega_c T_L >> 1) the open
  loop is ``K_p K_S T_L / s`` there, so a driver who holds his crossover
  frequency omega_c on this plant (K_S = 73 m/s^2/rad) sets K_p so.  (The
  actual crossover is a few % above omega_c.)
* multiloop: ``K_Y = K_psi / (U T_p)``: K_Y e - K_psi psi = K_psi (e / (U
  T_p) - psi), i.e. the driver steers the heading towards an aim point at
  the look-ahead time T_p [s] (distance U T_p at U = 25 m/s).

The ranges were chosen numerically with this plant (K_S = 73 m/s^2/rad,
d_S = 40 samples, i.e. 0.28 s of transport delay at Ts = 7 ms, on top of the
driver's delay): crossover 0.7-1.0 rad/s (single) and 0.85-1.25 rad/s
(multiloop, set by the heading loop), phase margin 40-60 deg (single) and
25-45 deg (multiloop), and a lane change 90 % complete after 1.6-2.2 s
(single: its error-only lead reacts to the lane step with a steering "kick",
then overshoots by 10-40 %) or 3.5-6 s (multiloop, overshoot below about
15 %), settled within 10 % in at most 6 s.  Each draw is kept only if its
closed loop is stable and meets :data:`ACCEPTANCE` (phase margin, gain
margin, overshoot, settling time); other draws are redrawn and counted.

The two families differ in kind, as the fits of [1]_ suggest: the
single-loop driver's position gain K_p is weak (0.0004-0.0014 rad/m), so it
rejects the low-frequency wind of scenarios 2-4 (and its own remnant)
poorly, while the multiloop driver's K_Y (0.0036-0.0078 rad/m) is about
five times larger.

The remnant is specified as an absolute RMS [rad], drawn from the same
range (0.4-1 mrad) for both families: 6-20 % of a multiloop driver's RMS
steering in scenario 1, 1.5-4 % of a single-loop driver's, whose RMS is
dominated by its kicks at the lane steps (a fraction of that would make it
wander by metres).  :attr:`DriverAssessment.reference_rms` gives the scale.

The ranges are illustrative (of the right order for a human driver on
this simulator), not identified values: [1]_ and [2]_ publish the fitted
parameters only as figures.

References
----------
.. [1] Paper 000: "A Simple State-Space Model of Human Driver Applicable to
   Windy Conditions" (12 drivers, four wind scenarios; sections 3-5, Figs.
   7 and 8: the Donges and McRuer structures).
.. [2] Paper 001: "Comparison of Direct and Indirect Identification of a Human
   Driver Model" (the same experiment with 23 drivers; section III, eq. 1:
   the plant).
"""

from __future__ import annotations

import json
import math
import numbers
import os
import zlib
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import control
import numpy as np
import scipy.signal

from steerfeel.cohort import driver_id as _driver_id
from steerfeel.cohort import trial_file_name
from steerfeel.errors import ParameterError, SteerfeelError, UnstableClosedLoop
from steerfeel.files import atomic_directory
from steerfeel.io import LaneChangeRecord
from steerfeel.lanechange.forcing import lane_sequence, trim_start
from steerfeel.lanechange.models import DriverPolynomials
from steerfeel.lanechange.plant import K_S as _K_S
from steerfeel.lanechange.plant import LaneChangePlant
from steerfeel.lanechange.plant import U as _U
from steerfeel.lanechange.simulation import closed_loop, loop_stability
from steerfeel.lanechange.wind import SCENARIOS, wind_disturbance

__all__ = [
    "FAMILIES",
    "PARAMETERS",
    "ParameterRange",
    "POPULATIONS",
    "ACCEPTANCE",
    "REFERENCE_LANE_WIDTH",
    "REFERENCE_HOLD",
    "VirtualDriver",
    "DriverAssessment",
    "assess_driver",
    "VirtualCohort",
    "draw_virtual_drivers",
    "remnant_noise",
    "simulate_lanechange",
    "lanechange_cohort",
    "write_lanechange_cohort",
]

FAMILIES = ("single", "multiloop")
"""Names of the virtual-driver families (the index seeds the population stream)."""

PARAMETERS = MappingProxyType(
    {
        "single": ("K_p", "T_L", "T_I", "T_N", "tau", "remnant_rms", "T_rem"),
        "multiloop": ("K_Y", "T", "K_psi", "T_N", "tau", "remnant_rms", "T_rem"),
    }
)
"""Parameter names of each family (the keys of ``VirtualDriver.params``)."""

# denominator time constants of each input channel (by parameter name)
_CHANNEL_LAGS = {
    "single": {"error": ("T_I", "T_N")},
    "multiloop": {"error": ("T", "T_N"), "psi": ("T_N",)},
}

REFERENCE_LANE_WIDTH = 3.5
"""float: lane step [m] of the reference steering activity (:func:`assess_driver`)."""

REFERENCE_HOLD = 9.0
"""float: mean time between lane changes [s] of the reference steering activity
(the mean of the default hold range (6, 12) s of :func:`lane_sequence`)."""

_STEP_DURATION = 30.0
"""float: length of the simulated lane-change step of :func:`assess_driver` [s]."""


# --------------------------------------------------------------------------- validation


def _positive(func, name, value, *, allow_zero=False):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ParameterError(f"{func}: {name} = {value!r} is not a number")
    value = float(value)
    if not math.isfinite(value) or value < 0.0 or (value == 0.0 and not allow_zero):
        raise ParameterError(f"{func}: {name} = {value!r} must be finite and {'>=' if allow_zero else '>'} 0")
    return value


def _count(func, name, value, *, minimum):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(f"{func}: {name} = {value!r} must be an integer >= {minimum}")
    return int(value)


def _family(func, family):
    if not isinstance(family, str) or family not in FAMILIES:
        raise ParameterError(f"{func}: family {family!r} unknown (known: {', '.join(FAMILIES)})")
    return family


def _scenario(func, scenario):
    if (
        isinstance(scenario, (bool, np.bool_))
        or not isinstance(scenario, numbers.Integral)
        or int(scenario) not in SCENARIOS
    ):
        raise ParameterError(f"{func}: scenario {scenario!r} unknown (known: {', '.join(map(str, SCENARIOS))})")
    return int(scenario)


# --------------------------------------------------------------------------- population


@dataclass(frozen=True)
class ParameterRange:
    """Distribution of one drawn quantity of a population.

    Attributes
    ----------
    low, high : float
        Range, ``0 < low <= high`` for ``"log-uniform"``, ``low <= high``
        otherwise [unit].
    scale : {"uniform", "log-uniform"}
        Uniform on [low, high], or uniform in log on it.
    unit : str
        Unit of the quantity.
    rationale : str
        Why this range (one line).
    """

    low: float
    high: float
    scale: str
    unit: str
    rationale: str

    def __post_init__(self):
        func = "ParameterRange"
        if self.scale not in ("uniform", "log-uniform"):
            raise ParameterError(f"{func}: scale {self.scale!r} unknown (known: uniform, log-uniform)")
        for name in ("low", "high"):
            v = getattr(self, name)
            if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ParameterError(f"{func}: {name} = {v!r} must be a finite number")
            object.__setattr__(self, name, float(v))
        if self.low > self.high or (self.scale == "log-uniform" and self.low <= 0.0):
            raise ParameterError(
                f"{func}: range [{self.low!r}, {self.high!r}] is not valid for a {self.scale} distribution"
            )

    def draw(self, rng) -> float:
        """One value from ``rng`` (a ``numpy.random.Generator``; exactly one draw)."""
        if self.scale == "uniform":
            return float(rng.uniform(self.low, self.high))
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))


def _ro(d):
    return MappingProxyType(dict(d))


_T_N = ParameterRange(
    0.08, 0.16, "uniform", "s", "neuromuscular lag of the arms and steering wheel; McRuer's T_N is about 0.1 s"
)
_TAU = ParameterRange(
    0.12, 0.26, "uniform", "s", "visual-motor reaction delay of a human operator, 0.1-0.3 s; rounded to a sample"
)
_REMNANT = ParameterRange(
    0.0004,
    0.001,
    "log-uniform",
    "rad",
    "remnant RMS, the same motor noise for both families: 6-20 % of a multiloop "
    "driver's scenario-1 steering RMS, 1.5-4 % of a single-loop driver's (whose RMS "
    "is dominated by the kicks at the lane steps); more makes a single-loop driver, "
    "weak at low frequencies (small K_p), wander by metres",
)
_T_REM = ParameterRange(
    0.1, 0.3, "log-uniform", "s", "remnant corner 0.5-1.6 Hz: broad-band but below the neuromuscular bandwidth"
)

POPULATIONS = MappingProxyType(
    {
        "single": _ro(
            {
                "omega_c": ParameterRange(
                    0.7,
                    1.0,
                    "uniform",
                    "rad/s",
                    "crossover frequency; K_p = omega_c / (K_S T_L).  Above 1 rad/s the 0.28 s "
                    "plant delay plus the driver's delay and lags leave too little phase; below "
                    "0.7 rad/s the lane change settles too slowly",
                ),
                "T_L": ParameterRange(
                    10.0,
                    25.0,
                    "log-uniform",
                    "s",
                    "lead: the driver supplies about 90 deg of lead on the double integrator.  The "
                    "zero 1/T_L of the type-2 loop leaves a slow overshoot tail; omega_c T_L >= 7 "
                    "keeps it below about 40 % and within 10 % of the step after 6 s",
                ),
                "T_I": ParameterRange(
                    0.08,
                    0.3,
                    "log-uniform",
                    "s",
                    "lag (perceptual smoothing): limits the steering kick of the error-only lead "
                    "at a lane step, at 3-17 deg of phase at crossover",
                ),
                "T_N": _T_N,
                "tau": _TAU,
                "remnant_rms": _REMNANT,
                "T_rem": _T_REM,
            }
        ),
        "multiloop": _ro(
            {
                "K_psi": ParameterRange(
                    0.3,
                    0.45,
                    "log-uniform",
                    "rad/rad",
                    "heading gain; the heading loop crosses over near K_psi K_S / U = "
                    "0.9-1.3 rad/s: higher costs phase margin (delays), lower settles slowly",
                ),
                "T_p": ParameterRange(
                    2.3,
                    3.3,
                    "uniform",
                    "s",
                    "look-ahead time of the aim point (58-83 m at 25 m/s); K_Y = K_psi / (U T_p) "
                    "= 0.0036-0.0078 rad/m.  A shorter look-ahead (larger K_Y) loses phase margin "
                    "fast: K_Y = 0.01-0.03 rad/m is unstable or badly damped with this plant",
                ),
                "T": ParameterRange(
                    0.15,
                    0.5,
                    "log-uniform",
                    "s",
                    "lateral-error filter of 000's first-order Donges model (a step response, "
                    "not a static gain, to a lane step)",
                ),
                "T_N": _T_N,
                "tau": _TAU,
                "remnant_rms": _REMNANT,
                "T_rem": _T_REM,
            }
        ),
    }
)
"""Population of each family: drawn quantity -> :class:`ParameterRange`.

Drawn in this order, one value each, from ``numpy.random.default_rng([seed,
family index])``.  Derived: ``K_p = omega_c / (K_S T_L)`` (single),
``K_Y = K_psi / (U T_p)`` (multiloop); ``tau`` is rounded to a whole number
of samples.  The other drawn quantities are the parameters themselves.
"""

ACCEPTANCE = MappingProxyType({"phase_margin": 25.0, "gain_margin": 1.5, "overshoot": 0.40, "settling_time": 6.0})
"""Acceptance of a drawn driver (besides a stable closed loop):
phase margin >= 25 deg, gain margin >= 1.5 (3.5 dB), lane-change overshoot
<= 40 % of the step, and the lane change settled (within 10 % of the step)
within 6 s, the shortest default hold between lane changes.  A draw that
fails is redrawn."""


# --------------------------------------------------------------------------- the driver


def _q_form(sysd):
    """(B, A) in powers of q = z^-1 of a SISO discrete TF (A[0] = 1)."""
    num = np.atleast_1d(np.asarray(sysd.num[0][0], float))
    den = np.atleast_1d(np.asarray(sysd.den[0][0], float))
    n = den.size - 1
    if num.size > n + 1:
        raise ParameterError("VirtualDriver: improper channel transfer function")
    num = np.concatenate([np.zeros(n + 1 - num.size), num])
    return num / den[0], den / den[0]


@dataclass(frozen=True)
class VirtualDriver:
    """One true driver of a synthetic study.

    Parameters
    ----------
    family : {"single", "multiloop"}
        Model family (module docstring).
    params : dict
        Continuous-time parameters, exactly :data:`PARAMETERS` ``[family]``:
        gains [rad/m] or [rad/rad] (K_p > 0, K_Y > 0, K_psi >= 0), time
        constants [s] (T_L >= 0, the others > 0), delay ``tau`` [s] >= 0,
        ``remnant_rms`` [rad] >= 0.  Stored as a read-only mapping in that
        order.
    driver_id : str
        Identifier, e.g. ``"driver_01"``; it also selects the remnant stream.

    References
    ----------
    .. [1] Paper 000, Figs. 7 and 8 (Donges and McRuer structures).
    .. [2] Paper 001, eq. 2 (McRuer model).
    """

    family: str
    params: dict
    driver_id: str = "virtual"

    def __post_init__(self):
        func = "VirtualDriver"
        _family(func, self.family)
        if not isinstance(self.driver_id, str) or not self.driver_id:
            raise ParameterError(f"{func}: driver_id must be a non-empty string (got {self.driver_id!r})")
        names = PARAMETERS[self.family]
        if not hasattr(self.params, "keys"):
            raise ParameterError(f"{func}: params must be a dict of {', '.join(names)}")
        unknown = sorted(set(self.params) - set(names))
        missing = [n for n in names if n not in self.params]
        if unknown or missing:
            raise ParameterError(
                f"{func}: {self.family} params need exactly {', '.join(names)}"
                f"{' (unknown: ' + ', '.join(map(str, unknown)) + ')' if unknown else ''}"
                f"{' (missing: ' + ', '.join(missing) + ')' if missing else ''}"
            )
        zero_ok = {"T_L", "tau", "remnant_rms", "K_psi"}
        p = {n: _positive(func, n, self.params[n], allow_zero=n in zero_ok) for n in names}
        object.__setattr__(self, "params", MappingProxyType(p))

    def __hash__(self):
        return hash((self.family, self.driver_id, tuple(self.params.items())))

    def __eq__(self, other):
        if not isinstance(other, VirtualDriver):
            return NotImplemented
        return (self.family, self.driver_id, dict(self.params)) == (other.family, other.driver_id, dict(other.params))

    def __reduce__(self):
        return (type(self), (self.family, dict(self.params), self.driver_id))

    # -- continuous form --------------------------------------------------------

    def continuous_channels(self) -> dict:
        """Continuous transfer function of each input channel, without the delay.

        Returns
        -------
        dict of str to control.TransferFunction
            ``"error"`` [rad/m] (and ``"psi"`` [rad/rad], with its minus sign,
            for the multiloop family): theta_sw = sum_j G_j(s) e^(-tau s) u_j.
        """
        p = self.params
        nm = [p["T_N"], 1.0]
        if self.family == "single":
            return {"error": control.tf([p["K_p"] * p["T_L"], p["K_p"]], np.polymul([p["T_I"], 1.0], nm))}
        return {"error": control.tf([p["K_Y"]], np.polymul([p["T"], 1.0], nm)), "psi": control.tf([-p["K_psi"]], nm)}

    def frequency_response(self, omega) -> dict:
        """Continuous frequency response with the exact delay e^(-j omega tau).

        Parameters
        ----------
        omega : array_like
            Angular frequencies [rad/s].

        Returns
        -------
        dict of str to numpy.ndarray
            Complex response of each channel ([rad/m] or [rad/rad]).
        """
        w = np.asarray(omega, float)
        delay = np.exp(-1j * w * self.params["tau"])
        return {name: np.asarray(G(1j * w), complex) * delay for name, G in self.continuous_channels().items()}

    # -- discrete form ----------------------------------------------------------

    def delay_samples(self, Ts) -> int:
        """Driver delay in samples, ``round(tau / Ts)``."""
        Ts = _positive("VirtualDriver.delay_samples", "Ts", Ts)
        return int(round(self.params["tau"] / Ts))

    def polynomials(self, Ts) -> DriverPolynomials:
        """Exact ZOH discrete equivalent as a MISO difference equation.

        Each channel's transfer function (without the delay) is sampled with
        ``control.sample_system(G, Ts, "zoh")``; the channels are put over
        the common denominator (the product of the distinct lags, each
        ``1 - exp(-Ts / T) q``), and the delay ``round(tau / Ts)`` samples is
        prepended as zeros to every numerator.

        Parameters
        ----------
        Ts : float
            Sample period [s].

        Returns
        -------
        DriverPolynomials
            ``A`` (``A[0] = 1``) and ``B`` by input name (``"error"``, and
            ``"psi"`` for the multiloop family), in powers of q = z^-1.
        """
        Ts = _positive("VirtualDriver.polynomials", "Ts", Ts)
        lags = _CHANNEL_LAGS[self.family]
        common = []
        for names in lags.values():
            for n in names:
                if n not in common:
                    common.append(n)
        pad = np.zeros(self.delay_samples(Ts))
        A = None
        B = {}
        for name, G in self.continuous_channels().items():
            b, a = _q_form(control.sample_system(G, Ts, "zoh"))
            for extra in (n for n in common if n not in lags[name]):
                factor = np.array([1.0, -math.exp(-Ts / self.params[extra])])
                b, a = np.convolve(b, factor), np.convolve(a, factor)
            if A is None:
                A = a
            B[name] = np.concatenate([pad, b])
        return DriverPolynomials(A, B)

    def without_remnant(self) -> VirtualDriver:
        """The same driver with ``remnant_rms = 0``."""
        return VirtualDriver(self.family, {**self.params, "remnant_rms": 0.0}, self.driver_id)


# --------------------------------------------------------------------------- assessment


@dataclass(frozen=True)
class DriverAssessment:
    """Closed-loop figures of a driver with the lane-change plant.

    Margins are those of the loop broken at the plant input (u_p), from its
    exact frequency response on the unit circle (the discrete loop that is
    simulated: ZOH driver, plant of [2]_ eq. 1, all delays exact, no Pade
    approximation).  The step figures are those of a lane step of 1 m from
    rest (the loop is linear: scale by the lane width).

    Attributes
    ----------
    stable : bool
        Closed loop stable (:func:`loop_stability`).
    spectral_radius : float
        Largest closed-loop pole magnitude [-].
    crossover : float
        Highest gain-crossover frequency [rad/s] (NaN if none).
    phase_margin : float
        Smallest phase margin over the gain crossovers [deg] (NaN if none).
    gain_margin : float
        Smallest ``1 / |L|`` at a phase crossover above the crossover [-] (inf if
        none).
    overshoot : float
        Peak lateral position beyond the new lane, fraction of the step [-].
    rise_time : float
        First time the position reaches 90 % of the step [s].
    settling_time : float
        Time after which the position stays within 10 % of the step [s].
    peak_theta_sw : float
        Largest ``|theta_sw|`` per metre of step [rad/m].
    theta_sw_energy : float
        Integral of theta_sw^2 over the step response per m^2 of step
        [rad^2 s / m^2].
    reference_rms : float
        RMS theta_sw [rad] of a noise-free scenario-1 run with lane steps of
        :data:`REFERENCE_LANE_WIDTH` every :data:`REFERENCE_HOLD` s on
        average, ``W sqrt(energy / hold)`` (the responses of successive lane
        changes barely overlap; within about 5 % of a simulated 200 s run):
        the scale against which to judge ``remnant_rms``.
    Ts : float
        Sample period of the assessment [s].
    """

    stable: bool
    spectral_radius: float
    crossover: float
    phase_margin: float
    gain_margin: float
    overshoot: float
    rise_time: float
    settling_time: float
    peak_theta_sw: float
    theta_sw_energy: float
    reference_rms: float
    Ts: float

    def failures(self, acceptance=None) -> tuple:
        """Reasons a drawn driver is rejected (empty if accepted).

        Parameters
        ----------
        acceptance : mapping, optional
            ``phase_margin`` [deg], ``gain_margin`` [-], ``overshoot`` [-]
            and ``settling_time`` [s] limits; default :data:`ACCEPTANCE`.

        Returns
        -------
        tuple of str
            Any of ``"unstable"`` (then nothing else), ``"phase_margin"``,
            ``"gain_margin"``, ``"overshoot"``, ``"settling_time"``.
        """
        acc = ACCEPTANCE if acceptance is None else acceptance
        if not self.stable:
            return ("unstable",)
        out = []
        if not (self.phase_margin >= acc["phase_margin"]):
            out.append("phase_margin")
        if not (self.gain_margin >= acc["gain_margin"]):
            out.append("gain_margin")
        if not (self.overshoot <= acc["overshoot"]):
            out.append("overshoot")
        if not (self.settling_time <= acc["settling_time"]):
            out.append("settling_time")
        return tuple(out)


def _loop_response(poly, plant, w):
    """Return ratio L(e^{j w Ts}) of the loop broken at the plant input (negative feedback)."""
    q = np.exp(-1j * w * plant.Ts)

    def pv(c):
        return np.polyval(np.asarray(c, float)[::-1], q)

    py_num, py_den = plant.position_polynomials()
    pp_num, pp_den = plant.heading_polynomials()
    return (
        pv(poly.numerator("error")) * pv(py_num) / pv(py_den) - pv(poly.numerator("psi")) * pv(pp_num) / pv(pp_den)
    ) / pv(poly.A)


def _margins(poly, plant):
    Ts = plant.Ts
    w = np.logspace(-3.0, math.log10(0.999 * math.pi / Ts), 6000)
    L = _loop_response(poly, plant, w)
    logmag = np.log(np.abs(L))
    logw = np.log(w)
    idx = np.flatnonzero(np.diff(np.sign(logmag)) != 0)
    if idx.size == 0:
        return math.nan, math.nan, math.inf
    wc = np.exp(logw[idx] - logmag[idx] * (logw[idx + 1] - logw[idx]) / (logmag[idx + 1] - logmag[idx]))
    pm = np.degrees(np.angle(-_loop_response(poly, plant, wc)))
    crossover = float(wc.max())
    # phase crossovers (L real and negative) above the highest gain crossover
    im = L.imag
    jdx = np.flatnonzero((np.diff(np.sign(im)) != 0) & (L.real[:-1] < 0.0) & (w[:-1] > crossover))
    if jdx.size:
        wp = w[jdx] - im[jdx] * (w[jdx + 1] - w[jdx]) / (im[jdx + 1] - im[jdx])
        gm = float(np.min(1.0 / np.abs(_loop_response(poly, plant, wp))))
    else:
        gm = math.inf
    return crossover, float(np.min(pm)), gm


def assess_driver(driver, *, Ts=0.007) -> DriverAssessment:
    """Stability, margins and lane-change step response of a driver with the plant.

    Parameters
    ----------
    driver : VirtualDriver
        The driver (its remnant is ignored).
    Ts : float, optional
        Sample period [s] (default 7 ms, [2]_).

    Returns
    -------
    DriverAssessment
        Step figures are NaN if the loop is unstable.

    References
    ----------
    .. [1] Paper 000, sections 3-4 (lane changes, plant gain 73, 40-step delay).
    .. [2] Paper 001, section III-A, eq. 1.
    """
    func = "assess_driver"
    if not isinstance(driver, VirtualDriver):
        raise ParameterError(f"{func}: driver must be a VirtualDriver (got {type(driver).__name__})")
    Ts = _positive(func, "Ts", Ts)
    plant = LaneChangePlant(Ts)
    poly = driver.polynomials(Ts)
    stab = loop_stability(poly, plant)
    crossover, pm, gm = _margins(poly, plant)
    nan = math.nan
    step = dict(
        overshoot=nan, rise_time=nan, settling_time=nan, peak_theta_sw=nan, theta_sw_energy=nan, reference_rms=nan
    )
    if stab.stable:
        n = int(round(_STEP_DURATION / Ts))
        lane = np.ones(n)
        zeros = np.zeros(n)
        res = closed_loop(poly, plant=plant, lane=lane, wind=zeros, error=zeros, theta_sw=zeros, start=0, stop=n)
        y, th = res["y"], res["theta_sw"]
        t = np.arange(n) * Ts
        outside = np.flatnonzero(np.abs(y - 1.0) > 0.1)
        reached = np.flatnonzero(y >= 0.9)
        energy = float(Ts * np.sum(th * th))
        step = dict(
            overshoot=float(max(0.0, y.max() - 1.0)),
            rise_time=float(t[reached[0]]) if reached.size else math.inf,
            settling_time=float(t[outside[-1]] + Ts) if outside.size else 0.0,
            peak_theta_sw=float(np.max(np.abs(th))),
            theta_sw_energy=energy,
            reference_rms=float(REFERENCE_LANE_WIDTH * math.sqrt(energy / REFERENCE_HOLD)),
        )
    return DriverAssessment(
        stable=stab.stable,
        spectral_radius=stab.spectral_radius,
        crossover=crossover,
        phase_margin=pm,
        gain_margin=gm,
        Ts=Ts,
        **step,
    )


# --------------------------------------------------------------------------- cohorts


@dataclass(frozen=True)
class VirtualCohort:
    """Drivers drawn from a population, with the bookkeeping of the draw.

    Attributes
    ----------
    drivers : tuple of VirtualDriver
        ``driver_01``, ``driver_02``, ...
    redraws : int
        Draws rejected (unstable or failing :data:`ACCEPTANCE`) and redrawn.
    family : str
    seed : int
    Ts : float
        Sample period of the checks [s] (``tau`` is a multiple of it).
    rejections : mapping of str to int
        Rejected draws by first failed criterion (``unstable``,
        ``phase_margin``, ``gain_margin``, ``overshoot``, ``settling_time``);
        sums to ``redraws``.
    assessments : tuple of DriverAssessment
        Of each accepted driver.
    """

    drivers: tuple
    redraws: int
    family: str
    seed: int
    Ts: float
    rejections: MappingProxyType
    assessments: tuple

    def __len__(self):
        return len(self.drivers)

    def __iter__(self):
        return iter(self.drivers)

    def __getitem__(self, i):
        return self.drivers[i]


def _check_population(func, family, population):
    if population is None:
        return POPULATIONS[family]
    names = tuple(POPULATIONS[family])
    if not hasattr(population, "keys") or set(population) != set(names):
        raise ParameterError(f"{func}: population of {family!r} needs exactly {', '.join(names)}")
    bad = [n for n in names if not isinstance(population[n], ParameterRange)]
    if bad:
        raise ParameterError(f"{func}: population entries must be ParameterRange (not: {', '.join(bad)})")
    return MappingProxyType({n: population[n] for n in names})


def _draw_one(family, population, rng, Ts, driver_name):
    v = {n: spec.draw(rng) for n, spec in population.items()}
    tau = round(v["tau"] / Ts) * Ts
    if family == "single":
        params = {
            "K_p": v["omega_c"] / (_K_S * v["T_L"]),
            "T_L": v["T_L"],
            "T_I": v["T_I"],
            "T_N": v["T_N"],
            "tau": tau,
        }
    else:
        params = {"K_Y": v["K_psi"] / (_U * v["T_p"]), "T": v["T"], "K_psi": v["K_psi"], "T_N": v["T_N"], "tau": tau}
    params.update(remnant_rms=v["remnant_rms"], T_rem=v["T_rem"])
    driver = VirtualDriver(family, params, driver_name)
    return driver, assess_driver(driver, Ts=Ts)


def draw_virtual_drivers(n, family, *, seed, Ts=0.007, population=None, max_redraws=None) -> VirtualCohort:
    """Draw ``n`` acceptable drivers of one family from its population.

    Each draw takes one value of every quantity of the population (in its
    order) from ``numpy.random.default_rng([seed, FAMILIES.index(family)])``,
    derives the model parameters (module docstring), rounds ``tau`` to a
    multiple of ``Ts`` and checks the driver with :func:`assess_driver`: a
    draw whose closed loop is unstable or that fails :data:`ACCEPTANCE` is
    discarded and redrawn (counted in ``redraws``).  The same seed gives the
    same cohort, and the first ``m`` drivers of a cohort of ``n > m`` are
    those of the cohort of ``m``.

    Parameters
    ----------
    n : int
        Number of drivers, >= 1 (12 in [1]_, 23 in [2]_).
    family : {"single", "multiloop"}
    seed : int
        Non-negative seed.
    Ts : float, optional
        Sample period of the checks [s] (default 7 ms).
    population : mapping, optional
        Replacement for :data:`POPULATIONS` ``[family]`` (same keys,
        :class:`ParameterRange` values).
    max_redraws : int, optional
        Give up (ParameterError) after this many rejected draws; default
        ``100 n``.

    Returns
    -------
    VirtualCohort

    References
    ----------
    .. [1] Paper 000 (12 drivers).
    .. [2] Paper 001 (23 drivers).
    """
    func = "draw_virtual_drivers"
    n = _count(func, "n", n, minimum=1)
    family = _family(func, family)
    seed = _count(func, "seed", seed, minimum=0)
    Ts = _positive(func, "Ts", Ts)
    population = _check_population(func, family, population)
    max_redraws = 100 * n if max_redraws is None else _count(func, "max_redraws", max_redraws, minimum=0)
    rng = np.random.default_rng([seed, FAMILIES.index(family)])
    drivers, assessments = [], []
    rejections = {"unstable": 0, "phase_margin": 0, "gain_margin": 0, "overshoot": 0, "settling_time": 0}
    redraws = 0
    while len(drivers) < n:
        driver, assessment = _draw_one(family, population, rng, Ts, _driver_id(len(drivers) + 1))
        failed = assessment.failures()
        if failed:
            redraws += 1
            rejections[failed[0]] += 1
            if redraws > max_redraws:
                raise ParameterError(
                    f"{func}: more than max_redraws = {max_redraws} rejected draws "
                    f"({', '.join(f'{k} {v}' for k, v in rejections.items() if v)}); "
                    "the population gives too few acceptable drivers"
                )
            continue
        drivers.append(driver)
        assessments.append(assessment)
    return VirtualCohort(
        drivers=tuple(drivers),
        redraws=redraws,
        family=family,
        seed=seed,
        Ts=Ts,
        rejections=MappingProxyType(rejections),
        assessments=tuple(assessments),
    )


# --------------------------------------------------------------------------- remnant


def remnant_noise(n, Ts, *, rms, T_rem, rng):
    """Coloured remnant: white noise through 1 / (T_rem s + 1), of RMS ``rms``.

    The continuous process (an Ornstein-Uhlenbeck process) is sampled
    exactly: ``x[k] = a x[k-1] + rms sqrt(1 - a^2) w[k]``, ``a = exp(-Ts /
    T_rem)``, ``w`` standard normal, with ``x[0] = rms w[0]`` drawn from the
    stationary distribution.  So every sample has variance ``rms^2`` (the
    expected RMS is ``rms`` for any record length and ``Ts``; one record's
    RMS scatters about it by about ``sqrt(T_rem / duration)``).

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    Ts : float
        Sample period [s], > 0.
    rms : float
        Standard deviation of the remnant [rad], >= 0.
    T_rem : float
        Filter time constant [s], > 0.
    rng : numpy.random.Generator
        Source of the ``n`` normal draws.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Remnant [rad].

    References
    ----------
    .. [1] Paper 000, section 4 (the driver's "significant random noise").
    .. [2] Paper 001, section II-A.
    """
    func = "remnant_noise"
    n = _count(func, "n", n, minimum=0)
    Ts = _positive(func, "Ts", Ts)
    rms = _positive(func, "rms", rms, allow_zero=True)
    T_rem = _positive(func, "T_rem", T_rem)
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"{func}: rng must be a numpy.random.Generator (got {type(rng).__name__})")
    w = rng.standard_normal(n)
    if n == 0:
        return w
    a = math.exp(-Ts / T_rem)
    x0 = rms * w[0]
    rest = scipy.signal.lfilter([rms * math.sqrt(1.0 - a * a)], [1.0, -a], w[1:], zi=[a * x0])[0]
    return np.concatenate([[x0], rest])


# --------------------------------------------------------------------------- simulation

_LANE_STREAM, _WIND_STREAM, _REMNANT_STREAM = 1, 2, 3


def _stream_seed(seed, stream):
    """A non-negative int seed of its own stream, derived from (seed, stream)."""
    return int(np.random.SeedSequence([seed, stream]).generate_state(1)[0])


def _driver_key(driver_id):
    return zlib.crc32(driver_id.encode("utf-8"))


def simulate_lanechange(
    driver,
    scenario,
    *,
    duration=200.0,
    Ts=0.007,
    seed,
    wind_rms=None,
    remnant_rms=None,
    lane_width=3.5,
    hold=(6.0, 12.0),
) -> LaneChangeRecord:
    """One simulated lane-change measurement of a virtual driver.

    The driver (:meth:`VirtualDriver.polynomials`) steers the plant of [2]_
    eq. 1 (:class:`LaneChangePlant`) from rest along a random lane sequence
    (:func:`lane_sequence`, starting in lane 0) with the scenario's wind at
    the plant input (:func:`wind_disturbance`) and its remnant added to its
    output (:func:`remnant_noise`).  Random streams:

    * lane sequence: seeded by ``(seed, 1)`` -- the same for every driver
      and every scenario of a seed (every driver drives the same course);
    * wind: ``(seed, 2)`` and the scenario -- the same for every driver;
    * remnant: ``(seed, 3)``, the family, the driver id and the scenario --
      different for every driver and scenario.

    Parameters
    ----------
    driver : VirtualDriver
    scenario : int
        Wind scenario 1-4 of [1]_ section 4 (1: no wind).
    duration : float, optional
        Record length [s] (default 200 s).
    Ts : float, optional
        Sample period [s] (default 7 ms, [2]_).
    seed : int
        Non-negative seed.
    wind_rms : float, optional
        Expected RMS of the wind [rad]; default the scenario's (must be 0 or
        None in scenario 1).
    remnant_rms : float, optional
        RMS of the remnant [rad]; default the driver's ``remnant_rms``; 0 for
        a noise-free run.
    lane_width : float, optional
        Lane step [m] (default 3.5 m).
    hold : tuple of float, optional
        ``(min, max)`` time between lane changes [s] (default (6, 12) s).

    Returns
    -------
    LaneChangeRecord
        Columns ``time`` [s], ``lane`` [m], ``wind`` [rad], ``error`` = lane
        - y [m], ``theta_sw`` [rad] (including the remnant), ``y`` [m], ``h``
        [m/s], ``psi`` [rad], ``remnant`` [rad].  Metadata: ``driver``,
        ``trial`` (= the scenario), ``scenario``, ``family``, ``seed``,
        ``dt`` [s], ``params`` (the true parameters), ``delay_samples``,
        ``change_times`` [s], ``fit_start`` [s] (:func:`trim_start`: the
        first two lane changes removed, [1]_ section 5; None if the record
        has fewer than three changes) and the window ``fit`` = [fit_start,
        end], ``wind_rms`` and ``remnant_rms`` [rad] used, ``lane_width``,
        ``hold``, ``noise``, ``duration``, ``source``.

    Raises
    ------
    ParameterError
        A bad argument (the message names it).
    UnstableClosedLoop
        The driver's closed loop is unstable (only for drivers not drawn by
        :func:`draw_virtual_drivers`).

    References
    ----------
    .. [1] Paper 000, sections 3-5 (scenarios, lane changes, trimming).
    .. [2] Paper 001, section III-A (plant, Ts about 7 ms).
    """
    func = "simulate_lanechange"
    if not isinstance(driver, VirtualDriver):
        raise ParameterError(f"{func}: driver must be a VirtualDriver (got {type(driver).__name__})")
    scenario = _scenario(func, scenario)
    duration = _positive(func, "duration", duration)
    Ts = _positive(func, "Ts", Ts)
    seed = _count(func, "seed", seed, minimum=0)
    n = int(round(duration / Ts))
    if n < 1:
        raise ParameterError(f"{func}: duration = {duration!r} s is shorter than half a sample (Ts = {Ts!r} s)")
    sc = SCENARIOS[scenario]
    if wind_rms is None:
        wind_rms = sc.rms
    else:
        wind_rms = _positive(func, "wind_rms", wind_rms, allow_zero=True)
        if sc.generator == "none" and wind_rms != 0.0:
            raise ParameterError(f"{func}: wind_rms = {wind_rms!r}: scenario {scenario} has no wind (0 or None)")
    remnant_rms = (
        driver.params["remnant_rms"]
        if remnant_rms is None
        else _positive(func, "remnant_rms", remnant_rms, allow_zero=True)
    )
    try:
        seq = lane_sequence(duration, Ts, lane_width=lane_width, hold=hold, seed=_stream_seed(seed, _LANE_STREAM))
    except ParameterError as exc:
        raise ParameterError(f"{func}: {exc}") from None
    lane = np.array(seq.lane)
    wind = wind_disturbance(scenario, n, Ts, seed=_stream_seed(seed, _WIND_STREAM), rms=wind_rms)
    rng = np.random.default_rng(
        [seed, _REMNANT_STREAM, FAMILIES.index(driver.family), _driver_key(driver.driver_id), scenario]
    )
    remnant = remnant_noise(n, Ts, rms=remnant_rms, T_rem=driver.params["T_rem"], rng=rng)

    plant = LaneChangePlant(Ts)
    poly = driver.polynomials(Ts)
    zeros = np.zeros(n)
    res = closed_loop(
        poly, plant=plant, lane=lane, wind=wind, error=zeros, theta_sw=zeros, start=0, stop=n, remnant=remnant
    )
    if not res["stable"] or res["diverged"]:
        raise UnstableClosedLoop(
            f"{func}: {driver.driver_id} ({driver.family}) is unstable in closed loop with "
            f"the plant (spectral radius {res['spectral_radius']:.6g})",
            res["spectral_radius"],
        )
    try:
        fit_start = trim_start(seq)
    except ParameterError:
        fit_start = None
    end = n * Ts
    meta = {
        "driver": driver.driver_id,
        "trial": scenario,
        "scenario": scenario,
        "family": driver.family,
        "seed": seed,
        "dt": Ts,
        "params": dict(driver.params),
        "delay_samples": driver.delay_samples(Ts),
        "change_times": [float(t) for t in seq.change_times],
        "fit_start": fit_start,
        "wind_rms": float(wind_rms),
        "remnant_rms": float(remnant_rms),
        "lane_width": float(seq.lane_width),
        "hold": [float(h) for h in hold],
        "noise": bool(remnant_rms > 0.0),
        "duration": end,
        "source": "steerfeel.lanechange.virtual",
    }
    if fit_start is not None:
        meta["windows"] = {"fit": [fit_start, end]}
    return LaneChangeRecord.from_arrays(
        seq.time,
        metadata=meta,
        lane=lane,
        wind=wind,
        error=res["error"],
        theta_sw=res["theta_sw"],
        y=res["y"],
        h=res["h"],
        psi=res["psi"],
        remnant=remnant,
    )


def lanechange_cohort(n, family, *, scenarios=(1, 2, 3, 4), seed, duration=200.0, Ts=0.007) -> dict:
    """Draw a cohort and simulate every driver in every scenario.

    Parameters
    ----------
    n : int
        Number of drivers (12 as in [1]_, 23 as in [2]_).
    family : {"single", "multiloop"}
    scenarios : sequence of int, optional
        Wind scenarios (default all four).
    seed : int
        Seed of the population draw (:func:`draw_virtual_drivers`) and of
        the simulations (:func:`simulate_lanechange`).
    duration : float, optional
        Record length [s].
    Ts : float, optional
        Sample period [s].

    Returns
    -------
    dict of (str, int) to LaneChangeRecord
        Keyed by (driver id, scenario), drivers in order, then scenarios.

    References
    ----------
    .. [1] Paper 000 (12 drivers x 4 scenarios).
    .. [2] Paper 001 (23 drivers x 4 scenarios).
    """
    func = "lanechange_cohort"
    if isinstance(scenarios, (str, bytes)) or not hasattr(scenarios, "__iter__"):
        raise ParameterError(f"{func}: scenarios must be a sequence of scenario numbers (got {scenarios!r})")
    scenarios = [_scenario(func, s) for s in scenarios]
    if not scenarios or len(set(scenarios)) != len(scenarios):
        raise ParameterError(f"{func}: scenarios must be non-empty and distinct (got {scenarios!r})")
    cohort = draw_virtual_drivers(n, family, seed=seed, Ts=Ts)
    return {
        (d.driver_id, s): simulate_lanechange(d, s, duration=duration, Ts=Ts, seed=seed)
        for d in cohort.drivers
        for s in scenarios
    }


def write_lanechange_cohort(cohort, directory) -> Path:
    """Write the records of a cohort as CSV files and a manifest, atomically.

    The files (``driver_01_trial_1.csv``, ... one per record, see
    :meth:`LaneChangeRecord.to_csv`) and ``manifest.json`` (``{"files":
    [{"file", "driver", "trial", "family"}, ...]}``) are written into a
    temporary sibling directory which is then renamed into place: the
    directory appears complete or not at all.

    Parameters
    ----------
    cohort : dict of (str, int) to LaneChangeRecord
        As returned by :func:`lanechange_cohort`.
    directory : str or os.PathLike
        Target; must not exist or be an empty directory.

    Returns
    -------
    pathlib.Path
        The directory.

    Raises
    ------
    ParameterError
        Bad ``cohort``, or ``directory`` exists and is not an empty
        directory.

    References
    ----------
    .. [1] Paper 000 (the measurement set re-created: 12 drivers, 4 scenarios).
    .. [2] Paper 001 (23 drivers, 4 scenarios).
    """
    func = "write_lanechange_cohort"
    if not isinstance(cohort, dict) or not cohort:
        raise ParameterError(f"{func}: cohort must be a non-empty dict of (driver, scenario) to LaneChangeRecord")
    entries = []
    for key, rec in cohort.items():
        if not (
            isinstance(key, tuple)
            and len(key) == 2
            and isinstance(key[0], str)
            and isinstance(key[1], numbers.Integral)
        ) or not isinstance(rec, LaneChangeRecord):
            raise ParameterError(f"{func}: cohort entry {key!r} is not (driver, scenario) -> LaneChangeRecord")
        entries.append((key[0], int(key[1]), rec))
    entries.sort(key=lambda e: (e[0], e[1]))
    path = Path(os.fspath(directory))
    if os.path.lexists(path):
        if not path.is_dir() or path.is_symlink():
            raise ParameterError(f"{func}: {path} exists and is not a directory")
        if any(path.iterdir()):
            raise ParameterError(f"{func}: {path} exists and is not empty")
    try:
        with atomic_directory(path, overwrite=False, marker=None) as tmp:
            files = []
            for driver, trial, rec in entries:
                name = trial_file_name(driver, trial)
                rec.to_csv(tmp / name)
                files.append({"file": name, "driver": driver, "trial": trial, "family": rec.metadata.get("family")})
            (tmp / "manifest.json").write_text(json.dumps({"files": files}, indent=2) + "\n", encoding="utf-8")
    except ParameterError:
        raise
    except SteerfeelError as exc:
        if "not empty" in str(exc):
            raise ParameterError(f"{func}: {path} exists and is not empty") from None
        raise
    return path
