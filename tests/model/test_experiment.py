"""The experiment as declared data (issue 11): TOML round trip, the paper's experiment, physics, refusals.

References for the physics checks: the steady-state yaw-rate gain of the
linear single-track car, ``r/delta = U / (L + K U^2)`` with the understeer
gradient ``K = m (b C_r - a C_f) / (L C_f C_r)`` and the critical speed
``sqrt(-L/K)`` of an oversteering car (Gillespie, Fundamentals of Vehicle
Dynamics, 1992, ch. 6), checked against the DC gain python-control computes
for the plant.
"""

import math

import control
import numpy as np
import pytest

import steerfeel as sf
from steerfeel.cli import main
from steerfeel.plant import STATES, plant_matrices

PAPER = sf.EXPERIMENTS["niu_cole_2024"]

# A study with every key set (apparatus, bounds, fit roles, cut-offs, logs, two dt-sharing trials, a
# disturbance with std = "record", F_y and M_z inputs).
FULL = """\
name = "every key"
dt = 0.02
[apparatus]
U = 20.0
m = 1450.0
G = 15.0
k_t = 90.0
[bounds]
q_e = [1.0, 2000.0]
tau_theta_a = [0.04, 0.2]
[fit]
trials = [1, 2, 7]
snr_trials = [2, 7]
cutoff = { 1 = 4.0, 2 = 2.0 }
[logs]
time = { column = "Time", unit = "ms" }
theta_sw = { column = "SWA", unit = "deg", sign = -1.0, scale = 2.0 }
r = { column = "TargetY", unit = "cm" }
T_d = { column = "DistTorque", unit = "N m" }
F_y = { column = "Wind", unit = "kN" }
M_z = "YawMoment"
offsets = ["theta_sw", "T_d"]
delimiter = ";"
header_row = 2
data_row = 4
[trials.1]
name = "torque"
trail = 0.01
duration = 200.0
windows = { discard = [0.0, 30.0], identification = [30.0, 150.0], validation = [150.0, 200.0] }
[[trials.1.disturbances]]
input = "T_d"
num = [40.0]
den = [1.0, 40.0]
std = "record"
[trials.2]
name = "path"
duration = 200.0
windows = { discard = [0.0, 30.0], identification = [30.0, 150.0], validation = [150.0, 200.0] }
[[trials.2.disturbances]]
input = "r"
num = [1.0, 0.0, 0.0]
den = [1.0, 1.48492424049175, 1.1025, 0.0742462120245875, 0.0025]
std = 10.0
[trials.7]
name = "wind and path"
trail = 0.03
duration = 200.0
windows = { discard = [0.0, 20.0], identification = [20.0, 200.0] }
[[trials.7.disturbances]]
input = "r"
num = [1.0, 0.0, 0.0]
den = [1.0, 1.48492424049175, 1.1025, 0.0742462120245875, 0.0025]
std = 10.0
[[trials.7.disturbances]]
input = "F_y"
num = [2.0]
den = [1.0, 2.0]
std = 800.0
[[trials.7.disturbances]]
input = "M_z"
num = [3.0]
den = [1.0, 3.0]
std = 300.0
"""


def _windows(e):
    return {n: dict(t.windows) for n, t in e.trials.items()}


@pytest.mark.parametrize("exp", [PAPER, sf.Experiment.from_toml(FULL)], ids=["paper", "every-key"])
def test_toml_round_trip(exp):
    again = sf.Experiment.from_toml(exp.to_toml())
    assert again == exp and again.hash == exp.hash
    assert _windows(again) == _windows(exp)  # Trial.windows is excluded from Trial equality: compare it here
    assert again.logs == exp.logs and again.bounds == exp.bounds and again.cutoff == exp.cutoff


def test_every_key_is_read():
    e = sf.Experiment.from_toml(FULL)
    assert e.dt == 0.02 and e.apparatus["U"] == 20.0 and e.apparatus["k_t"] == 90.0
    assert e.apparatus["I_z"] == sf.DriverParams().I_z  # omitted fields keep their defaults
    assert e.bounds == {"q_e": (1.0, 2000.0), "tau_theta_a": (0.04, 0.2)}
    assert e.search_bounds()["q_e"] == (1.0, 2000.0) and e.search_bounds(q_e=(2.0, 3.0))["q_e"] == (2.0, 3.0)
    assert e.fit_trials == (1, 2, 7) and e.snr_trials == (2, 7)
    assert e.cutoff == {1: 4.0, 2: 2.0, 7: 3.0}  # trial 7 takes the default for a trial without T_d
    assert e.trial(1).disturbances[0].from_record and e.trial(7).excited_inputs == ("r", "F_y", "M_z")
    assert e.trial(7).windows == {"discard": (0.0, 20.0), "identification": (20.0, 200.0)} and e.trial(1).d == 0.01
    ch = e.logs.channels
    assert (ch["theta_sw"].unit, ch["theta_sw"].sign, ch["theta_sw"].scale) == ("deg", -1.0, 2.0)
    assert ch["M_z"].unit == "N m" and ch["time"].factor("time") == 1e-3
    assert e.logs.offsets == ("theta_sw", "T_d") and e.logs.delimiter == ";" and e.logs.data_row == 4
    p = e.params(q_e=50.0)
    assert p.U == 20.0 and p.q_e == 50.0 and p.c_a == sf.DriverParams().c_a
    with pytest.raises(sf.ParameterError, match="'U' is part of the apparatus"):
        e.params(U=3.0)
    with pytest.raises(sf.ParameterError, match="no trial 4"):
        e.trial(4)


def test_paper_experiment_is_todays_defaults():
    assert sf.experiment("niu_cole_2024") is PAPER
    assert PAPER.fit_trials == (1, 2, 3) and PAPER.snr_trials == (2, 3) and sorted(PAPER.trials) == [1, 2, 3, 4, 5]
    assert PAPER.cutoff == {1: 5.0, 2: 3.0, 3: 3.0, 4: 3.0, 5: 3.0}  # paper section 4.2
    assert PAPER.params() == sf.DriverParams()
    for n in range(1, 6):
        assert PAPER.trial(n) == sf.trial(n) and PAPER.trial(n).windows == sf.trial(n).windows


# theta_sw of the default driver, trials 1-3, seed 1, at these samples, computed by steerfeel at commit
# 95c97a1 (before experiments existed) with experiments' predecessor code: sf.simulate(sf.DriverParams(),
# sf.trial(n), seed=1, driver="default").
_BEFORE = {
    1: [0.0, -0.10364460874775072, -0.3320537949728261, 0.24356864826064872, -0.18250644658827977, 0.12930103119618022],
    2: [0.0, -0.09079754160893838, 0.11170360597699225, -0.08875581547520262, -0.096033716338569, -0.3617890533526775],
    3: [
        0.0,
        0.08482468231235468,
        -0.023419961624826957,
        -0.05860494430042773,
        -0.06351694850904814,
        -0.2863379734655526,
    ],
}
_IDX = [0, 999, 6000, 12345, 24000, 29999]


@pytest.mark.parametrize("n", [1, 2, 3])
def test_paper_experiment_reproduces_the_numbers_before_experiments(n):
    a = sf.simulate(sf.DriverParams(), n, seed=1, experiment="niu_cole_2024")
    b = sf.simulate(sf.DriverParams(), sf.trial(n), seed=1)
    np.testing.assert_array_equal(a.theta_sw, b.theta_sw)
    np.testing.assert_allclose(a.theta_sw[_IDX], _BEFORE[n], rtol=1e-12, atol=1e-14)
    assert a.metadata["experiment"]["hash"] == PAPER.hash and "experiment" not in b.metadata


def test_apparatus_changes_the_yaw_rate_gain_as_physics_says():
    """DC gain yaw rate / road-wheel angle of the plant against U / (L + K U^2) for a non-default car."""
    e = sf.Experiment.from_toml(FULL)
    p = e.params()
    L = p.a + p.b
    K = p.m * (p.b * p.C_r - p.a * p.C_f) / (L * p.C_f * p.C_r)
    expected = p.U / (L + K * p.U**2)
    assert sf.design.steady_state_yaw_rate_gain(p) == pytest.approx(expected, rel=1e-14)
    # the vehicle alone (python-control): x = [v, r_z], input delta, from the plant matrices' vehicle block
    A, B, C, D = plant_matrices(p, e.trial(2))
    iv = [STATES.index(s) for s in ("v", "r_z")]
    jc = STATES.index("theta_c")
    veh = control.ss(A[np.ix_(iv, iv)], A[iv, jc][:, None] * p.G, np.array([[0.0, 1.0]]), 0.0)
    assert control.dcgain(veh) == pytest.approx(expected, rel=1e-10)
    assert expected != pytest.approx(sf.design.steady_state_yaw_rate_gain(sf.DriverParams()), rel=1e-3)


def test_an_oversteering_car_beyond_its_critical_speed_is_refused(tmp_path):
    # K < 0 (a C_f > b C_r): critical speed sqrt(-L/K) = 17.29 m/s for this car (m = 1450 kg)
    text = FULL.replace("U = 20.0\n", "U = 40.0\na = 1.6\nb = 1.2\nC_f = 140000.0\nC_r = 60000.0\n")
    p = sf.DriverParams(m=1450.0, a=1.6, b=1.2, C_f=140e3, C_r=60e3)
    K = 1450.0 * (1.2 * 60e3 - 1.6 * 140e3) / (2.8 * 140e3 * 60e3)
    assert sf.design.understeer_gradient(p) == pytest.approx(K, rel=1e-14)
    assert sf.design.critical_speed(p) == pytest.approx(math.sqrt(2.8 / -K), rel=1e-14)
    with pytest.raises(sf.ExperimentError, match=r"oversteers .* beyond its critical speed 17\.28"):
        sf.Experiment.from_toml(text)
    below = text.replace("U = 40.0", "U = 12.0")
    assert sf.Experiment.from_toml(below).apparatus["U"] == 12.0


@pytest.mark.parametrize(
    "change, needle",
    [
        (("[apparatus]\n", "[apparatus]\ncolour = 1.0\n"), r"\[apparatus\]: unknown key 'colour'"),
        (('name = "every key"\n', 'name = "every key"\nowner = "me"\n'), "top level: unknown key 'owner'"),
        (("std = 10.0\n[trials.7]", "std = 10.0\nstdd = 2.0\n[trials.7]"), r"disturbances\]\] 1: unknown key 'stdd'"),
        (("m = 1450.0", "m = -1450.0"), r"\[apparatus\] m = -1450.0 kg: must be > 0"),
        (("U = 20.0", "U = 0.0"), r"\[apparatus\] U = 0.0 m/s: must be > 0"),
        (("U = 20.0", "q_e = 20.0"), r"q_e: is an identified parameter"),
        (("num = [40.0]", "num = [40.0, 1.0]"), "not strictly proper"),
        (("den = [1.0, 40.0]", "den = [1.0, -40.0]"), "not stable"),
        (
            ('T_d = { column = "DistTorque", unit = "N m" }', 'T_d = { column = "DistTorque", unit = "lbf ft" }'),
            "unknown unit 'lbf ft'",
        ),
        (("trials = [1, 2, 7]", "trials = [1, 2, 9]"), r"\[fit\] trials: trial 9 is not declared"),
        (("cutoff = { 1 = 4.0, 2 = 2.0 }", "cutoff = { 1 = 40.0 }"), "not below the Nyquist frequency 25"),
        (("q_e = [1.0, 2000.0]", "q_e = [2000.0, 1.0]"), r"\[bounds\] q_e: expected \[low, high\]"),
        (('input = "M_z"', 'input = "wind"'), "input: 'wind' is not one of"),
        (
            (
                "windows = { discard = [0.0, 20.0], identification = [20.0, 200.0] }",
                "windows = { discard = [0.0, 20.0], identification = [20.0, 250.0] }",
            ),
            "ends at 250.0 s, after the duration",
        ),
        (("dt = 0.02\n", ""), r"\[trials.1\]: no dt"),
    ],
)
def test_bad_experiment_files_give_one_line_naming_the_file_and_key(tmp_path, capsys, change, needle):
    old, new = change
    assert old in FULL
    path = tmp_path / "study.toml"
    path.write_text(FULL.replace(old, new, 1))
    with pytest.raises(sf.ExperimentError, match=needle) as info:
        sf.Experiment.from_toml(path)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)
    code = main(["experiment", "check", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("steerfeel: error: ") and len(err.strip().splitlines()) >= 1
    out = tmp_path / "x.csv"
    assert main(["simulate", "--experiment", str(path), "--trial", "2", "--seed", "1", "--out", str(out)]) == 2
    assert not out.exists()  # nothing written


def test_check_lists_every_problem(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(
        FULL.replace("m = 1450.0", "m = -1.0")
        .replace("U = 20.0", "U = 0.0")
        .replace("num = [40.0]", "num = [40.0, 2.0]")
    )
    assert main(["experiment", "check", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and all(line.startswith(f"steerfeel: error: {path}: ") for line in lines)


def test_show_then_check_exits_zero(tmp_path, capsys, monkeypatch):
    import io

    assert main(["experiment", "show"]) == 0
    text = capsys.readouterr().out
    assert sf.Experiment.from_toml(text) == PAPER
    monkeypatch.setattr("sys.stdin", io.StringIO(text))
    assert main(["experiment", "check", "-"]) == 0
    out = capsys.readouterr().out
    assert "steady-state yaw-rate gain 5.111 1/s" in out and "usable: yes" in out
    assert "default driver stable" in out and "trial 2 [fit, SNR; f_c 3 Hz]" in out


def test_check_reports_what_the_experiment_implies():
    imp = sf.Experiment.from_toml(FULL).implications()
    assert set(imp["trials"]) == {1, 2, 7}
    d1 = imp["trials"][1]["disturbances"][0]
    assert d1["design_rms"] is None and d1["band"][0] == 0.0
    assert d1["band"][1] == pytest.approx(40.0 / (2 * math.pi), rel=1e-8)  # first-order low-pass: corner
    t2 = imp["trials"][2]["disturbances"][0]
    # design RMS: std times the filter's stationary RMS for unit white noise (scipy Lyapunov, independent)
    A, B, C = sf.trials.discrete_filter(
        (1.0, 0.0, 0.0), (1.0, 1.48492424049175, 1.1025, 0.0742462120245875, 0.0025), 0.02
    )
    import scipy.linalg

    P = scipy.linalg.solve_discrete_lyapunov(A, B @ B.T)
    assert t2["design_rms"] == pytest.approx(10.0 * math.sqrt((C @ P @ C.T)[0, 0]), rel=1e-12)
    modes = imp["steering_modes"]
    p = sf.Experiment.from_toml(FULL).params()
    M = np.diag([p.I_sw, p.I_c])
    K = np.array([[p.k_t, -p.k_t], [-p.k_t, p.k_t + p.k_sw]])
    undamped = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real)) / (2 * math.pi)
    np.testing.assert_allclose([f for f, _ in modes], undamped, rtol=0.05)  # lightly damped: near the undamped
    assert all(isinstance(v["stable"], bool) for v in imp["trials"].values())


def test_std_record_serves_fitting_only(tmp_path, capsys):
    e = sf.Experiment.from_toml(FULL)
    with pytest.raises(sf.ParameterError, match="std = 'record', which serves fitting only"):
        sf.simulate(e.params(), 1, seed=1, experiment=e)
    path = tmp_path / "e.toml"
    e.to_toml(path)
    for argv in (
        ["simulate", "--experiment", str(path), "--trial", "1", "--seed", "1", "--out", str(tmp_path / "x.csv")],
        ["cohort", "--experiment", str(path), "--drivers", "1", "--seed", "1", "--out", str(tmp_path / "c")],
        [
            "sweep",
            "k_r",
            "--values",
            "1,2",
            "--experiment",
            str(path),
            "--trial",
            "1",
            "--method",
            "stationary",
            "--out",
            str(tmp_path / "s"),
        ],
        ["sensitivity", "--method", "local", "--experiment", str(path), "--trial", "1", "--out", str(tmp_path / "l")],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "serves fitting only" in err and len(err.strip().splitlines()) == 1
    assert not any(p.name != "e.toml" for p in tmp_path.iterdir())


def test_std_record_is_estimated_from_the_recorded_disturbance():
    e = sf.Experiment.from_toml(FULL)
    declared = e.trial(1).with_stds({"T_d": 12.0})
    rec = sf.simulate(e.params(), declared, seed=4)  # no experiment: a record made with std 12
    est = e.record_stds(rec)["T_d"]
    assert est == pytest.approx(12.0, rel=0.05)  # 120 s of a 6 Hz low-passed noise: a few % sampling error
    assert e.trial_for_record(rec).std("T_d") == est


def test_records_carry_their_experiment_and_disagreeing_ones_are_refused():
    e = sf.Experiment.from_toml(FULL.replace('std = "record"', "std = 12.0"))
    rec = sf.simulate(e.params(), 2, seed=1, experiment=e)
    assert sf.record_experiment(rec) == e and sf.resolve_experiment([rec]) == e
    with pytest.raises(sf.DataError, match=r"dt = 0.02 s, but experiment 'niu_cole_2024' analyses at dt = 0.01 s"):
        sf.resolve_experiment([rec], experiment="niu_cole_2024")
    # a car simulated through the Python API without an experiment: its header states the apparatus
    mycar = sf.simulate(sf.DriverParams(U=20.0), sf.trial(3, duration=30.0), seed=1)
    with pytest.raises(
        sf.DataError,
        match=r"header apparatus U = 20 m/s, but experiment 'niu_cole_2024' has "
        r"U = 16.7 m/s",
    ):
        sf.resolve_experiment([mycar])
    paper = sf.simulate(sf.DriverParams(), 3, seed=1)
    with pytest.raises(sf.DataError, match="carries experiment 'niu_cole_2024'"):
        sf.resolve_experiment([rec, paper])
    trail = paper.copy()
    trail.metadata["d"] = 0.02
    with pytest.raises(
        sf.DataError, match="header says trail d = 0.02 m, but trial 3 of experiment 'niu_cole_2024' has d = 0.03 m"
    ):
        sf.resolve_experiment([trail])
    dist = paper.copy()
    dist.metadata["disturbances"][0]["std"] = 8.0
    with pytest.raises(
        sf.DataError, match="header disturbance r std = 8, but trial 3 of experiment 'niu_cole_2024' has std = 17"
    ):
        sf.resolve_experiment([dist])
    bad = rec.copy()
    bad.metadata["trial"] = 4
    with pytest.raises(sf.DataError, match="trial 4 is not a trial of experiment 'every key'"):
        e.check_record(bad)
    edited = rec.copy()
    edited.metadata["experiment"] = dict(edited.metadata["experiment"], hash="0" * 64)
    with pytest.raises(sf.DataError, match="does not match its definition"):
        sf.record_experiment(edited)


def test_parameter_files_must_match_the_apparatus(tmp_path, capsys):
    e = sf.Experiment.from_toml(FULL.replace('std = "record"', "std = 12.0"))
    path = tmp_path / "e.toml"
    e.to_toml(path)
    sf.save_params(sf.DriverParams(k_r=7.0), tmp_path / "paper_car.toml")  # every field, the paper's car
    out = tmp_path / "x.csv"
    argv = ["simulate", "--experiment", str(path), "--trial", "2", "--seed", "1", "--out", str(out)]
    assert main(argv + ["--params", str(tmp_path / "paper_car.toml")]) == 2
    assert (
        "fixed parameter m = 1564 kg differs from the apparatus of experiment 'every key'" in capsys.readouterr().err
        and not out.exists()
    )
    (tmp_path / "driver.toml").write_text("[params]\nk_r = 7.0\nq_e = 300.0\n")  # identified only: fine
    assert main(argv + ["--params", str(tmp_path / "driver.toml")]) == 0
    rec = sf.read_trial_data(out)
    assert rec.metadata["apparatus"]["U"] == 20.0 and sf.record_experiment(rec) == e
    assert main(["params", "--experiment", str(path), "--set-param", "k_r=7", "--out", str(tmp_path / "w.toml")]) == 0
    assert sf.load_params(tmp_path / "w.toml").U == 20.0
    assert main(argv + ["--set-param", "U=30", "--overwrite"]) == 2
    assert "--set-param: fixed parameter U = 30 m/s differs" in capsys.readouterr().err
    # without --experiment a parameter file's car is simulated as before, and the record says so: a fit of it in
    # the default experiment is refused instead of using the paper's car
    sf.save_params(sf.DriverParams(U=20.0), tmp_path / "mycar.toml")
    mine = tmp_path / "mine.csv"
    assert (
        main(["simulate", "--trial", "3", "--params", str(tmp_path / "mycar.toml"), "--seed", "1", "--out", str(mine)])
        == 0
    )
    assert "note: the parameters' apparatus is not that of niu_cole_2024" in capsys.readouterr().out
    rec = sf.read_trial_data(mine)
    assert rec.metadata["apparatus"]["U"] == 20.0 and "experiment" not in rec.metadata
    with pytest.raises(sf.DataError, match="header apparatus U = 20 m/s, but experiment 'niu_cole_2024'"):
        sf.resolve_experiment([rec])
    plain = tmp_path / "plain.csv"
    assert main(["simulate", "--trial", "3", "--seed", "1", "--out", str(plain)]) == 0
    assert sf.read_trial_data(plain).metadata["experiment"]["name"] == "niu_cole_2024"


def test_commands_take_the_experiment(tmp_path, capsys):
    """cohort writes the experiment into its manifest and records; fit's loader picks it up unasked; plot takes
    the experiment's windows for a record that states none; sweep runs in its apparatus."""
    from identification.fit.data import load_data

    e = sf.Experiment.from_toml(
        FULL.replace('std = "record"', "std = 12.0").replace("200.0", "60.0").replace("150.0", "50.0")
    )  # 60 s trials
    path = tmp_path / "e.toml"
    e.to_toml(path)
    cohort = tmp_path / "c"
    assert (
        main(
            [
                "cohort",
                "--experiment",
                str(path),
                "--drivers",
                "2",
                "--seed",
                "3",
                "--trials",
                "1",
                "2",
                "--out",
                str(cohort),
            ]
        )
        == 0
    )
    assert "experiment every key" in capsys.readouterr().out
    data = load_data(cohort)
    assert data.experiment == e and set(data.records) == {"driver_01", "driver_02"}
    assert all(sf.record_experiment(r) == e for recs in data.records.values() for r in recs.values())
    rec = sf.read_trial_data(cohort / "driver_01_trial_2.csv")
    bare = sf.TrialData.from_arrays(
        rec.time, metadata={"trial": 2, "driver": "x"}, r=rec.r, T_d=rec.T_d, theta_sw=rec.theta_sw
    )
    bare.to_csv(tmp_path / "bare.csv")
    fig = tmp_path / "f.png"
    assert main(["plot", str(tmp_path / "bare.csv"), "--window", "identification", "--out", str(fig)]) == 2
    # without --experiment the record takes niu_cole_2024's windows (its trial 2: 60-240 s)
    assert "window 'identification' [60, 240) s is outside the record" in capsys.readouterr().err
    assert (
        main(
            [
                "plot",
                str(tmp_path / "bare.csv"),
                "--experiment",
                str(path),
                "--window",
                "identification",
                "--out",
                str(fig),
            ]
        )
        == 0
        and fig.is_file()
    )
    capsys.readouterr()
    out = tmp_path / "sw"
    assert (
        main(
            [
                "sweep",
                "U",
                "--values",
                "15,25",
                "--experiment",
                str(path),
                "--trial",
                "2",
                "--method",
                "stationary",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert (out / "sweep.csv").is_file()
    with pytest.raises(sf.DataError, match="dt = 0.02 s, but experiment 'niu_cole_2024' analyses"):
        load_data(cohort, experiment="niu_cole_2024")


def test_a_record_without_windows_takes_the_experiments_and_must_cover_them():
    rec = sf.simulate(sf.DriverParams(), sf.trial(2, duration=30.0), seed=1)
    bare = sf.TrialData.from_arrays(
        rec.time, metadata={"trial": 2, "file": "short.csv"}, r=rec.r, T_d=rec.T_d, theta_sw=rec.theta_sw
    )
    with pytest.raises(
        sf.DataError,
        match="short.csv: record too short for the windows of trial 2 of experiment "
        "'niu_cole_2024': 300 s needed, found 30 s",
    ):
        PAPER.prepare(bare)
    full = sf.simulate(sf.DriverParams(), 2, seed=1)
    bare = sf.TrialData.from_arrays(full.time, metadata={"trial": 2}, r=full.r, T_d=full.T_d, theta_sw=full.theta_sw)
    assert PAPER.prepare(bare).metadata["windows"]["identification"] == [60.0, 240.0]
