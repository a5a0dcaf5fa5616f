"""Every script under experiments/ runs, on a tiny setting, and writes outputs that parse.

Each script is run as a user runs it (``python experiments/<name>/<script>.py
...``, in a subprocess, one BLAS thread) into ``tmp_path``; the tests check
the exit status and that the expected files exist and hold finite numbers
where they should (CSV cells are parsed as floats: the repr of a numpy scalar,
``np.float64(0.1)``, fails).  The settings are the scripts' own smoke
options (``--drivers 1``, ``--profile ci`` with a config file overriding it,
``--seeds 1`` ...); the default settings, which made the committed outputs,
are not run here.

The last test scans the committed files under experiments/ and docs/ for
absolute paths of a machine (``/work/``, ``/tmp/``, ``/home/``, ``/root/``).
"""

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ROOT / "experiments"

TINY_FIT = """\
later_n_gen = 1
steps = [1]
per_trial = false
snr = false
averaged = false
bj_orders = [2, 2, 2, 2]
bj_delay_range = [0, 8]
[optimizer]
pop_size = 6
n_gen = 1
n_refine = 1
sqp_max_iter = 2
"""
"""Fit settings over the ``ci`` profile: one step, tiny optimiser and Box-Jenkins models (a smoke run only)."""

TINY_FIT_PER_TRIAL = TINY_FIT.replace("per_trial = false", "per_trial = true\ntrials = [2, 3]")
"""As :data:`TINY_FIT`, fitting trials 2 and 3 with per-trial sets (what the torque-feedback cohort uses)."""

SMOKE_TESTED = {
    "adaptation/run.py",
    "lanechange/run.py",
    "model_mismatch/run.py",
    "niu_cole_2024/run.py",
    "own_study/run.py",
    "paper_levels/run.py",
    "recovery/run.py",
    "recovery/coverage.py",
    "recovery/w_uncertainty.py",
    "recovery/profile_intervals.py",
    "reliability/kill.py",
    "torque_feedback/run.py",
    "trial_calibration/run.py",
}
"""The scripts run by a test below, relative to experiments/."""

ABSOLUTE_PATH = re.compile(r"(?:^|[^\w.~/-]|file://)(/(?:work|tmp|home|root)/\S*)")
"""An absolute path of a machine: ``/work/``, ``/tmp/``, ``/home/``, ``/root/`` not inside a relative path."""

BINARY_SUFFIXES = {".png", ".pdf", ".npz", ".npy", ".mat", ".gz", ".zip"}


def run_script(script, *args, cwd, timeout=600):
    """Run ``experiments/<script>`` with ``args`` in ``cwd``; return the CompletedProcess after checking exit 0."""
    env = {
        **os.environ,
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "MPLBACKEND": "Agg",
    }
    proc = subprocess.run(
        [sys.executable, str(EXPERIMENTS / script), *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert proc.returncode == 0, (
        f"{script} {' '.join(map(str, args))}: exit {proc.returncode}\nstderr (tail):\n{proc.stderr[-3000:]}"
    )
    return proc


def read_csv_rows(path, *, numeric, finite=()):
    """Rows of a CSV file (dicts); every cell of ``numeric`` columns must parse as a float, ``finite`` ones finite."""
    assert path.is_file(), f"{path.name} was not written"
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert rows, f"{path.name}: no data rows"
    missing = [c for c in (*numeric, *finite) if c not in rows[0]]
    assert not missing, f"{path.name}: columns {missing} missing (has {list(rows[0])})"
    for i, row in enumerate(rows, start=2):
        for col in (*numeric, *finite):
            try:
                value = float(row[col])
            except ValueError:
                pytest.fail(f"{path.name} line {i}, column {col}: {row[col]!r} is not a number")
            if col in finite:
                assert math.isfinite(value), f"{path.name} line {i}, column {col}: {row[col]!r} is not finite"
    return rows


def markdown_numbers(text, first_cell):
    """The cells after the first of the Markdown table rows whose first cell is ``first_cell``, as floats."""
    out = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if cells and cells[0] == first_cell:
            out.append([float(c) for c in cells[1:]])
    return out


def write_config(directory, text, name="tiny_fit.toml"):
    path = Path(directory) / name
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------------------
# the list of scripts


def test_every_script_is_smoke_tested():
    scripts = {
        str(p.relative_to(EXPERIMENTS))
        for p in EXPERIMENTS.rglob("*.py")
        if "__pycache__" not in p.parts and not p.name.startswith("_")
    }
    assert scripts == SMOKE_TESTED, (
        f"scripts without a smoke test: {sorted(scripts - SMOKE_TESTED)}; "
        f"tested but gone: {sorted(SMOKE_TESTED - scripts)}"
    )


# ---------------------------------------------------------------------------------------------------------
# quick scripts


def test_trial_calibration(tmp_path):
    proc = run_script("trial_calibration/run.py", "--seeds", 1, cwd=tmp_path)
    rows = [markdown_numbers(proc.stdout, str(n)) for n in (1, 2, 3, 4, 5)]
    assert all(len(r) == 1 and len(r[0]) == 7 for r in rows), proc.stdout
    assert all(math.isfinite(v) for r in rows for v in r[0])
    assert 50.0 < rows[0][0][0] <= 100.0  # VAF ceiling of trial 1 [%]
    assert "trial 3 vs 2 (same driver)" in proc.stdout


@pytest.mark.slow
def test_model_mismatch(tmp_path):
    # one driver, the ordinary records (k = 1) and records made at dt/2, a tiny fit of each
    cfg = write_config(tmp_path, TINY_FIT)
    out = tmp_path / "runs"
    args = ["--drivers", 1, "--seed", 21, "--factors", 1, 2, "--profile", "ci", "--config", cfg, "--out", out]
    proc = run_script("model_mismatch/run.py", *args, cwd=tmp_path)
    for k in (1, 2):
        done = json.loads((out / f"driver_01_k{k}.json").read_text(encoding="utf-8"))
        assert done["k"] == k and len(done["rows"]) == 11
        assert all(math.isfinite(r["estimate"]) for r in done["rows"])
    assert "| c_a |" in proc.stdout and "k = 2: mean z" in proc.stdout
    # --rho into the same directory: the ordinary control is reused (resume), only the coloured records are fitted
    args = ["--drivers", 1, "--seed", 21, "--rho", 0.5, "--profile", "ci", "--config", cfg, "--out", out]
    proc = run_script("model_mismatch/run.py", *args, cwd=tmp_path)
    assert "driver_01 k=1" not in proc.stderr and "driver_01 rho=0.5" in proc.stderr
    assert json.loads((out / "driver_01_rho0.5.json").read_text(encoding="utf-8"))["rho"] == 0.5
    assert "k = 0: measurement noise coloured, AR(1) rho = 0.5" in proc.stdout


def _model_mismatch_module():
    """experiments/model_mismatch/run.py imported under a name of its own (every script is called run.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("model_mismatch_run", EXPERIMENTS / "model_mismatch" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_model_mismatch_record_at_dt_over_k_is_an_ordinary_record():
    # the sampled fine record has the trial's dt, length and header, and the same disturbance statistics
    import numpy as np

    fine_record = _model_mismatch_module().fine_record

    import steerfeel as sf

    p, t = sf.DriverParams(), sf.trial(2, duration=60.0)
    coarse = fine_record(p, t, 1, seed=3, driver="x")
    fine = fine_record(p, t, 5, seed=3, driver="x")
    assert fine.n_samples == coarse.n_samples and fine.metadata["dt"] == coarse.metadata["dt"] == t.dt
    assert fine.metadata["trial"] == 2 and "dt/5" in fine.metadata["source"]
    np.testing.assert_allclose(np.diff(fine.time), t.dt, rtol=1e-9)
    # the same filter driven by noise of the same density: RMS of r within 25 % on a 60 s record
    assert np.std(fine["r"]) == pytest.approx(np.std(coarse["r"]), rel=0.25)


def test_model_mismatch_coloured_noise_records():
    # the record route through DriverModel.response reproduces steerfeel.simulate (rho -> 0), and the AR(1)
    # colouring keeps the variance and has lag-1 autocorrelation rho
    import numpy as np

    import steerfeel as sf

    module = _model_mismatch_module()
    p, t = sf.DriverParams(), sf.trial(2, duration=60.0)
    ref = sf.simulate(p, t, seed=3, driver="x")
    near_white = module.coloured_record(p, t, 1e-12, seed=3, driver="x")
    np.testing.assert_allclose(near_white["theta_sw"], ref["theta_sw"], rtol=0, atol=1e-9 * np.std(ref["theta_sw"]))
    assert list(near_white.signals) == list(ref.signals) and near_white.metadata["dt"] == t.dt
    v = np.random.default_rng(0).standard_normal(200_000) * 0.3
    c = module.ar1(v, 0.9)
    assert np.std(c) == pytest.approx(0.3, rel=0.03)
    assert np.corrcoef(c[1:], c[:-1])[0, 1] == pytest.approx(0.9, abs=0.01)
    with pytest.raises(sf.ParameterError, match="rho"):
        module.coloured_record(p, t, 1.0, seed=3, driver="x")


def test_paper_levels(tmp_path):
    # the declared calibration only (W_r and q_e); an offered experiment file loads as an experiment
    import steerfeel as sf

    out = tmp_path / "out"
    proc = run_script("paper_levels/run.py", "--out", out, "--parameters", "q_e", cwd=tmp_path)
    res = json.loads((out / "calibration.json").read_text(encoding="utf-8"))
    [q] = res["results"]
    assert q["parameter"] == "q_e" and all(math.isfinite(v) for v in q["change"].values())
    assert (
        "## The finding" in proc.stdout
        and (out / "summary.md").read_text(encoding="utf-8").strip() == proc.stdout.strip()
    )
    toml = out / "niu_cole_2024_calibrated.toml"
    assert toml.exists() == q["reached"]  # the named experiment is offered only for a reached calibration
    if q["reached"]:
        exp = sf.Experiment.from_toml(toml)
        assert [d.std for d in exp.trial(2).disturbances if d.input == "r"] == [pytest.approx(q["W_r"])]
    else:  # q_e at its bound: the search beyond it and the post-hoc repeat are reported
        assert len(q["beyond_bound"]) == 7 and "post_hoc" in q and "**Post hoc**" in proc.stdout


def test_torque_feedback_default_driver(tmp_path):
    out = tmp_path / "tf"
    run_script("torque_feedback/run.py", "--seeds", 1, "--points", 3, "--out", out, cwd=tmp_path)
    rows = read_csv_rows(
        out / "default_driver.csv",
        numeric=("measured_change_pct",),
        finite=("rms_trial_2", "rms_trial_3", "change_pct"),
    )
    assert len(rows) == 8 and {r["method"] for r in rows} == {"simulation", "stationary"}
    sweep_cols = ("value", "d", "spectral_radius", "rms_e", "rms_theta_sw", "rms_T_a", "rms_a_y")
    assert len(read_csv_rows(out / "trail_sweep_default_stationary.csv", finite=sweep_cols, numeric=())) == 3
    assert len(read_csv_rows(out / "trail_sweep_default_simulation.csv", finite=sweep_cols, numeric=())) == 3
    read_csv_rows(out / "qe_sweep_default_stationary.csv", finite=sweep_cols, numeric=())
    for png in ("trail_sweep_default.png", "qe_sweep_default.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert "## Findings" in summary and "--seeds 1 --points 3" in summary
    assert not (out / "cohort.csv").exists()


@pytest.mark.slow
def test_kill_cohort(tmp_path):
    out = tmp_path / "kill"
    proc = run_script(
        "reliability/kill.py", "--kills", 1, "--commands", "cohort", "--seed", 1, "--out", out, cwd=tmp_path
    )
    rows = json.loads((out / "kills.json").read_text(encoding="utf-8"))
    assert len(rows) == 1 and rows[0]["command"] == "cohort"
    assert rows[0]["ok"] is True, rows[0]
    assert "1 runs" in proc.stdout and "1 ok" in proc.stdout


# ---------------------------------------------------------------------------------------------------------
# lane change


@pytest.mark.slow
def test_lanechange(tmp_path):
    out = tmp_path / "lc"
    proc = run_script(
        "lanechange/run.py",
        "--out",
        out,
        "--papers",
        "001",
        "--families",
        "single",
        "--drivers",
        1,
        "--scenarios",
        1,
        "--duration",
        60,
        cwd=tmp_path,
    )
    study = out / "001_single"
    spec = json.loads((study / "spec.json").read_text(encoding="utf-8"))
    assert spec["n_drivers"] == 1 and list(spec["scenarios"]) == [1] and spec["duration"] == 60.0
    summary = json.loads((study / "summary.json").read_text(encoding="utf-8"))
    assert summary["rows"], "no summary rows"
    assert len(list((study / "tasks").glob("*.json"))) == 2  # one driver, one scenario, direct and indirect
    text = (out / "summary.md").read_text(encoding="utf-8")
    assert "--scenarios 1 --duration 60" in text and "| finding | holds | detail |" in text
    assert text.strip() in proc.stdout


# ---------------------------------------------------------------------------------------------------------
# Niu & Cole (2024) end to end, and the torque-feedback comparison on its fitted cohort


@pytest.fixture(scope="module")
def niu_cole(tmp_path_factory):
    """A one-driver run of experiments/niu_cole_2024/run.py (trials 2 and 3, per-trial sets): its --out."""
    tmp = tmp_path_factory.mktemp("niu_cole")
    cfg = write_config(tmp, TINY_FIT_PER_TRIAL)
    out = tmp / "out"
    run_script(
        "niu_cole_2024/run.py",
        "--out",
        out,
        "--drivers",
        1,
        "--seed",
        1,
        "--profile",
        "ci",
        "--config",
        cfg,
        cwd=tmp,
    )
    return out


@pytest.mark.slow
def test_niu_cole_2024(niu_cole):
    findings = (niu_cole / "findings.md").read_text(encoding="utf-8")
    header = "| statement of the paper | kind | paper | this run | verdict |"
    assert header in findings and "--config tiny_fit.toml" in findings
    rows = [line.strip().strip("|").split(" | ") for line in findings.splitlines() if line.startswith("| ")]
    rows = [r for r in rows[1:] if not set(r[0]) <= set("-|")]
    assert rows
    for statement, kind, _, _, verdict in rows:
        # every statement says whether it could have failed; every scored comparison states its tolerance
        assert kind in ("finding", "sanity check", "reported", "cannot be shown"), (statement, kind)
        if (
            kind == "sanity check"
            and verdict.startswith(("holds", "does not hold"))
            and "points" in statement + verdict
        ):
            assert "<=" in verdict, (statement, verdict)
    assert (niu_cole / "fit" / "driver_01" / "result.json").is_file()
    tables = sorted(p.name for p in (niu_cole / "tables").glob("*.csv"))
    assert "parameters.csv" in tables and "vaf.csv" in tables, tables
    with open(niu_cole / "tables" / "vaf.csv", newline="", encoding="utf-8") as fh:
        vaf = list(csv.reader(fh))
    assert len(vaf) > 1
    report = json.loads((niu_cole / "report" / "report.json").read_text(encoding="utf-8"))
    assert report["results_dir"] == "../fit", report["results_dir"]  # relative: a committed report carries no path
    assert "driver_01" in report["drivers"]
    assert (niu_cole / "report" / "index.html").stat().st_size > 0


@pytest.mark.slow
def test_niu_cole_2024_fig8c_null_test(tmp_path):
    # --fig8c: trials 4 and 5 simulated, per-trial sets of trials 3-5 fitted, the null test in findings.md
    cfg = write_config(tmp_path, TINY_FIT)
    out = tmp_path / "out"
    run_script(
        "niu_cole_2024/run.py",
        "--out",
        out,
        "--drivers",
        1,
        "--profile",
        "ci",
        "--config",
        cfg,
        "--fig8c",
        cwd=tmp_path,
    )
    test = json.loads((out / "fig8c.json").read_text(encoding="utf-8"))
    assert sorted(test) == ["e", "psi", "theta_a"]
    assert all(t["scored"] is False for t in test.values())  # one driver: reported, not scored
    assert (out / "fit_345" / "driver_01" / "result.json").is_file()
    findings = (out / "findings.md").read_text(encoding="utf-8")
    assert "--fig8c" in findings and "Figure 8c" in findings


@pytest.mark.slow
def test_torque_feedback_fitted_cohort(niu_cole, tmp_path):
    out = tmp_path / "tf_cohort"
    run_script(
        "torque_feedback/run.py",
        "--results",
        niu_cole / "fit",
        "--data",
        niu_cole / "cohort",
        "--seeds",
        1,
        "--points",
        2,
        "--out",
        out,
        cwd=tmp_path,
    )
    rows = read_csv_rows(
        out / "cohort.csv", numeric=("rms_trial_2", "rms_trial_3", "measured_change_pct"), finite=("change_pct",)
    )
    sets = {(r["driver"], r["set"], r["method"]) for r in rows}
    assert ("driver_01", "single", "simulation") in sets and ("driver_01", "records", "records") in sets
    assert ("driver_01", "per-trial", "stationary") in sets
    group = [r for r in rows if r["driver"] == "cohort mean RMS"]
    assert group and all(math.isfinite(float(r["rms_trial_2"])) for r in group)
    sweep_cols = ("value", "d", "rms_e", "rms_theta_sw", "rms_T_a", "rms_a_y")
    assert len(read_csv_rows(out / "cohort_trail_sweep.csv", numeric=(), finite=sweep_cols)) == 2
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert "## 4. Identified cohort" in summary and "--data" in summary


# ---------------------------------------------------------------------------------------------------------
# own study from raw logs


@pytest.mark.slow
def test_own_study(tmp_path):
    cfg = write_config(tmp_path, TINY_FIT)
    out = tmp_path / "own"
    run_script(
        "own_study/run.py",
        "--drivers",
        1,
        "--seed",
        7,
        "--profile",
        "ci",
        "--workers",
        1,
        "--config",
        cfg,
        "--out",
        out,
        cwd=tmp_path,
    )
    logs = sorted(p.name for p in (out / "logs").glob("P01_run*.csv"))
    assert logs == ["P01_run1.csv", "P01_run2.csv", "P01_run3.csv"]
    with open(out / "logs" / "P01_run2.csv", encoding="utf-8") as fh:
        head = [next(fh) for _ in range(3)]
    assert head[1].startswith("ms;deg;cm") and all(math.isfinite(float(v)) for v in head[2].split(";"))
    assert "own_study_example" in (out / "check.txt").read_text(encoding="utf-8")
    assert "P01" in (out / "fit.txt").read_text(encoding="utf-8")
    recovery = (out / "recovery.md").read_text(encoding="utf-8")
    assert "| P01 | c_a |" in recovery and "## Fitted in the wrong experiment" in recovery
    assert str(out) not in recovery


# ---------------------------------------------------------------------------------------------------------
# the recovery study and its two re-scorings


@pytest.fixture(scope="module")
def recovery_runs(tmp_path_factory):
    """A one-driver recovery study (experiments/recovery/run.py): (runs directory, config file, stdout)."""
    tmp = tmp_path_factory.mktemp("recovery")
    cfg = write_config(tmp, TINY_FIT)
    runs = tmp / "runs"
    proc = run_script(
        "recovery/run.py",
        "--drivers",
        1,
        "--profile",
        "ci",
        "--seed",
        3,
        "--no-per-trial",
        "--config",
        cfg,
        "--out",
        runs,
        cwd=tmp,
    )
    return runs, cfg, proc.stdout


@pytest.mark.slow
def test_recovery_run(recovery_runs):
    runs, _, stdout = recovery_runs
    done = json.loads((runs / "driver_01.json").read_text(encoding="utf-8"))
    assert len(done["rows"]) == 11 and len(done["vaf_rows"]) == 3
    assert all(math.isfinite(r[3]) for r in done["rows"])  # every estimate
    assert "--config tiny_fit.toml" in stdout and "overall coverage" in stdout


@pytest.mark.slow
def test_recovery_coverage_scores_the_smoke_run(recovery_runs, tmp_path):
    runs, _, _ = recovery_runs
    out = tmp_path / "coverage.json"
    proc = run_script("recovery/coverage.py", "--runs", runs, "--drivers", 1, "--json", out, cwd=tmp_path)
    res = json.loads(out.read_text(encoding="utf-8"))
    assert res["overall"]["n"] == sum(st["n"] for st in res["per_parameter"].values()) > 0
    # one driver: fewer than 20 estimates of every parameter, so nothing is scored and the verdict is FAIL
    assert res["scored"] == [] and res["pass"] is False and "**FAIL**" in proc.stdout


def test_recovery_coverage_of_the_committed_seed3_study_is_the_documented_one(tmp_path):
    # docs/validation.md: "0.872 over 195 as run" (linearised intervals; the JSON files predate the
    # profile intervals in them); Clopper-Pearson 19 of 20 is 0.7513-0.9987 (standard tables)
    out = tmp_path / "coverage.json"
    run_script(
        "recovery/coverage.py",
        "--runs",
        EXPERIMENTS / "recovery" / "runs" / "paper_seed3",
        "--drivers",
        20,
        "--json",
        out,
        cwd=tmp_path,
    )
    res = json.loads(out.read_text(encoding="utf-8"))
    assert (res["overall"]["covered"], res["overall"]["n"]) == (170, 195)
    c_a = res["per_parameter"]["c_a"]
    assert (c_a["covered"], c_a["n"]) == (19, 20)
    assert c_a["binomial_95"] == pytest.approx([0.7513, 0.9987], abs=1e-4)
    # the misses cluster by driver: the design effect of the pooled coverage is well above 1
    assert res["overall"]["deff"] > 1.5
    assert res["per_parameter"]["W"]["pass"] is False  # 0.60 as first run: W's se was overconfident


def _run_on_a_copy_of_the_runs(recovery_runs, tmp_path, script, *extra):
    """``script`` (experiments/recovery/) on a copy of the recovery runs, driver 1, seed 3, ci profile."""
    runs, cfg, _ = recovery_runs
    copy = tmp_path / "runs"
    shutil.copytree(runs, copy)
    proc = run_script(
        f"recovery/{script}",
        "--runs",
        copy,
        "--drivers",
        1,
        "--seed",
        3,
        "--profile",
        "ci",
        "--config",
        cfg,
        *extra,
        cwd=tmp_path,
    )
    return copy, proc


@pytest.mark.slow
def test_recovery_w_uncertainty(recovery_runs, tmp_path):
    copy, proc = _run_on_a_copy_of_the_runs(recovery_runs, tmp_path, "w_uncertainty.py")
    res = json.loads((copy / "w_uncertainty.json").read_text(encoding="utf-8"))["driver_01"]
    assert all(math.isfinite(res[k]) for k in ("W", "W_true", "se", "z", "cost_estimate", "cost_truth"))
    assert "W coverage of +-1.96 se" in proc.stdout


@pytest.mark.slow
def test_recovery_profile_intervals(recovery_runs, tmp_path):
    copy, proc = _run_on_a_copy_of_the_runs(
        recovery_runs, tmp_path, "profile_intervals.py", "--max-points", 1, "--max-nfev", 4
    )
    res = json.loads((copy / "profile_intervals.json").read_text(encoding="utf-8"))["driver_01"]
    for name in ("tau_theta_a", "V_theta_a"):
        assert "error" in res[name] or res[name]["lower"] <= res[name]["upper"], res[name]
    assert "--max-points 1 --max-nfev 4" in proc.stdout and "| tau_theta_a |" in proc.stdout


# ---------------------------------------------------------------------------------------------------------
# committed artefacts carry no machine's path


def _committed_files():
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    proc = subprocess.run(["git", "ls-files", "-z", "--", "experiments", "docs"], cwd=ROOT, capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"git ls-files failed: {proc.stderr.decode(errors='replace').strip()}")
    return [ROOT / name for name in proc.stdout.decode().split("\0") if name]


def absolute_paths(path):
    """``(line number, path)`` of each absolute path of a machine in a text file (none for a binary file)."""
    if path.suffix.lower() in BINARY_SUFFIXES or not path.is_file():
        return []
    data = path.read_bytes()
    if b"\0" in data[:8192]:
        return []
    text = data.decode("utf-8", errors="replace")
    return [
        (i, m.group(1)[:80]) for i, line in enumerate(text.splitlines(), start=1) for m in ABSOLUTE_PATH.finditer(line)
    ]


def test_absolute_path_pattern():
    found = [
        m.group(1)
        for m in ABSOLUTE_PATH.finditer(
            'see /work/main/x, "/tmp/a" (/home/u) file:///root/r but not results/tmp/x, ./tmp/y, ~/home/z'
        )
    ]
    assert found == ["/work/main/x,", '/tmp/a"', "/home/u)", "/root/r"]


def test_committed_files_carry_no_absolute_path():
    files = _committed_files()
    assert files, "git ls-files found nothing under experiments/ and docs/"
    hits = [f"{p.relative_to(ROOT)}:{line}: {text}" for p in files for line, text in absolute_paths(p)]
    assert not hits, "absolute paths in committed files:\n" + "\n".join(hits[:50])


def test_adaptation(tmp_path):
    # every candidate on both bases; the reference row (A0, default driver) is the change the model
    # itself gives, recomputed here from the public API
    import steerfeel as sf
    from steerfeel.sweep import rms_metrics

    out = tmp_path / "out"
    proc = run_script("adaptation/run.py", "--out", out, "--drivers", 2, cwd=tmp_path)
    rows = read_csv_rows(out / "adaptations.csv", numeric=("rms_trial_2", "rms_trial_3", "change_pct"))
    assert len(rows) == 2 * 9 * 2 and {r["base"] for r in rows} == {"default", "population_2"}
    ref = {r["signal"]: float(r["change_pct"]) for r in rows if r["base"] == "default" and r["candidate"] == "A0"}
    p = sf.DriverParams()
    for s in ("e", "theta_sw"):
        a, b = (rms_metrics(p, sf.trial(n), method="stationary", outputs=(s,))[s] for n in (2, 3))
        assert ref[s] == pytest.approx(100.0 * (b / a - 1.0), rel=1e-9), s
    assert "## Result" in proc.stdout
    assert (out / "summary.md").read_text(encoding="utf-8").strip() == proc.stdout.strip()


def test_model_mismatch_tyre_records():
    # linear tyres at scale 1 give the ordinary record (the same noise draws, the exact ZOH plant); saturating
    # tyres on a low-friction road and twice the disturbances move theta_sw, and the header says what was made
    import numpy as np

    import steerfeel as sf

    tyre_record = _model_mismatch_module().tyre_record
    p, t = sf.DriverParams(), sf.trial(3, duration=20.0)
    ref = sf.simulate(p, t, seed=3, driver="x")
    lin = tyre_record(p, t, math.inf, 1.0, seed=3, driver="x")
    for name in ("theta_sw", "e", "a_y", "r"):
        assert np.max(np.abs(lin[name] - ref[name])) <= 1e-10 * np.max(np.abs(ref[name])), name
    assert "linear tyres, disturbances x 1" in lin.metadata["source"]
    wet = tyre_record(p, t, 0.3, 2.0, seed=3, driver="x")
    np.testing.assert_allclose(wet["r"], 2.0 * ref["r"])
    lin2 = tyre_record(p, t, math.inf, 2.0, seed=3, driver="x")
    diff = np.sqrt(np.mean((wet["theta_sw"] - lin2["theta_sw"]) ** 2) / np.mean(lin2["theta_sw"] ** 2))
    assert diff > 0.01 and "Magic-Formula tyres, mu 0.3" in wet.metadata["source"]
