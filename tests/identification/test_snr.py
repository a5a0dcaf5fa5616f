"""The SNR parameterisation of Niu & Cole section 5: fixed point, its limit, objective, re-identification."""

import dataclasses
import json
import math
import pickle

import numpy as np
import pytest
import scipy.signal

import steerfeel as sf
from identification.engine.optimize import OptimizerConfig
from identification.fit.config import FitConfig
from identification.fit.objective import PredictionError, TrialTarget
from identification.fit.snr import (
    CHANNELS,
    SNR_NAMES,
    STD_NAMES,
    SNRPredictionError,
    SNRResult,
    identify_snr,
    implied_snr,
    snr_bounds,
    snr_fixed_point,
    snr_limits,
    snr_problem,
)

UNSTABLE = dict(k_r=20.0, c_a=0.1, I_arm=0.01, tau_theta_a=0.15)  # unstable in trial 1 (tests/model/test_driver.py)


@pytest.fixture(scope="module")
def truth():
    return sf.DriverParams()


@pytest.fixture(scope="module")
def target3(truth):
    """Trial 3 (300 s, identification window 60-240 s) from a noise-free record of the defaults."""
    return TrialTarget.from_record(sf.simulate(truth, sf.trial(3), seed=4, noise=False))


@pytest.fixture(scope="module")
def short_targets(truth, short_windows):
    """Noisy 120 s records of trials 2 and 3 (identification 20-100 s), as targets."""
    return [
        TrialTarget.from_record(short_windows(sf.simulate(truth, sf.trial(n, duration=120.0), seed=9, driver="a")))
        for n in (2, 3)
    ]


def _rms_public(params, target):
    """RMS of the four channels over the window, from the public DriverModel API only."""
    model = sf.DriverModel(params, target.trial)
    k0, k1 = target.window
    det = model.predict(target.r, target.T_d, outputs=CHANNELS)
    cov = model.noise_covariance(outputs=CHANNELS)
    return {c: math.sqrt(float(np.mean(det[c][k0:k1] ** 2)) + cov.var(c)) for c in CHANNELS}


def test_fixed_point_recovers_the_stds_that_imply_the_snrs(truth, target3):
    # known answer: the SNRs the defaults imply (RMS from the model / their own stds) have the
    # defaults' stds as a fixed point; started from 3x and 1/3x those stds the solver returns them
    rms = _rms_public(truth, target3)
    snr = {n: rms[c] / getattr(truth, s) for n, c, s in zip(SNR_NAMES, CHANNELS, STD_NAMES)}
    assert implied_snr(truth, target3) == pytest.approx(snr, rel=1e-9)
    for factor in (3.0, 1.0 / 3.0):
        sol = snr_fixed_point(truth, target3, snr, start={s: factor * getattr(truth, s) for s in STD_NAMES})
        assert sol.converged, sol.message
        for s in STD_NAMES:
            assert sol.stds[s] == pytest.approx(getattr(truth, s), rel=1e-6)
        assert sol.n_models <= 12
        # the reported RMS and achieved SNRs are those of the public model at the returned stds
        assert sol.rms == pytest.approx(_rms_public(sol.params(truth), target3), rel=1e-8)
        assert sol.snr == pytest.approx(snr, rel=1e-6)


def test_fixed_point_with_a_subset_keeps_the_other_stds(truth, target3):
    snr = {k: v for k, v in implied_snr(truth, target3).items() if k in ("SNR_W", "SNR_e")}
    start = truth.replace(W=20.0, V_e=0.01, V_psi=0.02)  # V_psi, V_theta_a are kept at these values
    sol = snr_fixed_point(start, target3, snr)
    assert sol.converged, sol.message
    assert sol.stds["V_psi"] == 0.02 and sol.stds["V_theta_a"] == truth.V_theta_a
    # the kept V_psi changes the Kalman gain, so W and V_e move; the requested SNRs are met, and the
    # unrequested ones are the SNRs the kept stds imply
    assert sol.snr["SNR_W"] == pytest.approx(snr["SNR_W"], rel=1e-7)
    assert sol.snr["SNR_e"] == pytest.approx(snr["SNR_e"], rel=1e-7)
    assert sol.snr["SNR_psi"] == pytest.approx(sol.rms["psi"] / 0.02, rel=1e-12)


def test_snr_W_limit_is_the_T_a_noise_of_w_alone_as_W_grows(truth, target3):
    lim = snr_limits(truth, target3)
    # at the defaults: 0.3108 W of T_a noise is due to w at W = 6; as W -> inf the filter relies on
    # the measurements and the ratio falls to 0.30634; the measurement-noise limits vanish
    assert lim["SNR_W"] == pytest.approx(0.306343, abs=2e-6)
    assert lim["SNR_e"] < 1e-3 and lim["SNR_psi"] < 1e-3 and lim["SNR_theta_a"] < 1e-3
    # verify numerically: RMS(T_a)/W (public API) decreases towards the limit from above
    ratios = [_rms_public(truth.replace(W=W), target3)["T_a"] / W for W in (6.0, 60.0, 600.0, 6e4)]
    assert all(a > b for a, b in zip(ratios, ratios[1:]))
    assert ratios[0] == pytest.approx(implied_snr(truth, target3)["SNR_W"], rel=1e-9)
    assert 0 < ratios[-1] - lim["SNR_W"] < 1e-4

    below = snr_fixed_point(truth, target3, {"SNR_W": 0.99 * lim["SNR_W"]})
    assert not below.converged
    assert "no SNR fixed point" in below.message and "below its limit 0.3063" in below.message
    assert "\n" not in below.message
    assert all(math.isfinite(v) and v > 0 for v in below.stds.values())
    assert below.n_models <= 10
    above = snr_fixed_point(truth, target3, {"SNR_W": 1.01 * lim["SNR_W"]})
    assert above.converged, above.message
    assert above.snr["SNR_W"] == pytest.approx(1.01 * lim["SNR_W"], rel=1e-7)
    assert above.stds["W"] > 50.0  # close to the limit the noise dominates T_a: W is large


def test_unstable_loop_and_bad_input(short_windows):
    tg = TrialTarget.from_record(
        short_windows(sf.simulate(sf.DriverParams(), sf.trial(1, duration=120.0), seed=2, noise=False))
    )
    bad = sf.DriverParams().replace(**UNSTABLE)
    sol = snr_fixed_point(bad, tg, {"SNR_W": 1.0})
    assert not sol.converged and "unstable" in sol.message and "\n" not in sol.message
    assert all(math.isfinite(v) and v > 0 for v in sol.stds.values())
    with pytest.raises(sf.ParameterError, match="unknown SNR 'SNR_x'"):
        snr_fixed_point(sf.DriverParams(), tg, {"SNR_x": 1.0})
    with pytest.raises(sf.ParameterError, match="SNR_e must be a positive"):
        snr_fixed_point(sf.DriverParams(), tg, {"SNR_e": -1.0})
    with pytest.raises(sf.ParameterError, match="cannot both be free"):
        snr_problem(["SNR_W", "W"], targets=[tg], base=sf.DriverParams())


def test_objective_equals_the_prediction_error_at_the_implied_stds(truth, short_targets):
    values = {"SNR_W": 0.55, "SNR_e": 9.0, "SNR_psi": 4.0, "c_a": 2.5}
    obj = SNRPredictionError(short_targets, base=truth)
    base = truth.replace(c_a=2.5)
    expected = 0.0
    for tg in short_targets:
        sol = snr_fixed_point(base, tg, {k: v for k, v in values.items() if k.startswith("SNR")}, tol=1e-9)
        assert sol.converged
        expected += PredictionError([tg], base=sol.params(base))({})
    assert obj(values) == pytest.approx(expected, rel=1e-9)
    # each trial has its own stds from the shared SNRs
    p2, p3 = obj.trial_params(values)
    assert p2.W != p3.W and p2.c_a == p3.c_a == 2.5
    # deterministic and picklable: the same number in a copy
    assert pickle.loads(pickle.dumps(obj))(values) == obj(values)
    # no fixed point: UnstableClosedLoop with the fixed point's message ...
    with pytest.raises(sf.UnstableClosedLoop, match="no SNR fixed point"):
        obj({"SNR_W": 0.2, "SNR_e": 9.0})
    # ... which the optimiser's Problem turns into its finite penalty, counted
    problem = snr_problem(
        ["SNR_W", "SNR_e"], targets=short_targets, base=truth, bounds={"SNR_W": (0.1, 10.0), "SNR_e": (1.0, 100.0)}
    )
    assert problem.transforms == ("log", "log")
    assert problem.evaluate(problem.to_search({"SNR_W": 0.2, "SNR_e": 9.0})) == problem.penalty
    assert problem.n_penalised == 1 and problem.penalty_reasons == {"UnstableClosedLoop": 1}
    assert problem.evaluate(problem.to_search({"SNR_W": 0.55, "SNR_e": 9.0})) < 1e3


def test_objective_residuals_come_from_the_fixed_points_last_loop(truth, short_targets):
    # the objective takes each trial's prediction from the loop its fixed point ended on (no rebuild, the
    # prediction stopping at the window's end): the residuals of a fresh build at the solution's stds, to
    # rounding (1e-11 relative on the sum of squares; the causal weighting makes the cut exact)
    values = {"SNR_W": 0.55, "SNR_e": 9.0, "SNR_psi": 4.0, "k_r": 1.2}
    obj = SNRPredictionError(short_targets, base=truth)
    got = obj.residuals(values)
    for tg, p, r in zip(short_targets, obj.trial_params(values), got):
        (ref,) = PredictionError([tg], base=p).residuals({})
        assert r.shape == ref.shape
        assert float(np.dot(r, r)) == pytest.approx(float(np.dot(ref, ref)), rel=1e-11)
        assert np.max(np.abs(r - ref)) <= 1e-9 * np.max(np.abs(ref))
    assert obj(values) == pytest.approx(sum(float(np.dot(r, r)) for r in got), rel=1e-14)
    # a prediction shorter than the window is refused, not silently cut
    with pytest.raises(sf.ParameterError, match="prediction of 10 samples"):
        short_targets[0].residual(np.zeros(10))


def test_fixed_point_sees_every_measured_input(truth, short_targets):
    # a measured lateral force on the vehicle (a wind trial) is part of the deterministic response whose
    # RMS the SNR scales the noise to: the fixed point's RMS is the public model's with F_y in it
    tg = short_targets[1]
    rng = np.random.default_rng(3)
    F_y = 3000.0 * scipy.signal.lfilter([0.02], [1.0, -0.98], rng.standard_normal(len(tg.r)))  # ~300 N std
    windy = dataclasses.replace(tg, F_y=F_y)
    snr = {"SNR_e": 9.0, "SNR_psi": 4.0}
    calm, wind = (snr_fixed_point(truth, t, snr, tol=1e-10) for t in (tg, windy))
    assert calm.converged and wind.converged
    model = sf.DriverModel(wind.params(truth), tg.trial)
    k0, k1 = tg.window
    det = model.predict(windy.r, windy.T_d, F_y=F_y, outputs=CHANNELS)
    cov = model.noise_covariance(outputs=CHANNELS)
    for c in CHANNELS:
        rms = math.sqrt(float(np.mean(det[c][k0:k1] ** 2)) + cov.var(c))
        assert wind.rms[c] == pytest.approx(rms, rel=1e-7), c
    # the force moves the fixed point's RMS(e) by 1.5e-4 relative (the stds follow it), 1500x the
    # agreement above: leaving F_y out of the response would fail it
    assert abs(wind.rms["e"] / calm.rms["e"] - 1.0) > 1e-5


def test_near_objective_gives_the_same_values_from_the_centre_in_fewer_builds(truth, short_targets):
    # the objective prepared at a stencil's centre starts each trial's fixed point there: the same value to
    # the fixed point's tolerance (1e-9 on log std; measured up to 1.2e-10 relative in the objective), fewer builds
    obj = SNRPredictionError(short_targets, base=truth, snr={"SNR_W": 0.55})
    centre = {"SNR_e": 9.0, "SNR_psi": 4.0, "c_a": 2.5}
    near = obj.near(centre)
    assert near.snr == obj.snr and [s["W"] for s in near.starts] == [sol.stds["W"] for sol in obj.solutions(centre)]
    for name, h in (("c_a", 1e-6), ("SNR_e", -1e-6), ("SNR_psi", 1e-4)):
        point = dict(centre, **{name: centre[name] * (1.0 + h)})
        cold, warm = obj.solutions(point), near.solutions(point)
        assert all(s.converged for s in cold + warm)
        assert sum(s.n_models for s in warm) < sum(s.n_models for s in cold), name
        for a, b in zip(cold, warm):
            for k in STD_NAMES:
                assert b.stds[k] == pytest.approx(a.stds[k], rel=5e-9), (name, k)
        assert near(point) == pytest.approx(obj(point), rel=1e-9), name
    # no fixed point at the centre: no prepared objective
    assert obj.near({"SNR_W": 0.2, "SNR_e": 9.0}) is None


def test_bounds_start_above_the_limits(truth, short_targets):
    limits = [snr_limits(truth, tg, names=("SNR_W",))["SNR_W"] for tg in short_targets]
    b = snr_bounds(truth, short_targets)
    assert b["SNR_W"][0] == pytest.approx(1.05 * max(limits), rel=1e-12) and b["SNR_W"][1] == 100.0
    assert b["SNR_e"] == (0.05, 1000.0)
    problem = snr_problem(["SNR_W", "SNR_psi", "c_a", "k_r", "t_s"], targets=short_targets, base=truth)
    assert problem.transforms == ("log", "log", "log", "log1p", "linear")
    assert problem.bounds["SNR_W"] == b["SNR_W"] and problem.bounds["c_a"] == sf.default_bounds()["c_a"]
    with pytest.raises(sf.ParameterError, match="not below the upper bound"):
        snr_bounds(truth, short_targets, upper={"SNR_W": 0.3})


@pytest.mark.slow
def test_identify_snr_recovers_the_snrs_and_round_trips(truth, tmp_path, short_windows):
    # truth: one SNR set (the one the defaults imply in trial 3), V_theta_a kept (unseen in trials 2
    # and 3); each trial's stds solve its own fixed point, and its record is simulated with them
    trials = {n: sf.trial(n, duration=120.0) for n in (2, 3)}
    clean = {
        n: TrialTarget.from_record(short_windows(sf.simulate(truth, trials[n], seed=5, noise=False))) for n in (2, 3)
    }
    snr_true = {k: v for k, v in implied_snr(truth, clean[3]).items() if k != "SNR_theta_a"}
    per_trial = {n: snr_fixed_point(truth, clean[n], snr_true).params(truth) for n in (2, 3)}
    records = {n: short_windows(sf.simulate(per_trial[n], trials[n], seed=5, driver="d")) for n in (2, 3)}
    config = FitConfig(optimizer=OptimizerConfig(pop_size=6, n_gen=1, n_refine=1, sqp_max_iter=4), later_n_gen=1)
    kw = dict(
        config=config,
        seed=1,
        unseen=("k_r", "tau_theta_a", "V_theta_a"),
        fixed=("c_a", "I_arm", "q_e", "t_s", "tau_vi"),
        checkpoint=tmp_path,
    )
    res = identify_snr(records, truth, **kw)

    # Tolerances.  SNR_W is scaled to the measured noise: its standard error (delta method) is about 3 %
    # with these 80 s windows, so 10 % is over 3 se.  SNR_e's sandwich se is 7-10 % here (seeds 5-7
    # gave errors of 15 %, 4 %, 8 %): 30 %.  SNR_psi is not determined by 80 s of two trials (se of
    # 100 % or more): the result must say so rather than match.
    assert set(res.snr) == {"SNR_W", "SNR_e", "SNR_psi"}
    assert res.snr["SNR_W"] == pytest.approx(snr_true["SNR_W"], rel=0.10)
    assert abs(res.snr["SNR_W"] - snr_true["SNR_W"]) < 3.5 * res.se["SNR_W"]
    assert res.snr["SNR_e"] == pytest.approx(snr_true["SNR_e"], rel=0.30)
    assert abs(res.snr["SNR_e"] - snr_true["SNR_e"]) < 3.5 * res.se["SNR_e"]
    assert res.se["SNR_psi"] / res.snr["SNR_psi"] > 0.5 > res.se["SNR_e"] / res.snr["SNR_e"]
    # per trial: the stds the SNRs imply, with the unseen V_theta_a kept and its implied SNR reported
    for n in (2, 3):
        p = res.params[n]
        assert p.V_theta_a == truth.V_theta_a and p.k_r == truth.k_r and p.c_a == truth.c_a
        assert res.implied_snr[n]["SNR_W"] == pytest.approx(res.snr["SNR_W"], rel=1e-7)
        assert res.implied_snr[n]["SNR_theta_a"] == pytest.approx(res.rms[n]["theta_a"] / truth.V_theta_a)
        assert res.vaf[n]["vaf_validation"] > 80.0
    assert res.params[2].W != res.params[3].W
    assert res.flags["unseen"] == ["k_r", "tau_theta_a", "V_theta_a"]
    assert res.flags["kept_stds"] == {"V_theta_a": truth.V_theta_a}
    assert res.cost["models_per_evaluation"] <= 30

    d = json.loads(json.dumps(res.to_dict(), allow_nan=True))
    back = SNRResult.from_dict(d)
    assert back.to_dict() == res.to_dict() and back.params[3] == res.params[3]
    # resumed from the checkpoints: the same numbers without refitting
    again = identify_snr(records, truth, **kw)
    assert again.snr == res.snr and again.fit == res.fit and again.params == res.params


def test_screening_objective_ranks_to_its_looser_tolerance_in_fewer_builds(truth, short_targets):
    # the GA's ranking objective (fixed points to 1e-6 on log std instead of 1e-9): the same cost to
    # about 1e-6 relative, in fewer closed-loop builds from a cold start; the SQP keeps the tight one
    obj = SNRPredictionError(short_targets, base=truth, snr={"SNR_W": 0.55})
    screen = obj.screening()
    assert screen.tol == 1e-6 and obj.tol == 1e-9 and screen.snr == obj.snr
    problem = snr_problem(["SNR_e", "c_a"], targets=short_targets, base=truth, snr={"SNR_W": 0.55})
    assert problem.screening_objective().tol == 1e-6
    for values in ({"SNR_e": 9.0, "c_a": 2.5}, {"SNR_e": 20.0, "c_a": 3.5}, {"SNR_e": 5.0, "c_a": 1.5}):
        fine, coarse = obj.solutions(values), screen.solutions(values)
        assert all(s.converged for s in fine + coarse)
        assert sum(s.n_models for s in coarse) < sum(s.n_models for s in fine), values
        assert screen(values) == pytest.approx(obj(values), rel=1e-5), values
