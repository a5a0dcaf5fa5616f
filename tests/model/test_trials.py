"""Tests of the trials and their disturbance signals (steerfeel.trials).

References:

* Niu & Cole (2024), section 3.2 and Table 1: trial 1 column-torque
  disturbance only, trail 0; trial 2 random target path, trail 0; trial 3 as
  trial 2 with trail d (0.03 m, issue 2); 300 s; filters
  H_fT(s) = w_T/(s + w_T), w_T = 2 pi 10 rad/s and the band-pass H_fr with
  40 dB/decade slopes (issue 2: two Butterworth pairs, w_l = 0.05, w_h = 1 rad/s);
  trials 4, 5: trial-3 variants with the target-path std x0.5 and x1.5
  (paper section 4.5, issue 2).
* The ZOH equivalent of a strictly proper H(s) with simple poles p_i,
  computed here independently of the library by partial fractions:
  H(s)/s = H(0)/s + sum_i r_i/(s - p_i), r_i = num(p_i)/(p_i den'(p_i)), so
  H_zoh(z) = (1 - z^-1) Z{H(s)/s} = H(0) + sum_i r_i (z - 1)/(z - exp(p_i dt))
  (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*, section 6.3.2),
  cross-checked with python-control ``c2d(..., 'zoh')`` in state-space form.
* Spectrum of a discrete process y = std H(z) w, w unit white noise per sample:
  one-sided PSD per Hz S(f) = 2 dt std^2 |H(exp(j 2 pi f dt))|^2, estimated with
  scipy.signal.welch (Hann, 50 % overlap); with K segments each bin has a relative
  standard deviation of about sqrt(1.06 / K) (Welch 1967).
"""

import math

import control
import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.signal

import steerfeel as sf
from steerfeel.simulation import simulate
from steerfeel.trials import OMEGA_H, OMEGA_L, OMEGA_T, path_filter, torque_filter

DT = 0.01
KEY = {1: "T_d", 2: "r", 3: "r", 4: "r", 5: "r"}


def zoh_partial_fractions(num, den, dt, z):
    """ZOH equivalent of num/den evaluated at z (formula in the module docstring)."""
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    poles = np.roots(den)
    res = np.polyval(num, poles) / (poles * np.polyval(np.polyder(den), poles))
    h0 = np.polyval(num, 0.0) / np.polyval(den, 0.0)
    z = np.atleast_1d(np.asarray(z, complex))
    return h0 + np.sum(res[None, :] * (z[:, None] - 1.0) / (z[:, None] - np.exp(poles * dt)[None, :]), axis=1)


def filter_response(f, z):
    """Frequency response C (zI - A)^-1 B of a library discrete filter dict at points z."""
    n = f["A"].shape[0]
    return np.array([(f["C"] @ np.linalg.solve(zz * np.eye(n) - f["A"], f["B"]))[0, 0] for zz in np.atleast_1d(z)])


def c2d_ss_response(num, den, dt, z):
    """python-control ZOH (state-space route) evaluated at z.

    The transfer-function form is avoided on purpose: the path filter's discrete
    poles cluster at z = 0.99965, where evaluating expanded polynomials loses about
    five digits (control.c2d(tf, ...)(z) is off by 6e-6 at w_l).
    """
    sys = control.c2d(control.ss(control.tf(list(num), list(den))), dt, "zoh")
    A, B, C, D = (np.asarray(M) for M in control.ssdata(sys))
    n = A.shape[0]
    return np.array([(C @ np.linalg.solve(zz * np.eye(n) - A, B) + D)[0, 0] for zz in np.atleast_1d(z)])


def trial_filter(n):
    tr = sf.trial(n)
    (f,) = tr.discrete_filters()
    num, den = torque_filter() if f["input"] == "T_d" else path_filter()
    return tr, f, num, den


# ----------------------------------------------------------------------------
# the trials of Table 1
# ----------------------------------------------------------------------------
def test_trial_table():
    """Trail, excited disturbance, duration and windows of trials 1-5 (paper Table 1, issue 2)."""
    expect_d = {1: 0.0, 2: 0.0, 3: 0.03, 4: 0.03, 5: 0.03}
    for n in range(1, 6):
        tr = sf.trial(n)
        assert tr.number == n and tr.d == expect_d[n] and tr.dt == DT
        assert tr.duration == 300.0 and tr.n_samples == 30_000
        assert [d.input for d in tr.disturbances] == [KEY[n]]
        assert tr.windows == {"discard": (0.0, 60.0), "identification": (60.0, 240.0), "validation": (240.0, 300.0)}
    assert sf.trial(4).std("r") == pytest.approx(0.5 * sf.trial(3).std("r"), rel=1e-15)
    assert sf.trial(5).std("r") == pytest.approx(1.5 * sf.trial(3).std("r"), rel=1e-15)
    assert sf.trial(2).std("r") == sf.trial(3).std("r")
    assert sf.trial(1).std("r") == 0.0 and sf.trial(2).std("T_d") == 0.0
    with pytest.raises(sf.ParameterError):
        sf.trial(6)


# ----------------------------------------------------------------------------
# discrete filters = ZOH equivalents
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2])
def test_discrete_filter_is_zoh_equivalent(n):
    """Each discrete filter equals the ZOH equivalent of its continuous filter, computed by
    partial fractions and by python-control c2d, over 0.001 rad/s .. Nyquist (1e-9 relative,
    1e-12 absolute against the unit passband gain: the partial-fraction sum cancels to 1e-8 near
    Nyquist for the path filter)."""
    tr, f, num, den = trial_filter(n)
    w = np.logspace(-3, np.log10(math.pi / DT * 0.999), 200)
    z = np.exp(1j * w * DT)
    Hf = filter_response(f, z)
    Hpf = zoh_partial_fractions(num, den, DT, z)
    Hc2d = c2d_ss_response(num, den, DT, z)
    np.testing.assert_allclose(Hf, Hpf, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Hf, Hc2d, rtol=1e-9, atol=1e-12)


def test_torque_filter_gain_at_corner_is_zoh_not_continuous():
    """H_fT at its corner 10 Hz with dt = 0.01 s: continuous |H| = 1/sqrt(2) = 0.70711, the ZOH
    equivalent (1 - a)/(z - a), a = exp(-w_T dt), gives 0.71864; the filter must give the latter."""
    tr, f, num, den = trial_filter(1)
    zc = np.exp(1j * OMEGA_T * DT)
    a = math.exp(-OMEGA_T * DT)
    h_zoh = abs((1 - a) / (zc - a))
    h_filter = abs(filter_response(f, zc)[0])
    h_cont = abs(control.tf(list(num), list(den))(1j * OMEGA_T))
    assert h_cont == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert h_zoh == pytest.approx(0.718640, abs=1e-6)
    assert h_filter == pytest.approx(h_zoh, rel=1e-12)
    assert abs(h_filter - h_cont) / h_cont > 0.01
    # unit gain in the passband: DC gain 1
    assert abs(filter_response(f, 1.0)[0]) == pytest.approx(1.0, rel=1e-12)


def test_path_filter_gain_at_corners_is_zoh():
    """H_fr at w_l = 0.05 and w_h = 1 rad/s equals its ZOH equivalent to 1e-10; at w_h the ZOH
    value (0.7071016) differs measurably from the continuous one (0.7071046, 4e-6 relative)."""
    tr, f, num, den = trial_filter(2)
    Hc = control.tf(list(num), list(den))
    for w, differs in ((OMEGA_L, False), (OMEGA_H, True)):
        zc = np.exp(1j * w * DT)
        h_filter = abs(filter_response(f, zc)[0])
        h_zoh = abs(zoh_partial_fractions(num, den, DT, zc)[0])
        h_cont = abs(Hc(1j * w))
        assert h_filter == pytest.approx(h_zoh, rel=1e-10)
        assert h_cont == pytest.approx(1 / math.sqrt(2), rel=1e-4)  # Butterworth corners
        if differs:
            assert abs(h_filter - h_cont) / h_cont > 1e-6
            assert abs(h_filter - h_cont) > 1e3 * abs(h_filter - h_zoh)


@pytest.mark.parametrize("n", [1, 2, 4, 5])
def test_design_rms(n):
    """design_rms = std sqrt(C P C') with P the stationary covariance of an independent ZOH
    realisation (python-control c2d, scipy discrete Lyapunov)."""
    tr, f, num, den = trial_filter(n)
    sys = control.c2d(control.ss(control.tf(list(num), list(den))), DT, "zoh")
    A, B, C, _ = (np.asarray(M) for M in control.ssdata(sys))
    P = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    expected = f["std"] * math.sqrt((C @ P @ C.T)[0, 0])
    assert tr.design_rms()[KEY[n]] == pytest.approx(expected, rel=1e-8)


# ----------------------------------------------------------------------------
# realised signals
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rms_of_one_realisation(n, seed):
    """RMS of r / T_d over one 300 s realisation within 15 % of the design value."""
    tr = sf.trial(n)
    sig = tr.disturbance_signals(seed)
    assert sig[KEY[n]].shape == (30_000,)
    rms = math.sqrt(np.mean(sig[KEY[n]] ** 2))
    assert rms == pytest.approx(tr.design_rms()[KEY[n]], rel=0.15)
    other = "r" if KEY[n] == "T_d" else "T_d"
    assert np.all(sig[other] == 0.0) and np.all(sig["F_y"] == 0.0) and np.all(sig["M_z"] == 0.0)


def _long(n):
    tr = sf.trial(n)
    return tr, tr.disturbance_signals(2024, n_samples=2_000_000)[KEY[n]]  # 20,000 s


@pytest.mark.parametrize("n", [1, 2])
def test_rms_and_spectrum_of_long_realisation(n):
    """Over 20,000 s: RMS within 3 % of design; Welch PSD matches 2 dt std^2 |H_zoh|^2.

    Bins where the theoretical PSD exceeds 1e-3 of its peak (DC bin excluded) are compared:
    with K ~ 243 segments each bin scatters by ~6.6 % (module docstring), so the median
    ratio must be within 4 % of 1 and 90 % of the bins within 15 % (about 2.3 sigma).
    """
    tr, d = _long(n)
    f = tr.discrete_filters()[0]
    num, den = torque_filter() if n == 1 else path_filter()
    assert math.sqrt(np.mean(d**2)) == pytest.approx(tr.design_rms()[KEY[n]], rel=0.03)
    freq, psd = scipy.signal.welch(d, fs=1.0 / DT, window="hann", nperseg=2**14)
    H = zoh_partial_fractions(num, den, DT, np.exp(2j * math.pi * freq * DT))
    theory = 2.0 * DT * f["std"] ** 2 * np.abs(H) ** 2
    mask = theory > 1e-3 * theory.max()
    mask[0] = False
    assert mask.sum() > 100
    ratio = psd[mask] / theory[mask]
    assert np.median(ratio) == pytest.approx(1.0, abs=0.04)
    assert np.percentile(np.abs(ratio - 1.0), 90) < 0.15
    # Parseval: the realised variance equals the integral of the theoretical PSD
    assert scipy.integrate.trapezoid(theory, freq) == pytest.approx(tr.design_rms()[KEY[n]] ** 2, rel=0.01)


@pytest.mark.parametrize("n", [1, 2])
def test_record_is_stationary_from_start(n):
    """The filter starts from a draw of its stationary distribution: over 400 seeds the sample
    variance of d(0) matches design_rms^2 (relative standard error sqrt(2/400) = 7 %)."""
    tr = sf.trial(n)
    d0 = np.array([tr.disturbance_signals(s, n_samples=2)[KEY[n]][0] for s in range(400)])
    assert np.mean(d0**2) == pytest.approx(tr.design_rms()[KEY[n]] ** 2, rel=0.25)


def test_same_seed_same_histories_across_drivers_and_trials():
    """Same seed -> identical disturbance histories for different drivers and for trials 2 and 3
    (trials 4, 5: the same history scaled by their std); different seeds differ."""
    p1 = sf.DriverParams()
    p2 = sf.DriverParams(c_a=5.0, k_r=8.0, q_e=1000.0, tau_vi=0.3)
    t2 = sf.trial(2, duration=60.0)
    t3 = sf.trial(3, duration=60.0)
    a = simulate(p1, t2, seed=17, driver="A")
    b = simulate(p2, t2, seed=17, driver="B")
    c = simulate(p2, t3, seed=17, driver="B")
    for name in ("r", "T_d"):
        np.testing.assert_array_equal(a[name], b[name])
        np.testing.assert_array_equal(a[name], c[name])
    assert np.std(a["r"]) > 0.1
    assert not np.allclose(a["theta_sw"], b["theta_sw"])  # different drivers really differ
    r3 = sf.trial(3).disturbance_signals(5)["r"]
    np.testing.assert_array_equal(sf.trial(2).disturbance_signals(5)["r"], r3)
    np.testing.assert_allclose(sf.trial(4).disturbance_signals(5)["r"], 0.5 * r3, rtol=1e-14, atol=0)
    np.testing.assert_allclose(sf.trial(5).disturbance_signals(5)["r"], 1.5 * r3, rtol=1e-14, atol=0)
    # trial 1 torque history with the same seed is identical across drivers as well
    t1 = sf.trial(1, duration=60.0)
    np.testing.assert_array_equal(simulate(p1, t1, seed=3)["T_d"], simulate(p2, t1, seed=3)["T_d"])
    # reproducible, and different seeds give different (uncorrelated) histories
    np.testing.assert_array_equal(sf.trial(1).disturbance_signals(8)["T_d"], sf.trial(1).disturbance_signals(8)["T_d"])
    x = sf.trial(1).disturbance_signals(8)["T_d"]
    y = sf.trial(1).disturbance_signals(9)["T_d"]
    assert abs(np.corrcoef(x, y)[0, 1]) < 0.05
    assert np.max(np.abs(r3 - sf.trial(3).disturbance_signals(6)["r"])) > 0.5 * np.std(r3)
