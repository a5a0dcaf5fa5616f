"""Tests of the frequency-domain views (steerfeel.frequency, identification.studies.frequency, plots).

References of the checks:

* Bendat & Piersol, *Random Data: Analysis and Measurement Procedures*, 4th
  ed., Wiley, 2010, chapter 9 (statistical errors of frequency-response
  estimates), section 9.2 (single-input/single-output model): the H1
  estimate ``G = G_xy / G_xx`` from ``n_d`` independent averages has the
  normalised random error of its gain ``eps[|G|] = sqrt(1 - g^2) / (|g|
  sqrt(2 n_d))`` and the standard deviation of its phase ``s[phi] = sqrt(1 -
  g^2) / (|g| sqrt(2 n_d))`` [rad], ``g^2`` the coherence; both are first-order
  results, good for errors up to about 0.2.  Other inputs uncorrelated with
  the measured one act as output noise in that model.  Here the averages are
  disjoint Hann-windowed segments (no overlap), so ``n_d`` is their number.
* python-control ``frequency_response`` (its own per-frequency solve of the
  discrete state space at ``z = exp(j w dt)``) and ``numpy.linalg.solve``.
* Loop algebra (Skogestad & Postlethwaite, *Multivariable Feedback Control*,
  2nd ed., 2005, section 2.2): with the loop broken at the lateral-error
  input, ``e/r = -1/(1 + L)``, ``y/r = L/(1 + L)``, and closing the cut visual
  channels again (a linear fractional transformation) gives the closed loop.
* Crossover and phase margin by an independent computation: ``|L|`` from
  ``numpy.linalg.solve`` on a grid, then bisection on ``|L| = 1``; ``PM =
  angle(L) + pi`` wrapped to ``[-pi, pi)`` (python-control's convention).
* Uncertainty propagation: JCGM 100:2008 (GUM) section 5.2 (first order,
  exact for a linear model, so the band collapses for zero covariance and
  its log-width scales exactly with the standard errors); JCGM 101:2008
  (Monte Carlo; for small errors it agrees with the first-order band).
* Box-Jenkins conventions: ``identification.estimator.boxjenkins`` (MATLAB ``bj``):
  ``BoxJenkinsResult.input_model`` (a python-control transfer function) and
  the steady-state response of ``BoxJenkinsResult.simulate`` to a sinusoid.
"""

import math

import control
import numpy as np
import pytest
import scipy.signal

import steerfeel as sf
from identification.estimator.boxjenkins import BoxJenkinsResult
from identification.fit.procedure import IdentificationResult
from identification.studies.frequency import (
    ParameterCovariance,
    band_from_covariance,
    bj_summary_response,
    box_jenkins_response,
    frequency_views,
    parameter_covariance,
    response_band,
)
from steerfeel.frequency import (
    FrequencyBand,
    FrequencyResponse,
    closed_loop_response,
    driver_response,
    evaluate_ss,
    frequency_grid,
    loop_transfer,
    open_visual_loop,
    path_loop_margins,
)
from steerfeel.plots.frequency import plot_frequency_responses

UNSTABLE = dict(k_r=20.0, c_a=0.1, I_arm=0.01, tau_theta_a=0.15)  # unstable in trial 1 (tests/model/test_driver.py)
NEAR_UNSTABLE = dict(k_r=14.0, c_a=0.1, I_arm=0.01, tau_theta_a=0.15)  # stable; unstable from k_r ~ 17 (trial 1)
NOISES = ("w", "v_e", "v_psi", "v_theta_a")


def _wrap(x):
    return np.remainder(np.asarray(x) + math.pi, 2 * math.pi) - math.pi


# ----------------------------------------------------------------------------
# closed loop against a long noise-driven simulation (issue 5: "must hold")
# ----------------------------------------------------------------------------
def _h1_experiment(trial_number, excitation, *, n_segments=128, nperseg=8192, seed=20240429):
    """White excitation + driver noise through DriverModel.response; H1 and the exact FRF per input."""
    params, trial = sf.DriverParams(), sf.trial(trial_number)
    model = sf.DriverModel(params, trial)
    stds = {**excitation, "w": params.W, "v_e": params.V_e, "v_psi": params.V_psi, "v_theta_a": params.V_theta_a}
    n0 = 60000  # 600 s discarded: > 5 time constants of the slowest closed-loop mode (|z| = 0.99988, 86 s)
    n = n_segments * nperseg
    rng = np.random.default_rng(seed + trial_number)
    u = {k: s * rng.standard_normal(n + n0) for k, s in stds.items()}
    y = model.response(u, outputs=("theta_sw",))["theta_sw"][n0:]
    kw = dict(fs=1.0 / trial.dt, window="hann", nperseg=nperseg, noverlap=0, detrend=False)
    out = {}
    for name in excitation:
        x = u[name][n0:]
        f, pxy = scipy.signal.csd(x, y, **kw)
        _, pxx = scipy.signal.welch(x, **kw)
        _, pyy = scipy.signal.welch(y, **kw)
        w = 2 * np.pi * f
        sel = (w >= 0.5) & (w <= 60.0)
        w = w[sel]
        resp = closed_loop_response(params, trial, omega=w, inputs=tuple(stds), model=model)
        syy = sum(np.abs(resp[f"theta_sw/{k}"]) ** 2 * s**2 for k, s in stds.items())
        H = resp[f"theta_sw/{name}"]
        coh = np.abs(H) ** 2 * stds[name] ** 2 / syy  # exact coherence: inputs independent and white
        coh_est = np.abs(pxy[sel]) ** 2 / (pxx[sel] * pyy[sel])
        out[name] = dict(w=w, H1=pxy[sel] / pxx[sel], H=H, coh=coh, coh_est=coh_est, nd=n_segments)
    return out


def _z_scores(H1, H, coh, nd):
    eps = np.sqrt(1.0 - coh) / (np.sqrt(coh) * np.sqrt(2.0 * nd))  # Bendat & Piersol ch. 9.2
    ok = eps <= 0.2  # first-order formulas valid (B&P); the rest are too noisy to test
    zm = (np.abs(H1[ok]) - np.abs(H[ok])) / (np.abs(H[ok]) * eps[ok])
    zp = np.angle(H1[ok] / H[ok]) / eps[ok]
    return zm, zp, ok


def _rms(z):
    return float(np.sqrt(np.mean(np.square(z))))


def _standard_normal_like(z):
    """RMS in 0.85-1.15, |mean| < 0.3, none beyond 4.5: N(0, 1) over >= 300 bins (about 4.5 sigma each)."""
    return 0.85 <= _rms(z) <= 1.15 and abs(float(np.mean(z))) < 0.3 and float(np.max(np.abs(z))) < 4.5


@pytest.mark.parametrize("trial_number, excitation", [(1, {"T_d": 3.0}), (3, {"r": 0.5, "T_d": 3.0})])
def test_closed_loop_frf_matches_h1_estimate_within_statistical_error(trial_number, excitation):
    """theta_sw/T_d (trial 1), theta_sw/r and theta_sw/T_d (trial 3) against Welch H1 from 2^20 samples.

    White inputs (stds per sample in ``excitation``) plus the driver's own process and measurement
    noise; 128 disjoint Hann segments of 8192 samples, 0.5-60 rad/s, the bins where the first-order
    errors are at most 0.2.  The errors normalised by Bendat & Piersol's gain and phase errors must
    look standard normal: RMS within 0.85-1.15 and |mean| below 0.3 (each about 4.5 standard errors
    over the 380-780 correlated bins), none beyond 4.5.  The same check rejects a 5 % gain error and
    half a sample more delay (the test has power; measured: mean z -0.66 to -1.36, phase RMS >= 4.3).
    """
    res = _h1_experiment(trial_number, excitation)
    for name, r in res.items():
        zm, zp, ok = _z_scores(r["H1"], r["H"], r["coh"], r["nd"])
        assert ok.sum() >= 300, f"{name}: only {ok.sum()} testable bins"
        assert _standard_normal_like(zm), f"{name}: gain z RMS {_rms(zm):.3f}, mean {zm.mean():.3f}"
        assert _standard_normal_like(zp), f"{name}: phase z RMS {_rms(zp):.3f}, mean {zp.mean():.3f}"
        # power: a 5 % gain error and half a sample more delay are both rejected
        zm_bad, _, _ = _z_scores(r["H1"], 1.05 * r["H"], r["coh"], r["nd"])
        _, zp_bad, _ = _z_scores(r["H1"], r["H"] * np.exp(-0.5j * r["w"] * 0.01), r["coh"], r["nd"])
        assert not _standard_normal_like(zm_bad) and not _standard_normal_like(zp_bad)
        # coherence estimate: Bendat & Piersol's normalised random error of g^2 is
        # sqrt(2) (1 - g^2) / (|g| sqrt(n_d)); its estimator is skewed, so RMS and mean only
        coh = r["coh"][ok]
        sd_coh = coh * np.sqrt(2.0) * (1.0 - coh) / (np.sqrt(coh) * np.sqrt(r["nd"]))
        zc = (r["coh_est"][ok] - coh) / sd_coh
        assert 0.85 <= _rms(zc) <= 1.15 and abs(zc.mean()) < 0.3, f"{name}: coherence z RMS {_rms(zc):.3f}"


# ----------------------------------------------------------------------------
# independent evaluations of the same discrete systems
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("trial_number", [1, 3])
def test_closed_loop_response_equals_python_control(model, trial_number):
    """closed_loop_response == control.frequency_response of DriverModel.closed_loop() (relative 1e-9)."""
    m = model(trial=trial_number)
    w = np.geomspace(0.01, 0.999 * math.pi / 0.01, 25)
    ours = closed_loop_response(m.params, m.trial, omega=w, model=m)
    ref = control.frequency_response(m.closed_loop()[["theta_sw"], ["r", "T_d"]], w).complex
    scale = np.max(np.abs(ref), axis=-1, keepdims=True)
    assert np.max(np.abs(ours.values - ref) / scale) < 1e-9
    assert ours.keys() == ("theta_sw/r", "theta_sw/T_d")
    assert ours.unit("theta_sw/r") == "rad/m" and ours.unit("theta_sw/T_d") == "rad/(N m)"


def test_driver_response_equals_python_control_on_cut_loop(model):
    """driver_response == control.frequency_response of open_visual_loop (e_in, psi_in -> theta_sw, u)."""
    m = model(trial=3)
    w = np.geomspace(0.05, 300.0, 20)
    ours = driver_response(m.params, m.trial, omega=w, model=m)
    sys = open_visual_loop(m.params, m.trial, model=m)
    ref = control.frequency_response(sys[["theta_sw", "u"], ["e_in", "psi_in"]], w).complex
    scale = np.max(np.abs(ref), axis=-1, keepdims=True)
    assert np.max(np.abs(ours.values - ref) / scale) < 1e-9
    assert ours.keys() == ("theta_sw/e", "theta_sw/psi", "u/e", "u/psi")
    assert ours.unit("theta_sw/e") == "rad/m" and ours.unit("u/e") == "N m/m"


def test_evaluate_ss_equals_numpy_solve(model):
    """The Schur evaluation equals C (zI - A)^-1 B + D by numpy.linalg.solve (relative 1e-10)."""
    A, B, C, D = model(trial=1).matrices()
    w = np.array([0.003, 0.3, 3.0, 30.0, 314.0])
    ours = evaluate_ss(A, B, C, D, w, 0.01)
    n = A.shape[0]
    ref = np.stack([C @ np.linalg.solve(np.exp(1j * x * 0.01) * np.eye(n) - A, B) + D for x in w], axis=-1)
    assert np.max(np.abs(ours - ref)) < 1e-10 * np.max(np.abs(ref))


# ----------------------------------------------------------------------------
# the loop cuts
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("trial_number", [1, 3])
def test_path_loop_identities(model, trial_number):
    """e/r = -1/(1 + L) and y/r = L/(1 + L) to 1e-9: the cut is exactly the path-following loop."""
    m = model(trial=trial_number)
    w = np.geomspace(0.01, 300.0, 40)
    cl = closed_loop_response(m.params, m.trial, omega=w, outputs=("e", "y"), inputs=("r",), model=m)
    Ls = loop_transfer(m.params, m.trial, model=m)
    L = evaluate_ss(Ls.A, Ls.B, Ls.C, Ls.D, w, 0.01)[0, 0]
    assert np.max(np.abs(cl["e/r"] + 1.0 / (1.0 + L))) < 1e-9
    assert np.max(np.abs(cl["y/r"] - L / (1.0 + L))) < 1e-9


def test_closing_the_cut_visual_loops_gives_the_closed_loop(model):
    """LFT: theta_sw/r = h (I - M)^-1 [-1, 0]' from the cut system (M: e_in, psi_in -> e, psi)."""
    m = model(trial=3)
    w = np.geomspace(0.05, 100.0, 30)
    sys = open_visual_loop(m.params, m.trial, model=m)
    G = evaluate_ss(sys.A, sys.B[:, :2], sys.C, sys.D[:, :2], w, 0.01)
    out = list(sys.output_labels)
    M = G[[out.index("e"), out.index("psi")]]  # (2, 2, n)
    h = G[out.index("theta_sw")]  # (2, n)
    cl = closed_loop_response(m.params, m.trial, omega=w, model=m)["theta_sw/r"]
    for k in range(w.size):
        lft = h[:, k] @ np.linalg.solve(np.eye(2) - M[:, :, k], np.array([-1.0, 0.0]))
        assert abs(lft - cl[k]) < 1e-9 * max(1.0, abs(cl[k]))
    # and the cut removed r from the state equation: only e's feedthrough -1 is left
    r = list(sys.input_labels).index("r")
    assert not np.any(sys.B[:, r]) and sys.D[out.index("e"), r] == -1.0


# ----------------------------------------------------------------------------
# margins
# ----------------------------------------------------------------------------
def _bisection_crossovers(m):
    """Independent: |L| by numpy.linalg.solve on a grid, bisection on |L| = 1 (60 halvings)."""
    Ls = loop_transfer(m.params, m.trial, model=m)
    A, B, C = np.asarray(Ls.A), np.asarray(Ls.B), np.asarray(Ls.C)
    eye = np.eye(A.shape[0])

    def L(x):
        return (C @ np.linalg.solve(np.exp(1j * x * 0.01) * eye - A, B))[0, 0]

    grid = np.geomspace(1e-3, 0.999 * math.pi / 0.01, 500)
    f = np.array([abs(L(x)) - 1.0 for x in grid])
    out = []
    for i in np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]:
        lo, hi = grid[i], grid[i + 1]
        flo = f[i]
        for _ in range(60):
            mid = math.sqrt(lo * hi)
            fm = abs(L(mid)) - 1.0
            if np.sign(fm) == np.sign(flo):
                lo, flo = mid, fm
            else:
                hi = mid
        wc = math.sqrt(lo * hi)
        out.append((wc, float(_wrap(np.angle(L(wc)) - math.pi))))
    return out


@pytest.mark.parametrize("trial_number, n_crossovers", [(1, 1), (2, 3), (3, 3)])
def test_margins_against_bisection(model, trial_number, n_crossovers):
    """Every crossover and phase margin equals the bisection result (1e-9 relative, 1e-8 rad).

    Trial 1: one crossover (0.631 rad/s, PM 1.143 rad = 65.5 deg at the defaults); trials 2 and 3:
    three, the principal (highest) one near 0.8-1 rad/s, two more in the notch the target-path
    filter of the internal model makes near 0.02 rad/s.  The loop has one integrator (z = 1).
    """
    m = model(trial=trial_number)
    got = path_loop_margins(m.params, m.trial, model=m)
    ref = _bisection_crossovers(m)
    assert got.found and got.reason == ""
    assert len(got.crossovers) == len(ref) == n_crossovers
    for wc, pm, (wr, pr) in zip(got.crossovers, got.phase_margins, ref):
        assert wc == pytest.approx(wr, rel=1e-9)
        assert pm == pytest.approx(pr, abs=1e-8)
    assert got.crossover_frequency == got.crossovers[-1] and got.phase_margin == got.phase_margins[-1]
    assert 0.0 < got.phase_margin < math.pi / 2 + 0.2 and got.closed_loop_stable
    assert got.n_integrators == 1 and got.n_unstable_open_loop_poles == 0
    assert 0.0 < got.stability_margin <= 1.0


def test_margins_report_no_crossover_and_no_loop(model):
    """No crossover in the searched band, or no loop at all: None and a one-line reason, no exception."""
    m = model(trial=1)
    got = path_loop_margins(m.params, m.trial, omega=np.geomspace(5.0, 300.0, 400), model=m)
    assert got.crossover_frequency is None and got.phase_margin is None and not got.found
    assert got.reason.startswith("no crossover: |L| stays below 1") and "\n" not in got.reason
    assert got.crossovers == ()
    broken = sf.DriverModel(m.params, m.trial)
    broken.status, broken.reason = "riccati_failed", "no stabilising Riccati solution (test)"
    got = path_loop_margins(m.params, m.trial, model=broken)
    assert got.crossover_frequency is None and got.reason.startswith("no loop:")


def test_unstable_loop_margins_reported_response_refused(model):
    """Unstable closed loop: margins still reported (flagged), the closed-loop FRF refused in one line."""
    m = model(sf.DriverParams(**UNSTABLE), 1)
    assert not m.is_stable
    got = path_loop_margins(m.params, m.trial, model=m)
    assert not got.closed_loop_stable
    with pytest.raises(sf.UnstableClosedLoop) as exc:
        closed_loop_response(m.params, m.trial, omega=[1.0], model=m)
    assert "\n" not in str(exc.value)


def test_frequency_checks():
    """Frequencies outside (0, pi/dt], unknown signals and a foreign model are refused (ParameterError)."""
    p, t = sf.DriverParams(), sf.trial(1)
    for bad in ([0.0], [-1.0], [400.0], [np.nan], []):
        with pytest.raises(sf.ParameterError):
            closed_loop_response(p, t, omega=bad)
    with pytest.raises(sf.ParameterError, match="unknown output"):
        closed_loop_response(p, t, omega=[1.0], outputs=("theta",))
    with pytest.raises(sf.ParameterError, match="other parameters"):
        closed_loop_response(p.replace(k_r=1.0), t, omega=[1.0], model=sf.DriverModel(p, t))
    assert frequency_grid(t, n=5)[-1] == pytest.approx(0.999 * math.pi / 0.01)


# ----------------------------------------------------------------------------
# uncertainty bands
# ----------------------------------------------------------------------------
SE = {"c_a": 0.2, "q_e": 10.0, "tau_vi": 0.01, "k_r": 0.5, "t_s": 0.03}
CORR = {
    "names": ["c_a", "q_e", "tau_vi", "k_r", "t_s"],
    "matrix": [
        [1.0, 0.5, 0.0, 0.2, 0.0],
        [0.5, 1.0, -0.3, 0.0, 0.1],
        [0.0, -0.3, 1.0, 0.0, 0.0],
        [0.2, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.1, 0.0, 0.0, 1.0],
    ],
}
W_BAND = np.geomspace(0.1, 60.0, 15)


def _cov(scale=1.0):
    return ParameterCovariance.from_se(sf.DriverParams(), SE, correlation=CORR).scaled(scale)


@pytest.mark.parametrize("method", ["delta", "monte_carlo"])
def test_band_collapses_for_zero_covariance(method):
    """Zero covariance: lower = median = upper = the nominal response (magnitude and phase, to 1e-12)."""
    band = band_from_covariance(sf.DriverParams(), 3, _cov(0.0), omega=W_BAND, method=method, n_draws=8)
    nominal = closed_loop_response(sf.DriverParams(), sf.trial(3), omega=W_BAND)
    for key in ("theta_sw/r", "theta_sw/T_d"):
        mag, ph = band.magnitude[key], band.phase[key]
        ref_m, ref_p = np.abs(nominal[key]), nominal.phase(key)
        for arr in (mag.median, mag.lower, mag.upper):
            assert np.allclose(arr, ref_m, rtol=1e-12, atol=0)
        for arr in (ph.median, ph.lower, ph.upper):
            assert np.allclose(arr, ref_p, rtol=0, atol=1e-12)


def test_delta_band_width_scales_with_se():
    """Delta method: log(upper/lower) and the phase width are exactly proportional to the se (GUM 5.2)."""
    widths = {}
    for s in (0.5, 1.0, 2.0):
        b = band_from_covariance(sf.DriverParams(), 3, _cov(s), omega=W_BAND, method="delta")
        widths[s] = (
            np.log(b.magnitude["theta_sw/r"].upper / b.magnitude["theta_sw/r"].lower),
            b.phase["theta_sw/T_d"].upper - b.phase["theta_sw/T_d"].lower,
        )
    for i in range(2):
        assert np.all(widths[1.0][i] > 0)
        assert np.allclose(widths[2.0][i], 2 * widths[1.0][i], rtol=1e-9)
        assert np.allclose(widths[0.5][i], 0.5 * widths[1.0][i], rtol=1e-9)


def test_monte_carlo_band_grows_with_se_and_agrees_with_delta_for_small_se():
    """Monte Carlo (seeded): the width grows with the se; for small se it matches the delta band.

    Same seed, se x 1, 2: wider at every frequency.  At se x 0.25 (the model is close to linear
    there) the 68 % half-widths of 300 draws agree with the delta method's within 20 % (the quantile
    estimates' own relative error is about 6 %).
    """
    kw = dict(omega=W_BAND, method="monte_carlo", keys=("theta_sw/r",), seed=3)
    b1 = band_from_covariance(sf.DriverParams(), 3, _cov(1.0), n_draws=60, **kw)
    b2 = band_from_covariance(sf.DriverParams(), 3, _cov(2.0), n_draws=60, **kw)
    w1 = np.log(b1.magnitude["theta_sw/r"].upper / b1.magnitude["theta_sw/r"].lower)
    w2 = np.log(b2.magnitude["theta_sw/r"].upper / b2.magnitude["theta_sw/r"].lower)
    assert np.all(w2 > w1) and np.all(w1 > 0)
    assert b1.n_unstable == 0 and b1.n_draws == 60 and b1.seed == 3
    small = _cov(0.25)
    mc = band_from_covariance(sf.DriverParams(), 3, small, level=0.68, n_draws=300, **kw)
    de = band_from_covariance(
        sf.DriverParams(), 3, small, omega=W_BAND, method="delta", level=0.68, keys=("theta_sw/r",)
    )
    half_mc = 0.5 * np.log(mc.magnitude["theta_sw/r"].upper / mc.magnitude["theta_sw/r"].lower)
    half_de = 0.5 * np.log(de.magnitude["theta_sw/r"].upper / de.magnitude["theta_sw/r"].lower)
    ratio = half_mc / half_de
    assert np.all((ratio > 0.8) & (ratio < 1.2)), ratio
    ph_mc = 0.5 * (mc.phase["theta_sw/r"].upper - mc.phase["theta_sw/r"].lower)
    ph_de = 0.5 * (de.phase["theta_sw/r"].upper - de.phase["theta_sw/r"].lower)
    assert np.all((ph_mc / ph_de > 0.8) & (ph_mc / ph_de < 1.2))


def test_driver_band_brackets_the_nominal():
    """kind="driver": the band of theta_sw/e, theta_sw/psi is finite, non-degenerate and brackets the nominal."""
    b = band_from_covariance(sf.DriverParams(), 3, _cov(), omega=W_BAND, kind="driver", method="delta")
    assert b.keys() == ("theta_sw/e", "theta_sw/psi")
    nominal = driver_response(sf.DriverParams(), sf.trial(3), omega=W_BAND)
    for key in b.keys():
        m = b.magnitude[key]
        assert np.allclose(m.median, np.abs(nominal[key]), rtol=1e-12)
        assert np.all(m.lower < m.median) and np.all(m.median < m.upper) and np.all(np.isfinite(m.upper))
    with pytest.raises(sf.ParameterError, match="kind"):
        band_from_covariance(sf.DriverParams(), 3, _cov(), omega=W_BAND, kind="open_loop")


def test_monte_carlo_same_seed_same_band_and_unstable_draws_counted():
    """Same seed -> identical band; draws with unstable loops and k_r < 0 are counted, not raised."""
    p = sf.DriverParams(**NEAR_UNSTABLE)
    cov = ParameterCovariance.from_se(p, {"k_r": 8.0})
    kw = dict(omega=W_BAND, keys=("theta_sw/T_d",), method="monte_carlo", n_draws=60)
    a = band_from_covariance(p, 1, cov, seed=11, **kw)
    b = band_from_covariance(p, 1, cov, seed=11, **kw)
    c = band_from_covariance(p, 1, cov, seed=12, **kw)
    assert np.array_equal(a.magnitude["theta_sw/T_d"].upper, b.magnitude["theta_sw/T_d"].upper)
    assert not np.array_equal(a.magnitude["theta_sw/T_d"].upper, c.magnitude["theta_sw/T_d"].upper)
    # k_r ~ N(14, 8^2): P(k_r > 17.5) ~ 0.33 (unstable), P(k_r < 0) ~ 0.04 (outside the domain)
    assert a.n_unstable >= 8 and a.n_invalid >= 1
    assert 0.0 < a.unstable_share == a.n_unstable / 60 < 0.6
    assert any("draws unstable" in n for n in a.notes)
    assert np.all(np.isfinite(a.magnitude["theta_sw/T_d"].lower))


def test_band_of_unstable_estimate_or_foreign_covariance_refused():
    """A band around an unstable estimate, or a covariance built around other values, is refused."""
    p = sf.DriverParams(**UNSTABLE)
    with pytest.raises(sf.UnstableClosedLoop) as exc:
        band_from_covariance(p, 1, ParameterCovariance.from_se(p, {"k_r": 1.0}), omega=W_BAND, method="delta")
    assert "\n" not in str(exc.value)
    with pytest.raises(sf.ParameterError, match="built around k_r"):
        band_from_covariance(sf.DriverParams(), 1, ParameterCovariance.from_se(p, {"k_r": 1.0}), omega=W_BAND)
    with pytest.raises(sf.ParameterError, match="method"):
        band_from_covariance(sf.DriverParams(), 1, _cov(), omega=W_BAND, method="bootstrap")


def _result(**over):
    p = sf.DriverParams(c_a=2.5, k_r=6.0, V_theta_a=0.004)
    se = {n: float("nan") for n in sf.IDENTIFIED}
    se.update({"c_a": 0.1, "k_r": 1.5, "W": 0.2, "V_theta_a": 0.02, "q_e": float("nan")})
    corr = {"names": ["c_a", "k_r", "V_theta_a"], "matrix": [[1.0, 0.4, -0.2], [0.4, 1.0, 0.0], [-0.2, 0.0, 1.0]]}
    bj = {
        1: {
            "input": "T_d",
            "delays": [3],
            "noise_variance": 1e-4,
            "B": [[-0.002, 0.001]],
            "F": [[1.0, -0.9]],
            "C": [1.0],
            "D": [1.0],
        }
    }
    kw = dict(
        driver="d1",
        params=p,
        se=se,
        crb=dict(se),
        flags={"unseen": ["V_theta_a"], "at_bound": []},
        correlation=corr,
        vaf={},
        box_jenkins=bj,
        steps=[],
    )
    kw.update(over)
    return IdentificationResult(**kw)


def test_parameter_covariance_from_result():
    """cov = D R D over the correlated parameters; W uncorrelated; NaN se held fixed (noted)."""
    cov = parameter_covariance(_result())
    assert cov.names == ("c_a", "k_r", "W", "V_theta_a")
    i = {n: k for k, n in enumerate(cov.names)}
    assert cov.covariance[i["c_a"], i["k_r"]] == pytest.approx(0.4 * 0.1 * 1.5)
    assert cov.covariance[i["c_a"], i["V_theta_a"]] == pytest.approx(-0.2 * 0.1 * 0.02)
    assert cov.covariance[i["W"], i["c_a"]] == 0.0 and cov.covariance[i["W"], i["W"]] == pytest.approx(0.04)
    assert cov.log == (True, False, True, True)  # k_r (range includes 0) in x, the others in log x
    assert any("q_e" in n and "held" in n for n in cov.notes)
    assert any("W" in n and "uncorrelated" in n for n in cov.notes)
    Sc = cov.coordinate_covariance()
    assert Sc[i["c_a"], i["c_a"]] == pytest.approx((0.1 / 2.5) ** 2)
    with pytest.raises(sf.ParameterError):
        parameter_covariance(_result(), parameter_set="per_trial", trial=3)
    with pytest.raises(sf.ParameterError):
        parameter_covariance(_result(), exclude=("m",))


def test_response_band_from_result_delta_flags_large_se():
    """response_band on a result: V_theta_a (se 500 %) is flagged for the delta method."""
    band = response_band(_result(), 1, omega=W_BAND, method="delta", keys=("theta_sw/T_d",))
    assert band.names == ("c_a", "k_r", "W", "V_theta_a") and band.method == "delta"
    assert any("V_theta_a" in n and "monte_carlo" in n for n in band.notes)
    again = FrequencyBand.from_dict(band.to_dict())
    assert np.array_equal(again.magnitude["theta_sw/T_d"].upper, band.magnitude["theta_sw/T_d"].upper)
    assert np.array_equal(again.nominal.values, band.nominal.values)


# ----------------------------------------------------------------------------
# Box-Jenkins response
# ----------------------------------------------------------------------------
BJ = {"input": "r", "delays": [14], "B": [[0.02, -0.01, 0.004]], "F": [[1.0, -1.2, 0.5]]}


def test_bj_response_equals_python_control_transfer_function():
    """bj_summary_response == control.frequency_response of BoxJenkinsResult.input_model (1e-12)."""
    w = np.geomspace(0.05, 300.0, 30)
    ours = bj_summary_response(BJ, omega=w, dt=0.01, trial=3)
    bj = BoxJenkinsResult.from_polynomials(BJ["B"], BJ["F"], delays=BJ["delays"])
    ref = control.frequency_response(bj.input_model(0, dt=0.01), w).complex
    assert np.max(np.abs(ours["theta_sw/r"] - ref)) < 1e-12 * np.max(np.abs(ref))
    assert ours.keys() == ("theta_sw/r",) and ours.trial == 3


def test_bj_response_equals_steady_state_of_bj_simulate():
    """A sampled cosine through BoxJenkinsResult.simulate: steady-state gain and phase equal G(e^jwdt)."""
    bj = BoxJenkinsResult.from_polynomials(BJ["B"], BJ["F"], delays=BJ["delays"])
    k = np.arange(20000)
    for w in (0.7, 9.0, 120.0):
        y = bj.simulate(np.cos(w * 0.01 * k))[-5000:]
        X = np.column_stack([np.cos(w * 0.01 * k[-5000:]), -np.sin(w * 0.01 * k[-5000:])])
        a, b = np.linalg.lstsq(X, y, rcond=None)[0]
        G = bj_summary_response(BJ, omega=[w], dt=0.01)["theta_sw/r"][0]
        assert abs(complex(a, b) - G) < 1e-9 * abs(G)


def test_box_jenkins_response_of_result_and_views():
    """The result's trial-1 BJ model is theta_sw/T_d; a missing trial is a DataError; views pair them."""
    res = _result()
    r = box_jenkins_response(res, 1, omega=W_BAND)
    assert r.keys() == ("theta_sw/T_d",)
    with pytest.raises(sf.DataError, match="no Box-Jenkins model of trial 3"):
        box_jenkins_response(res, 3, omega=W_BAND)
    views = frequency_views(res, omega=W_BAND, method="delta")
    assert list(views) == [1]
    assert views[1]["band"].keys() == ("theta_sw/T_d",) == views[1]["box_jenkins"].keys()


# ----------------------------------------------------------------------------
# plot
# ----------------------------------------------------------------------------
def test_bode_plot_band_beside_bj(tmp_path):
    """Agg figure: one column per transfer, magnitude and phase rows; saves a PNG; empty/unknown refused."""
    from steerfeel.plots.time_history import save_figure

    res = _result()
    band1 = response_band(res, 1, omega=W_BAND, method="delta")  # both inputs
    bj = box_jenkins_response(res, 1, omega=W_BAND)
    fig = plot_frequency_responses(band1, responses=bj, title="d1")
    assert len(fig.axes) == 4
    titles = [ax.get_title() for ax in fig.axes]
    assert "theta_sw / r" in titles and "theta_sw / T_d" in titles
    save_figure(fig, tmp_path / "bode.png")
    assert (tmp_path / "bode.png").stat().st_size > 10000
    with pytest.raises(sf.ParameterError, match="nothing to plot"):
        plot_frequency_responses()
    with pytest.raises(sf.ParameterError, match="no band or response"):
        plot_frequency_responses(band1, keys=("u/e",))
    assert isinstance(bj, FrequencyResponse)
