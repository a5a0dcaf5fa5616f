"""Lane-change models, their simulation and their identification (papers 000 and 001).

References: 000 = "A Simple State-Space Model of Human Driver Applicable to
Windy Conditions"; 001 = "Comparison of Direct and Indirect Identification of
a Human Driver Model".  Reference values come from python-control
(``sample_system``, ZOH) and from a straightforward sample-by-sample
recursion written here, independently of the blocked simulator.
"""

import json
import math
import warnings

import control
import numpy as np
import pytest

from identification.lanechange.fit import (
    LaneChangeConfig,
    cross_validate,
    evaluate,
    fit_lanechange,
    prepare,
    simulate_segment,
)
from steerfeel.cli import main
from steerfeel.io import LaneChangeRecord
from steerfeel.lanechange import LaneChangePlant, closed_loop, get_model, loop_stability
from steerfeel.lanechange.forcing import lane_sequence
from steerfeel.lanechange.wind import wind_disturbance

TS = 0.007


def donges_truth():
    a = math.exp(-TS / 0.5)
    return {"a_lat": a, "b_lat": 0.02 * (1 - a), "K_psi": 0.5}, 25


def mcruer_truth():
    return get_model("mcruer").from_continuous({"K_R": 0.02, "T_R": 0.4, "zeta": 0.7, "tau": 0.2}, TS)


def noise_free_log(model, params, delay, *, scenario=2, duration=120.0, seed=1):
    seq = lane_sequence(duration, TS, seed=seed)
    n = seq.time.size
    wind = wind_disturbance(scenario, n, TS, seed=seed)
    z = np.zeros(n)
    out = closed_loop(
        get_model(model).polynomials(params, delay),
        plant=LaneChangePlant(TS),
        lane=seq.lane,
        wind=wind,
        error=z,
        theta_sw=z,
        start=0,
        stop=n,
    )
    assert out["stable"] and not out["diverged"]
    return LaneChangeRecord.from_arrays(
        seq.time, lane=seq.lane, wind=wind, error=out["error"], theta_sw=out["theta_sw"]
    )


def reference_loop(poly, plant, lane, wind):
    """Sample-by-sample closed loop from rest: the plant recursion of 001 eq. 1 and the driver's difference eq."""
    n = lane.size
    A, B = poly.A, poly.B
    y = h = 0.0
    up = np.zeros(n)
    th = np.zeros(n)
    err = np.zeros(n)
    psi = np.zeros(n)
    for k in range(n):
        err[k] = lane[k] - y
        psi[k] = h / plant.U
        sig = {"error": err, "psi": psi}
        acc = 0.0
        for name, b in B.items():
            for i, c in enumerate(b):
                if k - i >= 0:
                    acc += c * sig[name][k - i]
        for i in range(1, len(A)):
            if k - i >= 0:
                acc -= A[i] * th[k - i]
        th[k] = acc
        up[k] = th[k] + wind[k]
        ud = up[k - plant.d_S] if k >= plant.d_S else 0.0
        y, h = y + plant.Ts * h, h + plant.K_S * plant.Ts * ud
    return th, err


# --------------------------------------------------------------------------- simulation


@pytest.mark.parametrize("model", ["donges", "mcruer"])
def test_blocked_closed_loop_equals_the_sample_by_sample_recursion(model):
    params, delay = donges_truth() if model == "donges" else mcruer_truth()
    poly = get_model(model).polynomials(params, delay)
    plant = LaneChangePlant(TS)
    seq = lane_sequence(30.0, TS, seed=3)
    wind = wind_disturbance(3, seq.time.size, TS, seed=3)
    th_ref, err_ref = reference_loop(poly, plant, seq.lane, wind)
    z = np.zeros(seq.time.size)
    out = closed_loop(poly, plant=plant, lane=seq.lane, wind=wind, error=z, theta_sw=z, start=0, stop=z.size)
    np.testing.assert_allclose(out["theta_sw"], th_ref, rtol=0, atol=1e-12 * np.max(np.abs(th_ref)))
    np.testing.assert_allclose(out["error"], err_ref, rtol=0, atol=1e-10)


@pytest.mark.parametrize("model", ["donges", "mcruer"])
def test_a_segment_restarts_exactly_from_the_reconstructed_state(model):
    # noise-free data from the model itself: re-simulating a segment from its reconstructed
    # plant and driver state reproduces the record (the segment never starts from zero)
    params, delay = donges_truth() if model == "donges" else mcruer_truth()
    rec = noise_free_log(model, params, delay, duration=60.0)
    data = prepare(rec)
    a, b = data.folds[1]
    out = simulate_segment(model, params, delay, data, (a, b), "closed")
    np.testing.assert_allclose(out["theta_sw"], data.theta_sw[a:b], atol=1e-9 * np.max(np.abs(data.theta_sw)))
    np.testing.assert_allclose(out["error"], data.error[a:b], atol=1e-7)
    ol = simulate_segment(model, params, delay, data, (a, b), "open")["theta_sw"]
    np.testing.assert_allclose(ol, data.theta_sw[a:b], atol=1e-9 * np.max(np.abs(data.theta_sw)))


def test_unstable_closed_loop_is_marked_not_a_number_and_warns_nothing():
    params, delay = donges_truth()
    rec = noise_free_log("donges", params, delay, duration=60.0)
    data = prepare(rec)
    bad = {"a_lat": 0.99, "b_lat": 0.1, "K_psi": -3.0}  # negative heading gain: unstable loop
    assert not loop_stability(get_model("donges").polynomials(bad, 30), data.plant).stable
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = evaluate("donges", bad, 30, data, data.folds[1])
    assert res["closed"]["stable"] is False
    assert res["closed"]["mean"] is None and res["closed"]["error"] is None


# --------------------------------------------------------------------------- continuous equivalents


def test_mcruer_discrete_form_is_the_exact_zoh_of_the_continuous_model():
    # python-control's ZOH of K_R s / (T_R^2 s^2 + 2 zeta T_R s + 1) is b1 (z - 1) / (z^2 - a1 z - a2),
    # i.e. b1 (1 - z^-1) z^-1 / (1 - a1 z^-1 - a2 z^-2): the one-step delay the issue assigns to tau
    K_R, T_R, zeta = 0.03, 0.5, 0.8
    Gd = control.sample_system(control.tf([K_R, 0.0], [T_R**2, 2 * zeta * T_R, 1.0]), TS, method="zoh")
    num, den = Gd.num[0][0], Gd.den[0][0]
    p, d = get_model("mcruer").from_continuous({"K_R": K_R, "T_R": T_R, "zeta": zeta, "tau": 0.0}, TS)
    assert d == 1
    np.testing.assert_allclose(num / den[0], [p["b1"], -p["b1"]], rtol=1e-9)
    np.testing.assert_allclose(den / den[0], [1.0, -p["a1"], -p["a2"]], rtol=1e-12)
    c = get_model("mcruer").continuous(p, 22, TS)
    assert c["exists"]
    np.testing.assert_allclose([c["K_R"], c["T_R"], c["zeta"], c["tau"]], [K_R, T_R, zeta, 21 * TS], rtol=1e-9)


def test_donges_continuous_equivalent_is_000_eq_4():
    # b / (z - a) <=> K_Y / (T s + 1) under ZOH (000 eq. 4); reference: python-control
    K_Y, T = 0.02, 0.5
    Gd = control.sample_system(control.tf([K_Y], [T, 1.0]), TS, method="zoh")
    b, a = Gd.num[0][0][-1] / Gd.den[0][0][0], -Gd.den[0][0][1] / Gd.den[0][0][0]
    c = get_model("donges").continuous({"a_lat": a, "b_lat": b, "K_psi": 0.4}, 20, TS)
    np.testing.assert_allclose([c["K_Y"], c["T"], c["K_psi"], c["tau"]], [K_Y, T, 0.4, 20 * TS], rtol=1e-9)


def test_a_pole_on_the_negative_real_axis_has_no_continuous_equivalent():
    for model, p in (
        ("mcruer", {"b1": 1e-3, "a1": -0.5, "a2": 0.2}),
        ("mcruer1", {"b1": 1e-3, "a1": -0.3}),
        ("donges", {"a_lat": -0.2, "b_lat": 1e-3, "K_psi": 0.5}),
    ):
        c = get_model(model).continuous(p, 10, TS)
        assert c["exists"] is False and "negative real axis" in c["reason"]


# --------------------------------------------------------------------------- identification


@pytest.mark.parametrize("model", ["donges", "mcruer"])
def test_indirect_identification_recovers_a_known_driver_from_noise_free_data(model):
    # issue 4: "parameters to 1e-6 relative, delay exact"
    params, delay = donges_truth() if model == "donges" else mcruer_truth()
    data = prepare(noise_free_log(model, params, delay))
    cfg = LaneChangeConfig(delays=(delay - 9, delay + 9), delay_step=3)
    fit = fit_lanechange(data, model=model, method="indirect", segment=data.folds[0], config=cfg)
    assert fit.delay_steps == delay
    for k, v in params.items():
        assert fit.params[k] == pytest.approx(v, rel=1e-6), k
    assert fit.stable and fit.me_train["mean"] > 1 - 1e-9


def test_direct_identification_recovers_a_known_driver_from_noise_free_data():
    params, delay = donges_truth()
    data = prepare(noise_free_log("donges", params, delay))
    fit = fit_lanechange(data, model="donges", method="direct", config=LaneChangeConfig(delays=(10, 40)))
    assert fit.delay_steps == delay
    for k, v in params.items():
        assert fit.params[k] == pytest.approx(v, rel=1e-6), k


def test_cross_validation_reports_both_folds_and_both_loops():
    params, delay = donges_truth()
    data = prepare(noise_free_log("donges", params, delay))
    cv = cross_validate(data, model="donges", method="direct", config=LaneChangeConfig(delays=(19, 31)))
    assert len(cv.fits) == 2 and cv.n_unstable == 0
    assert cv.fits[0].segment == data.folds[0] and cv.fits[1].segment == data.folds[1]
    assert cv.me["closed"]["mean"] == pytest.approx(1.0, abs=1e-8)
    assert cv.me["open"]["theta_sw"] == pytest.approx(1.0, abs=1e-8)
    json.dumps(cv.to_dict(), allow_nan=False)


def test_too_few_lane_changes_is_a_clear_error():
    params, delay = donges_truth()
    rec = noise_free_log("donges", params, delay, duration=12.0)
    with pytest.raises(Exception, match="column 'lane'.*lane change"):
        prepare(rec)


# --------------------------------------------------------------------------- CLI


def test_cli_fit_json_feeds_back_into_the_model(tmp_path, capsys):
    params, delay = donges_truth()
    rec = noise_free_log("donges", params, delay)
    path = tmp_path / "log.csv"
    rec.to_csv(path)
    assert (
        main(["lanechange", "fit", str(path), "--model", "donges", "--method", "direct", "--delays", "19,31", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["delay_steps"] == delay and out["stable"] is True
    for k, v in params.items():
        assert out["params"][k] == pytest.approx(v, rel=1e-6)
    assert set(out["me"]) == {"error", "theta_sw", "mean"}
    assert out["continuous"]["exists"] and out["continuous"]["T"] == pytest.approx(0.5, rel=1e-6)
    get_model(out["model"]).polynomials(out["params"], out["delay_steps"])  # feeds straight back


def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,lane,theta_sw\n0,0,0\n0.007,0,0\n")
    assert main(["lanechange", "fit", str(bad), "--model", "donges", "--method", "direct"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "missing required columns 'wind', 'error'" in err
    assert main(["lanechange", "fit", str(bad), "--model", "donges", "--method", "direct", "--delays", "9,3"]) == 2
    assert "--delays" in capsys.readouterr().err


def test_cli_reports_the_sampling_jitter_and_uses_the_mean_time_step(tmp_path, capsys):
    # the papers took the mean time-stamp difference as the sample period (000 section 4, 001 III-A)
    params, delay = donges_truth()
    rec = noise_free_log("donges", params, delay, duration=60.0)
    rng = np.random.default_rng(0)
    t = rec.time + rng.uniform(-0.5, 0.5, rec.time.size) * 0.003 * TS  # ~0.1 % jitter
    jittered = LaneChangeRecord.from_arrays(t, **{k: rec[k] for k in ("lane", "wind", "error", "theta_sw")})
    path = tmp_path / "jitter.mat"
    jittered.to_mat(path)
    assert (
        main(["lanechange", "fit", str(path), "--model", "donges", "--method", "direct", "--delays", "22,28", "--json"])
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert 0.0005 < out["sampling_jitter"] < 0.002
    assert out["Ts"] == pytest.approx((t[-1] - t[0]) / (t.size - 1), rel=1e-12)
    assert out["delay_steps"] == delay
