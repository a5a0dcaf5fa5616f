"""Profile-likelihood intervals (identification.fit.uncertainty.profile_interval).

References: for a criterion quadratic in the search coordinates the profile
interval is the linearised one exactly (the profile of a quadratic form);
for a nonlinear regression with white Gaussian noise it is the classical
likelihood-ratio interval, Delta SSR / sigma_hat^2 = chi2_1(0.95)
(Venzon & Moolgavkar 1988; Bates & Watts, Nonlinear Regression Analysis,
1988, section 6.1), computed here independently in closed form: the
amplitude of y = a exp(-b t) is linear, so the profile over b is explicit.
"""

import math

import numpy as np
import pytest
import scipy.optimize
import scipy.stats

import steerfeel as sf
from identification.engine.problem import Problem
from identification.fit.objective import PredictionError, TrialTarget
from identification.fit.uncertainty import profile_interval

K95 = scipy.stats.chi2.ppf(0.95, 1)


class _Target:
    """The parts of a TrialTarget the uncertainty code uses: white, unfiltered residuals."""

    def __init__(self, n, sigma2):
        self.window = (0, n)
        self.noise_model = None
        self.innovation_variance = sigma2

    def weight(self, x):
        return np.asarray(x, float)


class _Regression:
    """Objective interface of identification.fit.objective.PredictionError for y = f(t; theta) + noise."""

    def __init__(self, t, y, f, sigma2):
        self.t, self.y, self.f = t, y, f
        self.targets = (_Target(len(t), sigma2),)

    def params(self, values):
        return dict(values)

    def simulate(self, params):
        return [self.f(self.t, **params)]

    def residuals(self, values):
        r = self.f(self.t, **values) - self.y
        return [r / math.sqrt(len(r) * self.targets[0].innovation_variance)]

    def __call__(self, values):
        r = self.residuals(values)[0]
        return float(r @ r)


def _exp_decay(t, a, b):
    return a * np.exp(-b * t)


def _fit(obj, problem, start):
    sol = scipy.optimize.least_squares(
        lambda z: obj.residuals(problem.from_search(z))[0],
        problem.to_search(start),
        bounds=problem.search_bounds,
        xtol=1e-14,
        ftol=1e-14,
        gtol=1e-14,
    )
    return problem.from_search(sol.x)


def _decay_data(seed, *, n=60, sigma=0.25):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 4.0, n)
    return t, _exp_decay(t, 1.0, 0.8) + sigma * rng.standard_normal(n)


def test_quadratic_criterion_gives_the_linearised_interval():
    # a straight line, linear coordinates: the criterion is exactly quadratic
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 400)
    y = 0.3 + 2.0 * t + 0.1 * rng.standard_normal(t.size)
    obj = _Regression(t, y, lambda t, c0, c1: c0 + c1 * t, 0.01)
    problem = Problem(["c0", "c1"], [-10.0, -10.0], [10.0, 10.0], objective=obj)
    est = _fit(obj, problem, {"c0": 0.0, "c1": 1.0})
    for name in ("c0", "c1"):
        iv = profile_interval(obj, problem, est, name, max_lag=0, rtol=1e-3)
        assert iv.converged and not (iv.lower_open or iv.upper_open)
        np.testing.assert_allclose([iv.lower, iv.upper], [iv.linear_lower, iv.linear_upper], rtol=1e-6, atol=1e-9)
        # and the linearised interval is the textbook one: sigma_hat^2 (X'X)^-1 with sigma_hat^2 = SSR / n
        X = np.column_stack([np.ones_like(t), t])
        r = y - X @ np.array([est["c0"], est["c1"]])
        i = ["c0", "c1"].index(name)
        se = math.sqrt((r @ r / t.size) * np.linalg.inv(X.T @ X)[i, i])
        assert iv.upper - iv.lower == pytest.approx(2 * math.sqrt(K95) * se, rel=1e-6)


def _closed_form_profile_interval(t, y, b_hat, threshold_ssr):
    # a(b) = sum(y e) / sum(e^2) minimises the SSR for each b; the interval ends are roots of SSR(b) - SSR_min
    def ssr(b):
        e = np.exp(-b * t)
        a = (y @ e) / (e @ e)
        r = y - a * e
        return r @ r

    s_min = ssr(b_hat)
    g = lambda b: ssr(b) - s_min - threshold_ssr  # noqa: E731
    lo = scipy.optimize.brentq(g, 1e-3, b_hat, xtol=1e-12)
    hi = scipy.optimize.brentq(g, b_hat, 50.0, xtol=1e-12)
    return lo, hi


def test_nonlinear_interval_is_the_likelihood_ratio_interval():
    t, y = _decay_data(4)
    sigma2 = 0.25**2
    obj = _Regression(t, y, _exp_decay, sigma2)
    problem = Problem(["a", "b"], [0.01, 0.01], [100.0, 100.0], transforms=["log", "log"], objective=obj)
    est = _fit(obj, problem, {"a": 1.0, "b": 1.0})
    iv = profile_interval(obj, problem, est, "b", max_lag=0, rtol=1e-4, max_points=30)
    assert iv.converged
    # with max_lag=0 the adjustment is the variance of the scaled residuals r / sqrt(n sigma2), so the
    # threshold is Delta SSR = chi2 * sigma_hat^2 with sigma_hat^2 the residual variance
    r = y - _exp_decay(t, **est)
    assert iv.adjustment == pytest.approx(np.var(r) / (t.size * sigma2), rel=1e-6)
    lo, hi = _closed_form_profile_interval(t, y, est["b"], K95 * np.var(r))
    assert iv.lower == pytest.approx(lo, rel=1e-3) and iv.upper == pytest.approx(hi, rel=1e-3)
    # this case is far from quadratic: the profile interval is visibly asymmetric, the linearised one is not
    assert (iv.upper - iv.estimate) / (iv.estimate - iv.lower) > 1.15
    # the linearised interval is symmetric about the given value (iv.estimate is the profile's own minimum)
    assert iv.linear_upper - est["b"] == pytest.approx(est["b"] - iv.linear_lower, rel=1e-9)


def test_side_without_a_crossing_is_open_at_the_bound():
    t, y = _decay_data(4)
    obj = _Regression(t, y, _exp_decay, 0.25**2)
    wide = Problem(["a", "b"], [0.01, 0.01], [100.0, 100.0], transforms=["log", "log"], objective=obj)
    est = _fit(obj, wide, {"a": 1.0, "b": 1.0})
    full = profile_interval(obj, wide, est, "b", max_lag=0)
    cap = est["b"] + 0.3 * (full.upper - est["b"])
    capped = Problem(["a", "b"], [0.01, 0.01], [100.0, cap], transforms=["log", "log"], objective=obj)
    iv = profile_interval(obj, capped, est, "b", max_lag=0)
    assert iv.upper_open and not iv.lower_open and iv.upper == pytest.approx(cap, rel=1e-12)
    assert iv.lower == pytest.approx(full.lower, rel=0.02)


def _double_well(t, a, b):
    # residual entries: K (b - 1)(b - 1.3), eps (b - 1.3), a - b, then zeros (the data hold white noise there)
    out = np.zeros_like(t)
    out[0], out[1], out[2] = (b - 1.0) * (b - 1.3), 0.05 * (b - 1.3), a - b
    return out


def test_a_lower_basin_met_on_the_profile_rebases_the_interval():
    # the criterion along b has a local minimum near b = 1.008 and the global one at b = 1.3, the barrier
    # between them (about 3.5e-4) below the threshold; started at the local minimum, the profile meets
    # the lower basin, re-bases on it, and the interval spans both basins.  Reference: the exact profile
    # (a = b): S(b) - S_min = (b - 1)^2 (b - 1.3)^2 + 0.05^2 (b - 1.3)^2, ends by brentq
    rng = np.random.default_rng(3)
    t = np.arange(1003.0)
    y = np.concatenate([[0.0, 0.0, 0.0], 0.016 * rng.standard_normal(1000)])
    obj = _Regression(t, y, _double_well, 1.0 / t.size)  # scaled residual = raw residual
    problem = Problem(["a", "b"], [-5.0, -5.0], [5.0, 5.0], objective=obj)
    local = _fit(obj, problem, {"a": 0.95, "b": 0.95})
    assert local["b"] == pytest.approx(1.0083, abs=2e-3)
    iv = profile_interval(obj, problem, local, "b", max_lag=0, rtol=1e-3, max_points=40)
    assert iv.converged and iv.estimate == pytest.approx(1.3, abs=1e-6)

    def rise(b):
        return (b - 1.0) ** 2 * (b - 1.3) ** 2 + 0.05**2 * (b - 1.3) ** 2 - iv.threshold

    lo = scipy.optimize.brentq(rise, 0.0, 1.0)
    hi = scipy.optimize.brentq(rise, 1.3, 3.0)
    assert iv.lower == pytest.approx(lo, abs=2e-3) and iv.upper == pytest.approx(hi, abs=2e-3)
    assert iv.lower < local["b"] < iv.upper  # both basins inside


def test_basins_beyond_a_barrier_above_the_threshold_give_the_hull_flagged_disjoint():
    # the same double well with less noise: threshold about 4.5e-4, between the barrier seen from the
    # local minimum (3.5e-4) and from the global one (5.6e-4).  Started at the local minimum, the profile
    # crosses into the global basin and re-bases there; from there the barrier rises above the threshold,
    # but the local basin (2.1e-4 above the global minimum) is inside the confidence set: the interval is
    # the hull of both pieces, flagged disjoint, its lower end the crossing below the local basin
    rng = np.random.default_rng(3)
    t = np.arange(1003.0)
    y = np.concatenate([[0.0, 0.0, 0.0], 0.0108 * rng.standard_normal(1000)])
    obj = _Regression(t, y, _double_well, 1.0 / t.size)
    problem = Problem(["a", "b"], [-5.0, -5.0], [5.0, 5.0], objective=obj)
    local = _fit(obj, problem, {"a": 0.95, "b": 0.95})
    iv = profile_interval(obj, problem, local, "b", max_lag=0, rtol=1e-3, max_points=40)
    assert 3.6e-4 < iv.threshold < 5.5e-4, iv.threshold
    assert iv.converged and iv.disjoint and iv.estimate == pytest.approx(1.3, abs=1e-6)

    def rise(b):
        return (b - 1.0) ** 2 * (b - 1.3) ** 2 + 0.05**2 * (b - 1.3) ** 2 - iv.threshold

    assert iv.lower == pytest.approx(scipy.optimize.brentq(rise, 0.0, 1.0), abs=2e-3)
    assert iv.upper == pytest.approx(scipy.optimize.brentq(rise, 1.3, 3.0), abs=2e-3)
    # the barrier between the pieces is outside the set
    assert rise(1.15) > 0


def test_profile_interval_coverage_on_a_nonlinear_regression():
    # 300 replicates of y = exp(-0.8 t) + noise, 60 samples: coverage of the true b near 0.95
    # (binomial 3-sigma band 0.912-0.988); the linearised interval is printed beside it
    hits, lin_hits, n = 0, 0, 300
    for seed in range(n):
        t, y = _decay_data(1000 + seed)
        obj = _Regression(t, y, _exp_decay, 0.25**2)
        problem = Problem(["a", "b"], [0.01, 0.01], [100.0, 100.0], transforms=["log", "log"], objective=obj)
        est = _fit(obj, problem, {"a": 1.0, "b": 1.0})
        iv = profile_interval(obj, problem, est, "b", max_lag=0)
        hits += iv.covers(0.8)
        lin_hits += iv.linear_lower <= 0.8 <= iv.linear_upper
    print(f"coverage: profile {hits / n:.3f}, linearised {lin_hits / n:.3f}")
    assert 0.912 <= hits / n <= 0.988


def test_bad_requests_fail_clearly():
    t, y = _decay_data(4)
    obj = _Regression(t, y, _exp_decay, 0.25**2)
    problem = Problem(["a", "b"], [0.01, 0.01], [100.0, 100.0], transforms=["log", "log"], objective=obj)
    est = _fit(obj, problem, {"a": 1.0, "b": 1.0})
    with pytest.raises(ValueError, match="cannot profile 'c': not a free parameter"):
        profile_interval(obj, problem, est, "c")
    with pytest.raises(ValueError, match="level"):
        profile_interval(obj, problem, est, "b", level=1.5)


def test_profile_of_a_well_determined_driver_parameter_is_near_its_linearised_interval(short_windows):
    # steerfeel's own model, one 120 s trial 1 record at the default driver, I_arm and q_e free:
    # I_arm is well determined (docs/validation.md), so its criterion is close to quadratic over
    # its interval and the two intervals agree to a few per cent of their width
    truth = sf.DriverParams()
    rec = short_windows(sf.simulate(truth, sf.trial(1, duration=120.0), seed=5, driver="x"))
    target = TrialTarget.from_record(rec, innovation_variance=np.var(rec.theta_sw) * 1e-2)
    obj = PredictionError([target], base=truth)
    problem = Problem.from_params(["I_arm", "q_e"], objective=obj)
    start = {"I_arm": truth.I_arm, "q_e": truth.q_e}
    sol = scipy.optimize.least_squares(
        lambda z: np.concatenate(obj.residuals(problem.from_search(z))),
        problem.to_search(start),
        bounds=problem.search_bounds,
        x_scale="jac",
    )
    est = problem.from_search(sol.x)
    iv = profile_interval(obj, problem, est, "I_arm")
    width = iv.linear_upper - iv.linear_lower
    assert iv.converged and iv.lower < est["I_arm"] < iv.upper
    assert abs(iv.lower - iv.linear_lower) < 0.1 * width and abs(iv.upper - iv.linear_upper) < 0.1 * width


def test_identify_reports_the_configured_profile_intervals_and_resumes_them(tmp_path, default_short_records):
    # ci profile, step 1 only, 120 s records: the interval of a well-determined parameter brackets its
    # estimate, lands in result.json and the table, and a rerun on the checkpoint gives the same numbers
    from identification import IdentificationResult, identify, profile

    recs = default_short_records
    cfg = profile("ci").replace(steps=(1,), per_trial=False, snr=False, profile_intervals=("I_arm",))
    res = identify(recs, config=cfg, seed=2, checkpoint=tmp_path / "ckpt", driver="x")
    iv = res.profile_intervals["I_arm"]
    assert iv["lower"] < res.params.I_arm < iv["upper"] and not (iv["lower_open"] or iv["upper_open"])
    assert iv["linear_lower"] < res.params.I_arm < iv["linear_upper"]
    assert "I_arm: 95 % profile-likelihood interval" in res.table()
    res.save(tmp_path / "out")
    assert IdentificationResult.load(tmp_path / "out").profile_intervals == res.to_dict()["profile_intervals"]
    again = identify(recs, config=cfg, seed=2, checkpoint=tmp_path / "ckpt", driver="x")
    assert again.profile_intervals == res.profile_intervals


def test_strongly_correlated_pairs_are_flagged_with_a_pointer_to_profiles():
    from identification.fit.procedure import _correlated_pairs

    corr = {
        "names": ["q_e", "tau_theta_a", "V_theta_a"],
        "matrix": [[1.0, 0.2, -0.1], [0.2, 1.0, -0.998], [-0.1, -0.998, 1.0]],
    }
    [flag] = _correlated_pairs(corr)
    assert flag["names"] == ["tau_theta_a", "V_theta_a"] and flag["correlation"] == -0.998
    assert "not computed for tau_theta_a, V_theta_a" in flag["message"]
    [flag] = _correlated_pairs(corr, profiled=("tau_theta_a", "V_theta_a"))
    assert "see their profile-likelihood intervals" in flag["message"]
    assert _correlated_pairs({"names": ["q_e"], "matrix": []}) == []  # uncertainty not computed
