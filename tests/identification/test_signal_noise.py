"""Signal-dependent noise (Niu & Cole section 4.5, Figure 8): T_a(exp) by smoothing, W vs RMS T_a, V vs RMS signal."""

import json
import math

import numpy as np
import pytest

import steerfeel as sf
from identification.fit.objective import identification_window
from identification.studies.signal_noise import (
    NOISE_INPUTS,
    MeasurementNoiseSignal,
    OriginLine,
    SignalDependentNoise,
    _state_sequence,
    estimate_activation_torque,
    fit_origin_line,
    measurement_noise_vs_signal,
    rms_activation_torque,
    signal_dependent_noise,
    smooth_record,
)
from steerfeel.simulation import driver_noise, noise_seed_sequence


def _rms(x):
    return float(np.sqrt(np.mean(np.asarray(x) ** 2)))


@pytest.fixture(scope="module")
def truth():
    return sf.DriverParams()


@pytest.fixture(scope="module", params=[1, 3])
def noisy(request, truth):
    """A 300 s noisy record (identification window 60-240 s) of the defaults, with the true T_a."""
    return sf.simulate(truth, sf.trial(request.param), seed=11, driver="known")


# ---------------------------------------------------------------------------
# the blocked recursion


@pytest.mark.parametrize("N", [0, 1, 5, 63, 64, 65, 1000])
def test_state_sequence_is_the_recursion(N):
    rng = np.random.default_rng(N)
    M = rng.standard_normal((7, 7))
    M *= 0.97 / np.max(np.abs(np.linalg.eigvals(M)))
    b, u, C = rng.standard_normal(7), rng.standard_normal(N), rng.standard_normal((3, 7))
    x, ref = np.zeros(7), [np.zeros(7)]
    for k in range(N):
        x = M @ x + b * u[k]
        ref.append(x)
    ref = np.array(ref)
    X = _state_sequence(M, b, u)
    assert X.shape == (N + 1, 7)
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
    np.testing.assert_allclose(
        _state_sequence(M, b, u, C), ref @ C.T, rtol=0, atol=1e-12 * max(1.0, np.abs(ref @ C.T).max())
    )


# ---------------------------------------------------------------------------
# known answer: T_a(exp) of a simulated driver


def test_smoothed_activation_torque_recovers_the_true_one(truth, noisy):
    k0, k1 = identification_window(noisy)
    true = noisy.T_a[k0:k1]
    est = estimate_activation_torque(truth, noisy)
    assert est.shape == noisy.T_a.shape
    det = estimate_activation_torque(truth, noisy, method="deterministic")
    r_est = np.corrcoef(est[k0:k1], true)[0, 1]
    r_det = np.corrcoef(det[k0:k1], true)[0, 1]
    assert r_est > 0.99
    assert _rms(est[k0:k1]) == pytest.approx(_rms(true), rel=0.02)
    # the deterministic response misses the noise-driven part (about a fifth of the RMS here)
    assert r_det < 0.9 < r_est
    assert abs(_rms(det[k0:k1]) / _rms(true) - 1) > 0.05
    assert _rms(est[k0:k1] - true) < 0.2 * _rms(det[k0:k1] - true)
    # and the window RMS function agrees with the estimate
    assert rms_activation_torque(truth, noisy) == pytest.approx(_rms(est[k0:k1]), rel=1e-12)
    assert rms_activation_torque(truth, noisy, method="deterministic") == pytest.approx(_rms(det[k0:k1]), rel=1e-12)


def test_smoothed_noises_drive_the_loop_to_the_smoothed_outputs(truth, noisy):
    # the smoothed state obeys the closed-loop dynamics driven by the smoothed noises: simulating the
    # loop with the measured inputs and the smoothed w, v gives the smoothed T_a and theta_sw (up to
    # the decaying response to the smoothed initial state, which is not zero)
    sm = smooth_record(truth, noisy, outputs=("T_a", "theta_sw", "e"))
    assert set(sm.noise) == set(NOISE_INPUTS)
    model = sf.DriverModel(truth, sf.trial(noisy.metadata["trial"]))
    resp = model.response({"r": noisy.r, "T_d": noisy.T_d, **sm.noise}, outputs=("T_a", "theta_sw", "e"))
    k0, k1 = identification_window(noisy)
    for name in ("T_a", "theta_sw"):
        assert np.max(np.abs(resp[name][k0:k1] - sm.outputs[name][k0:k1])) < 1e-4 * _rms(noisy[name][k0:k1])
    # the path error sees the slow (lateral-position) modes, whose initial response decays over minutes
    diff = np.abs(resp["e"] - sm.outputs["e"])
    assert diff[-100:].max() < 0.2 * diff[k0 : k0 + 100].max() + 1e-6 * _rms(noisy.e)
    # the smoothed loop explains the measured handwheel angle to about the conditioning noise
    assert sm.theta_sw_misfit < 3 * sm.measurement_std
    assert sm.theta_sw_misfit < 1e-3 * _rms(noisy.theta_sw)
    # the smoothed process noise follows the true one (same seed stream as sf.simulate)
    rng = np.random.default_rng(noise_seed_sequence(11, noisy.metadata["trial"], "known"))
    w_true = driver_noise(truth, noisy.n_samples, rng)["w"]
    assert np.corrcoef(sm.noise["w"][k0:k1], w_true[k0:k1])[0, 1] > 0.5


def test_measurement_std_trades_fit_for_smoothness(truth):
    rec = sf.simulate(truth, sf.trial(3, duration=120.0), seed=3, driver="m")
    k0, k1 = identification_window(rec)
    tight = smooth_record(truth, rec, measurement_std=1e-6, posterior=True)
    loose = smooth_record(truth, rec, measurement_std=1e-2, posterior=True)
    default = smooth_record(truth, rec, posterior=True)
    assert tight.measurement_std == 1e-6 and loose.measurement_std == 1e-2
    assert 1e-5 < default.measurement_std < 1e-3  # 1e-3 of the model's theta_sw noise std
    err = {
        k: _rms(s.outputs["T_a"][k0:k1] - rec.T_a[k0:k1])
        for k, s in (("tight", tight), ("default", default), ("loose", loose))
    }
    assert err["tight"] < err["default"] < err["loose"]
    assert tight.posterior_std["T_a"] < default.posterior_std["T_a"] < loose.posterior_std["T_a"]
    # the posterior variance adds to the mean square of the smoothed mean
    plain = rms_activation_torque(truth, rec, measurement_std=1e-2)
    full = rms_activation_torque(truth, rec, measurement_std=1e-2, add_posterior_variance=True)
    assert full == pytest.approx(math.sqrt(plain**2 + loose.posterior_std["T_a"] ** 2), rel=1e-12)
    # outputs with direct noise feedthrough have no posterior std
    assert math.isnan(smooth_record(truth, rec, outputs=("u",), posterior=True).posterior_std["u"])


def test_window_as_seconds(truth):
    rec = sf.simulate(truth, sf.trial(3, duration=120.0), seed=3, driver="m")
    est = estimate_activation_torque(truth, rec)
    t = rec.time - rec.time[0]
    sel = (t >= 70.0 - 1e-9) & (t < 100.0 - 1e-9)
    assert rms_activation_torque(truth, rec, window=(70.0, 100.0)) == pytest.approx(_rms(est[sel]), rel=1e-12)


# ---------------------------------------------------------------------------
# W against RMS T_a(exp): the line through the origin


def test_origin_line_on_known_slope():
    rng = np.random.default_rng(5)
    x = rng.uniform(2.0, 6.0, 13)
    exact = fit_origin_line(x, 2.1 * x)
    assert isinstance(exact, OriginLine) and exact.n == 13
    assert exact.slope == pytest.approx(2.1, rel=1e-12)
    assert exact.slope_se == pytest.approx(0.0, abs=1e-12)
    assert exact.r_squared == pytest.approx(1.0, abs=1e-12)
    # noisy: slope within its standard error band, SE as ordinary least squares without intercept
    y = x / 0.47 + rng.normal(0.0, 0.3, x.size)
    line = fit_origin_line(x, y)
    coef, sse, *_ = np.linalg.lstsq(x[:, None], y, rcond=None)
    assert line.slope == pytest.approx(coef[0], rel=1e-12)
    assert line.slope_se == pytest.approx(math.sqrt(sse[0] / (x.size - 1) / (x @ x)), rel=1e-12)
    assert line.r_squared == pytest.approx(1 - sse[0] / (y @ y), rel=1e-12)
    assert abs(line.slope - 1 / 0.47) < 3 * line.slope_se
    np.testing.assert_allclose(line.predict(x), line.slope * x)
    assert json.loads(json.dumps(line.to_dict()))["n"] == 13
    assert math.isnan(fit_origin_line([2.0], [1.0]).slope_se)
    with pytest.raises(sf.ParameterError):
        fit_origin_line([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(sf.ParameterError):
        fit_origin_line([1.0, 2.0], [1.0])


@pytest.fixture(scope="module")
def cohort(truth):
    """Three drivers (W = 3, 6, 9 N m) with 120 s records of trials 1 and 3 (identification 60-120 s)."""
    out = {}
    for i, W in enumerate((3.0, 6.0, 9.0)):
        p = truth.replace(W=W, c_a=truth.c_a * (1 + 0.1 * i))
        out[f"d{i}"] = (p, {n: sf.simulate(p, sf.trial(n, duration=120.0), seed=7, driver=f"d{i}") for n in (1, 3)})
    return out


def test_signal_dependent_noise_per_driver_snr_and_line(cohort):
    res = signal_dependent_noise(cohort)
    assert isinstance(res, SignalDependentNoise)
    assert [d.driver for d in res.drivers] == list(cohort)
    for d in res.drivers:
        params, recs = cohort[d.driver]
        assert d.W == params.W
        assert d.snr == pytest.approx(d.rms_T_a / d.W, rel=1e-12)
        # pooled RMS over the trials' identification windows
        sizes = {n: np.subtract(*identification_window(r)[::-1]) for n, r in recs.items()}
        rms = {n: rms_activation_torque(params, r) for n, r in recs.items()}
        assert d.rms_by_trial == pytest.approx(rms, rel=1e-12)
        pooled = math.sqrt(sum(sizes[n] * rms[n] ** 2 for n in recs) / sum(sizes.values()))
        assert d.rms_T_a == pytest.approx(pooled, rel=1e-12)
        assert d.n_samples == sum(sizes.values())
        # the estimate is close to the true pooled RMS of T_a
        true = math.sqrt(sum(np.sum(r.T_a[slice(*identification_window(r))] ** 2) for r in recs.values()) / d.n_samples)
        assert d.rms_T_a == pytest.approx(true, rel=0.02)
    snrs = [d.snr for d in res.drivers]
    assert res.mean_snr == pytest.approx(np.mean(snrs), rel=1e-12)
    assert res.snr_std == pytest.approx(np.std(snrs, ddof=1), rel=1e-12)
    assert res.snr == {d.driver: d.snr for d in res.drivers}
    ref = fit_origin_line([d.rms_T_a for d in res.drivers], [d.W for d in res.drivers])
    assert res.line == ref
    assert res.line_snr == pytest.approx(1 / ref.slope)
    # the noise feeds T_a, so its RMS grows with W but less than in proportion: the SNR falls
    assert snrs[0] > snrs[1] > snrs[2]
    d = json.loads(json.dumps(res.to_dict()))
    assert d["mean_snr"] == pytest.approx(res.mean_snr) and len(d["drivers"]) == 3
    # records may also be given as a sequence
    seq = signal_dependent_noise({k: (p, list(r.values())) for k, (p, r) in cohort.items()})
    assert seq.mean_snr == pytest.approx(res.mean_snr, rel=1e-12)


# ---------------------------------------------------------------------------
# measurement noise against RMS signal, trials 3, 4, 5


@pytest.fixture(scope="module")
def variants(truth):
    """Trials 3, 4, 5 (target-path std x1, x0.5, x1.5) with measurement-noise stds in proportion."""
    out = {}
    for n, f in ((3, 1.0), (4, 0.5), (5, 1.5)):
        p = truth.replace(V_e=truth.V_e * f, V_psi=truth.V_psi * f, V_theta_a=truth.V_theta_a * f)
        out[n] = (p, sf.simulate(p, sf.trial(n), seed=21, driver="averaged"))
    return out


@pytest.mark.parametrize("method", ["smoother", "model"])
def test_measurement_noise_vs_signal(variants, method):
    res = measurement_noise_vs_signal(variants, method=method)
    assert isinstance(res, MeasurementNoiseSignal) and res.method == method
    assert [t.trial for t in res.trials] == [3, 4, 5]
    assert set(res.lines) == {"e", "psi", "theta_a"}
    for t in res.trials:
        params, rec = variants[t.trial]
        assert t.target_std == sf.trial(t.trial).std("r")
        assert t.stds == {"V_e": params.V_e, "V_psi": params.V_psi, "V_theta_a": params.V_theta_a}
        assert set(t.rms) == {"e", "psi", "theta_a"}
        assert t.snr["e"] == pytest.approx(t.rms["e"] / params.V_e)
        k0, k1 = identification_window(rec)
        for c in t.rms:  # close to the RMS of the recorded (true) signals
            assert t.rms[c] == pytest.approx(_rms(rec[c][k0:k1]), rel=0.01 if method == "smoother" else 0.05)
    by_std = sorted(res.trials, key=lambda t: t.target_std)
    for c in ("e", "psi", "theta_a"):
        values = [t.rms[c] for t in by_std]
        assert values[0] < values[1] < values[2]
        line = res.lines[c]
        assert line.n == 3 and line.r_squared > 0.99  # stds set in proportion to the target std
        ref = fit_origin_line(
            [t.rms[c] for t in res.trials],
            [t.stds[{"e": "V_e", "psi": "V_psi", "theta_a": "V_theta_a"}[c]] for t in res.trials],
        )
        assert line == ref
    d = json.loads(json.dumps(res.to_dict()))
    assert [t["trial"] for t in d["trials"]] == [3, 4, 5]


# ---------------------------------------------------------------------------
# bad input


def test_bad_input_fails_clearly(truth):
    rec = sf.simulate(truth, sf.trial(3, duration=120.0), seed=3, driver="m")
    with pytest.raises(sf.ParameterError, match="method"):
        estimate_activation_torque(truth, rec, method="deconvolve")
    with pytest.raises(sf.ParameterError, match="measurement_std"):
        smooth_record(truth, rec, measurement_std=0.0)
    with pytest.raises(sf.ParameterError, match="unknown output"):
        smooth_record(truth, rec, outputs=("nope",))
    with pytest.raises(sf.ParameterError, match="model is for trial"):
        smooth_record(truth, rec, model=sf.DriverModel(truth, sf.trial(1)))
    with pytest.raises(sf.DataError, match="window"):
        rms_activation_torque(truth, rec, window=(500.0, 600.0))
    with pytest.raises(sf.DataError, match="validation"):
        rms_activation_torque(truth, rec, window="validation")  # cut off: the record ends at 120 s
    bad = sf.TrialData.from_arrays(
        rec.time,
        metadata=dict(rec.metadata),
        r=rec.r,
        T_d=rec.T_d,
        theta_sw=np.where(np.arange(rec.n_samples) == 500, np.nan, rec.theta_sw),
    )
    with pytest.raises(sf.DataError, match="theta_sw"):
        estimate_activation_torque(truth, bad)
    with pytest.raises(sf.ParameterError):
        signal_dependent_noise({})
    with pytest.raises(sf.ParameterError):
        signal_dependent_noise({"a": truth})
    with pytest.raises(sf.ParameterError):
        measurement_noise_vs_signal({3: (truth, ["not a record"])})
    with pytest.raises(sf.ParameterError, match="method"):
        measurement_noise_vs_signal({3: (truth, rec)}, method="deterministic")
