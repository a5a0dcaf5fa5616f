"""steerfeel fit: data validation, averaged driver, determinism, workers, resume, CLI errors.

The fits here use the ``ci`` profile on short synthetic records (120 s: identification
20-100 s, validation 100-120 s), so they test the machinery, not the accuracy; parameter
recovery is tested in tests/identification/test_recovery.py and documented in docs/validation.md.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import steerfeel as sf
from identification.engine.optimize import OptimizerConfig
from identification.fit.config import PROFILES, FitConfig, load_config
from identification.fit.data import average_driver, load_records
from identification.fit.runner import fit_cohort
from steerfeel.cli import main
from steerfeel.cohort import draw_population

WINDOWS = {"discard": [0.0, 20.0], "identification": [20.0, 100.0], "validation": [100.0, 120.0]}


def make_short_cohort(directory, *, n_drivers=2, seed=5, trials=(1, 2, 3), perturb=None):
    """Write a small cohort of 120 s records with a manifest; returns the true parameters."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    pop = draw_population(n_drivers, seed=seed, trials=trials) if n_drivers > 1 else None
    params = list(pop.params) if pop else [sf.DriverParams()]
    entries = []
    for i, p in enumerate(params, start=1):
        driver = f"driver_{i:02d}"
        for n in trials:
            rec = sf.simulate(p, sf.trial(n, duration=120.0), seed=seed, driver=driver)
            rec.metadata["windows"] = {k: list(v) for k, v in WINDOWS.items()}
            if perturb is not None:
                perturb(driver, n, rec)
            name = f"{driver}_trial_{n}.csv"
            rec.to_csv(directory / name)
            entries.append({"file": name, "driver": driver, "trial": n})
    (directory / "manifest.json").write_text(json.dumps({"files": entries}))
    return params


SMALL_OPTIMIZER = {"pop_size": 8, "n_gen": 2, "n_refine": 1, "sqp_max_iter": 4}
"""GA and SQP sizes of these machinery tests: smaller than the ``ci`` profile's (16 individuals, 12 SQP
iterations), which the renovation fixture and the demo test run; the same code paths, half the time."""

CI = PROFILES["ci"].replace(per_trial=False, bj_delay_range=(0, 25), optimizer=OptimizerConfig(**SMALL_OPTIMIZER))


@pytest.fixture(scope="module")
def cohort(tmp_path_factory):
    d = tmp_path_factory.mktemp("cohort")
    truth = make_short_cohort(d)
    return d, truth


SERIAL_EVENTS = []
"""The progress events of the serial fit (``serial_fit``), in order."""


@pytest.fixture(scope="module")
def serial_fit(cohort, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "serial"
    SERIAL_EVENTS.clear()
    return fit_cohort(cohort[0], out, config=CI, seed=4, workers=1, progress=SERIAL_EVENTS.append)


def _stage_starts(events, driver):
    return [ev["stage"] for ev in events if ev.get("driver") == driver and ev["event"] == "start"]


def test_progress_events_follow_the_announced_plan(serial_fit):
    # every driver announces its stages (identification.fit.plan) first, then starts them in that order;
    # with this config (no per-trial sets, no SNR): Box-Jenkins x3, steps 1-4, polish, uncertainty
    assert SERIAL_EVENTS[0]["stage"] == "cohort" and SERIAL_EVENTS[0]["todo"] == ["driver_01", "driver_02", "averaged"]
    for d in ("driver_01", "driver_02", "averaged"):
        starts = _stage_starts(SERIAL_EVENTS, d)
        assert starts[0] == "driver"
        plan = next(ev["plan"] for ev in SERIAL_EVENTS if ev.get("driver") == d and ev["stage"] == "driver")
        names = [name for name, weight in plan]
        assert all(weight > 0 for name, weight in plan)
        assert (
            starts[1:]
            == names
            == [f"box-jenkins trial {n}" for n in (1, 2, 3)]
            + ["step1", "step2", "step3", "step4", "polish", "uncertainty"]
        )
        progress = [ev for ev in SERIAL_EVENTS if ev.get("driver") == d and ev["event"] == "progress"]
        fractions = [ev["fraction"] for ev in progress if ev["stage"] == "step1"]
        assert fractions == sorted(fractions) and 0 < fractions[0] and fractions[-1] == 1.0
        last = [ev for ev in SERIAL_EVENTS if ev.get("driver") == d][-1]
        assert last == {"driver": d, "stage": "driver", "event": "done"}


def test_averaged_driver_is_the_mean_of_identical_histories(cohort):
    recs = load_records(cohort[0], trials=(1, 2, 3))
    av = average_driver(recs)
    for n in (1, 2, 3):
        mean = 0.5 * (recs["driver_01"][n].theta_sw + recs["driver_02"][n].theta_sw)
        np.testing.assert_array_equal(av[n].theta_sw, mean)
        np.testing.assert_array_equal(av[n].r, recs["driver_01"][n].r)
        assert av[n].metadata["driver"] == "averaged"


def test_different_histories_skip_only_the_averaged_driver(tmp_path):
    """Drivers whose disturbance histories differ are fitted on their own; the averaged driver is skipped
    with a note (issue 11), not the whole cohort failed."""

    def shift(driver, n, rec):
        if driver == "driver_02" and n == 2:
            rec.signals["r"] = rec.signals["r"] * 1.01

    make_short_cohort(tmp_path, perturb=shift)
    with pytest.raises(sf.DataError, match="disturbance 'r' differs"):
        average_driver(load_records(tmp_path))
    fast = CI.replace(steps=(1,), trials=(2,), snr=False)
    fit = fit_cohort(tmp_path, tmp_path / "out", config=fast, seed=0)
    assert set(fit.results) == {"driver_01", "driver_02"} and not fit.failed
    assert len(fit.notes) == 1 and "averaged driver skipped" in fit.notes[0] and "'r' differs" in fit.notes[0]
    assert json.loads((tmp_path / "out" / "fit.json").read_text())["notes"] == list(fit.notes)


def test_fit_writes_results_that_feed_back_into_the_model(serial_fit):
    out = serial_fit.out_dir
    assert not serial_fit.failed and set(serial_fit.results) == {"driver_01", "driver_02", "averaged"}
    for d in ("driver_01", "driver_02", "averaged"):
        res = json.loads((out / d / "result.json").read_text())
        assert {"params", "se", "vaf", "flags", "per_trial", "box_jenkins", "steps"} <= set(res)
        p = sf.DriverParams(**res["params"])  # keys feed straight back into the forward model
        assert sf.DriverModel(p, sf.trial(3)).is_stable
        assert all(np.isfinite(res["vaf"][str(n)]["vaf_identification"]) for n in (1, 2, 3))
        lines = (out / d / "params.csv").read_text().splitlines()
        assert lines[0] == "name,value,se,crb,unit,status" and len(lines) == 12
    summary = (out / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("driver,c_a,se_c_a,status_c_a") and len(summary) == 4


def test_same_seed_same_result_on_one_and_two_workers(serial_fit, cohort, tmp_path):
    # determinism: identical results serially and with two Dask workers (one task per driver)
    events = []
    two = fit_cohort(cohort[0], tmp_path / "two", config=CI, seed=4, workers=2, progress=events.append)
    for d in ("driver_01", "driver_02", "averaged"):
        assert two.results[d].params == serial_fit.results[d].params, d
        assert two.results[d].se == serial_fit.results[d].se
        # the drivers ran on the workers; their stage reports came back through the engine's events
        assert _stage_starts(events, d)[:2] == ["driver", "box-jenkins trial 1"], d
        assert any(ev.get("driver") == d and ev["stage"] == "step1" and ev["event"] == "done" for ev in events), d


def test_resume_after_sigterm_gives_identical_results(serial_fit, cohort, tmp_path):
    out = tmp_path / "resumed"
    cfg = tmp_path / "ci.toml"
    cfg.write_text(
        "per_trial = false\nbj_delay_range = [0, 25]\n[optimizer]\n"
        + "".join(f"{k} = {v}\n" for k, v in SMALL_OPTIMIZER.items())
    )
    cmd = [
        sys.executable,
        "-m",
        "steerfeel.cli",
        "fit",
        str(cohort[0]),
        "--profile",
        "ci",
        "--config",
        str(cfg),
        "--seed",
        "4",
        "--out",
        str(out),
    ]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    target = out / "driver_01" / "checkpoints" / "step1.json"
    deadline = time.time() + 300
    while not target.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.2)
    assert target.exists(), "no checkpoint appeared"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and b"--resume" in err
    assert not (out / "driver_02" / "result.json").exists()  # it really stopped mid-run
    done = subprocess.run(cmd + ["--resume"], capture_output=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr.decode()[-2000:]
    for d in ("driver_01", "driver_02", "averaged"):
        res = json.loads((out / d / "result.json").read_text())
        assert sf.DriverParams(**res["params"]) == serial_fit.results[d].params, d


def _run_cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err.strip()
    return code, err


def test_bad_input_fails_fast_with_one_line(tmp_path, capsys):
    good = tmp_path / "good"
    make_short_cohort(good, n_drivers=1, trials=(1, 2, 3))
    # a missing trial
    partial = tmp_path / "partial"
    make_short_cohort(partial, n_drivers=1, trials=(1, 2))
    # NaN in a record
    nan = tmp_path / "nan"
    make_short_cohort(nan, n_drivers=1, perturb=lambda d, n, rec: rec.signals["theta_sw"].__setitem__(50, np.nan))
    # records shorter than the windows
    short = tmp_path / "short"
    make_short_cohort(short, n_drivers=1)
    for f in short.glob("*.csv"):
        lines = f.read_text().splitlines()
        f.write_text("\n".join(lines[:-3000]) + "\n")
    bad_key = tmp_path / "bad.toml"
    bad_key.write_text("popsize = 3\n")
    bad_bound = tmp_path / "bound.toml"
    bad_bound.write_text("[bounds]\nc_a = [-1.0, 5.0]\n")
    cases = [
        ([str(partial), "--out", str(tmp_path / "o1")], "trial 3 missing"),
        ([str(nan), "--out", str(tmp_path / "o2")], "NaN"),
        ([str(short), "--out", str(tmp_path / "o3")], "short"),
        ([str(good), "--config", str(bad_key), "--out", str(tmp_path / "o4")], "unknown setting 'popsize'"),
        ([str(good), "--config", str(bad_bound), "--out", str(tmp_path / "o5")], "'c_a' must be > 0"),
        ([str(good), "--profile", "fast", "--out", str(tmp_path / "o6")], "unknown profile"),
        ([str(good), "--only", "driver_09", "--out", str(tmp_path / "o7")], "driver_09"),
        ([str(tmp_path / "nowhere"), "--out", str(tmp_path / "o8")], "nowhere"),
    ]
    for args, needle in cases:
        t0 = time.perf_counter()
        code, err = _run_cli(["fit", *args, "--profile", "ci"] if "--profile" not in args else ["fit", *args], capsys)
        assert code == 2, (args, err)
        assert err.startswith("steerfeel: error:") and "\n" not in err and "Traceback" not in err
        assert needle in err, (needle, err)
        assert time.perf_counter() - t0 < 10.0  # before any long computation
        assert not Path(args[args.index("--out") + 1]).exists()


def test_config_file_and_profiles(tmp_path):
    path = tmp_path / "fit.toml"
    path.write_text("later_n_gen = 2\nsteps = [1, 2]\n[optimizer]\npop_size = 12\n[bounds]\nk_r = [0.0, 12.0]\n")
    cfg = load_config(path, base=PROFILES["quick"])
    assert cfg.optimizer.pop_size == 12 and cfg.optimizer.n_gen == PROFILES["quick"].optimizer.n_gen
    assert cfg.steps == (1, 2) and cfg.bounds == {"k_r": (0.0, 12.0)} and cfg.later_n_gen == 2
    assert PROFILES["paper"].optimizer.pop_size == 100  # the paper's 100 starting points
    with pytest.raises(sf.ParameterError, match="steps"):
        FitConfig(steps=(2, 3))
    for bad, needle in (
        (["W"], "'W' is not an identified parameter other than W"),
        (["k_r", "k_r"], "twice"),
        ("tau_theta_a", "expected a list"),
    ):
        with pytest.raises(sf.ParameterError, match=needle):
            FitConfig(profile_intervals=bad)
    assert FitConfig(profile_intervals=["V_theta_a"]).to_dict()["profile_intervals"] == ["V_theta_a"]
    # the documented default file is the paper profile
    doc = Path(__file__).resolve().parents[2] / "docs" / "fit.toml"
    assert load_config(doc, base=FitConfig()).to_dict() == PROFILES["paper"].to_dict()
