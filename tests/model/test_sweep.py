"""Parameter sweeps (steerfeel.sweep, steerfeel.plots.sweep, ``steerfeel sweep``).

Reference values and their sources:

* docs/model.md section 10 ("Trial 2 vs trial 3"): the default driver,
  ``simulate`` over seeds 0-4, RMS over 60-300 s: RMS theta_sw 0.245 ->
  0.202 rad (-18 %), RMS e 0.667 -> 0.701 m (+5 %), RMS T_a 3.38 -> 3.83 N m;
* the stationary RMS against two independent computations: the driver-noise
  part from ``DriverModel.noise_covariance`` and the disturbance part as the
  sum of squares of the impulse response of the disturbance filter in series
  with the closed loop (``control.series``, powers of its state matrix): for unit
  white noise the variance of a stable LTI output is sum_k h(k)^2;
* exact invariances of the equations of docs/model.md section 1 and 7.
"""

import csv
import math
import pickle

import control
import numpy as np
import pytest

import steerfeel as sf
from steerfeel.cli import main
from steerfeel.plots.sweep import plot_sweep, read_sweep_csv, write_sweep_csv
from steerfeel.simulation import simulate
from steerfeel.sweep import METRICS, SWEEP_PARAMETERS, rms_metrics, sweep, sweep_parameter_info


def _rms_after_60s(record, names=METRICS):
    """Independent RMS of a record over t >= 60 s (the discard window of docs/model.md section 2)."""
    mask = record.time >= 60.0 - 1e-9
    return {n: float(np.sqrt(np.mean(record[n][mask] ** 2))) for n in names}


# ---------------------------------------------------------------------------
# the sweep equals the direct computation
# ---------------------------------------------------------------------------


def test_sweep_point_equals_direct_simulation():
    res = sweep("k_r", [2.0, 8.0], trials=(3,), seed=4)
    direct = _rms_after_60s(simulate(sf.DriverParams(k_r=8.0), sf.trial(3), seed=4))
    pt = res.point(1, 3)
    assert pt.status == "stable" and pt.value == 8.0 and pt.d == 0.03
    for n in METRICS:
        assert pt.rms[n] == pytest.approx(direct[n], rel=1e-12)
    assert res.metric("e", 3)[1] == pt.rms["e"]


def test_trail_sweep_equals_direct_simulation_with_that_trail():
    res = sweep("d", [0.015], trials=(2,), seed=1, n_seeds=2)
    t = sf.trial(2).replace(d=0.015)
    runs = [_rms_after_60s(simulate(sf.DriverParams(), t, seed=s)) for s in (1, 2)]
    pt = res.point(0, 2)
    assert pt.d == 0.015
    for n in METRICS:
        assert pt.rms[n] == pytest.approx(np.mean([r[n] for r in runs]), rel=1e-12)


def test_stationary_point_equals_rms_metrics():
    p = sf.DriverParams(U=20.0)
    res = sweep("U", [20.0], trials=(1,), method="stationary")
    direct = rms_metrics(p, sf.trial(1), method="stationary")
    assert res.seeds == ()
    for n in METRICS:
        assert res.point(0, 1).rms[n] == pytest.approx(direct[n], rel=1e-12)


# ---------------------------------------------------------------------------
# the stationary RMS, checked independently
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 3])
def test_stationary_rms_equals_impulse_response_plus_noise_covariance(n):
    p, t = sf.DriverParams(), sf.trial(n)
    model = sf.DriverModel(p, t)
    stat = rms_metrics(p, t, method="stationary", model=model)
    noise = model.noise_covariance(outputs=METRICS)
    (f,) = t.discrete_filters()
    filt = control.ss(f["A"], f["B"], f["std"] * f["C"], np.zeros((1, 1)), t.dt)
    cl = model.closed_loop()
    rows = [sf.CLOSED_LOOP_OUTPUTS.index(m) for m in METRICS]
    col = sf.CLOSED_LOOP_INPUTS.index(f["input"])
    series = control.series(filt, cl[rows, col])
    # 1500 s of impulse response: the slowest closed-loop pole (|z| = 0.99988 in trial 3, ~83 s)
    # has decayed to exp(-18) in amplitude, so the truncated sum of squares is exact to ~1e-15;
    # the two computations agree to about 1e-11.
    # h(0) = D, h(k) = C A^(k-1) B, accumulated in blocks of 100 samples: X = [B, A B, ... A^99 B]
    A, B, C, D = (np.asarray(M, float) for M in (series.A, series.B, series.C, series.D))
    block = np.empty((A.shape[0], 100))
    x = B[:, 0]
    for j in range(100):
        block[:, j] = x
        x = A @ x
    A100 = np.linalg.matrix_power(A, 100)
    dist_var = D[:, 0] ** 2
    scale = np.abs(block).max()
    for _ in range(int(1500.0 / t.dt) // 100):
        dist_var = dist_var + np.sum((C @ block) ** 2, axis=1)
        block = A100 @ block
        if np.abs(block).max() < 1e-20 * scale:  # decayed (and stop before denormals slow the products)
            break
    for i, m in enumerate(METRICS):
        expected = math.sqrt(dist_var[i] + noise.var(m))
        assert stat[m] == pytest.approx(expected, rel=1e-9), m


def test_stationary_rms_agrees_with_simulation_within_sampling_error():
    # ergodicity: the mean over seeds of the mean square over 60-300 s estimates the stationary variance
    p, t = sf.DriverParams(), sf.trial(2)
    model = sf.DriverModel(p, t)
    stat = rms_metrics(p, t, method="stationary", model=model)
    ms = np.array([[v**2 for v in _rms_after_60s(simulate(p, t, seed=s, model=model)).values()] for s in range(8)])
    mean, se = ms.mean(axis=0), ms.std(axis=0, ddof=1) / math.sqrt(len(ms))
    for i, m in enumerate(METRICS):
        assert abs(stat[m] ** 2 - mean[i]) < 4.0 * se[i], (m, stat[m] ** 2, mean[i], se[i])


# ---------------------------------------------------------------------------
# docs/model.md: trail 0 vs trail d with the default driver
# ---------------------------------------------------------------------------


def test_trail_reproduces_model_md_trial_2_vs_3():
    # docs/model.md section 10: seeds 0-4, 60-300 s; trial 2 (d = 0) against trial 3 (d = 0.03 m)
    t2 = sweep("d", [0.0], trials=(2,), seed=0, n_seeds=5).point(0, 2).rms
    t3 = sweep("d", [0.03], trials=(3,), seed=0, n_seeds=5).point(0, 3).rms
    assert round(t2["theta_sw"], 3) == 0.245 and round(t3["theta_sw"], 3) == 0.202
    assert round(t2["e"], 3) == 0.667 and round(t3["e"], 3) == 0.701
    assert round(t2["T_a"], 2) == 3.38 and round(t3["T_a"], 2) == 3.83
    assert round(100 * (t3["theta_sw"] / t2["theta_sw"] - 1)) == -18
    assert round(100 * (t3["e"] / t2["e"] - 1)) == 5


def test_trail_stationary_same_direction_as_model_md():
    res = sweep("d", [0.0, 0.03], trials=(3,), method="stationary")
    th, e = res.metric("theta_sw", 3), res.metric("e", 3)
    assert th[1] < th[0] and e[1] > e[0]  # the finding of docs/model.md section 10 without Monte Carlo error


# ---------------------------------------------------------------------------
# analytic sanity
# ---------------------------------------------------------------------------


def test_mass_stiffness_scaling_with_trail_is_invariant():
    # docs/model.md section 1: scaling m, I_z, C_f, C_r by c leaves the single-track equations unchanged
    # (divide both force/moment balances by c) and multiplies F_yf by c; with the trail d / c the
    # aligning torque (d/G) F_yf is unchanged too, so every metric (e, theta_sw, T_a, a_y) is identical.
    c = 2.0
    p = sf.DriverParams()
    scaled = p.replace(m=c * p.m, I_z=c * p.I_z, C_f=c * p.C_f, C_r=c * p.C_r)
    ref = sweep("d", [0.03], trials=(3,), method="stationary")
    got = sweep("d", [0.03 / c], params=scaled, trials=(3,), method="stationary")
    for n in METRICS:
        assert got.point(0, 3).rms[n] == pytest.approx(ref.point(0, 3).rms[n], rel=1e-8), n
    # and it is not trivially so: the same scaling with the unscaled trail changes the result
    other = sweep("d", [0.03], params=scaled, trials=(3,), method="stationary")
    assert abs(other.point(0, 3).rms["theta_sw"] / ref.point(0, 3).rms["theta_sw"] - 1) > 0.05


def test_reflex_delay_is_rounded_to_whole_samples():
    # docs/model.md section 7: n_r = round(tau_r / dt); 0.036, 0.04 and 0.044 s are all 4 samples
    res = sweep("tau_r", [0.036, 0.04, 0.044, 0.05], trials=(1,), method="stationary")
    e = res.metric("e", 1)
    assert e[0] == e[1] == e[2]
    assert e[3] != e[1]


# ---------------------------------------------------------------------------
# unstable points, parallel map, errors
# ---------------------------------------------------------------------------


def test_unstable_points_are_flagged_not_raised():
    # the default driver's reflex loop is unstable at k_r = 500 in trial 1 (spectral radius 1.07)
    for method in ("stationary", "simulation"):
        res = sweep("k_r", [5.0, 500.0], trials=(1,), method=method)
        assert res.stable(1).tolist() == [True, False]
        assert res.n_unstable == 1
        bad = res.point(1, 1)
        assert bad.status == "unstable" and "spectral radius" in bad.reason and "\n" not in bad.reason
        assert bad.spectral_radius == pytest.approx(
            sf.DriverModel(sf.DriverParams(k_r=500.0), sf.trial(1)).spectral_radius
        )
        assert bad.spectral_radius > 1.0
        assert all(math.isnan(v) for v in bad.rms.values())
        assert all(math.isfinite(v) for v in res.point(0, 1).rms.values())
    with pytest.raises(sf.UnstableClosedLoop):
        rms_metrics(sf.DriverParams(k_r=500.0), sf.trial(1), method="stationary")


def _pickling_map(fn, items):
    """A map that sends the function and every item through pickle, as a process engine does."""
    fn = pickle.loads(pickle.dumps(fn))
    return [pickle.loads(pickle.dumps(fn(pickle.loads(pickle.dumps(it))))) for it in items]


def test_map_argument_and_determinism():
    a = sweep("G", [14.0, 18.0], trials=(2, 3), method="simulation", seed=3)
    b = sweep("G", [14.0, 18.0], trials=(2, 3), method="simulation", seed=3, map=_pickling_map)
    assert a.rows() == b.rows()
    c = sweep("G", [14.0, 18.0], trials=(2, 3), method="simulation", seed=4)
    assert c.rows() != a.rows()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: sweep("nope", [1.0]), r"unknown sweep parameter 'nope' \(known: c_a"),
        (lambda: sweep("k_r", []), "at least one value"),
        (lambda: sweep("k_r", [1.0, math.nan]), "finite numbers"),
        (lambda: sweep("k_r", "1,2"), "sequence of numbers"),
        (lambda: sweep("k_r", [1.0], trials=(7,)), "unknown trial 7"),
        (lambda: sweep("k_r", [1.0], trials=(2, 2)), "at most once"),
        (lambda: sweep("k_r", [1.0], method="mc"), "method"),
        (lambda: sweep("k_r", [1.0], n_seeds=0), "n_seeds"),
        (lambda: sweep("k_r", [1.0], outputs=("nope",)), "unknown signal"),
        (lambda: sweep("U", [10.0, 0.0]), r"U = 0: parameter 'U' must be > 0"),
        (lambda: sweep("tau_vi", [0.01], trials=(1,)), r"tau_vi = 0.01, trial 1: .*2 samples"),
    ],
)
def test_errors_are_one_line_parameter_errors(call, match):
    with pytest.raises(sf.ParameterError, match=match) as info:
        call()
    assert "\n" not in str(info.value)


def test_sweep_parameters_cover_params_and_trail():
    assert set(sf.IDENTIFIED) | set(sf.FIXED) | {"d"} == set(SWEEP_PARAMETERS)
    assert sweep_parameter_info("d") == {
        "unit": "m",
        "kind": "trial",
        "description": sweep_parameter_info("d")["description"],
    }
    assert sweep_parameter_info("U")["kind"] == "fixed" and sweep_parameter_info("q_e")["kind"] == "identified"


# ---------------------------------------------------------------------------
# CSV, figure, command line
# ---------------------------------------------------------------------------


def test_csv_round_trip_and_figure(tmp_path):
    res = sweep("k_r", [0.0, 5.0, 500.0], trials=(1, 3), method="stationary")
    path = tmp_path / "s.csv"
    write_sweep_csv(res, path)
    rows = read_sweep_csv(path)
    assert len(rows) == 6
    for row, pt in zip(rows, res.points):
        assert (row["value"], row["trial"], row["status"]) == (pt.value, pt.trial, pt.status)
        for n in METRICS:
            v = row[f"rms_{n}"]
            assert (math.isnan(v) and not pt.stable) or v == pt.rms[n]  # exact round trip
    fig = plot_sweep(res)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 4
    crosses = [ln for ln in axes[0].get_lines() if ln.get_marker() == "x"]
    assert sorted(len(ln.get_xdata()) for ln in crosses) == [1, 1]  # k_r = 500 in trials 1 and 3
    assert axes[0].get_xlabel() == "k_r [N m/rad]"


def test_cli_sweep_writes_csv_and_png(tmp_path, capsys):
    out = tmp_path / "sw"
    rc = main(["sweep", "k_r", "--values", "5,500", "--trial", "1", "--method", "stationary", "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["value"], r["trial"], r["status"]) for r in rows] == [("5.0", "1", "stable"), ("500.0", "1", "unstable")]
    ref = rms_metrics(sf.DriverParams(), sf.trial(1), method="stationary")
    assert float(rows[0]["rms_theta_sw"]) == pytest.approx(ref["theta_sw"], rel=1e-12)
    assert rows[1]["rms_e"] == "nan"
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "unstable" in captured.out and "sweep.csv" in captured.out
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_cli_sweep_range_with_set_param(tmp_path, capsys):
    out = tmp_path / "qe"
    rc = main(
        [
            "sweep",
            "q_e",
            "--range",
            "10:1000:3",
            "--log",
            "--trial",
            "2",
            "--set-param",
            "k_r=8",
            "--method",
            "stationary",
            "--out",
            str(out),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    rows = read_sweep_csv(out / "sweep.csv")
    assert [r["value"] for r in rows] == pytest.approx([10.0, 100.0, 1000.0])
    ref = rms_metrics(sf.DriverParams(k_r=8.0, q_e=100.0), sf.trial(2), method="stationary")
    assert rows[1]["rms_e"] == pytest.approx(ref["e"], rel=1e-12)


@pytest.mark.parametrize(
    "argv, match",
    [
        (["sweep", "nope", "--range", "0:1"], "unknown sweep parameter 'nope'"),
        (["sweep", "k_r", "--range", "1:0"], "--range: need finite LO < HI"),
        (["sweep", "k_r", "--range", "a:b"], "--range: expected LO:HI"),
        (["sweep", "k_r", "--range", "0:1:1"], "N >= 2"),
        (["sweep", "k_r", "--range", "0:1", "--log"], "LO > 0"),
        (["sweep", "k_r", "--values", "1,x"], "--values: expected numbers"),
        (["sweep", "k_r", "--values", "1", "--trial", "9"], "--trial: experiment 'niu_cole_2024' has no trial 9"),
        (["sweep", "k_r"], "one of the arguments --range --values is required"),
        (["sweep", "U", "--values", "0"], "U = 0"),
        (["sweep", "k_r", "--values", "1", "--set-param", "bogus=1"], "--set-param: unknown parameter 'bogus'"),
    ],
)
def test_cli_sweep_errors_exit_2_one_line(tmp_path, capsys, argv, match):
    out = tmp_path / "never"
    rc = main(argv + ["--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("steerfeel: error: ") and err.count("\n") == 1
    assert match in err
    assert not out.exists()
