"""Synthetic cohorts: population draws, stability, files, determinism, atomicity."""

import csv
import json
import math

import numpy as np
import pytest

import steerfeel as sf
from steerfeel.cohort import DEFAULT_SPREAD, DISTRIBUTION, atomic_directory, draw_population, make_cohort, rms_summary
from steerfeel.io import read_trial_data

# A driver at the edge of stability found in a sweep of the bounds box: low
# muscle damping and arm inertia with a large reflex gain.  Unstable in trial 2
# (spectral radius 1.0043 at k_r = 12; the boundary is near k_r = 11).
UNSTABLE = dict(
    c_a=0.197,
    I_arm=0.024,
    k_r=12.0,
    W=0.066,
    V_e=0.254,
    V_psi=0.007,
    V_theta_a=0.111,
    q_e=45.9,
    t_s=0.805,
    tau_vi=0.097,
    tau_theta_a=0.097,
)


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    """Two drivers, trials 1 and 3 (about 2 s)."""
    out = tmp_path_factory.mktemp("cohort") / "c"
    steps = []
    result = make_cohort(
        out, n_drivers=2, seed=11, trials=(1, 3), progress=lambda step, total, text: steps.append((step, total, text))
    )
    return result, steps


def test_population_is_stable_within_bounds_and_keeps_fixed_parameters():
    pop = draw_population(13, seed=3)
    bounds = sf.default_bounds()
    base = sf.DriverParams()
    assert pop.drivers == tuple(f"driver_{i:02d}" for i in range(1, 14))
    assert len({p.c_a for p in pop.params}) == 13  # really drawn
    for p in pop.params:
        for name, (lo, hi) in bounds.items():
            assert lo <= getattr(p, name) <= hi
        for name in sf.FIXED:
            assert getattr(p, name) == getattr(base, name)
        for n in (1, 2, 3):
            assert sf.DriverModel(p, sf.trial(n)).is_stable
    assert pop.redraws == len(pop.redraw_reasons)


def test_same_seed_same_population_other_seed_differs():
    a = draw_population(4, seed=5, trials=(2,))
    b = draw_population(4, seed=5, trials=(2,))
    c = draw_population(4, seed=6, trials=(2,))
    assert a.params == b.params
    assert a.params != c.params


def test_population_spread_matches_documented_distribution():
    pop = draw_population(80, seed=1, trials=(2,))
    assert pop.redraws == 0
    values = {n: np.array([getattr(p, n) for p in pop.params]) for n in sf.IDENTIFIED}
    base = sf.DriverParams()
    for name in ("c_a", "q_e", "W"):
        logs = np.log(values[name] / getattr(base, name))
        sigma = math.sqrt(math.log1p(DEFAULT_SPREAD[name] ** 2))  # 0.246 for cv 25 %
        assert abs(np.median(logs)) < 0.1
        assert np.std(logs) == pytest.approx(sigma, rel=0.25)
    logs = np.log(values["tau_vi"] / base.tau_vi)
    assert np.std(logs) == pytest.approx(math.sqrt(math.log1p(0.01)), rel=0.25)
    assert DISTRIBUTION["t_s"] == "normal"
    assert np.std(values["t_s"]) == pytest.approx(0.15, rel=0.25)
    assert np.mean(values["t_s"]) == pytest.approx(0.5, abs=0.05)


def test_zero_spread_gives_the_base_driver():
    base = sf.DriverParams(k_r=7.0)
    pop = draw_population(2, seed=0, base=base, spread={n: 0.0 for n in sf.IDENTIFIED}, trials=(1,))
    assert pop.params == (base, base)


def test_unstable_draws_are_redrawn_and_reported():
    base = sf.DriverParams().replace(**UNSTABLE)
    assert not sf.DriverModel(base, sf.trial(2)).is_stable
    pop = draw_population(4, seed=1, base=base, trials=(2,))
    assert pop.redraws > 0
    assert len(pop.redraw_reasons) == pop.redraws
    assert all("trial 2: closed loop unstable: spectral radius" in r for r in pop.redraw_reasons)
    assert pop.redraw_reasons[0].startswith("driver_01 draw 1:")
    for p in pop.params:
        assert sf.DriverModel(p, sf.trial(2)).is_stable


def test_gives_up_after_max_redraws():
    base = sf.DriverParams().replace(**UNSTABLE)
    with pytest.raises(sf.SteerfeelError, match=r"gave up after 4 unstable draws \(max_redraws=3\)"):
        draw_population(1, seed=0, base=base, spread={n: 0.0 for n in sf.IDENTIFIED}, trials=(2,), max_redraws=3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(n_drivers=0), "--drivers"),
        (dict(trials=(1, 9)), "--trials: experiment .niu_cole_2024. has no trial 9"),
        (dict(trials=(2, 2)), "--trials: trial 2 is given twice"),
        (dict(trials=()), "--trials: no trial"),
        (dict(spread={"m": 0.1}), "'m' is not an identified parameter"),
        (dict(spread={"c_a": -0.1}), "'c_a' must be a finite number >= 0"),
        (dict(seed=-1), "--seed"),
    ],
)
def test_bad_population_options(kwargs, match):
    args = dict(n_drivers=2, seed=0, trials=(1,))
    args.update(kwargs)
    n = args.pop("n_drivers")
    with pytest.raises(sf.ParameterError, match=match):
        draw_population(n, **args)


def test_cohort_files_manifest_and_progress(cohort):
    result, steps = cohort
    out = result.out_dir
    assert steps == [
        (1, 4, "driver_01 trial 1"),
        (2, 4, "driver_01 trial 3"),
        (3, 4, "driver_02 trial 1"),
        (4, 4, "driver_02 trial 3"),
    ]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 11 and manifest["n_drivers"] == 2 and manifest["trials"] == [1, 3]
    assert manifest["steerfeel_version"] == sf.__version__
    assert manifest["redraws"] == 0 and manifest["redraw_reasons"] == []
    entries = manifest["files"]
    assert entries == [dict(e) for e in result.entries]
    listed = {e["file"] for e in entries}
    on_disk = {p.name for p in out.glob("driver_*_trial_*.csv")}
    assert listed == on_disk == {f"driver_0{d}_trial_{n}.csv" for d in (1, 2) for n in (1, 3)}
    assert sorted(p.name for p in out.iterdir()) == sorted(
        on_disk | {"manifest.json", "truth.csv", "driver_01.toml", "driver_02.toml"}
    )
    for e in entries:
        data = read_trial_data(out / e["file"], require_ids=True)
        assert data.metadata["driver"] == e["driver"]
        assert data.metadata["trial"] == e["trial"]
        assert data.metadata["seed"] == 11
        assert data.n_samples == 30000


def test_cohort_records_are_the_simulations_of_the_true_drivers(cohort):
    result, _ = cohort
    out = result.out_dir
    p = sf.load_params(out / "driver_02.toml")
    assert p == result.params["driver_02"]
    expected = sf.simulation.simulate(p, sf.trial(3), seed=11, driver="driver_02")
    data = read_trial_data(out / "driver_02_trial_3.csv")
    np.testing.assert_array_equal(data["theta_sw"], expected["theta_sw"])
    # every driver sees the same disturbance histories, but its own noise
    other = read_trial_data(out / "driver_01_trial_3.csv")
    np.testing.assert_array_equal(other["r"], data["r"])
    assert np.any(other["theta_sw"] != data["theta_sw"])


def test_truth_csv_equals_toml_files(cohort):
    result, _ = cohort
    with open(result.truth, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["driver"] for r in rows] == ["driver_01", "driver_02"]
    assert list(rows[0]) == ["driver", *sf.IDENTIFIED]
    for row in rows:
        params = sf.load_params(result.out_dir / f"{row['driver']}.toml")
        for name in sf.IDENTIFIED:
            assert float(row[name]) == getattr(params, name)  # exact: both written with repr


def test_cohort_rms_summary(cohort):
    result, _ = cohort
    summary = result.summary()
    assert list(summary) == [1, 3]
    for n in (1, 3):
        for name in ("e", "theta_sw", "a_y"):
            vals = [result.rms[(d, n)][name] for d in ("driver_01", "driver_02")]
            assert summary[n][name] == pytest.approx(np.mean(vals))
    data = read_trial_data(result.out_dir / "driver_01_trial_3.csv")
    mask = data.time >= 60.0 - 1e-9
    assert result.rms[("driver_01", 3)]["theta_sw"] == pytest.approx(
        np.sqrt(np.mean(data["theta_sw"][mask] ** 2)), rel=1e-12
    )
    assert rms_summary({("a", 2): {"e": 1.0}, ("b", 2): {"e": 3.0}}) == {2: {"e": 2.0}}


def test_same_seed_gives_byte_identical_cohort(tmp_path, cohort):
    first, _ = cohort
    seen = {}
    again = make_cohort(
        tmp_path / "again",
        n_drivers=2,
        seed=11,
        trials=(1, 3),
        on_record=lambda driver, n, rec: seen.__setitem__((driver, n), rec),
    )
    # on_record hands over each record as written: the file read back holds the same numbers, bit for bit
    assert sorted(seen) == [("driver_01", 1), ("driver_01", 3), ("driver_02", 1), ("driver_02", 3)]
    for (driver, n), rec in seen.items():
        back = read_trial_data(again.out_dir / f"{driver}_trial_{n}.csv")
        assert rec.metadata["driver"] == driver and rec.metadata["trial"] == n
        for name in back.signals:
            np.testing.assert_array_equal(rec[name], back[name])
    names = sorted(p.name for p in first.out_dir.iterdir())
    assert names == sorted(p.name for p in again.out_dir.iterdir())
    for name in names:
        assert (first.out_dir / name).read_bytes() == (again.out_dir / name).read_bytes(), name


def test_refuses_non_empty_directory_and_leaves_it_alone(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(sf.SteerfeelError, match=r"busy: directory exists and is not empty \(use --overwrite"):
        make_cohort(out, n_drivers=1, trials=(1,))
    with pytest.raises(sf.SteerfeelError, match="busy: not a steerfeel output directory"):
        make_cohort(out, n_drivers=1, trials=(1,), overwrite=True)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]


def test_empty_directory_is_used_and_old_cohort_is_replaced(tmp_path):
    out = tmp_path / "c"
    out.mkdir()
    make_cohort(out, n_drivers=1, seed=1, trials=(2,))
    assert (out / "driver_01_trial_2.csv").exists()
    make_cohort(out, n_drivers=1, seed=2, trials=(1,), overwrite=True)
    assert json.loads((out / "manifest.json").read_text())["seed"] == 2
    assert not (out / "driver_01_trial_2.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]  # no temporary siblings left


def test_failure_midway_leaves_nothing(tmp_path):
    def boom(step, total, text):
        if step == 2:
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        make_cohort(tmp_path / "c", n_drivers=2, trials=(1,), progress=boom)
    assert list(tmp_path.iterdir()) == []


def test_atomic_directory_refuses_a_file(tmp_path):
    target = tmp_path / "f"
    target.write_text("x")
    with pytest.raises(sf.SteerfeelError, match="f: exists and is not a directory"):
        with atomic_directory(target):
            pass
    assert target.read_text() == "x"


def test_trial_changes_give_drivers_whose_strategy_differs_between_trials(tmp_path):
    # the paper's trial-1 finding (section 4.4) as a design: q_e x10, c_a and k_r x1.5 in trial 1 only
    changes = {1: {"q_e": 10.0, "c_a": 1.5, "k_r": 1.5}}
    plain = draw_population(2, seed=3, trials=(1, 2))
    pop = draw_population(2, seed=3, trials=(1, 2), trial_changes=changes)
    assert pop.params == plain.params  # the draws themselves are unchanged (no redraw was needed)
    p1, p2 = pop.params_in("driver_01", 1), pop.params_in("driver_01", 2)
    assert p2 == pop.params[0]
    assert p1.q_e == pytest.approx(10.0 * p2.q_e) and p1.c_a == pytest.approx(1.5 * p2.c_a)
    assert p1.k_r == pytest.approx(1.5 * p2.k_r) and p1.I_arm == p2.I_arm
    out = tmp_path / "adapting"
    result = make_cohort(out, n_drivers=2, seed=3, trials=(1, 2), trial_changes=changes)
    # each record is the simulation of the parameters of its own trial
    for trial, params in ((1, p1), (2, p2)):
        expected = sf.simulation.simulate(params, sf.trial(trial), seed=3, driver="driver_01")
        data = read_trial_data(out / f"driver_01_trial_{trial}.csv")
        np.testing.assert_array_equal(data["theta_sw"], expected["theta_sw"])
    assert sf.load_params(out / "driver_01_trial_1.toml") == p1
    assert not (out / "driver_01_trial_2.toml").exists()
    with open(out / "truth_per_trial.csv", newline="") as fh:
        rows = {(r["driver"], int(r["trial"])): r for r in csv.DictReader(fh)}
    assert sorted(rows) == [("driver_01", 1), ("driver_01", 2), ("driver_02", 1), ("driver_02", 2)]
    assert float(rows[("driver_02", 1)]["q_e"]) == pop.params_in("driver_02", 1).q_e
    manifest = json.loads(result.manifest.read_text())
    assert manifest["trial_changes"] == {"1": changes[1]} and manifest["truth_per_trial"] == "truth_per_trial.csv"
    # without changes there is no per-trial truth
    assert "trial_changes" not in json.loads(
        (make_cohort(tmp_path / "plain", n_drivers=1, seed=3, trials=(2,))).manifest.read_text()
    )


@pytest.mark.parametrize(
    "changes, match",
    [
        ({4: {"q_e": 2.0}}, "trial 4 is not one of the cohort's trials"),
        ({1: {"qq": 2.0}}, "'qq' is not an identified parameter"),
        ({1: {"q_e": 0.0}}, "q_e: expected a positive factor"),
        ({1: {"q_e": float("nan")}}, "q_e: expected a positive factor"),
        ({1: {}}, r"trial 1: expected \{parameter: factor\}"),
        ({"x": {"q_e": 2.0}}, "'x' is not a trial number"),
    ],
)
def test_bad_trial_changes_fail_with_one_line(changes, match):
    with pytest.raises(sf.ParameterError, match=match):
        draw_population(1, seed=3, trials=(1, 2, 3), trial_changes=changes)


def test_cli_trial_change_option(tmp_path, capsys):
    from steerfeel.cli import main

    out = tmp_path / "c"
    assert (
        main(
            [
                "cohort",
                "--drivers",
                "1",
                "--seed",
                "3",
                "--trials",
                "2",
                "3",
                "--quiet",
                "--out",
                str(out),
                "--trial-change",
                "3:q_e=2",
                "--trial-change",
                "3:c_a=1.2",
            ]
        )
        == 0
    )
    assert json.loads((out / "manifest.json").read_text())["trial_changes"] == {"3": {"q_e": 2.0, "c_a": 1.2}}
    assert "trial 3: strategy changed (q_e x2, c_a x1.2)" in capsys.readouterr().out
    assert (
        main(["cohort", "--drivers", "1", "--seed", "3", "--out", str(tmp_path / "d"), "--trial-change", "1q_e=2"]) == 2
    )
    assert "expected N:NAME=FACTOR" in capsys.readouterr().err and not (tmp_path / "d").exists()
