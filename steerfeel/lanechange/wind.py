"""Wind disturbance of the lane-change scenarios: generators, filters, scenarios.

The simulator of [1]_ (section 3) adds a disturbance ``v(n Ts)`` to the
driver's steering-wheel angle, i.e. at the input of the controlled plant.
It is produced by a generator (white noise or a pseudo-random binary
sequence, PRBS) followed by one of four filters ([1]_ Table 1):

=========  ==============================  ===================================================
name       F(s)                            H(z) (ZOH equivalent)
=========  ==============================  ===================================================
none       1                               1
first      s / (5 s + 1)                   0.2 (1 - z^-1) / (1 - 0.998 z^-1)
second     s / (s + 1)^2                   0.0099 z^-1 (1 - z^-1) / (1 - 0.99 z^-1)^2
fourth     (Tf s)^2 / (Tf s + 1)^4         K_f z^-1 (1 + b_f z^-1)(1 - z^-1)^2 / (1 - a_f z^-1)^4
=========  ==============================  ===================================================

The numbers are those of ``Ts = 0.01 s``.  [1]_ omits the one-sample delay
``z^-1`` of the second- and fourth-order filters; :func:`wind_filter` returns
the exact zero-order-hold equivalents, which contain it.

The four measurement scenarios of [1]_ (section 4) and [2]_ (section III.A)
are :data:`SCENARIOS`; :func:`wind_disturbance` draws a seeded realisation.

All angles are steering-wheel angles [rad]; times [s].

References
----------
.. [1] "A Simple State-Space Model of Human Driver Applicable to Windy
   Conditions" (lane-change driving simulator with wind; Table 1, sections
   3 to 5).
.. [2] "Comparison of Direct and Indirect Identification of a Human Driver
   Model" (same experiment, 23 drivers; section III.A).
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import control
import numpy as np
import scipy.signal

from steerfeel.errors import ParameterError

__all__ = [
    "FILTER_KINDS",
    "GENERATORS",
    "PRBS_TAPS",
    "PRBS_REGISTER_LENGTH",
    "PRBS_CLOCK",
    "wind_filter",
    "filter_coefficients",
    "filter_sos",
    "fourth_order_coefficients",
    "variance_gain",
    "prbs_variance_gain",
    "white_noise",
    "prbs",
    "WindScenario",
    "SCENARIOS",
    "wind_disturbance",
]

FILTER_KINDS = ("none", "first", "second", "fourth")
"""Names of the disturbance filters of [1]_ Table 1."""

GENERATORS = ("none", "white", "prbs")
"""Names of the disturbance generators ([1]_ section 3; ``"none"``: no wind)."""

PRBS_TAPS = {
    7: 6,
    9: 5,
    10: 7,
    11: 9,
    15: 14,
    17: 14,
    18: 11,
    20: 17,
    21: 19,
    22: 21,
    23: 18,
    25: 22,
    28: 25,
    29: 27,
    31: 28,
}
"""Register length L -> tap k of a primitive trinomial ``x^L + x^k + 1``.

The bit sequence obeys ``s[n] = s[n-k] XOR s[n-L]``; since the trinomial is
primitive, every non-zero start state gives a maximal-length sequence of
period ``2^L - 1`` bits (the tests verify primitivity in GF(2)).
"""

PRBS_REGISTER_LENGTH = 23
"""Default PRBS register length: period ``2^23 - 1 = 8 388 607`` bits (PRBS23
of ITU-T O.150, ``x^23 + x^18 + 1``): 48 days at the 0.5 s clock, 16 h even
at one bit per 7 ms sample, so no realistic record repeats."""

PRBS_CLOCK = 0.5
"""Default PRBS bit duration [s] (our choice; [1]_ gives none)."""

_STATIONARY_TOL = 1e-13
"""Relative impulse-response energy beyond which a filter has 'forgotten' its input."""


# --------------------------------------------------------------------------- filters


def _check_positive(name, value, func):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{func}: {name} = {value!r} is not a number") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ParameterError(f"{func}: {name} = {value!r} s must be finite and > 0")
    return value


def _check_filter(kind, Ts, Tf, func):
    """Validated ``(kind, Ts, Tf)``; one-line ParameterError naming the option."""
    if not isinstance(kind, str) or kind not in FILTER_KINDS:
        raise ParameterError(f"{func}: kind {kind!r} unknown (known: {', '.join(FILTER_KINDS)})")
    Ts = _check_positive("Ts", Ts, func)
    if kind == "fourth":
        if Tf is None:
            raise ParameterError(f"{func}: the 'fourth' filter needs Tf (time constant [s])")
        Tf = _check_positive("Tf", Tf, func)
    elif Tf is not None:
        raise ParameterError(f"{func}: Tf is used only by the 'fourth' filter (got Tf={Tf!r} for {kind!r})")
    return kind, Ts, Tf


def fourth_order_coefficients(Ts, Tf):
    """Parameters ``(K_f, b_f, a_f)`` of the fourth-order filter of [1]_ Table 1.

    The table writes the ZOH equivalent of ``F(s) = (Tf s)^2 / (Tf s + 1)^4``
    as ``K_f (1 + b_f z^-1)(1 - z^-1)^2 / (1 - a_f z^-1)^4``; the exact
    equivalent has an extra one-sample delay ``z^-1``.  With ``x = Ts/Tf``:

    * ``a_f = exp(-x)`` (the ZOH image of the quadruple pole ``-1/Tf``);
    * ``K_f = a_f x^2 (3 - x) / 6``, the first non-zero impulse-response
      sample ``h[1]`` (exact);
    * ``b_f = a_f^2 (3 + x) / (3 - x)``, which makes the last numerator
      coefficient exact.

    Derivation: the sampled step response of ``F`` is
    ``g[k] = a_f^k (x^2 k^2 / 2 - x^3 k^3 / 6)``; its z-transform is
    ``a_f z^-1 (c0 + c1 z^-1 + c2 z^-2) / (1 - a_f z^-1)^4`` with
    ``c0 = x^2 (3 - x)/6``, ``c1 = -2 a_f x^3/3``, ``c2 = -a_f^2 x^2 (3 + x)/6``,
    and ``H = (1 - z^-1) G``.  One zero at ``z = 1`` is exact (``F(0) = 0``);
    the second lies at ``z = 1 + x^5/180 + O(x^6)`` (ZOH does not map the
    double zero at ``s = 0`` exactly), so the table's ``(1 - z^-1)^2`` holds to
    relative ``~x^5/180`` (6e-13 at ``Ts = 0.01 s``, ``Tf = 1 s``): far below
    what a numerical root finder can resolve at a near-double root (~1e-8).

    Parameters
    ----------
    Ts : float
        Sample period [s], > 0.
    Tf : float
        Filter time constant [s], > 0.

    Returns
    -------
    K_f, b_f, a_f : float
        Gain [-], zero parameter [-] and pole [-].
    """
    Ts = _check_positive("Ts", Ts, "fourth_order_coefficients")
    Tf = _check_positive("Tf", Tf, "fourth_order_coefficients")
    x = Ts / Tf
    a = math.exp(-x)
    return a * x * x * (3.0 - x) / 6.0, a * a * (3.0 + x) / (3.0 - x), a


@functools.lru_cache(maxsize=128)
def _ba(kind, Ts, Tf):
    """Exact ZOH equivalent as ``(b, a)`` in powers of ``z^-1`` (``a[0] = 1``, equal lengths)."""
    if kind == "none":
        b, a = [1.0], [1.0]
    elif kind == "first":  # F = s/(5s+1): step response 0.2 exp(-t/5)
        p = math.exp(-Ts / 5.0)
        b, a = [0.2, -0.2], [1.0, -p]
    elif kind == "second":  # F = s/(s+1)^2: step response t exp(-t)
        p = math.exp(-Ts)
        b, a = [0.0, Ts * p, -Ts * p], [1.0, -2.0 * p, p * p]
    else:  # fourth; see fourth_order_coefficients
        x = Ts / Tf
        p = math.exp(-x)
        c = [x * x * (3.0 - x) / 6.0, -2.0 * p * x**3 / 3.0, -p * p * x * x * (3.0 + x) / 6.0]
        b = np.concatenate([[0.0], p * np.polymul([1.0, -1.0], c)])
        a = [1.0, -4.0 * p, 6.0 * p**2, -4.0 * p**3, p**4]
    b = np.asarray(b, float)
    a = np.asarray(a, float)
    b.setflags(write=False)
    a.setflags(write=False)
    return b, a


@functools.lru_cache(maxsize=128)
def _sos(kind, Ts, Tf):
    """The ZOH equivalent as first-order sections (``scipy.signal.sosfilt`` layout)."""
    if kind == "none":
        sos = [[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]
    elif kind == "first":
        p = math.exp(-Ts / 5.0)
        sos = [[0.2, -0.2, 0.0, 1.0, -p, 0.0]]
    elif kind == "second":
        p = math.exp(-Ts)
        sos = [[1.0, -1.0, 0.0, 1.0, -p, 0.0], [0.0, Ts * p, 0.0, 1.0, -p, 0.0]]
    else:
        x = Ts / Tf
        p = math.exp(-x)
        c = [p * x * x * (3.0 - x) / 6.0, -2.0 * p * p * x**3 / 3.0, -(p**3) * x * x * (3.0 + x) / 6.0]
        sos = [
            [1.0, -1.0, 0.0, 1.0, -p, 0.0],
            [*c, 1.0, -p, 0.0],
            [0.0, 1.0, 0.0, 1.0, -p, 0.0],
            [1.0, 0.0, 0.0, 1.0, -p, 0.0],
        ]
    sos = np.array(sos, float)
    sos.setflags(write=False)
    return sos


def filter_sos(kind, Ts, Tf=None):
    """:func:`wind_filter` as cascaded sections for :func:`scipy.signal.sosfilt`.

    Each row ``[b0, b1, b2, 1, a1, a2]`` is a first-order section with the
    pole ``exp(-Ts/T)``, built from the closed form (no root finding).  Use
    these rather than the polynomial form of :func:`filter_coefficients`
    for filtering: the repeated poles near ``z = 1`` make the direct form
    ill-conditioned (with ``lfilter``, relative output errors of about 1e-6
    at ``Ts = 7 ms``, ``Tf = 2 s``, and 3e-3 at ``Ts = 1 ms``; the sections
    stay at rounding level).

    Parameters
    ----------
    kind, Ts, Tf
        As :func:`wind_filter`.

    Returns
    -------
    ndarray, shape (n_sections, 6)
        A fresh array.
    """
    kind, Ts, Tf = _check_filter(kind, Ts, Tf, "filter_sos")
    return _sos(kind, Ts, Tf).copy()


def filter_coefficients(kind, Ts, Tf=None):
    """Coefficients ``(b, a)`` of :func:`wind_filter` in powers of ``z^-1``.

    The layout of :func:`scipy.signal.lfilter`: ``a[0] = 1``; ``b`` and ``a``
    have equal length (leading zeros of ``b`` are the delay).
    For filtering long records prefer :func:`filter_sos` (better
    conditioned for the repeated poles near ``z = 1``).

    Parameters
    ----------
    kind : {"none", "first", "second", "fourth"}
        Filter of [1]_ Table 1.
    Ts : float
        Sample period [s].
    Tf : float, optional
        Time constant of the ``"fourth"`` filter [s] (required for it, None
        otherwise).

    Returns
    -------
    b, a : ndarray
    """
    kind, Ts, Tf = _check_filter(kind, Ts, Tf, "filter_coefficients")
    b, a = _ba(kind, Ts, Tf)
    return b.copy(), a.copy()


def wind_filter(kind, Ts, Tf=None):
    """Exact ZOH discrete equivalent of a disturbance filter of [1]_ Table 1.

    Parameters
    ----------
    kind : {"none", "first", "second", "fourth"}
        ``"none"``: ``F(s) = 1``; ``"first"``: ``s/(5 s + 1)``;
        ``"second"``: ``s/(s + 1)^2``; ``"fourth"``: ``(Tf s)^2/(Tf s + 1)^4``.
    Ts : float
        Sample period [s], finite and > 0.
    Tf : float, optional
        Time constant [s] of the ``"fourth"`` filter (required for it, must be
        None for the others).

    Returns
    -------
    control.TransferFunction
        Discrete (``dt = Ts``), input ``"noise"``, output ``"wind"``.  The
        coefficients are the closed-form ZOH equivalent (they agree with
        ``control.sample_system(F, Ts, method="zoh")`` to rounding).

    Raises
    ------
    ParameterError
        Unknown kind, bad ``Ts`` or ``Tf``.

    Notes
    -----
    ``"first"`` is biproper: ``0.2 (1 - z^-1)/(1 - p z^-1)``, ``p = exp(-Ts/5)``.
    ``"second"``: ``Ts p z^-1 (1 - z^-1)/(1 - p z^-1)^2``, ``p = exp(-Ts)``.
    ``"fourth"``: see :func:`fourth_order_coefficients`.
    """
    kind, Ts, Tf = _check_filter(kind, Ts, Tf, "wind_filter")
    b, a = _ba(kind, Ts, Tf)
    num = np.trim_zeros(np.asarray(b), "f")
    return control.TransferFunction(num, np.asarray(a), Ts, inputs="noise", outputs="wind")


def _slowest_time_constant(kind, Tf):
    return {"none": 0.0, "first": 5.0, "second": 1.0, "fourth": Tf}[kind]


@functools.lru_cache(maxsize=128)
def _impulse_response(kind, Ts, Tf):
    """Impulse response truncated where its remaining energy is below ``_STATIONARY_TOL``.

    The length starts at 10 slowest time constants and doubles until the
    energy of the added half is below ``_STATIONARY_TOL`` of the total.
    """
    sos = _sos(kind, Ts, Tf)
    if kind == "none":
        h = np.ones(1)
    else:
        n = max(64, int(math.ceil(10.0 * _slowest_time_constant(kind, Tf) / Ts)))
        while True:
            imp = np.zeros(2 * n)
            imp[0] = 1.0
            h = scipy.signal.sosfilt(np.array(sos), imp)  # sosfilt needs a writable sos
            e_half, e_all = float(np.sum(h[:n] ** 2)), float(np.sum(h**2))
            if e_all - e_half <= _STATIONARY_TOL * e_all:
                h = h[:n]
                break
            n *= 2
    h.setflags(write=False)
    return h


def variance_gain(kind, Ts, Tf=None):
    """Output variance of a filter driven by unit-variance white noise [-].

    ``sum_k h[k]^2`` over the impulse response of :func:`wind_filter`,
    summed until the remaining energy is below 1e-13 of the total.

    Parameters
    ----------
    kind, Ts, Tf
        As :func:`wind_filter`.

    Returns
    -------
    float
    """
    kind, Ts, Tf = _check_filter(kind, Ts, Tf, "variance_gain")
    return float(np.sum(_impulse_response(kind, Ts, Tf) ** 2))


def _check_register(register_length, func):
    try:
        known = not isinstance(register_length, bool) and register_length in PRBS_TAPS
    except TypeError:  # unhashable
        known = False
    if not known:
        raise ParameterError(
            f"{func}: register_length {register_length!r} unsupported (known: {', '.join(map(str, PRBS_TAPS))})"
        )
    return int(register_length)


def _check_count(name, value, func, *, minimum):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ParameterError(f"{func}: {name} = {value!r} must be an integer >= {minimum}")
    return int(value)


def prbs_variance_gain(kind, Ts, Tf=None, *, clock, register_length=PRBS_REGISTER_LENGTH):
    """Expected mean square of a filter's output for a unit-amplitude PRBS input [-].

    The expectation is over the random start phase of :func:`prbs` (uniform
    over the ``N clock`` sample phases of a period, ``N = 2^L - 1``), i.e. it
    equals the time average over one period in steady state.  The sample
    autocorrelation of the held PRBS is
    ``r(k) = (1 + 1/N) max(0, 1 - |k|/clock) - 1/N`` (periodic), so

        E[y^2] = (1 + 1/N)/clock * sum_m (h * box)[m]^2 - (sum_k h[k])^2 / N,

    with ``box`` ``clock`` ones (circular convolution over the period if
    ``h`` is longer than the period, from the frequency response on the DFT
    grid).

    Parameters
    ----------
    kind, Ts, Tf
        As :func:`wind_filter`.
    clock : int
        Samples per PRBS bit, >= 1.
    register_length : int, optional
        LFSR length ``L`` (a key of :data:`PRBS_TAPS`).

    Returns
    -------
    float
    """
    kind, Ts, Tf = _check_filter(kind, Ts, Tf, "prbs_variance_gain")
    clock = _check_count("clock", clock, "prbs_variance_gain", minimum=1)
    L = _check_register(register_length, "prbs_variance_gain")
    N = 2**L - 1
    period = N * clock
    h = np.asarray(_impulse_response(kind, Ts, Tf))
    if len(h) + clock - 1 <= period:  # linear convolution equals the circular one
        g = scipy.signal.fftconvolve(h, np.ones(clock)) if clock > 1 else h
        dc = float(np.sum(h))
    else:  # h outlasts the period: the DFT of h folded onto a period is H on the DFT grid
        box = np.zeros(period)
        box[:clock] = 1.0
        w = 2.0 * np.pi * np.arange(period // 2 + 1) / period
        H = scipy.signal.freqz_sos(np.array(_sos(kind, Ts, Tf)), worN=w)[1]
        g = np.fft.irfft(H * np.fft.rfft(box), period)
        dc = float(H[0].real)
    return float((1.0 + 1.0 / N) / clock * np.sum(g**2) - dc**2 / N)


# --------------------------------------------------------------------------- generators


def _check_rng(rng, func):
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"{func}: rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return rng


def _check_nonnegative(name, value, func):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{func}: {name} = {value!r} is not a number") from None
    if not math.isfinite(value) or value < 0.0:
        raise ParameterError(f"{func}: {name} = {value!r} must be finite and >= 0")
    return value


def white_noise(n, *, std, rng):
    """Gaussian white noise.

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    std : float
        Standard deviation per sample (unit of the result, e.g. [rad]).
    rng : numpy.random.Generator
        Source of randomness (one ``standard_normal(n)`` draw, so a longer
        record extends a shorter one of the same stream).

    Returns
    -------
    ndarray, shape (n,)
    """
    n = _check_count("n", n, "white_noise", minimum=0)
    std = _check_nonnegative("std", std, "white_noise")
    rng = _check_rng(rng, "white_noise")
    return std * rng.standard_normal(n)


def _lfsr_bits(n_bits, state, L):
    """``n_bits`` bits of the m-sequence ``s[n] = s[n-k] ^ s[n-L]`` starting with ``state`` (L bits)."""
    k = PRBS_TAPS[L]
    s = np.empty(max(n_bits, L), np.uint8)
    s[:L] = state
    for start in range(L, n_bits, k):  # vectorised in blocks of k (all lags >= k)
        stop = min(start + k, n_bits)
        s[start:stop] = s[start - k : stop - k] ^ s[start - L : stop - L]
    return s[:n_bits]


def prbs(n, *, amplitude, clock, rng, register_length=PRBS_REGISTER_LENGTH):
    """Maximal-length pseudo-random binary sequence, values ``+-amplitude``.

    A Fibonacci LFSR with the primitive trinomial ``x^L + x^k + 1``
    (:data:`PRBS_TAPS`; default ``L = 23``, period ``2^23 - 1`` bits); bit 0
    gives ``+amplitude``, bit 1 ``-amplitude``.  Each bit is held for
    ``clock`` samples.  The start phase is random: the register starts in a
    uniformly drawn non-zero state (a uniform bit phase, as an m-sequence
    passes through every non-zero state once per period) and the first bit
    is held for a uniformly drawn ``1 ... clock`` samples, so the phase is
    uniform over all ``(2^L - 1) clock`` samples of the period and the
    sequence is stationary.

    Parameters
    ----------
    n : int
        Number of samples, >= 0.
    amplitude : float
        Level [unit of the result, e.g. rad], >= 0.
    clock : int
        Samples per bit, >= 1.
    rng : numpy.random.Generator
        Source of the start phase (two ``integers`` draws).
    register_length : int, optional
        LFSR length ``L``, a key of :data:`PRBS_TAPS`.

    Returns
    -------
    ndarray, shape (n,)
        Period ``(2^L - 1) clock`` samples; over one period ``2^(L-1)``
        samples-per-bit blocks are ``-amplitude`` and ``2^(L-1) - 1`` are
        ``+amplitude``.
    """
    n = _check_count("n", n, "prbs", minimum=0)
    amplitude = _check_nonnegative("amplitude", amplitude, "prbs")
    clock = _check_count("clock", clock, "prbs", minimum=1)
    rng = _check_rng(rng, "prbs")
    L = _check_register(register_length, "prbs")
    start = int(rng.integers(1, 2**L))  # non-zero register state
    offset = int(rng.integers(0, clock))  # samples of the first bit already elapsed
    state = (start >> np.arange(L)) & 1
    n_bits = -(-(n + offset) // clock)
    bits = _lfsr_bits(n_bits, state.astype(np.uint8), L)
    samples = np.repeat(bits, clock)[offset : offset + n]
    return amplitude * (1.0 - 2.0 * samples.astype(float))


# --------------------------------------------------------------------------- scenarios


@dataclass(frozen=True)
class WindScenario:
    """One wind scenario of [1]_ section 4.

    Attributes
    ----------
    number : int
        Scenario number (1-4 in [1]_); also seeds the stream.
    generator : {"none", "white", "prbs"}
        Disturbance generator.
    filter : {"none", "first", "second", "fourth"}
        Filter of [1]_ Table 1 after the generator.
    Tf : float or None
        Time constant of the ``"fourth"`` filter [s].
    rms : float
        Default expected RMS of the filtered wind [rad] (steering-wheel
        angle added to the plant input).  Our choice: [1]_ gives none.
    description : str
        One line.
    clock : float or None
        PRBS bit duration [s] (``"prbs"`` only; default :data:`PRBS_CLOCK`).
    """

    number: int
    generator: str
    filter: str
    Tf: float | None
    rms: float
    description: str
    clock: float | None = None

    def __post_init__(self):
        func = f"WindScenario {self.number!r}"
        _check_count("number", self.number, func, minimum=0)
        object.__setattr__(self, "number", int(self.number))
        if self.generator not in GENERATORS:
            raise ParameterError(f"{func}: generator {self.generator!r} unknown (known: {', '.join(GENERATORS)})")
        object.__setattr__(self, "Tf", _check_filter(self.filter, 1.0, self.Tf, func)[2])
        object.__setattr__(self, "rms", _check_nonnegative("rms", self.rms, func))
        if self.generator == "none" and (self.filter != "none" or self.rms != 0):
            raise ParameterError(f"{func}: generator 'none' needs filter 'none' and rms 0")
        if self.generator == "prbs":
            if self.clock is None:
                object.__setattr__(self, "clock", PRBS_CLOCK)
            object.__setattr__(self, "clock", _check_positive("clock", self.clock, func))
        elif self.clock is not None:
            raise ParameterError(f"{func}: clock is used only by the 'prbs' generator")


SCENARIOS = {
    1: WindScenario(1, "none", "none", None, 0.0, "no wind"),
    2: WindScenario(2, "white", "fourth", 1.0, 0.004, "white noise, 4th-order filter, Tf = 1 s"),
    3: WindScenario(3, "white", "second", None, 0.008, "white noise, 2nd-order filter"),
    4: WindScenario(
        4, "prbs", "fourth", 2.0, 0.008, "PRBS (0.5 s clock), 4th-order filter, Tf = 2 s", clock=PRBS_CLOCK
    ),
}
"""The four measurement scenarios of [1]_ section 4 (and [2]_ section III.A).

The default RMS values of the filtered wind, 0, 0.004, 0.008 and 0.008 rad of
steering-wheel angle, and the PRBS clock of 0.5 s are our choice: [1]_ and
[2]_ give no amplitudes.  With the plant gain of 73 m/s^2 per rad, 0.004 rad
RMS is about 0.3 m/s^2 of lateral acceleration.  The ordering follows [1]_,
where scenarios 3 and 4 have the strongest disturbance.
"""


def _prbs_clock_samples(clock, Ts):
    return max(1, int(round(clock / Ts)))


def wind_disturbance(scenario, n, Ts, *, seed, rms=None):
    """Seeded wind disturbance of one scenario [rad].

    The generator output is filtered by the scenario's :func:`wind_filter`,
    applied as the cascaded sections of :func:`filter_sos` with
    :func:`scipy.signal.sosfilt` (the polynomial form with ``lfilter`` loses
    up to 3e-3 relative accuracy at 1 ms sampling, see :func:`filter_sos`).  Stationarity: the generator runs
    for a warm-up before the record, which is discarded; the warm-up is the
    length of the impulse response after which its remaining energy is below
    1e-13 of the total (at least 10 slowest time constants; e.g. 4000
    samples for the 4th-order filter with ``Tf = 1 s`` at ``Ts = 0.01 s``),
    so the record starts, to that accuracy, in the filter's stationary state.

    Scaling: the generator is scaled so that the *expected* RMS of the
    filtered wind equals ``rms`` -- white noise with
    ``std = rms / sqrt(variance_gain)`` (the exact ``sum h^2``), PRBS with
    ``amplitude = rms / sqrt(prbs_variance_gain)`` (the exact expectation
    over the PRBS phase from its autocorrelation, see
    :func:`prbs_variance_gain`).  The RMS of one record scatters about it.

    Parameters
    ----------
    scenario : int or WindScenario
        1-4 (:data:`SCENARIOS`) or a custom scenario.
    n : int
        Number of samples, >= 0.
    Ts : float
        Sample period [s], finite and > 0; the PRBS clock is rounded to
        ``max(1, round(clock/Ts))`` samples.
    seed : int
        Non-negative seed.  The stream is ``numpy.random.default_rng([seed,
        number])``: the same seed and scenario give the same samples,
        different scenarios independent ones, and a longer record extends a
        shorter one (same ``Ts``).
    rms : float, optional
        Expected RMS of the wind [rad]; default the scenario's.

    Returns
    -------
    ndarray, shape (n,)
        Steering-wheel angle disturbance [rad], zeros for scenario 1.

    Raises
    ------
    ParameterError
        Unknown scenario, bad ``n``, ``Ts``, ``seed`` or ``rms``.
    """
    func = "wind_disturbance"
    if isinstance(scenario, WindScenario):
        sc = scenario
    elif (
        isinstance(scenario, numbers.Integral)
        and not isinstance(scenario, (bool, np.bool_))
        and int(scenario) in SCENARIOS
    ):
        sc = SCENARIOS[int(scenario)]
    else:
        raise ParameterError(f"{func}: scenario {scenario!r} unknown (known: {', '.join(map(str, SCENARIOS))})")
    n = _check_count("n", n, func, minimum=0)
    Ts = _check_positive("Ts", Ts, func)
    seed = _check_count("seed", seed, func, minimum=0)
    rms = sc.rms if rms is None else _check_nonnegative("rms", rms, func)
    if sc.generator == "none":
        if rms != 0.0:
            raise ParameterError(f"{func}: scenario {sc.number} has no wind generator; rms must be 0 or None")
        return np.zeros(n)
    rng = np.random.default_rng([seed, sc.number])
    sos = _sos(sc.filter, Ts, sc.Tf)
    warmup = 0 if sc.filter == "none" else len(_impulse_response(sc.filter, Ts, sc.Tf))
    if sc.generator == "white":
        gain = variance_gain(sc.filter, Ts, sc.Tf)
        x = white_noise(warmup + n, std=rms / math.sqrt(gain), rng=rng)
    else:
        clock = _prbs_clock_samples(sc.clock, Ts)
        gain = prbs_variance_gain(sc.filter, Ts, sc.Tf, clock=clock)
        x = prbs(warmup + n, amplitude=rms / math.sqrt(gain), clock=clock, rng=rng)
    return scipy.signal.sosfilt(np.array(sos), x)[warmup:]
