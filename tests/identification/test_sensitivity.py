"""Global and local sensitivity, identifiability (issue 5, items 1 and 2): identification.studies.sensitivity.

Reference values:

* Ishigami function (a = 7, b = 0.1): analytic first-order and total Sobol'
  indices S1 = (0.3139, 0.4424, 0), ST = (0.5576, 0.4424, 0.2437), from
  T. Ishigami and T. Homma, Proc. ISUMA '90, 398-403, 1990, and A. Saltelli
  et al., *Global Sensitivity Analysis: The Primer*, Wiley, 2008, section
  4.7 (variance decomposition V1 = (1 + b pi^4/5)^2 / 2, V2 = a^2/8,
  V13 = b^2 pi^8 (1/18 - 1/50), V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2).
* Morris elementary effects of a linear function: exact (the effect of
  ``c x`` over a range of width w is ``c w`` per whole range).
* Stationary RMS values: independent computations (the closed loop's own
  ``noise_covariance`` via scipy's Lyapunov solver; a long seeded
  simulation with Bartlett's standard error of a sample variance).
* Fisher information: an independent central-difference computation with
  ``DriverModel.predict``; the exact degeneracy of ``I_arm`` and ``I_sw``,
  which enter the model only as their sum (docs/model.md section 1).
"""

import json
import math
import pickle

import numpy as np
import pytest
import scipy.linalg

import steerfeel as sf
from identification.engine.parallel import SerialEngine, make_engine
from identification.fit.noise import sample_variance_se
from identification.fit.objective import TrialTarget
from identification.studies import sensitivity as sens
from steerfeel import cli
from steerfeel.driver import discrete_lyapunov

# -- Ishigami ---------------------------------------------------------------------------------------------

A_ISH, B_ISH = 7.0, 0.1
_V = A_ISH**2 / 8 + B_ISH * math.pi**4 / 5 + B_ISH**2 * math.pi**8 / 18 + 0.5
_V1 = 0.5 * (1 + B_ISH * math.pi**4 / 5) ** 2
_V2 = A_ISH**2 / 8
_V13 = B_ISH**2 * math.pi**8 * (1 / 18 - 1 / 50)
ISHIGAMI_S1 = (_V1 / _V, _V2 / _V, 0.0)
ISHIGAMI_ST = ((_V1 + _V13) / _V, _V2 / _V, _V13 / _V)
ISH_NAMES = ("x1", "x2", "x3")
ISH_RANGES = {n: (-math.pi, math.pi) for n in ISH_NAMES}


def ishigami(values):
    """Ishigami & Homma (1990) test function, a = 7, b = 0.1, inputs uniform on [-pi, pi]."""
    x1, x2, x3 = values["x1"], values["x2"], values["x3"]
    return math.sin(x1) + A_ISH * math.sin(x2) ** 2 + B_ISH * x3**4 * math.sin(x1)


def linear(values):
    return 2.0 * values["x1"] + 0.0 * values["x2"] - 3.0 * values["x3"]


class Interrupting(sens.FunctionOutputs):
    """Ishigami evaluator that fails after a number of calls (an interrupted run), same spec."""

    def __init__(self, limit):
        super().__init__(ishigami)
        self.limit = limit
        self.calls = 0

    def __call__(self, values):
        self.calls += 1
        if self.calls > self.limit:
            raise KeyboardInterrupt
        return super().__call__(values)


def test_analytic_ishigami_values_match_the_quoted_ones():
    # the values quoted in the issue / Saltelli et al. (2008)
    np.testing.assert_allclose(ISHIGAMI_S1, (0.3139, 0.4424, 0.0), atol=5e-5)
    np.testing.assert_allclose(ISHIGAMI_ST, (0.5576, 0.4424, 0.2437), atol=5e-5)


def test_sobol_ishigami_matches_analytic_within_salib_intervals():
    res = sens.sobol_analysis(sens.FunctionOutputs(ishigami), names=ISH_NAMES, ranges=ISH_RANGES, n=2048, seed=0)
    ind = res.indices["y"]
    for key, truth in (("S1", ISHIGAMI_S1), ("ST", ISHIGAMI_ST)):
        est, conf = np.array(ind[key]), np.array(ind[f"{key}_conf"])
        assert np.all(conf < 0.07), (key, conf)  # the intervals are narrow enough for the check to mean something
        assert np.all(np.abs(est - truth) <= conf), (key, est, conf, truth)
    assert abs(ind["sum_S1"] - sum(ISHIGAMI_S1)) <= ind["sum_S1_conf"]
    assert res.warnings == ()
    assert res.n_evaluations == 2048 * 5 and ind["n_used"] == 2048


def test_sobol_same_seed_same_numbers_other_seed_other_numbers():
    ev = sens.FunctionOutputs(ishigami)
    a = sens.sobol_analysis(ev, names=ISH_NAMES, ranges=ISH_RANGES, n=256, seed=5, second_order=True)
    b = sens.sobol_analysis(ev, names=ISH_NAMES, ranges=ISH_RANGES, n=256, seed=5, second_order=True)
    c = sens.sobol_analysis(ev, names=ISH_NAMES, ranges=ISH_RANGES, n=256, seed=6, second_order=True)
    assert a.to_dict() == b.to_dict()
    assert a.indices["y"]["S1"] != c.indices["y"]["S1"]
    assert a.indices["y"]["S1_conf"] != c.indices["y"]["S1_conf"]
    assert a.n_evaluations == 256 * 8


def test_sobol_resume_gives_identical_indices(tmp_path):
    kw = dict(names=ISH_NAMES, ranges=ISH_RANGES, n=256, seed=3, block_rows=5 * 40)
    full = sens.sobol_analysis(sens.FunctionOutputs(ishigami), checkpoint=tmp_path / "full", **kw)
    with pytest.raises(KeyboardInterrupt):
        sens.sobol_analysis(Interrupting(limit=450), checkpoint=tmp_path / "cut", **kw)
    saved = sorted(p.name for p in (tmp_path / "cut").glob("block_*.npz"))
    assert saved == ["block_00000.npz", "block_00001.npz"]  # 400 rows done, the third block interrupted
    with pytest.raises(sf.ParameterError, match="resume"):
        sens.sobol_analysis(sens.FunctionOutputs(ishigami), checkpoint=tmp_path / "cut", **kw)
    counting = Interrupting(limit=10**9)
    resumed = sens.sobol_analysis(counting, checkpoint=tmp_path / "cut", resume=True, **kw)
    assert counting.calls == 256 * 5 - 400
    assert resumed.to_dict() == full.to_dict()
    with pytest.raises(sf.ParameterError, match="different analysis"):
        sens.sobol_analysis(
            sens.FunctionOutputs(ishigami), checkpoint=tmp_path / "cut", resume=True, **{**kw, "seed": 4}
        )


def test_small_sample_warns_and_records_why():
    with pytest.warns(sens.SensitivityWarning, match="usable Saltelli blocks"):
        res = sens.sobol_analysis(sens.FunctionOutputs(ishigami), names=ISH_NAMES, ranges=ISH_RANGES, n=16, seed=0)
    assert any("< 64" in w for w in res.warnings)
    assert res.to_dict()["warnings"] == list(res.warnings)
    with pytest.raises(sf.ParameterError, match="power of 2"):
        sens.sobol_analysis(sens.FunctionOutputs(ishigami), names=ISH_NAMES, ranges=ISH_RANGES, n=100)


def test_morris_effects_of_a_linear_function_are_exact():
    # effect of c x over a range of width w, per whole range: c w
    ranges = {"x1": (0.0, 1.0), "x2": (0.0, 1.0), "x3": (1.0, 6.0)}
    res = sens.morris_analysis(sens.FunctionOutputs(linear), names=("x1", "x2", "x3"), ranges=ranges, n=12, seed=1)
    ind = res.indices["y"]
    np.testing.assert_allclose(ind["mu"], [2.0, 0.0, -15.0], atol=1e-12)
    np.testing.assert_allclose(ind["mu_star"], [2.0, 0.0, 15.0], atol=1e-12)
    np.testing.assert_allclose(ind["sigma"], [0.0, 0.0, 0.0], atol=1e-12)
    assert res.n_evaluations == 12 * 4 and res.warnings == ()
    again = sens.morris_analysis(sens.FunctionOutputs(ishigami), names=ISH_NAMES, ranges=ISH_RANGES, n=12, seed=1)
    same = sens.morris_analysis(sens.FunctionOutputs(ishigami), names=ISH_NAMES, ranges=ISH_RANGES, n=12, seed=1)
    assert again.to_dict() == same.to_dict()


# -- the model's outputs ----------------------------------------------------------------------------------


def test_stationary_rms_noise_part_and_sum_against_independent_computations():
    model = sf.DriverModel(sf.DriverParams(), sf.trial(3))
    names = ("e", "theta_sw", "T_a")
    total = sens.stationary_rms(model, outputs=names)
    forced = sens.stationary_rms(model, outputs=names, component="forced")
    noise = sens.stationary_rms(model, outputs=names, component="noise")
    cov = model.noise_covariance(outputs=names)  # scipy's Lyapunov solver, the model's own code
    for n in names:
        assert noise[n] == pytest.approx(cov.std(n), rel=1e-8)
        assert total[n] ** 2 == pytest.approx(forced[n] ** 2 + noise[n] ** 2, rel=1e-12)
    # the doubling solution satisfies the Lyapunov equation better than scipy's bilinear route
    A, B, _, _ = model.matrices()
    Q = B[:, 2:6] @ np.diag([6.0**2, 0.05**2, 0.005**2, 0.005**2]) @ B[:, 2:6].T
    S1 = discrete_lyapunov(A, Q, method="doubling")
    S2 = scipy.linalg.solve_discrete_lyapunov(A, Q)
    res1 = np.max(np.abs(A @ S1 @ A.T + Q - S1)) / np.max(np.abs(S1))
    res2 = np.max(np.abs(A @ S2 @ A.T + Q - S2)) / np.max(np.abs(S2))
    assert res1 < 1e-14 and res1 <= res2
    np.testing.assert_allclose(S1, S2, rtol=0, atol=1e-7 * np.max(np.abs(S1)))


def test_stationary_rms_matches_a_long_simulation_within_its_statistical_error():
    trial = sf.trial(3, duration=1500.0)
    params = sf.DriverParams()
    record = sf.simulate(params, trial, seed=11)
    exact = sens.stationary_rms(sf.DriverModel(params, trial), outputs=("e", "theta_sw", "T_a"))
    k0 = int(60.0 / trial.dt)  # the closed loop starts from rest: drop the first minute
    for name, rms in exact.items():
        x = np.asarray(record[name])[k0:]
        se = sample_variance_se(x, max_lag=10000)  # Bartlett's formula, identification.fit.noise
        assert abs(np.mean(x**2) - rms**2) < 4.0 * se, (name, np.mean(x**2), rms**2, se)


def test_model_outputs_names_units_unstable_and_pickling():
    ev = sens.ModelOutputs((1, 3), base=sf.DriverParams(c_a=0.2, W=0.1))
    assert ev.output_names == (
        "rms_e_t1",
        "rms_e_t3",
        "rms_theta_sw_t1",
        "rms_theta_sw_t3",
        "rms_T_a_t1",
        "rms_T_a_t3",
        "margin_t1",
        "margin_t3",
    )
    assert ev.units["rms_T_a_t3"] == "N m" and ev.units["rms_e_t1"] == "m"
    out = ev({"k_r": 40.0})  # unstable in trial 3 only (spectral radius 1.0165)
    m3 = sf.DriverModel(sf.DriverParams(c_a=0.2, W=0.1, k_r=40.0), sf.trial(3))
    assert not m3.is_stable
    assert out["margin_t3"] == pytest.approx(1.0 - m3.spectral_radius, abs=0) and out["margin_t3"] < 0
    assert math.isinf(out["rms_e_t3"]) and math.isfinite(out["rms_e_t1"]) and out["margin_t1"] > 0
    assert pickle.loads(pickle.dumps(ev))({"k_r": 40.0}) == out
    with pytest.raises(sf.ParameterError, match="cost"):
        sens.ModelOutputs(3, outputs=("cost",))
    with pytest.raises(sf.ParameterError, match="unknown output"):
        sens.ModelOutputs(3, outputs=("rms_x",))
    with pytest.raises(sf.ParameterError, match="omega"):
        sens.ModelOutputs(3, outputs=("driver_mag",))


def test_driver_magnitude_output_equals_the_frequency_module():
    from steerfeel.frequency import driver_response

    params = sf.DriverParams(q_e=300.0)
    ev = sens.ModelOutputs(3, outputs=("driver_mag",), omega=(0.5, 4.0))
    out = ev({"q_e": 300.0})
    fr = driver_response(params, sf.trial(3), omega=[0.5, 4.0], outputs=("theta_sw",))
    assert ev.output_names == ("driver_mag_w0.5_t3", "driver_mag_w4_t3")
    np.testing.assert_allclose(
        [out["driver_mag_w0.5_t3"], out["driver_mag_w4_t3"]], np.abs(fr["theta_sw/e"]), rtol=1e-12
    )


@pytest.fixture(scope="module")
def driver_sobol():
    ev = sens.ModelOutputs(1)
    with pytest.warns(sens.SensitivityWarning):
        return sens.sobol_analysis(ev, names=("c_a", "q_e", "W"), n=32, seed=1)


def test_driver_sobol_first_order_below_total_within_intervals(driver_sobol):
    res = driver_sobol
    assert res.n_evaluations == 32 * 5 and res.unstable["n_rows_nonfinite"] == 0
    for o in res.outputs:
        ind = res.indices[o]
        s1, c1, st, ct = (np.array(ind[k]) for k in ("S1", "S1_conf", "ST", "ST_conf"))
        assert np.all(np.isfinite(s1)) and np.all(np.isfinite(st))
        assert np.all(s1 - c1 <= st + ct), o  # S1 <= ST, each within its interval
        assert ind["sum_S1"] <= 1.0 + ind["sum_S1_conf"], o  # sum S1 <= 1 within the bootstrap interval of the sum
        assert ind["n_used"] == 32
    # the LQR path weight dominates the path error (local derivatives below agree)
    rms_e = res.indices["rms_e_t1"]
    assert int(np.argmax(rms_e["ST"])) == 1


@pytest.mark.slow  # a local Dask cluster takes several seconds to start
def test_driver_sobol_same_numbers_through_a_dask_engine(tmp_path):
    ev = sens.ModelOutputs(1)
    kw = dict(names=("c_a", "q_e"), n=8, seed=2)
    with pytest.warns(sens.SensitivityWarning):
        serial = sens.sobol_analysis(ev, engine=SerialEngine(), **kw)
    with make_engine(workers=2) as engine, pytest.warns(sens.SensitivityWarning):
        parallel = sens.sobol_analysis(ev, engine=engine, checkpoint=tmp_path / "ck", **kw)
    assert parallel.to_dict() == serial.to_dict()


def _unit_rows_to_values(U, res):
    rows = []
    for u in U:
        v = {}
        for j, n in enumerate(res.names):
            lo, hi = res.ranges[n]
            v[n] = (
                math.exp(math.log(lo) + u[j] * math.log(hi / lo)) if res.scales[n] == "log" else lo + u[j] * (hi - lo)
            )
        rows.append(v)
    return rows


def test_unstable_samples_counted_and_rule_reported(tmp_path):
    base = sf.DriverParams(c_a=0.2, W=0.1)  # unstable in trial 3 from k_r of about 22 upward
    ev = sens.ModelOutputs(3, base=base, outputs=("rms_e", "margin"))
    kw = dict(names=("k_r", "q_e"), ranges={"k_r": (0.0, 60.0)}, n=16, seed=0, checkpoint=tmp_path / "ck")
    with pytest.warns(sens.SensitivityWarning):
        drop = sens.sobol_analysis(ev, **kw)
    # independent recount: rebuild every sampled closed loop from the saved design
    with np.load(tmp_path / "ck" / "block_00000.npz") as z:
        U = z["U"]
    assert U.shape == (64, 2)
    unstable = np.array(
        [not sf.DriverModel(base.replace(**v), sf.trial(3)).is_stable for v in _unit_rows_to_values(U, drop)]
    )
    assert 10 <= unstable.sum() <= 54  # the range straddles the stability boundary
    blocks_hit = int(unstable.reshape(16, 4).any(axis=1).sum())
    assert drop.unstable["n_rows_nonfinite"] == int(unstable.sum())
    pe = drop.unstable["per_output"]
    assert pe["rms_e_t3"] == {
        "n_rows_nonfinite": int(unstable.sum()),
        "n_dropped": blocks_hit,
        "n_used": 16 - blocks_hit,
    }
    assert pe["margin_t3"] == {"n_rows_nonfinite": 0, "n_dropped": 0, "n_used": 16}  # the margin stays defined
    assert drop.indices["rms_e_t3"]["n_used"] == 16 - blocks_hit
    assert drop.unstable["rule"].startswith("drop:") and "Saltelli block" in drop.unstable["rule"]
    assert drop.to_dict()["unstable"]["rule_name"] == "drop"
    # the other rule on the same evaluations (the checkpoint is reused: the rule is applied afterwards)
    with pytest.warns(sens.SensitivityWarning):
        clip = sens.sobol_analysis(ev, unstable="clip", resume=True, **kw)
    assert clip.unstable["rule"].startswith("clip:")
    assert clip.unstable["per_output"]["rms_e_t3"]["n_dropped"] == 0
    assert clip.indices["rms_e_t3"]["n_used"] == 16
    assert all(math.isfinite(v) for v in clip.indices["rms_e_t3"]["ST"])
    assert clip.indices["margin_t3"] == drop.indices["margin_t3"]
    assert f"unstable samples: {unstable.sum()} of 64 rows; rule: clip" in clip.table()


def test_ranges_the_model_refuses_fail_before_sampling():
    ev = sens.ModelOutputs(3)
    with pytest.raises(sf.ParameterError, match="tau_vi"):
        sens.sobol_analysis(ev, names=("tau_vi",), ranges={"tau_vi": (0.005, 0.3)}, n=8)
    with pytest.raises(sf.ParameterError, match="unknown parameter 'nope'"):
        sens.sobol_analysis(ev, names=("nope", "c_a"), ranges={"nope": (0.0, 1.0)}, n=8)
    with pytest.raises(sf.ParameterError, match="unknown parameter 'nope'"):
        sens.morris_analysis(ev, names=("c_a", "nope"), n=8)
    with pytest.raises(sf.ParameterError, match="includes 0"):
        sens.parameter_space(("k_r",), scales={"k_r": "log"})
    space = sens.parameter_space(None, default_names=sf.IDENTIFIED)
    assert space.names == sf.IDENTIFIED
    assert dict(zip(space.names, space.scales))["k_r"] == "linear"
    assert dict(zip(space.names, space.scales))["W"] == "log"


# -- local sensitivities ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_data():
    trial = sf.trial(3, duration=40.0)
    rec = sf.simulate(sf.DriverParams(), trial, seed=3)
    return TrialTarget(
        trial=trial,
        r=np.asarray(rec.r),
        T_d=np.asarray(rec.T_d),
        theta_sw=np.asarray(rec.theta_sw),
        window=(1000, 4000),
    )


def _check_richardson(res):
    big = np.max(np.abs(res.sensitivity), axis=0)
    significant = np.abs(res.sensitivity) >= 1e-3 * big
    assert np.array_equal(significant, res.significant)
    assert np.all(np.isfinite(res.agreement[significant]))
    # the requirement: two step sizes agree to 1e-4 relative for every sensitivity above 1e-3 of the largest
    assert np.all(res.agreement[significant] <= 1e-4), res.table()
    nz = res.sensitivity != 0  # exact zeros (e.g. the margin does not depend on q_e) have agreement 0
    with np.errstate(invalid="ignore", divide="ignore"):
        expected = np.abs(res.coarse - res.fine) / np.abs(res.sensitivity)
    np.testing.assert_allclose(res.agreement[nz], expected[nz])


def test_local_sensitivities_two_steps_agree_to_1e4_at_the_defaults(small_data):
    res = sens.local_sensitivities(sf.DriverParams(), 3, outputs=sens.DEFAULT_OUTPUTS + ("cost",), targets=[small_data])
    assert res.names == sf.IDENTIFIED and res.outputs[-1] == "cost"
    assert res.normalisation["k_r"] == "width 20" and res.normalisation["t_s"] == "width 3"
    assert res.normalisation["c_a"] == "log"
    assert set(res.stencil.values()) == {"central"}
    _check_richardson(res)
    assert res.significant[:, :3].sum() >= 30  # nearly every parameter matters for the RMS outputs
    # plumbing of the normalisations, against a plain central difference of the evaluator
    ev = sens.ModelOutputs(3)
    k = res.outputs.index("rms_T_a_t3")
    h = 1e-3
    d_kr = (ev({"k_r": 5.0 + h})["rms_T_a_t3"] - ev({"k_r": 5.0 - h})["rms_T_a_t3"]) / (2 * h) * 20.0
    d_qe = (ev({"q_e": 100.0 * math.exp(h)})["rms_T_a_t3"] - ev({"q_e": 100.0 * math.exp(-h)})["rms_T_a_t3"]) / (2 * h)
    assert res.sensitivity[res.names.index("k_r"), k] == pytest.approx(d_kr, rel=1e-5)
    assert res.sensitivity[res.names.index("q_e"), k] == pytest.approx(d_qe, rel=1e-5)


def test_local_sensitivities_at_domain_edges_use_one_sided_steps():
    # k_r = 0 (lower end of its domain), tau_vi = 0.2 s exactly on a Catmull-Rom knot (20 dt)
    res = sens.local_sensitivities(sf.DriverParams(k_r=0.0, tau_vi=0.2), 1, names=("k_r", "tau_vi", "q_e", "t_s"))
    assert res.stencil == {"k_r": "forward", "tau_vi": "forward", "q_e": "central", "t_s": "central"}
    _check_richardson(res)
    with pytest.raises(sf.ParameterError, match="tau_r"):
        sens.local_sensitivities(sf.DriverParams(), 1, names=("tau_r",))
    with pytest.raises(sf.UnstableClosedLoop):
        sens.local_sensitivities(sf.DriverParams(c_a=0.2, W=0.1, k_r=40.0), 3, names=("q_e",))


# -- identifiability ----------------------------------------------------------------------------------------


def test_identifiability_finds_the_degenerate_inertia_pair(small_data):
    p = sf.DriverParams()
    names = ("I_arm", "I_sw", "c_a")
    res = sens.identifiability([small_data], p, names=names)

    # independent Fisher information: central differences of the prediction in log coordinates, white noise
    # of unit variance (no noise model), over the window
    def pred(q):
        return sf.DriverModel(q, small_data.trial).predict(small_data.r, small_data.T_d)["theta_sw"]

    h = 1e-4
    J = np.column_stack(
        [
            (pred(p.replace(**{n: getattr(p, n) * math.exp(h)})) - pred(p.replace(**{n: getattr(p, n) * math.exp(-h)})))
            / (2 * h)
            for n in names
        ]
    )
    J = J[1000:4000]
    F = J.T @ J
    np.testing.assert_allclose(res.fisher, F, rtol=0, atol=1e-8 * np.max(np.abs(F)))
    # I_arm and I_sw enter only as I_arm + I_sw: d(I_arm + I_sw) = I_arm dlog I_arm + I_sw dlog I_sw = 0
    assert res.eigenvalues[0] < 1e-10 * res.eigenvalues[-1]
    assert res.eigenvalues[1] > 1e-3 * res.eigenvalues[-1]
    v = np.array([p.I_sw, -p.I_arm, 0.0])
    v /= np.linalg.norm(v)
    assert abs(res.eigenvectors[:, 0] @ v) > 1 - 1e-6
    poorest = res.ranking()[0]
    assert {n for n, _ in poorest["combination"]} == {"I_arm", "I_sw"}
    table = res.table_markdown()
    assert table.splitlines()[2].startswith("| 1 |") and "I_sw" in table.splitlines()[2]
    assert json.loads(json.dumps(res.to_dict()))["names"] == list(names)


# -- plots and the command line ------------------------------------------------------------------------------


def test_plots_draw_every_result(driver_sobol, small_data):
    from identification.report import sensitivity_plots as sp

    fig = sp.plot_sobol(driver_sobol)
    assert len([a for a in fig.axes if a.get_visible()]) == len(driver_sobol.outputs)
    morris = sens.morris_analysis(sens.FunctionOutputs(ishigami), names=ISH_NAMES, ranges=ISH_RANGES, n=10, seed=0)
    assert len(sp.plot_morris(morris).axes) >= 1
    with pytest.raises(sf.DataError):
        sp.plot_morris(driver_sobol)
    ident = sens.identifiability([small_data], sf.DriverParams(), names=("c_a", "q_e"))
    assert len(sp.plot_identifiability(ident).axes) == 3  # eigenvalues, eigenvectors, colour bar
    # the figures take typed results: a result.json dict is refused in one line, and read back with
    # sensitivity_from_dict it draws the same figure
    with pytest.raises(sf.ParameterError, match="sensitivity_from_dict"):
        sp.plot_sobol(driver_sobol.to_dict())
    for result, plot in ((driver_sobol, sp.plot_sobol), (morris, sp.plot_morris), (ident, sp.plot_identifiability)):
        back = sens.sensitivity_from_dict(json.loads(json.dumps(result.to_dict())))
        assert type(back) is type(result) and back.to_dict() == result.to_dict()
        assert _png(plot(back)) == _png(plot(result))


def _png(fig):
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def test_sensitivity_from_dict_round_trips_local_results_and_refuses_others():
    local = sens.local_sensitivities(sf.DriverParams(k_r=0.0, tau_vi=0.2), 1, names=("k_r", "tau_vi", "q_e"))
    back = sens.sensitivity_from_dict(json.loads(json.dumps(local.to_dict())))
    assert isinstance(back, sens.LocalSensitivity) and back.to_dict() == local.to_dict()
    from identification.report import sensitivity_plots as sp

    assert _png(sp.plot_local(back)) == _png(sp.plot_local(local))
    with pytest.raises(sf.DataError, match="not a sensitivity result"):
        sens.sensitivity_from_dict({"names": ["c_a"]})
    with pytest.raises(sf.DataError, match="field 'indices' missing"):
        sens.sensitivity_from_dict({k: v for k, v in morris_like().items() if k != "indices"})


def morris_like():
    return {
        "method": "morris",
        "names": ["a"],
        "ranges": {"a": [0, 1]},
        "scales": {"a": "linear"},
        "outputs": ["y"],
        "n": 4,
    }


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_sobol_writes_json_csv_plot_and_resumes(tmp_path, capsys):
    out = tmp_path / "s"
    args = [
        "sensitivity",
        "--method",
        "sobol",
        "--params",
        "c_a,q_e",
        "--trial",
        1,
        "--n",
        8,
        "--seed",
        4,
        "--out",
        out,
    ]
    code, stdout, err = run(capsys, *args)
    assert code == 0, err
    for f in ("sensitivity.json", "indices.csv", "sobol.png"):
        assert (out / f).is_file()
    data = json.loads((out / "sensitivity.json").read_text())
    assert data["method"] == "sobol" and data["names"] == ["c_a", "q_e"] and data["n"] == 8
    lines = (out / "indices.csv").read_text().splitlines()
    assert lines[0] == "output,parameter,S1,S1_conf,ST,ST_conf,n_used" and len(lines) == 1 + 4 * 2
    assert "rms_e_t1 [m]" in stdout and "unstable samples: 0 of 32 rows; rule: drop" in stdout
    assert "steerfeel: warning:" in err  # N = 8 is too small for the intervals
    code, _, err = run(capsys, *args)
    assert code == 2 and "--resume" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, *args, "--resume")
    assert code == 0, err
    assert json.loads((out / "sensitivity.json").read_text()) == data


def test_cli_local_and_morris(tmp_path, capsys):
    code, stdout, err = run(
        capsys, "sensitivity", "--method", "local", "--params", "k_r,q_e", "--trial", 1, "--out", tmp_path / "l"
    )
    assert code == 0, err
    assert (tmp_path / "l" / "local.csv").is_file() and (tmp_path / "l" / "local.png").is_file()
    assert "largest step-size disagreement" in stdout
    code, stdout, err = run(
        capsys,
        "sensitivity",
        "--method",
        "morris",
        "--params",
        "q_e,k_r",
        "--trial",
        1,
        "--n",
        4,
        "--range",
        "k_r=0:10",
        "--out",
        tmp_path / "m",
    )
    assert code == 0, err
    data = json.loads((tmp_path / "m" / "sensitivity.json").read_text())
    assert data["ranges"]["k_r"] == [0.0, 10.0] and data["n_evaluations"] == 4 * 3
    assert (tmp_path / "m" / "morris.png").is_file()


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--method", "sobol", "--params", "c_a,nope"], "--params: unknown parameter 'nope'"),
        (["--method", "sobol", "--params", "c_a", "--range", "c_a=5"], "--range: expected NAME=LO:HI"),
        (["--method", "sobol", "--params", "c_a", "--range", "c_a=3:1"], "--range c_a=3:1: need finite LO < HI"),
        (["--method", "sobol", "--params", "c_a", "--range", "c_a=1:x"], "--range: expected NAME=LO:HI"),
        (["--method", "sobol", "--params", "c_a", "--range", "zz=1:2"], "--range: unknown parameter 'zz'"),
        (["--method", "fast", "--params", "c_a"], "argument --method: invalid choice"),
        (["--method", "sobol", "--params", "c_a", "--n", 100], "power of 2"),
        (["--method", "identifiability"], "needs a data set"),
    ],
)
def test_cli_errors_are_one_line_exit_2(tmp_path, capsys, extra, message):
    code, stdout, err = run(capsys, "sensitivity", *extra, "--out", tmp_path / "x")
    assert code == 2
    assert err.startswith("steerfeel: error:") and message in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "x" / "sensitivity.json").exists()
