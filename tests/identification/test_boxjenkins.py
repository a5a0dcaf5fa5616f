"""Tests of identification.estimator.boxjenkins: the MISO Box-Jenkins prediction-error estimator.

References cited by the tests:

* [L] L. Ljung, System Identification: Theory for the User, 2nd ed., 1999:
  section 9.2 (PEM estimates are asymptotically normal with covariance
  sigma^2 (J'J)^-1), section 9.3 (output-error estimate under coloured
  noise: sandwich covariance), section 10.3 (PEM gradients), section 16.6
  (residual tests: +-2.58/sqrt(N) band at 99 %).
* [M] MathWorks System Identification Toolbox, ``bj``: ``nb`` is "order of
  the B polynomial + 1" (number of coefficients), ``nk`` the input delay as
  leading zeros of B, so ``B(q) = b1 q^-nk + ... + b_nb q^-(nk+nb-1)``.
* [N] Niu & Cole (2024), Vehicle System Dynamics, eq. (4): VAF, not mean-removed.
* [LB] Ljung & Box (1978), Biometrika 65(2): the portmanteau statistic.

The data are simulated from known Box-Jenkins systems with seeded numpy
generators; noise levels give output SNRs of 3-6 (VAF 75-85 %).
"""

import control
import numpy as np
import pytest
import scipy.signal
import scipy.stats

from identification.estimator import boxjenkins as bjm
from identification.estimator.boxjenkins import BoxJenkinsResult, WhitenessTest, box_jenkins, whiteness_test
from steerfeel.errors import DataError, ParameterError

# --------------------------------------------------------------------------- known systems


def _poly(roots):
    return np.real(np.poly(roots))


def _simulate_bj(B, F, C, D, nk, u, e):
    """y = sum_j B_j q^-nk_j / F_j u_j + C/D e, all filters from rest."""
    U = u[:, None] if u.ndim == 1 else u
    ys = sum(scipy.signal.lfilter(np.r_[np.zeros(nk[j]), B[j]], F[j], U[:, j]) for j in range(U.shape[1]))
    yn = scipy.signal.lfilter(C, D, e)
    return ys + yn, ys, yn


def _system_siso2(seed, n=5000, sigma=0.3):
    """Second-order SISO: nb=2, nf=2, nc=2, nd=2, nk=3; white input; SNR about 5.6."""
    rng = np.random.default_rng(seed)
    sysd = dict(
        B=[np.array([0.5, 0.3])],
        F=[np.array([1.0, -1.5, 0.7])],
        C=np.array([1.0, 0.6, 0.2]),
        D=np.array([1.0, -1.2, 0.5]),
        nk=(3,),
    )
    u = rng.standard_normal(n)
    e = sigma * rng.standard_normal(n)
    y, ys, yn = _simulate_bj(sysd["B"], sysd["F"], sysd["C"], sysd["D"], sysd["nk"], u, e)
    return dict(sysd, y=y, u=u, ys=ys, yn=yn, e=e, orders=dict(nb=2, nc=2, nd=2, nf=2))


def _system_miso(seed, n=10000, sigma=0.5):
    """Two inputs: white u1 (nb=2, nf=1, nk=3), filtered u2 (nb=3, nf=2, nk=7); nc=nd=1; SNR about 3."""
    rng = np.random.default_rng(seed)
    sysd = dict(
        B=[np.array([1.0, 0.5]), np.array([0.4, -0.2, 0.1])],
        F=[np.array([1.0, -0.8]), np.array([1.0, -1.2, 0.6])],
        C=np.array([1.0, 0.4]),
        D=np.array([1.0, -0.9]),
        nk=(3, 7),
    )
    u1 = rng.standard_normal(n)
    u2 = scipy.signal.lfilter([1.0], [1.0, -0.7], rng.standard_normal(n))
    u = np.column_stack([u1, u2])
    e = sigma * rng.standard_normal(n)
    y, ys, yn = _simulate_bj(sysd["B"], sysd["F"], sysd["C"], sysd["D"], sysd["nk"], u, e)
    return dict(sysd, y=y, u=u, ys=ys, yn=yn, e=e, orders=dict(nb=[2, 3], nc=1, nd=1, nf=[1, 2]))


def _system_order5(seed, n=10000, sigma=0.7):
    """Fifth-order F (nb=4, nk=7), third-order C and D; low-pass input; SNR about 5.5."""
    rng = np.random.default_rng(seed)
    F = _poly([0.7 * np.exp(0.4j), 0.7 * np.exp(-0.4j), 0.6 * np.exp(1.2j), 0.6 * np.exp(-1.2j), 0.5])
    sysd = dict(
        B=[np.array([1.0, -0.5, 0.3, 0.2])],
        F=[F],
        C=_poly([0.3, -0.4 + 0.3j, -0.4 - 0.3j]),
        D=_poly([0.8, 0.5 * np.exp(0.7j), 0.5 * np.exp(-0.7j)]),
        nk=(7,),
    )
    u = scipy.signal.lfilter([1.0], [1.0, -0.5], rng.standard_normal(n))
    e = sigma * rng.standard_normal(n)
    y, ys, yn = _simulate_bj(sysd["B"], sysd["F"], sysd["C"], sysd["D"], sysd["nk"], u, e)
    return dict(sysd, y=y, u=u, ys=ys, yn=yn, e=e, orders=dict(nb=4, nc=3, nd=3, nf=5))


def _truth(s):
    return np.concatenate([*s["B"], *(f[1:] for f in s["F"]), s["C"][1:], s["D"][1:]])


def _assert_within_3se(result, truth):
    """Every parameter within 3 SE [L section 9.2], and the whole vector by a chi-square test at 99.9 %."""
    d = result.parameters - truth
    assert np.all(np.isfinite(result.se)) and np.all(result.se > 0)
    z = d / result.se
    assert np.all(np.abs(z) < 3.0), dict(zip(result.parameter_names, np.round(z, 2)))
    chi2 = float(d @ np.linalg.solve(result.covariance, d))
    assert chi2 < scipy.stats.chi2.ppf(0.999, len(truth)), chi2


def _assert_stable(result):
    for poly in (*result.F, result.C, result.D):
        if len(poly) > 1:
            assert np.max(np.abs(np.roots(poly))) < 1.0


@pytest.fixture(scope="module")
def siso():
    return _system_siso2(0)


@pytest.fixture(scope="module")
def siso_fit(siso):
    return box_jenkins(siso["y"], siso["u"], delays=3, **siso["orders"])


@pytest.fixture(scope="module")
def miso():
    return _system_miso(0)


@pytest.fixture(scope="module")
def miso_scan(miso):
    return box_jenkins(miso["y"], miso["u"], delay_range=(0, 10), **miso["orders"])


# --------------------------------------------------------------------------- estimates vs truth


def test_siso_second_order_within_3se(siso, siso_fit):
    # [L] section 9.2; truth from _system_siso2
    assert siso_fit.delays == (3,)
    _assert_within_3se(siso_fit, _truth(siso))
    # innovation variance: sigma = 0.3 -> 0.09, within 3 of its SEs sqrt(2/N) 0.09
    assert abs(siso_fit.noise_variance - 0.09) < 3 * 0.09 * np.sqrt(2 / 5000)


def test_siso_delay_scan_finds_true_delay(siso, siso_fit):
    fit = box_jenkins(siso["y"], siso["u"], delay_range=(0, 15), **siso["orders"])
    assert fit.delays == (3,)
    _assert_within_3se(fit, _truth(siso))
    # the scan's final fit agrees with the fit at the known delay to a small fraction of an SE
    # (the scan leaves out the first 15 + 2 - 1 samples for every candidate, the fixed-delay fit 4)
    assert fit.fit_info["n_skip"] == 16 and siso_fit.fit_info["n_skip"] == 4
    assert np.all(np.abs(fit.parameters - siso_fit.parameters) < 0.2 * siso_fit.se)
    scan = fit.fit_info["delay_scan"][0]
    assert min(scan["bj_loss"], key=scan["bj_loss"].get) == 3


def test_screened_scan_finds_the_full_search_optimum(siso):
    # "screen" must pick the delay an exhaustive Box-Jenkins search picks
    kw = dict(delay_range=(0, 8), **siso["orders"])
    full = box_jenkins(siso["y"], siso["u"], delay_search="full", **kw)
    screen = box_jenkins(siso["y"], siso["u"], **kw)
    losses = full.fit_info["delay_scan"][0]["bj_loss"]
    assert sorted(losses) == list(range(9))
    assert full.delays == screen.delays == (min(losses, key=losses.get),) == (3,)
    assert screen.loss == pytest.approx(full.loss, rel=1e-9)


def test_two_inputs_delays_found_and_within_3se(miso, miso_scan):
    # white input nk=3 and filtered input nk=7, found by the coordinate-wise scan
    assert miso_scan.delays == (3, 7)
    _assert_within_3se(miso_scan, _truth(miso))
    assert miso_scan.parameter_names[:5] == ("b1[0]", "b2[0]", "b1[1]", "b2[1]", "b3[1]")
    assert miso_scan.parameter_names[5:] == ("f1[0]", "f1[1]", "f2[1]", "c1", "d1")


def test_fifth_order_within_3se():
    s = _system_order5(0)
    fit = box_jenkins(s["y"], s["u"], delays=7, **s["orders"])
    _assert_within_3se(fit, _truth(s))
    _assert_stable(fit)


@pytest.mark.parametrize("make", [_system_siso2, _system_miso], ids=["siso", "miso"])
def test_simulation_focus_within_3se(make):
    # output-error B/F with the sandwich covariance [L section 9.3], ARMA noise model of its residual
    s = make(1)
    fit = box_jenkins(s["y"], s["u"], delays=s["nk"], focus="simulation", **s["orders"])
    assert fit.fit_info["focus"] == "simulation"
    _assert_within_3se(fit, _truth(s))


def test_covariance_is_calibrated_over_replicates():
    # Monte Carlo over 30 seeds [L section 9.2]: the Wald statistic d' P^-1 d is chi2(8), mean 8
    # (30 draws: 99 % interval of the mean about 8 +- 2.6), and z-scores have unit spread
    stats, z = [], []
    for seed in range(100, 130):
        s = _system_siso2(seed, n=2000)
        fit = box_jenkins(s["y"], s["u"], delays=3, **s["orders"])
        d = fit.parameters - _truth(s)
        stats.append(d @ np.linalg.solve(fit.covariance, d))
        z.append(d / fit.se)
    assert 8 - 2.6 < np.mean(stats) < 8 + 2.6
    assert 0.8 < np.std(z) < 1.2


# --------------------------------------------------------------------------- stability


def test_returned_polynomials_are_stable(siso_fit, miso_scan):
    _assert_stable(siso_fit)
    _assert_stable(miso_scan)


def test_non_minimum_phase_noise_numerator_is_reflected():
    # noise (1 - 2 q^-1)/(1 - 0.8 q^-1) e, sigma_e = 0.5: the same spectrum has the stable
    # spectral factor (1 - 0.5 q^-1)/(1 - 0.8 q^-1) with innovation variance 4 * 0.25 = 1
    # (root 2 reflected to 1/2; [L] section 3.2, spectral factorisation)
    rng = np.random.default_rng(3)
    n = 10000
    u = rng.standard_normal(n)
    y = scipy.signal.lfilter([0, 1.0, 0.5], [1, -0.7], u) + scipy.signal.lfilter(
        [1, -2.0], [1, -0.8], 0.5 * rng.standard_normal(n)
    )
    fit = box_jenkins(y, u, nb=2, nc=1, nd=1, nf=1, delays=1)
    _assert_stable(fit)
    assert abs(fit.C[1] + 0.5) < 3 * fit.se[fit.parameter_names.index("c1")]
    assert abs(fit.D[1] + 0.8) < 3 * fit.se[fit.parameter_names.index("d1")]
    assert fit.noise_variance == pytest.approx(1.0, abs=3 * np.sqrt(2 / n))


def test_stabilise_reflects_roots():
    p = _poly([2.0, 0.5])
    q = bjm._stabilise(p, 0.9999)
    np.testing.assert_allclose(np.sort(np.abs(np.roots(q))), [0.5, 0.5])
    np.testing.assert_array_equal(bjm._stabilise(_poly([0.3, 0.2]), 0.9999), _poly([0.3, 0.2]))


# --------------------------------------------------------------------------- model methods


def test_simulate_prewhiten_predict_match_lfilter(miso):
    true = BoxJenkinsResult.from_polynomials(miso["B"], miso["F"], miso["C"], miso["D"], delays=miso["nk"])
    u, y = miso["u"], miso["y"]
    ysim = sum(
        scipy.signal.lfilter(np.r_[np.zeros(miso["nk"][j]), miso["B"][j]], miso["F"][j], u[:, j]) for j in range(2)
    )
    np.testing.assert_allclose(true.simulate(u), ysim, rtol=0, atol=1e-12)
    np.testing.assert_allclose(true.prewhiten(y), scipy.signal.lfilter(miso["D"], miso["C"], y), atol=1e-12)
    # with the true model and data simulated from rest, the residuals are the innovations
    np.testing.assert_allclose(true.residuals(y, u), miso["e"], atol=1e-10)
    np.testing.assert_allclose(true.predict(y, u), y - miso["e"], atol=1e-10)
    assert true.parameter_names == ("b1[0]", "b2[0]", "b1[1]", "b2[1]", "b3[1]", "f1[0]", "f1[1]", "f2[1]", "c1", "d1")
    np.testing.assert_array_equal(true.parameters, _truth(miso))
    assert np.all(np.isnan(true.se)) and true.whiteness is None


def test_vaf_is_paper_eq4(siso, siso_fit):
    # [N] eq. (4): (1 - sum (y - ysim)^2 / sum y^2) * 100, not mean-removed
    y, u = siso["y"] + 3.0, siso["u"]  # an offset changes eq. 4 but not a mean-removed VAF
    ysim = siso_fit.simulate(u)
    expected = (1 - np.sum((y - ysim) ** 2) / np.sum(y**2)) * 100
    assert siso_fit.vaf(y, u) == pytest.approx(expected, rel=1e-12)
    mean_removed = (1 - np.var(y - ysim) / np.var(y)) * 100
    assert abs(siso_fit.vaf(y, u) - mean_removed) > 1.0
    # deterministic part in simulation: the noise share of the data is what it misses
    vaf_true = (1 - np.sum(siso["yn"] ** 2) / np.sum(siso["y"] ** 2)) * 100
    assert siso_fit.vaf(siso["y"], u) == pytest.approx(vaf_true, abs=0.5)


@pytest.mark.parametrize("nc, nd", [(0, 0), (1, 1)])
def test_noise_free_data_give_vaf_above_99_9(nc, nd):
    rng = np.random.default_rng(5)
    u = rng.standard_normal(3000)
    y = scipy.signal.lfilter([0, 0, 0, 0.5, 0.3], [1, -1.5, 0.7], u)
    fit = box_jenkins(y, u, nb=2, nc=nc, nd=nd, nf=2, delays=3)
    assert fit.vaf(y, u) > 99.9
    np.testing.assert_allclose(fit.B[0], [0.5, 0.3], atol=1e-6)
    np.testing.assert_allclose(fit.F[0], [1, -1.5, 0.7], atol=1e-6)


def test_vaf_of_zero_output_raises(siso_fit):
    with pytest.raises(DataError):
        siso_fit.vaf(np.zeros(100), np.ones(100))


def test_matlab_delay_convention_impulse_response():
    # [M]: with nb=2, nk=3, B(q) = b1 q^-3 + b2 q^-4, so the impulse response of B/F is zero
    # for k < 3, b1 at k = 3 and b2 - f1 b1 at k = 4
    b1, b2, f1 = 0.8, -0.3, -0.5
    model = BoxJenkinsResult.from_polynomials([b1, b2], [1.0, f1], delays=3)
    impulse = np.zeros(10)
    impulse[0] = 1.0
    h = model.simulate(impulse)
    np.testing.assert_allclose(h[:5], [0, 0, 0, b1, b2 - f1 * b1], atol=1e-15)
    tf = model.input_model(0, dt=1.0)
    _, h_tf = control.impulse_response(tf, T=np.arange(10))
    np.testing.assert_allclose(np.ravel(h_tf), h, atol=1e-12)
    # an estimate with nb=2, nk=3 has the same structure: its response starts at sample 3 with b_1
    rng = np.random.default_rng(7)
    u = rng.standard_normal(3000)
    y = model.simulate(u) + 0.1 * rng.standard_normal(3000)
    fit = box_jenkins(y, u, nb=2, nc=0, nd=0, nf=1, delays=3)
    h_fit = fit.simulate(impulse)
    assert np.all(h_fit[:3] == 0) and h_fit[3] == fit.B[0][0]
    assert fit.B[0][0] == pytest.approx(b1, abs=0.02)


def test_transfer_functions_match_polynomials():
    # C/D with nc != nd, and B q^-nk / F, against direct evaluation in z^-1
    model = BoxJenkinsResult.from_polynomials(
        [0.5, 0.25], [1.0, -0.9, 0.2], C=[1.0, 0.3], D=[1.0, -0.5, 0.1, 0.05], delays=2
    )
    w = np.array([0.01, 0.3, 1.0, 2.5])
    zi = np.exp(-1j * w)
    h_noise = np.polyval([0.3, 1.0], zi) / np.polyval([0.05, 0.1, -0.5, 1.0], zi)
    np.testing.assert_allclose(model.noise_model(dt=0.01)(np.exp(1j * w)), h_noise, rtol=1e-12)
    h_input = zi**2 * np.polyval([0.25, 0.5], zi) / np.polyval([0.2, -0.9, 1.0], zi)
    np.testing.assert_allclose(model.input_model(0, dt=0.01)(np.exp(1j * w)), h_input, rtol=1e-12)
    assert model.noise_model(dt=0.01).dt == 0.01
    with pytest.raises(ParameterError):
        model.input_model(1)


def test_analytic_jacobian_matches_finite_differences(miso):
    # the PEM gradients of [L] section 10.3 (with the initial-state columns) are exact for
    # filters started from rest: compare with central differences
    st = bjm._Structure((2, 3), (1, 2), 1, 1, (3, 7), ic=True, n_skip=9)
    y, U = miso["y"][:800], miso["u"][:800]
    rng = np.random.default_rng(0)
    theta = np.concatenate([_truth(miso), 0.1 * rng.standard_normal(st.n_ic)])
    problem = bjm._Problem(y, U, st, 0.9999)
    J = problem.jac(theta)
    h = 1e-6
    J_fd = np.column_stack(
        [
            (problem.fun(theta + h * np.eye(st.n_total)[i]) - problem.fun(theta - h * np.eye(st.n_total)[i])) / (2 * h)
            for i in range(st.n_total)
        ]
    )
    np.testing.assert_allclose(J, J_fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())


def test_initial_state_estimate_vs_zero(siso):
    # a record cut from a longer run: with filters from rest the start-up transient adds to the
    # loss; estimating the initial state removes it (both fits stay within 3 SE here)
    s = _system_siso2(11, n=8000)
    y, u = s["y"][3000:], s["u"][3000:]
    est = box_jenkins(y, u, delays=3, **s["orders"])
    zero = box_jenkins(y, u, delays=3, initial="zero", **s["orders"])
    assert est.fit_info["initial"] == "estimate" and zero.fit_info["initial"] == "zero"
    assert est.loss < zero.loss
    _assert_within_3se(est, _truth(s))
    assert est.fit_info["n_skip"] == 4 and zero.fit_info["n_skip"] == 0


def test_result_is_immutable(siso_fit):
    with pytest.raises(AttributeError):
        siso_fit.loss = 0.0
    with pytest.raises(ValueError):
        siso_fit.B[0][0] = 1.0
    with pytest.raises(ValueError):
        siso_fit.covariance[0, 0] = 1.0


def test_fit_is_deterministic(siso, siso_fit):
    again = box_jenkins(siso["y"], siso["u"], delays=3, **siso["orders"])
    np.testing.assert_array_equal(again.parameters, siso_fit.parameters)


# --------------------------------------------------------------------------- residual tests


def test_whiteness_of_a_correct_fit_passes(siso_fit, miso_scan):
    # [L] section 16.6: 25 lags, 99 % band 2.576/sqrt(N); Ljung-Box [LB]
    for fit in (siso_fit, miso_scan):
        wt = fit.whiteness
        assert isinstance(wt, WhitenessTest)
        assert wt.bound == pytest.approx(2.5758293 / np.sqrt(wt.n_samples), rel=1e-6)
        assert wt.white and wt.independent and wt.passed
        assert wt.lags.tolist() == list(range(1, 26)) and wt.cross_lags.tolist() == list(range(-25, 26))
        assert wt.dof == 25 - (len(fit.C) - 1) - (len(fit.D) - 1)


def test_whiteness_of_an_under_ordered_noise_model_fails():
    # resonant coloured noise 1/(1 - 1.6 q^-1 + 0.8 q^-2) fitted with no noise model (nc = nd = 0)
    rng = np.random.default_rng(2)
    n = 5000
    u = rng.standard_normal(n)
    y = scipy.signal.lfilter([0, 1.0, 0.5], [1, -0.7], u) + scipy.signal.lfilter(
        [1.0], [1, -1.6, 0.8], 0.3 * rng.standard_normal(n)
    )
    fit = box_jenkins(y, u, nb=2, nc=0, nd=0, nf=1, delays=1)
    assert not fit.whiteness.white and fit.whiteness.p_value < 1e-10
    assert not fit.whiteness.autocorrelation_inside
    # the right noise order passes
    good = box_jenkins(y, u, nb=2, nc=0, nd=2, nf=1, delays=1)
    assert good.whiteness.white


def test_whiteness_test_statistics_by_hand():
    rng = np.random.default_rng(4)
    e = rng.standard_normal(2000)
    u = scipy.signal.lfilter([1.0], [1, -0.9], rng.standard_normal(2000))
    wt = whiteness_test(e, u, max_lag=10)
    x = e - e.mean()
    r = np.array([x[k:] @ x[:-k] for k in range(1, 11)]) / (x @ x)
    np.testing.assert_allclose(wt.autocorrelation, r, atol=1e-12)
    q = 2000 * 2002 * np.sum(r**2 / (2000 - np.arange(1, 11)))
    assert wt.ljung_box == pytest.approx(q, rel=1e-10)
    assert wt.p_value == pytest.approx(scipy.stats.chi2.sf(q, 10), rel=1e-10)
    # eps white and independent of u: the cross test's statistic is ~chi2(21)
    assert wt.cross_dof[0] == 21 and wt.cross_p_value[0] > 0.01
    # residuals that still contain the input fail the cross-correlation test
    assert not whiteness_test(e + 0.2 * np.roll(u, 2), u, max_lag=10).independent


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs, error",
    [
        (dict(y=np.ones(99)), DataError),  # mismatched lengths
        (dict(y=np.r_[np.nan, np.ones(99)]), DataError),  # NaN in y
        (dict(u=np.r_[np.ones(99), np.inf]), DataError),  # inf in u
        (dict(u=np.zeros(100)), DataError),  # identically zero input
        (dict(y=np.ones((100, 2))), DataError),  # y not 1-D
        (dict(u=np.ones((100, 2)), nb=[2, 2, 2]), ParameterError),  # per-input list of wrong length
        (dict(nb=0), ParameterError),
        (dict(nc=-1), ParameterError),
        (dict(nd=-2), ParameterError),
        (dict(nf=-1), ParameterError),
        (dict(nf=1.5), ParameterError),
        (dict(nb=True), ParameterError),
        (dict(delays=-1), ParameterError),
        (dict(delay_range=(5, 2)), ParameterError),
        (dict(focus="sim"), ParameterError),
        (dict(initial="rest"), ParameterError),
        (dict(delay_search="ga"), ParameterError),
        (dict(stability_radius=1.5), ParameterError),
    ],
)
def test_bad_input_raises_one_line_error(kwargs, error):
    rng = np.random.default_rng(0)
    args = dict(y=rng.standard_normal(100), u=rng.standard_normal(100), nb=2, nc=1, nd=1, nf=1, delays=1)
    args.update(kwargs)
    with pytest.raises(error) as info:
        box_jenkins(args.pop("y"), args.pop("u"), **args)
    assert "\n" not in str(info.value) and str(info.value)


def test_too_few_samples():
    rng = np.random.default_rng(0)
    with pytest.raises(DataError, match="too few samples") as info:
        box_jenkins(rng.standard_normal(60), rng.standard_normal(60))  # defaults: 21 parameters
    assert "\n" not in str(info.value)


def test_from_polynomials_rejects_non_monic():
    with pytest.raises(ParameterError, match="monic"):
        BoxJenkinsResult.from_polynomials([1.0], [2.0, 0.5])
    with pytest.raises(ParameterError, match="monic"):
        BoxJenkinsResult.from_polynomials([1.0], [1.0, 0.5], C=[0.5, 1.0])
    with pytest.raises(ParameterError):
        BoxJenkinsResult.from_polynomials([[1.0], [2.0]], [[1.0]])


# --------------------------------------------------------------------------- steerfeel trial


@pytest.mark.slow
def test_steerfeel_trial1_vaf_close_to_true_model():
    # issue 3: on steerfeel's own synthetic trial the fifth-order BJ VAF is within a few points
    # of the true-parameter VAF (noise-free response against the noisy record, about 90 %)
    import steerfeel as sf
    from steerfeel.simulation import simulate

    rec = simulate(sf.DriverParams(), sf.trial(1), seed=0)
    clean = simulate(sf.DriverParams(), sf.trial(1), seed=0, noise=False)
    window = slice(6000, 24000)
    y, u, y0 = rec.theta_sw[window], rec.T_d[window], clean.theta_sw[window]
    vaf_true = (1 - np.sum((y - y0) ** 2) / np.sum(y**2)) * 100
    assert 88 < vaf_true < 92
    # the simulation focus (output-error B/F): the prediction focus's VAF is poorly determined on
    # these smooth 100 Hz records (see the box_jenkins Notes)
    fit = box_jenkins(y, u, delays=None, delay_range=(0, 10), focus="simulation")
    assert abs(fit.vaf(y, u) - vaf_true) < 3.0
    _assert_stable(fit)
