"""Weighted prediction error (Niu & Cole eq. 3), metrics and the W noise scaling."""

import numpy as np
import pytest
import scipy.signal

import steerfeel as sf
from identification.engine.problem import Problem
from identification.fit.noise import propagate_W_uncertainty, sample_variance_se, scale_process_noise
from identification.fit.objective import PENALTY, PredictionError, TrialTarget, lowpass_coefficients
from identification.metrics import model_efficiency, vaf

UNSTABLE = dict(k_r=20.0, c_a=0.1, I_arm=0.01, tau_theta_a=0.15)  # unstable in trial 1 (tests/model/test_driver.py)


@pytest.fixture(scope="module")
def records():
    truth = sf.DriverParams()
    return {n: sf.simulate(truth, sf.trial(n, duration=120.0), seed=11, driver="x") for n in (1, 2, 3)}


def test_lowpass_is_the_prewarped_bilinear_second_order_filter():
    # reference: |(w_c/(j w + w_c))^2| = 1/2 at w = w_c and 1 at DC; the bilinear transform
    # prewarped at f_c keeps the value at f_c exactly (scipy.signal.bilinear with the prewarped corner)
    for f_c, dt in ((5.0, 0.01), (3.0, 0.01), (3.0, 0.007)):
        b, a = lowpass_coefficients(f_c, dt)
        _, h = scipy.signal.freqz(b, a, worN=[0.0, 2 * np.pi * f_c * dt])
        np.testing.assert_allclose(np.abs(h), [1.0, 0.5], rtol=1e-12)
        w_a = 2 / dt * np.tan(np.pi * f_c * dt)
        b1, a1 = scipy.signal.bilinear([w_a], [1.0, w_a], fs=1 / dt)
        np.testing.assert_allclose(b, np.polymul(b1, b1), rtol=1e-12)
        np.testing.assert_allclose(a, np.polymul(a1, a1), rtol=1e-12)
    with pytest.raises(sf.ParameterError, match="Nyquist"):
        lowpass_coefficients(60.0, 0.01)


def test_filters_run_from_the_start_of_the_record(records):
    rec = records[2]
    tg = TrialTarget.from_record(rec)
    x = np.sin(np.arange(rec.n_samples) * 0.01)
    b, a = lowpass_coefficients(3.0, 0.01)
    k0, k1 = tg.window
    np.testing.assert_array_equal(tg.weight(x), scipy.signal.lfilter(b, a, x)[k0:k1])
    assert (k0, k1) == (6000, 12000) or (k0, k1) == (6000, rec.n_samples) or k1 <= rec.n_samples
    assert tg.f_c == 3.0 and TrialTarget.from_record(records[1]).f_c == 5.0


def test_cost_is_zero_at_the_truth_on_noise_free_data_and_positive_elsewhere(short_windows):
    truth = sf.DriverParams()
    recs = [short_windows(sf.simulate(truth, sf.trial(n, duration=120.0), seed=3, noise=False)) for n in (1, 3)]
    obj = PredictionError([TrialTarget.from_record(r) for r in recs], base=truth)
    assert obj({}) < 1e-25
    assert obj({"c_a": 2.2}) > 1e-6 and obj({"tau_vi": 0.21}) > 1e-6


def test_unstable_loop_gets_the_finite_penalty(records):
    tg = [TrialTarget.from_record(records[n]) for n in (1, 3)]
    assert PredictionError(tg, base=sf.DriverParams(), penalty=PENALTY)(UNSTABLE) == PENALTY
    obj = PredictionError(tg, base=sf.DriverParams())
    with pytest.raises(sf.UnstableClosedLoop):
        obj(UNSTABLE)
    assert obj.residuals(UNSTABLE) is None
    assert np.isfinite(obj({"c_a": 5.0}))
    # through the optimiser's problem: finite penalty, counted
    problem = Problem.from_params(["c_a", "k_r", "I_arm", "tau_theta_a"], objective=obj)
    z = problem.to_search(UNSTABLE)
    assert problem.evaluate(z) == problem.penalty and problem.n_penalised == 1


def test_trials_are_combined_in_units_of_their_innovation_variance(records):
    class Identity:
        noise_variance = 4.0

        def prewhiten(self, x):
            return x

    p = sf.DriverParams(c_a=2.5)
    one = PredictionError([TrialTarget.from_record(records[1])], base=p)({})
    scaled = PredictionError([TrialTarget.from_record(records[1], noise_model=Identity())], base=p)({})
    assert scaled == pytest.approx(one / 4.0, rel=1e-12)
    both = PredictionError([TrialTarget.from_record(records[n]) for n in (1, 2)], base=p)({})
    two = PredictionError([TrialTarget.from_record(records[2])], base=p)({})
    assert both == pytest.approx(one + two, rel=1e-12)


def test_vaf_and_model_efficiency_by_hand():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    s = np.array([1.0, 2.0, 2.0, 5.0])
    assert vaf(y, s) == pytest.approx((1 - 2 / 30) * 100)  # eq. 4, not mean-removed
    assert model_efficiency(y, s) == pytest.approx(1 - 2 / 5)


def test_sample_variance_se_of_white_noise():
    # Bartlett: for white noise var(s^2) = 2 sigma^4 / N
    x = np.random.default_rng(0).standard_normal(100_000) * 3.0
    assert sample_variance_se(x) == pytest.approx(np.sqrt(2 * 81 / 1e5), rel=0.05)


@pytest.mark.slow
def test_noise_scaling_recovers_the_true_W():
    # known answer: data from the default driver (W = 6 N m, all noises on), three 300 s trials;
    # scaling from W = 2 at the true other parameters recovers W within 3 standard errors
    truth = sf.DriverParams()
    recs = [sf.simulate(truth, sf.trial(n), seed=11, driver="x") for n in (1, 2, 3)]
    tg = [TrialTarget.from_record(r) for r in recs]
    res = scale_process_noise(tg, truth.replace(W=2.0))
    assert res.bracketed and res.model_variance == pytest.approx(res.residual_variance, rel=1e-4)
    assert abs(res.W - 6.0) < 3 * res.se and res.se < 0.5


def test_W_uncertainty_propagates_the_other_parameters_through_the_implicit_W(records, short_windows):
    # independent reference: dW/dtheta of the implicit function g(W, theta) = 0 equals the change of
    # the re-solved root (brentq at theta +- h); with zero covariance the se is the sampling term alone,
    # and with cov = diag(s^2) the propagated term is |dW/dtheta| s.
    tg = [TrialTarget.from_record(short_windows(records[n])) for n in (1, 3)]
    base = sf.DriverParams()
    root = scale_process_noise(tg, base)
    p = base.replace(W=root.W)
    names = ["V_psi", "tau_vi"]
    zero = propagate_W_uncertainty(tg, p, names=names, cov=np.zeros((2, 2)))
    assert zero["se_parameters"] == 0.0 and zero["se"] == pytest.approx(zero["se_sampling"], rel=1e-12)
    assert zero["se_sampling"] == pytest.approx(root.se, rel=1e-2)  # same terms as scale_process_noise
    assert zero["W_resolved"] == pytest.approx(root.W, rel=1e-5)
    for name in names:
        x = getattr(base, name)
        h = 0.02 * x
        Wp = scale_process_noise(tg, p.replace(**{name: x + h})).W
        Wm = scale_process_noise(tg, p.replace(**{name: x - h})).W
        assert zero["dW_dtheta"][name] == pytest.approx((Wp - Wm) / (2 * h), rel=2e-2)
    s = np.array([0.1 * base.V_psi, 0.1 * base.tau_vi])
    full = propagate_W_uncertainty(tg, p, names=names, cov=np.diag(s**2))
    d = np.array([full["dW_dtheta"][n] for n in names])
    assert full["se_parameters"] == pytest.approx(float(np.sqrt(np.sum((d * s) ** 2))), rel=1e-9)
    assert full["se"] == pytest.approx(np.hypot(full["se_sampling"], full["se_parameters"]), rel=1e-12)
    assert full["se"] > zero["se"]


def test_noise_scaling_without_root_keeps_the_bound_and_says_so(records, short_windows):
    # data from the default driver (W = 6 N m).  (a) W searched in [0.5, 1]: the prediction
    # error exceeds the model noise even at the upper bound.  (b) a model whose measurement
    # noise alone (V_e = 1 m, V_psi = 0.3 rad) exceeds the residual, W searched in [5, 7]:
    # no root, W stays at the lower bound.
    rec = short_windows(records[1])
    tg = [TrialTarget.from_record(rec)]
    up = scale_process_noise(tg, sf.DriverParams(), bounds=(0.5, 1.0))
    assert not up.bracketed and up.W == 1.0 and "upper bound" in up.message
    assert up.residual_variance > up.model_variance
    low = scale_process_noise(tg, sf.DriverParams(V_e=1.0, V_psi=0.3, V_theta_a=0.2), bounds=(5.0, 7.0))
    assert not low.bracketed and low.W == 5.0 and "lower bound" in low.message
    assert low.model_variance > low.residual_variance
    for res in (up, low):
        assert "no root" in res.message and "\n" not in res.message and np.isnan(res.se)
