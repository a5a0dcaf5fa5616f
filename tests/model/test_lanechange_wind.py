"""Wind disturbance of the lane-change scenarios (steerfeel.lanechange.wind).

Sources: "000" = "A Simple State-Space Model of Human Driver Applicable to
Windy Conditions" (Table 1 filters, section 3 generators, section 4
scenarios); "001" = "Comparison of Direct and Indirect Identification of a
Human Driver Model" (section III.A, same scenarios).
"""

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from steerfeel.errors import ParameterError
from steerfeel.lanechange import wind
from steerfeel.lanechange.wind import (
    FILTER_KINDS,
    PRBS_TAPS,
    SCENARIOS,
    WindScenario,
    filter_coefficients,
    fourth_order_coefficients,
    prbs,
    prbs_variance_gain,
    variance_gain,
    white_noise,
    wind_disturbance,
    wind_filter,
)

TS = 0.01  # the sample period of the coefficients printed in 000 Table 1 [s]


def continuous(kind, Tf=None):
    """The continuous F(s) of 000 Table 1."""
    if kind == "none":
        return control.tf([1.0], [1.0])
    if kind == "first":
        return control.tf([1.0, 0.0], [5.0, 1.0])
    if kind == "second":
        return control.tf([1.0, 0.0], [1.0, 2.0, 1.0])
    return control.tf([Tf**2, 0.0, 0.0], np.polynomial.polynomial.polypow([1.0, Tf], 4)[::-1])


def coefficients_zinv(H):
    """(b, a) of a discrete SISO TF in powers of z^-1, a[0] = 1, equal lengths."""
    num = np.asarray(H.num[0][0], float)
    den = np.asarray(H.den[0][0], float)
    b = np.concatenate([np.zeros(len(den) - len(num)), num]) / den[0]
    return b, den / den[0]


CASES = [("none", None), ("first", None), ("second", None), ("fourth", 1.0), ("fourth", 2.0)]


# ------------------------------------------------------------------ filters, 000 Table 1


def test_filter_kinds():
    assert FILTER_KINDS == ("none", "first", "second", "fourth")


@pytest.mark.parametrize("Ts", [0.01, 0.007, 0.05])
@pytest.mark.parametrize("kind,Tf", CASES + [("fourth", 0.3)])
def test_closed_form_equals_control_zoh(kind, Tf, Ts):
    # wind_filter is the exact ZOH equivalent: agrees with python-control's sample_system
    H = wind_filter(kind, Ts, Tf)
    Hz = control.sample_system(continuous(kind, Tf), Ts, method="zoh")
    if kind == "none":  # control returns (1 - z^-1)/(1 - z^-1) for a static gain
        assert H(np.exp(0.3j)) == pytest.approx(1.0) and Hz(np.exp(0.3j)) == pytest.approx(1.0)
        return
    b, a = coefficients_zinv(H)
    bz, az = coefficients_zinv(Hz)
    assert b.shape == bz.shape and a.shape == az.shape
    scale = np.max(np.abs(b))
    # python-control's numerator comes out of ss2tf as differences of O(1) polynomial coefficients, so
    # it is exact only to a few eps of the denominator's scale: 64 eps (numpy 2.4.6 differs by 50 eps
    # where the numerator is 6e-6, fourth order, T_f 2 s, Ts 0.007 s)
    np.testing.assert_allclose(b, bz, rtol=0, atol=1e-9 * scale + 64 * np.finfo(float).eps * np.max(np.abs(az)))
    np.testing.assert_allclose(a, az, rtol=0, atol=1e-9)
    assert H.dt == Ts


def test_signal_names():
    H = wind_filter("second", TS)
    assert H.input_labels == ["noise"] and H.output_labels == ["wind"]


def test_first_order_table1():
    # 000 Table 1: 0.2 (1 - z^-1) / (1 - 0.998 z^-1), biproper (no delay)
    b, a = coefficients_zinv(wind_filter("first", TS))
    assert len(b) == len(a) == 2
    np.testing.assert_allclose(b, [0.2, -0.2], rtol=1e-14)
    assert round(-a[1], 3) == 0.998
    assert a[1] == pytest.approx(-math.exp(-TS / 5.0), rel=1e-14)
    H = wind_filter("first", TS)
    assert len(H.num[0][0]) == len(H.den[0][0])  # biproper


def test_second_order_table1():
    # 000 Table 1: 0.0099 (1 - z^-1) / (1 - 0.99 z^-1)^2; the exact ZOH has one more z^-1
    b, a = coefficients_zinv(wind_filter("second", TS))
    assert b[0] == 0.0  # the one-sample delay the table leaves out
    gain = b[1]
    np.testing.assert_allclose(b[1:], gain * np.array([1.0, -1.0]), rtol=1e-14)
    assert round(gain, 4) == 0.0099
    assert gain == pytest.approx(TS * math.exp(-TS), rel=1e-14)
    poles = np.roots(a)
    np.testing.assert_allclose(poles, [math.exp(-TS)] * 2, atol=1e-7)  # double root
    assert round(float(np.mean(poles).real), 2) == 0.99
    np.testing.assert_allclose(a, np.polymul([1, -math.exp(-TS)], [1, -math.exp(-TS)]), rtol=1e-14)


@pytest.mark.parametrize("Tf", [1.0, 2.0])
def test_fourth_order_table1(Tf):
    # 000 Table 1: K_f z^-1 (1 + b_f z^-1)(1 - z^-1)^2 / (1 - a_f z^-1)^4 (z^-1 left out there)
    K, bf, af = fourth_order_coefficients(TS, Tf)
    assert af == pytest.approx(math.exp(-TS / Tf), rel=1e-15)
    assert 0 < bf < 1 and K > 0
    b_table = np.concatenate([[0.0], K * np.polymul([1.0, bf], np.polymul([1.0, -1.0], [1.0, -1.0]))])
    a_table = np.polymul(np.polymul([1, -af], [1, -af]), np.polymul([1, -af], [1, -af]))
    b, a = filter_coefficients("fourth", TS, Tf)
    np.testing.assert_allclose(b, b_table, rtol=0, atol=1e-9 * np.max(np.abs(b)))
    np.testing.assert_allclose(a, a_table, rtol=0, atol=1e-14)
    # the same against python-control's numerical ZOH (independent of our closed form)
    bz, az = coefficients_zinv(control.sample_system(continuous("fourth", Tf), TS, method="zoh"))
    np.testing.assert_allclose(bz, b_table, rtol=0, atol=1e-9 * np.max(np.abs(b)))
    # the table form built from (K_f, b_f, a_f), evaluated factored, matches the exact
    # ZOH (the sections of filter_sos) pointwise from 0.01 Hz to Nyquist; the residual
    # ~1e-9 at 0.01 Hz is the ZOH's second zero at z = 1 + (Ts/Tf)^5/180
    f = np.logspace(-2, np.log10(0.5 / TS) - 0.01, 60)
    w = np.exp(-2j * np.pi * f * TS)  # z^-1
    one_minus_w = -np.expm1(-2j * np.pi * f * TS)
    resp_t = K * w * (1 + bf * w) * one_minus_w**2 / (1 - af * w) ** 4
    resp = scipy.signal.freqz_sos(wind.filter_sos("fourth", TS, Tf), worN=2 * np.pi * f * TS)[1]
    np.testing.assert_allclose(resp, resp_t, rtol=1e-8)


@pytest.mark.parametrize("Tf", [1.0, 2.0])
def test_fourth_order_double_zero_at_one(Tf):
    # the numerator is z^-1 (1 - z^-1) * quadratic, and that quadratic has its other
    # root near -b_f and one at z = 1 up to the ZOH offset (Ts/Tf)^5/180 (~6e-13):
    # deflate (1 - z^-1) by exact synthetic division instead of rooting the near-double root
    K, bf, af = fourth_order_coefficients(TS, Tf)
    b, _ = filter_coefficients("fourth", TS, Tf)
    num = np.trim_zeros(np.asarray(b), "f")  # cubic in z: (z - 1) * q(z)
    q, rem = np.polydiv(num, [1.0, -1.0])
    assert abs(rem[-1]) <= 1e-13 * np.max(np.abs(num))  # one exact zero at z = 1 (F(0) = 0)
    assert abs(np.polyval(q, 1.0)) <= 1e-9 * np.max(np.abs(q))  # the second one to ~1e-9
    roots = np.sort(np.roots(q).real)
    np.testing.assert_allclose(roots, [-bf, 1.0], atol=1e-9)
    assert q[0] == pytest.approx(K, rel=1e-12)
    # K_f = h[1], the first non-zero impulse-response sample (h[0] = 0: the delay)
    _, a = filter_coefficients("fourth", TS, Tf)
    h = scipy.signal.lfilter(b, a, np.eye(1, 5).ravel())
    assert h[0] == 0.0 and h[1] == pytest.approx(K, rel=1e-14)


def test_fourth_order_coefficients_analytic():
    # closed form: K_f = a x^2 (3 - x)/6, b_f = a^2 (3 + x)/(3 - x), x = Ts/Tf
    x = TS / 1.0
    a = math.exp(-x)
    K, bf, af = fourth_order_coefficients(TS, 1.0)
    assert (K, bf, af) == pytest.approx((a * x * x * (3 - x) / 6, a * a * (3 + x) / (3 - x), a), rel=1e-15)
    assert round(bf, 4) == 0.9868 and round(af, 4) == 0.99


@pytest.mark.parametrize("kind,Tf", [c for c in CASES if c[0] != "none"])
def test_dc_gain_zero(kind, Tf):
    # all three filters have zeros at s = 0 (000 Table 1) -> H(1) = 0
    H = wind_filter(kind, TS, Tf)
    f = np.logspace(-2, 1, 40)
    peak = np.max(np.abs(H(np.exp(2j * np.pi * f * TS))))
    assert abs(H(1.0)) <= 1e-12 * peak


def test_no_filter_is_unity():
    H = wind_filter("none", 0.02)
    assert H(np.exp(0.3j)) == pytest.approx(1.0)
    assert H.dt == 0.02


@pytest.mark.parametrize("Ts", [0.01, 0.007])
@pytest.mark.parametrize("kind,Tf", CASES)
def test_low_frequency_response_matches_continuous(kind, Tf, Ts):
    # ZOH equivalent matches F(j w) at 0.1 Hz within 1 % (complex)
    w = 2 * np.pi * 0.1
    Hd = wind_filter(kind, Ts, Tf)(np.exp(1j * w * Ts))
    Fc = continuous(kind, Tf)(1j * w)
    assert abs(Hd - Fc) <= 0.01 * abs(Fc)


def cascade(kind, Tf):
    """F(s) as a series of first-order state-space sections (well conditioned)."""

    def lag(T):
        return control.tf2ss(control.tf([1.0], [T, 1.0]))

    def washout(T, gain=1.0):
        return control.tf2ss(control.tf([gain * T, 0.0], [T, 1.0]))

    if kind == "first":
        return washout(5.0, 0.2)
    if kind == "second":
        return control.series(washout(1.0), lag(1.0))
    return control.series(washout(Tf), washout(Tf), lag(Tf), lag(Tf))


@pytest.mark.parametrize("kind,Tf", CASES)
def test_variance_gain(kind, Tf):
    # sum h^2 equals the stationary output variance from the discrete Lyapunov equation
    # of the ZOH of a cascade realisation (the companion form is too ill-conditioned)
    if kind == "none":
        assert variance_gain(kind, TS) == 1.0
        return
    S = control.sample_system(cascade(kind, Tf), TS, method="zoh")
    P = scipy.linalg.solve_discrete_lyapunov(S.A, S.B @ S.B.T)
    expected = float((S.C @ P @ S.C.T + S.D @ S.D.T)[0, 0])
    assert variance_gain(kind, TS, Tf) == pytest.approx(expected, rel=1e-8)


def test_variance_gain_first_order_analytic():
    # h = 0.2, 0.2 a^(k-1) (a - 1): sum h^2 = 0.08 / (1 + a)
    a = math.exp(-TS / 5)
    assert variance_gain("first", TS) == pytest.approx(0.08 / (1 + a), rel=1e-12)


@pytest.mark.parametrize("kind,Tf", CASES)
def test_sections_equal_polynomial_form(kind, Tf):
    sos = wind.filter_sos(kind, TS, Tf)
    b, a = np.ones(1), np.ones(1)
    for row in sos:
        b, a = np.convolve(b, row[:3]), np.convolve(a, row[3:])  # keeps leading zeros
    b0, a0 = filter_coefficients(kind, TS, Tf)
    n = len(a0)
    np.testing.assert_allclose(b[:n], b0, rtol=0, atol=1e-14 * np.max(np.abs(b0)))
    np.testing.assert_allclose(a[:n], a0, rtol=0, atol=1e-14)
    assert not np.any(b[n:]) and not np.any(a[n:])


def test_sections_accurate_at_fast_sampling():
    # exact-arithmetic recursion (Decimal, 40 digits) of the 4th-order filter at Ts = 1 ms,
    # Tf = 2 s (poles 0.9995): the sections stay at rounding level
    from decimal import Decimal, getcontext

    getcontext().prec = 40
    Ts, Tf, n = 0.001, 2.0, 3000
    x = np.random.default_rng(0).standard_normal(n)
    xx = Decimal(Ts) / Decimal(Tf)
    p = (-xx).exp()
    c = [xx * xx * (3 - xx) / 6, -2 * p * xx**3 / 3, -p * p * xx * xx * (3 + xx) / 6]
    b = [Decimal(0), p * c[0], p * (c[1] - c[0]), p * (c[2] - c[1]), -p * c[2]]
    a = [Decimal(1), -4 * p, 6 * p * p, -4 * p**3, p**4]
    xd = [Decimal(float(v)) for v in x]
    y = []
    for k in range(n):
        acc = sum(b[i] * xd[k - i] for i in range(5) if k >= i)
        y.append(acc - sum(a[i] * y[k - i] for i in range(1, 5) if k >= i))
    ref = np.array([float(v) for v in y])
    out = scipy.signal.sosfilt(wind.filter_sos("fourth", Ts, Tf), x)
    assert np.max(np.abs(out - ref)) <= 1e-11 * np.max(np.abs(ref))


@pytest.mark.parametrize(
    "call,match",
    [
        (
            lambda: wind_filter("third", TS),
            r"^wind_filter: kind 'third' unknown \(known: none, first, second, fourth\)$",
        ),
        (lambda: wind_filter(2, TS), r"kind 2 unknown"),
        (lambda: wind_filter("fourth", TS), r"^wind_filter: the 'fourth' filter needs Tf"),
        (lambda: wind_filter("fourth", TS, 0.0), r"^wind_filter: Tf = 0.0"),
        (lambda: wind_filter("fourth", TS, float("inf")), r"^wind_filter: Tf = inf"),
        (lambda: wind_filter("second", TS, 1.0), r"^wind_filter: Tf is used only by the 'fourth' filter"),
        (lambda: wind_filter("first", 0.0), r"^wind_filter: Ts = 0.0"),
        (lambda: wind_filter("first", float("nan")), r"^wind_filter: Ts = nan"),
        (lambda: wind_filter("first", -0.01), r"^wind_filter: Ts = -0.01"),
        (lambda: wind_filter("first", "fast"), r"^wind_filter: Ts = 'fast' is not a number"),
        (lambda: fourth_order_coefficients(TS, -1.0), r"^fourth_order_coefficients: Tf = -1.0"),
        (lambda: variance_gain("third", TS), r"^variance_gain: kind 'third' unknown"),
    ],
)
def test_filter_errors(call, match):
    with pytest.raises(ParameterError, match=match) as info:
        call()
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ generators, 000 section 3


def test_white_noise_statistics_and_determinism():
    x = white_noise(200_000, std=0.3, rng=np.random.default_rng(1))
    # std of the sample std ~ std / sqrt(2 n) = 0.16 % -> 1 % is > 6 sigma
    assert np.std(x) == pytest.approx(0.3, rel=0.01)
    assert abs(np.mean(x)) < 5 * 0.3 / math.sqrt(len(x))
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 5 / math.sqrt(len(x))
    np.testing.assert_array_equal(x, white_noise(200_000, std=0.3, rng=np.random.default_rng(1)))
    assert white_noise(0, std=1.0, rng=np.random.default_rng(1)).shape == (0,)


def transitions(x):
    return np.flatnonzero(np.diff(x)) + 1


@pytest.mark.parametrize("clock", [1, 3, 50])
def test_prbs_levels_and_hold(clock):
    amp = 0.7
    for seed in range(5):
        x = prbs(5000, amplitude=amp, clock=clock, rng=np.random.default_rng(seed))
        assert x.shape == (5000,)
        assert set(np.unique(x)) == {-amp, amp}  # exactly +-amplitude
        t = transitions(x)
        # level changes only on the grid of bit boundaries, `clock` samples apart
        assert np.all(np.diff(t) % clock == 0)
        assert 1 <= t[0] <= 23 * clock
        # runs of an m-sequence are at most L bits (L = 23)
        assert np.max(np.diff(t)) <= 23 * clock


@pytest.mark.parametrize("L", [7, 15])
def test_prbs_period_is_maximal(L):
    N = 2**L - 1
    clock = 2
    x = prbs(3 * N * clock, amplitude=1.0, clock=clock, rng=np.random.default_rng(4), register_length=L)
    P = N * clock
    np.testing.assert_array_equal(x[P:], x[:-P])  # period N clock samples
    primes = [p for p in range(2, N + 1) if N % p == 0 and all(p % q for q in range(2, int(p**0.5) + 1))]
    for p in primes:  # and no shorter period (any shorter one divides N bits)
        Pp = N // p * clock
        assert not np.array_equal(x[Pp:], x[:-Pp])
    # balance of an m-sequence: 2^(L-1) ones (-1) and 2^(L-1) - 1 zeros (+1) per period
    assert np.sum(x[:P] < 0) == 2 ** (L - 1) * clock
    assert np.sum(x[:P] > 0) == (2 ** (L - 1) - 1) * clock


def _gf2_power(M, e):
    R = np.eye(len(M), dtype=np.int64)
    B = M.copy()
    while e:
        if e & 1:
            R = R @ B % 2
        B = B @ B % 2
        e >>= 1
    return R


def _prime_factors(n):
    out, p = set(), 2
    while p * p <= n:
        while n % p == 0:
            out.add(p)
            n //= p
        p += 1
    if n > 1:
        out.add(n)
    return sorted(out)


@pytest.mark.parametrize("L,k", sorted(PRBS_TAPS.items()))
def test_prbs_taps_are_primitive(L, k):
    # s[n] = s[n-k] ^ s[n-L]: the companion matrix has multiplicative order 2^L - 1 over GF(2)
    M = np.zeros((L, L), dtype=np.int64)  # state (s[n-L], ..., s[n-1]) -> next state
    M[np.arange(L - 1), np.arange(1, L)] = 1
    M[L - 1, 0] = 1
    M[L - 1, L - k] = 1
    N = 2**L - 1
    assert np.array_equal(_gf2_power(M, N), np.eye(L, dtype=np.int64))
    for p in _prime_factors(N):
        assert not np.array_equal(_gf2_power(M, N // p), np.eye(L, dtype=np.int64))


def test_prbs_default_recurrence():
    # the default register: PRBS23, x^23 + x^18 + 1 (period 2^23 - 1 bits)
    assert wind.PRBS_REGISTER_LENGTH == 23 and PRBS_TAPS[23] == 18
    x = prbs(4000, amplitude=1.0, clock=1, rng=np.random.default_rng(9))
    s = (x < 0).astype(int)
    np.testing.assert_array_equal(s[23:], s[5:-18] ^ s[:-23])


def test_prbs_start_phase_random_and_deterministic():
    a = prbs(2000, amplitude=1.0, clock=7, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(a, prbs(2000, amplitude=1.0, clock=7, rng=np.random.default_rng(1)))
    starts = {tuple(prbs(200, amplitude=1.0, clock=7, rng=np.random.default_rng(s))) for s in range(10)}
    assert len(starts) == 10
    offsets = {transitions(prbs(400, amplitude=1.0, clock=7, rng=np.random.default_rng(s)))[0] for s in range(40)}
    assert len(offsets) > 3  # the sub-bit phase varies too


@pytest.mark.parametrize(
    "kind,Tf,clock", [("fourth", 0.05, 3), ("second", None, 2), ("none", None, 4), ("first", None, 1)]
)
def test_prbs_variance_gain_exact_over_a_period(kind, Tf, clock):
    # deterministic reference: the steady-state time average over one full period (L = 7)
    # equals the expectation over the random phase, also when h outlasts the period
    L, Ts = 7, 0.01
    P = (2**L - 1) * clock
    x = prbs(300 * P, amplitude=1.0, clock=clock, rng=np.random.default_rng(0), register_length=L)
    y = scipy.signal.sosfilt(wind.filter_sos(kind, Ts, Tf), x)[-P:]  # transient gone (< exp(-70))
    expected = prbs_variance_gain(kind, Ts, Tf, clock=clock, register_length=L)
    assert np.mean(y**2) == pytest.approx(expected, rel=1e-9)


def test_generator_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(ParameterError, match=r"^prbs: clock = 0 must be an integer >= 1$"):
        prbs(10, amplitude=1.0, clock=0, rng=rng)
    with pytest.raises(ParameterError, match=r"^prbs: register_length 8 unsupported"):
        prbs(10, amplitude=1.0, clock=1, rng=rng, register_length=8)
    with pytest.raises(ParameterError, match=r"^prbs: rng must be a numpy.random.Generator"):
        prbs(10, amplitude=1.0, clock=1, rng=0)
    with pytest.raises(ParameterError, match=r"^white_noise: std = -1.0"):
        white_noise(10, std=-1.0, rng=rng)
    with pytest.raises(ParameterError, match=r"^white_noise: n = 2.5"):
        white_noise(2.5, std=1.0, rng=rng)


# ------------------------------------------------------------------ scenarios, 000 section 4 / 001 III.A


def test_scenario_table():
    assert sorted(SCENARIOS) == [1, 2, 3, 4]
    s1, s2, s3, s4 = (SCENARIOS[i] for i in (1, 2, 3, 4))
    assert (s1.generator, s1.filter, s1.rms) == ("none", "none", 0.0)  # (1) no noise
    assert (s2.generator, s2.filter, s2.Tf) == ("white", "fourth", 1.0)  # (2) 4th order, Tf = 1 s
    assert (s3.generator, s3.filter, s3.Tf) == ("white", "second", None)  # (3) 2nd order
    assert (s4.generator, s4.filter, s4.Tf) == ("prbs", "fourth", 2.0)  # (4) PRBS, 4th order, Tf = 2 s
    assert s4.clock == wind.PRBS_CLOCK == 0.5
    assert [SCENARIOS[i].rms for i in (1, 2, 3, 4)] == [0.0, 0.004, 0.008, 0.008]  # our choice
    assert all(SCENARIOS[i].number == i for i in SCENARIOS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s2.rms = 1.0  # frozen


def test_scenario_1_is_zero():
    x = wind_disturbance(1, 500, TS, seed=3)
    assert x.shape == (500,) and not np.any(x)
    with pytest.raises(ParameterError, match=r"^wind_disturbance: scenario 1 has no wind generator"):
        wind_disturbance(1, 10, TS, seed=3, rms=0.01)


def _mean_square_sigma(h, n):
    """Relative std of the mean square of n samples of Gaussian noise coloured by h."""
    R = np.correlate(h, h, "full")
    return math.sqrt(2.0 * np.sum((R / R.max()) ** 2) / n)


@pytest.mark.parametrize("number", [2, 3])
def test_white_scenarios_rms(number):
    # expected RMS = the scenario's default; tolerance from the mean-square variance 2 sum rho^2 / n
    sc = SCENARIOS[number]
    n = 400_000
    x = wind_disturbance(number, n, TS, seed=11)
    sigma = _mean_square_sigma(np.asarray(wind._impulse_response(sc.filter, TS, sc.Tf)), n)
    assert abs(np.mean(x**2) / sc.rms**2 - 1) < 5 * sigma
    assert abs(np.mean(x)) < 5 * sc.rms * math.sqrt(sigma)  # zero-mean (zero DC gain)


def test_prbs_scenario_rms():
    # scenario 4: PRBS through the 4th-order filter; averaged over records of 1000 s
    sc = SCENARIOS[4]
    n = 100_000
    ms = [np.mean(wind_disturbance(4, n, TS, seed=s) ** 2) / sc.rms**2 for s in range(8)]
    clock = round(sc.clock / TS)
    h = scipy.signal.fftconvolve(np.asarray(wind._impulse_response("fourth", TS, 2.0)), np.ones(clock))
    sigma = _mean_square_sigma(h, n) / math.sqrt(len(ms))  # Gaussian approximation
    assert abs(np.mean(ms) - 1) < 5 * sigma


def test_rms_override_scales():
    a = wind_disturbance(2, 3000, TS, seed=5)
    b = wind_disturbance(2, 3000, TS, seed=5, rms=0.012)
    np.testing.assert_allclose(b, a * 3.0, rtol=0, atol=1e-13 * 0.012)
    assert not np.any(wind_disturbance(3, 100, TS, seed=5, rms=0.0))


@pytest.mark.parametrize("number", [2, 3, 4])
def test_determinism_and_prefix(number):
    a = wind_disturbance(number, 4000, TS, seed=7)
    np.testing.assert_array_equal(a, wind_disturbance(number, 4000, TS, seed=7))
    np.testing.assert_array_equal(a[:1000], wind_disturbance(number, 1000, TS, seed=7))  # longer extends shorter
    assert not np.allclose(a, wind_disturbance(number, 4000, TS, seed=8))


def test_different_scenarios_different_streams():
    # the stream is default_rng([seed, scenario]): with the same seed and the same
    # generator and filter, scenario numbers 2 and 3 still give independent records
    n = 100_000
    x3 = wind_disturbance(3, n, TS, seed=7)
    as2 = wind_disturbance(WindScenario(2, "white", "second", None, 0.008, "scenario 3 renumbered"), n, TS, seed=7)
    assert abs(np.corrcoef(as2, x3)[0, 1]) < 0.15
    x2 = wind_disturbance(2, n, TS, seed=7)
    assert abs(np.corrcoef(x2, x3)[0, 1]) < 0.15
    x4 = wind_disturbance(4, n, TS, seed=7)
    assert abs(np.corrcoef(x2, x4)[0, 1]) < 0.15


def test_stationary_from_the_first_sample():
    # the warm-up puts the record in the filter's stationary state: the RMS over the first
    # 0.5 s (across many seeds) equals the expected one
    sc = SCENARIOS[2]
    first = np.array([wind_disturbance(2, 50, TS, seed=s)[[0, 49]] for s in range(400)])
    ms = np.mean(first**2, axis=0) / sc.rms**2
    # 400 Gaussian samples: std of the mean square ~ sqrt(2/400) = 7 %
    np.testing.assert_allclose(ms, 1.0, atol=0.3)


def test_other_sample_periods():
    x = wind_disturbance(4, 30_000, 0.007, seed=2)
    assert x.shape == (30_000,) and np.all(np.isfinite(x))
    assert 0.3 * 0.008 < np.sqrt(np.mean(x**2)) < 3 * 0.008


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(scenario=5), r"^wind_disturbance: scenario 5 unknown \(known: 1, 2, 3, 4\)$"),
        (dict(scenario="2"), r"^wind_disturbance: scenario '2' unknown"),
        (dict(scenario=True), r"^wind_disturbance: scenario True unknown"),
        (dict(n=-1), r"^wind_disturbance: n = -1 must be an integer >= 0$"),
        (dict(Ts=0.0), r"^wind_disturbance: Ts = 0.0"),
        (dict(seed=-3), r"^wind_disturbance: seed = -3 must be an integer >= 0$"),
        (dict(seed=None), r"^wind_disturbance: seed = None"),
        (dict(rms=-0.1), r"^wind_disturbance: rms = -0.1 must be finite and >= 0$"),
        (dict(rms=float("nan")), r"^wind_disturbance: rms = nan"),
    ],
)
def test_wind_disturbance_errors(kwargs, match):
    args = dict(scenario=2, n=10, Ts=TS, seed=1) | kwargs
    with pytest.raises(ParameterError, match=match) as info:
        wind_disturbance(args.pop("scenario"), args.pop("n"), args.pop("Ts"), **args)
    assert "\n" not in str(info.value)


def test_scenario_validation():
    with pytest.raises(ParameterError, match=r"generator 'gust' unknown"):
        WindScenario(5, "gust", "second", None, 0.01, "x")
    with pytest.raises(ParameterError, match=r"kind 'third' unknown"):
        WindScenario(5, "white", "third", None, 0.01, "x")
    with pytest.raises(ParameterError, match=r"needs Tf"):
        WindScenario(5, "white", "fourth", None, 0.01, "x")
    with pytest.raises(ParameterError, match=r"clock is used only by the 'prbs' generator"):
        WindScenario(5, "white", "second", None, 0.01, "x", clock=1.0)
    assert WindScenario(5, "prbs", "second", None, 0.01, "x").clock == wind.PRBS_CLOCK
