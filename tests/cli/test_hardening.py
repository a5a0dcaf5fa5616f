"""Hardening (issue 12): each failure the hostile-user probe found, with its exact input, as a regression test.

1. a driver id never decides where results go; 2. nothing is deleted or
overwritten that steerfeel did not make; 3. and 4. every bad input is one
line and exit 2, never a traceback or silent garbage; 5. manifests read
only inside their directory; 6. leftovers, locks, paths and limits; 7. the
same seed gives the same numbers in any shell; 8. the scheduler trust note.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import steerfeel as sf
from steerfeel.cli import main

ROOT = Path(__file__).resolve().parents[2]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, needle):
    lines = [x for x in err.splitlines() if x.startswith("steerfeel: error:")]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert re.search(needle, lines[0]), lines[0]


SHORT = {"discard": [0.0, 10.0], "identification": [10.0, 50.0], "validation": [50.0, 60.0]}


def record(tmp_path, name="r.csv", *, driver="d1", trial=1, duration=60.0, **meta):
    rec = sf.simulate(sf.DriverParams(), sf.trial(trial, duration=duration), seed=1, driver=driver)
    rec.metadata["windows"] = dict(SHORT)
    rec.metadata.update(meta)
    path = tmp_path / name
    rec.to_csv(path)
    return path


# -- 1. containment ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("driver", ["../../escaped_driver", "/srv/elsewhere", "a/b"])
def test_a_driver_id_never_decides_where_results_go(tmp_path, capsys, driver):
    work = tmp_path / "w"
    work.mkdir()
    files = [record(work, f"t{n}.csv", driver=driver, trial=n) for n in (1, 2, 3)]
    code, _, err = run(capsys, "fit", *files, "--profile", "ci", "--out", work / "out")
    one_line_error(code, err, r"driver id .* is not valid")
    assert not (work / "out").exists() and not (tmp_path / "escaped_driver").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w"]


# -- 2. never delete what steerfeel did not make ----------------------------------------------------------------


def test_cohort_overwrite_keeps_a_users_measured_data(tmp_path, capsys):
    mine = tmp_path / "measured"
    mine.mkdir()
    record(mine, "p01_t1.csv", driver="p01")
    (mine / "manifest.json").write_text(json.dumps({"files": [{"file": "p01_t1.csv", "driver": "p01", "trial": 1}]}))
    before = {p.name: p.read_bytes() for p in mine.iterdir()}
    code, _, err = run(capsys, "cohort", "--drivers", 1, "--seed", 1, "--trials", 1, "--out", mine, "--overwrite")
    one_line_error(code, err, "not that of a steerfeel synthetic cohort")
    assert {p.name: p.read_bytes() for p in mine.iterdir()} == before
    # a cohort steerfeel made is replaced; a user's file put into it is not deleted
    made = tmp_path / "made"
    assert run(capsys, "cohort", "--drivers", 1, "--seed", 1, "--trials", 1, "--out", made)[0] == 0
    assert run(capsys, "cohort", "--drivers", 1, "--seed", 2, "--trials", 1, "--out", made, "--overwrite")[0] == 0
    (made / "notes.txt").write_text("mine")
    code, _, err = run(capsys, "cohort", "--drivers", 1, "--seed", 3, "--trials", 1, "--out", made, "--overwrite")
    one_line_error(code, err, "holds 'notes.txt', which steerfeel did not write there")
    assert (made / "notes.txt").read_text() == "mine"


def test_report_and_table_outputs_replace_nothing_foreign(tmp_path, capsys):
    from identification.report.html import write_report

    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "report.json").write_text("{}")
    (foreign / "thesis.tex").write_text("precious")
    fit = tmp_path / "fit"
    (fit / "d1").mkdir(parents=True)
    with pytest.raises(sf.SteerfeelError):
        write_report(fit, foreign)
    assert (foreign / "thesis.tex").read_text() == "precious"
    # table --out: an input trial CSV of the fit is never overwritten, any other file only with --overwrite
    trial_csv = record(tmp_path, "input_trial.csv")
    (fit / "fit.json").write_text(json.dumps({"files": {"d1": {"1": "../input_trial.csv"}}}))
    res = {
        "driver": "d1",
        "params": sf.DriverParams().as_dict(),
        "se": {},
        "crb": {},
        "flags": {},
        "correlation": {},
        "vaf": {},
        "box_jenkins": {},
        "steps": [],
    }
    (fit / "d1" / "result.json").write_text(json.dumps(res))
    before = trial_csv.read_bytes()
    code, _, err = run(capsys, "table", fit, "--kind", "parameters", "--out", trial_csv, "--overwrite")
    one_line_error(code, err, r"is an input of this command")
    assert trial_csv.read_bytes() == before
    other = tmp_path / "t.md"
    other.write_text("old")
    code, _, err = run(capsys, "table", fit, "--kind", "parameters", "--out", other)
    one_line_error(code, err, r"exists \(add --overwrite to replace it\)")
    assert run(capsys, "table", fit, "--kind", "parameters", "--out", other, "--overwrite")[0] == 0


# -- 3./4. one line and exit 2, never a traceback or silent garbage -------------------------------------------


@pytest.mark.parametrize(
    "entry, needle",
    [
        ({"file": "r.csv", "driver": "d1", "trial": "one"}, "'trial' must be a positive whole number"),
        ({"file": "r.csv", "driver": "d1", "trial": None}, "'trial' must be a positive whole number"),
        ({"file": "r.csv", "driver": "d1", "trial": float("nan")}, "'trial' must be a positive whole number"),
        ({"file": "r.csv", "driver": "d1", "trial": 1.9}, "'trial' must be a positive whole number"),
        ({"file": 42, "driver": "d1", "trial": 1}, "'file' must be a non-empty path string"),
    ],
)
def test_bad_manifest_entries(tmp_path, capsys, entry, needle):
    record(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"files": [entry]}))
    code, _, err = run(capsys, "fit", tmp_path, "--profile", "ci", "--out", tmp_path / "out")
    one_line_error(code, err, needle)
    assert not (tmp_path / "out").exists()


def test_deeply_nested_json_in_a_manifest_a_csv_header_and_mat_metadata(tmp_path, capsys):
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "manifest.json").write_text("[" * 100000 + "]" * 100000)
    one_line_error(*run(capsys, "fit", tmp_path / "m", "--out", tmp_path / "o")[::2], "nested deeper than 64")
    path = tmp_path / "h.csv"
    path.write_text("# units: " + "[" * 100000 + "]" * 100000 + "\ntime,r,T_d,theta_sw\n0,0,0,0\n0.1,0,0,0\n")
    one_line_error(*run(capsys, "plot", path, "--out", tmp_path / "f.png")[::2], "nested deeper than 64")
    import scipy.io

    scipy.io.savemat(
        tmp_path / "h.mat",
        {
            "time": np.arange(3.0),
            "r": np.zeros(3),
            "T_d": np.zeros(3),
            "theta_sw": np.zeros(3),
            "metadata": "[" * 5000 + "]" * 5000,
        },
    )
    one_line_error(*run(capsys, "plot", tmp_path / "h.mat", "--out", tmp_path / "f.png")[::2], "nested deeper")


@pytest.mark.parametrize(
    "text, needle",
    [
        ("cutoff = 5\n", "cutoff: expected a table"),
        ('[cutoff]\n"abc" = 5.0\n', "cutoff: key 'abc' is not a trial number"),
        ('averaged = "false"\n', "averaged: expected true or false"),
        ('later_n_gen = "2"\n', "later_n_gen: expected a whole number"),
        ('sensitivity_step = "x"\n', "sensitivity_step: expected a number"),
        ("bj_delay_range = [30, 0]\n", "bj_delay_range: lowest 30 is above highest 0"),
        ('[cutoff]\n"1" = -5.0\n', "cutoff 1: expected a positive number"),
        ("trials = []\n", "trials: expected distinct positive trial numbers"),
    ],
)
def test_config_values_of_the_wrong_type_or_range(tmp_path, capsys, text, needle):
    (tmp_path / "fit.toml").write_text(text)
    code, _, err = run(capsys, "fit", record(tmp_path), "--config", tmp_path / "fit.toml", "--out", tmp_path / "o")
    one_line_error(code, err, needle)


def test_a_cutoff_above_nyquist_is_refused_before_any_output(tmp_path, capsys):
    files = [record(tmp_path, f"t{n}.csv", trial=n) for n in (1, 2, 3)]
    (tmp_path / "fit.toml").write_text('[cutoff]\n"1" = 80.0\n')
    code, _, err = run(
        capsys, "fit", *files, "--config", tmp_path / "fit.toml", "--profile", "ci", "--out", tmp_path / "o"
    )
    one_line_error(code, err, r"config cutoff 1 = 80 Hz: must lie in \(0, Nyquist = 50 Hz\)")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["simulate", "--trial", "1", "--seed", "1", "--set-param", "V_e=1e300"], "V_e' = 1e\\+300 m is outside"),
        (["simulate", "--trial", "1", "--seed", "1", "--set-param", "k_r=1e308"], "k_r' = 1e\\+308 N m/rad is outside"),
        (["sweep", "k_r", "--values", "5,1e200", "--method", "stationary"], "k_r = 1e\\+200"),
        (["sweep", "k_r", "--values", "5,1e308"], "k_r = 1e\\+308"),
        (["sweep", "k_r", "--range", "0:1:100000000"], "--range: at most 10000 values"),
        (["cohort", "--drivers", "100000000", "--seed", "1"], "at most 1000"),
    ],
)
def test_values_that_would_overflow_are_refused_not_simulated(tmp_path, capsys, argv, needle):
    out = tmp_path / ("x.csv" if argv[0] == "simulate" else "out")
    code, _, err = run(capsys, *argv, "--out", out)
    one_line_error(code, err, needle)
    assert not out.exists()


def test_a_record_holding_1e308_and_csv_cell_1_000_and_semicolons(tmp_path, capsys):
    path = tmp_path / "big.csv"
    path.write_text("time,r,T_d,theta_sw\n0,0,0,0\n0.01,1e308,0,0\n0.02,0,0,0\n")
    one_line_error(*run(capsys, "plot", path, "--out", tmp_path / "f.png")[::2], "exceeds 1e\\+12 in magnitude")
    path.write_text("time,r,T_d,theta_sw\n0,0,0,0\n0.01,1_000,0,0\n0.02,0,0,0\n")
    one_line_error(*run(capsys, "plot", path, "--out", tmp_path / "f.png")[::2], "'1_000' is not a number")
    path.write_text("time;r;T_d;theta_sw\n0;0;0;0\n0.01;0;0;0\n")
    one_line_error(*run(capsys, "plot", path, "--out", tmp_path / "f.png")[::2], "looks ';'-separated")


def test_an_unreachable_or_malformed_scheduler_fails_fast_before_out_exists(tmp_path, capsys):
    files = [record(tmp_path, f"t{n}.csv", trial=n) for n in (1, 2, 3)]
    t0 = time.perf_counter()
    code, _, err = run(
        capsys, "fit", *files, "--profile", "ci", "--scheduler", "tcp://127.0.0.1:1", "--out", tmp_path / "o1"
    )
    one_line_error(code, err, "cannot connect within 10 s")
    assert time.perf_counter() - t0 < 25 and not (tmp_path / "o1").exists()
    code, _, err = run(capsys, "fit", *files, "--profile", "ci", "--scheduler", "/etc/passwd", "--out", tmp_path / "o2")
    one_line_error(code, err, "--scheduler: expected an address such as tcp://host:8786")
    assert not (tmp_path / "o2").exists()


# -- 5. manifests read inside their directory only --------------------------------------------------------------


@pytest.mark.parametrize("name", ["../secret.csv", "SECRET_ABS"])
def test_manifest_paths_outside_the_directory_are_not_followed(tmp_path, capsys, name):
    secret = tmp_path / "secret.csv"
    secret.write_text("TOP SECRET FIRST LINE\n")
    cohort = tmp_path / "c"
    cohort.mkdir()
    name = str(secret) if name == "SECRET_ABS" else name
    (cohort / "manifest.json").write_text(json.dumps({"files": [{"file": name, "driver": "d", "trial": 1}]}))
    code, _, err = run(capsys, "fit", cohort, "--out", tmp_path / "o")
    one_line_error(code, err, "outside the manifest's directory|is an absolute path")
    assert "TOP SECRET" not in err


# -- 6. leftovers, locks, paths, modes ---------------------------------------------------------------------------


def test_a_killed_cohort_leaves_nothing_behind_the_next_run(tmp_path, capsys):
    out = tmp_path / "c"
    cmd = [sys.executable, "-m", "steerfeel.cli", "cohort", "--drivers", "3", "--seed", "1", "--out", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(1200):  # kill it while it builds its temporary directory (up to 60 s on a loaded machine)
        if any(x.name.endswith(".tmp") for x in tmp_path.iterdir()):
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    left = [x.name for x in tmp_path.iterdir()]
    assert any(x.endswith(".tmp") for x in left) and not out.exists(), left
    code, _, err = run(capsys, "cohort", "--drivers", 1, "--seed", 1, "--trials", 1, "--out", out)
    assert code == 0 and "steerfeel: warning:" in err and "left by an interrupted run" in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c"]  # no .tmp, no stale lock


def test_a_second_run_on_the_same_out_is_refused_naming_the_holder(tmp_path, capsys):
    files = [record(tmp_path, f"t{n}.csv", trial=n) for n in (1, 2, 3)]
    out = tmp_path / "o"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        import socket

        (out / ".steerfeel.lock").write_text(
            json.dumps({"pid": holder.pid, "host": socket.gethostname(), "started": "now"})
        )
        code, _, err = run(capsys, "fit", *files, "--profile", "ci", "--out", out, "--resume")
        one_line_error(code, err, f"in use by steerfeel process {holder.pid}")
    finally:
        holder.kill()
        holder.wait()
    assert sorted(x.name for x in out.iterdir()) == [".steerfeel.lock"]  # nothing else written


def test_fit_json_paths_work_from_any_directory_and_files_share_one_mode(tmp_path, capsys, monkeypatch):
    from identification.fit.config import profile
    from identification.fit.runner import fit_cohort
    from identification.report.html import load_fit_records

    files = [record(tmp_path, "t1.csv", trial=1)]
    cfg = profile("ci").replace(trials=(1,), steps=(1,), per_trial=False, snr=False, bj_delay_range=(0, 10))
    fit = fit_cohort(files, tmp_path / "fit", config=cfg, seed=0)
    assert not fit.failed
    listed = json.loads((tmp_path / "fit" / "fit.json").read_text())["files"]["d1"]["1"]
    assert listed == os.path.join("..", "t1.csv")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    records, notes = load_fit_records(tmp_path / "fit", drivers={"d1"})
    assert set(records) == {"d1"} and not notes
    modes = {
        p.name: p.stat().st_mode & 0o777
        for p in (tmp_path / "fit").rglob("*")
        if p.is_file() and p.suffix in (".json", ".csv")
    }
    assert len(set(modes.values())) == 1, modes


# -- 7. the same seed, the same numbers, in any shell ---------------------------------------------------------


@pytest.mark.slow
def test_the_same_seed_gives_the_same_numbers_whatever_the_blas_environment(tmp_path):
    (tmp_path / "fit.toml").write_text(
        "trials = [1]\nsteps = [1]\nper_trial = false\nsnr = false\nbj_delay_range = [0, 10]\n"
    )
    rec = record(tmp_path, "t1.csv", trial=1)
    results = {}
    for name, blas, workers in (("unset-1", None, "1"), ("four-1", "4", "1"), ("unset-2", None, "2")):
        env = {
            k: v
            for k, v in os.environ.items()
            if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
        }
        if blas:
            env.update(OPENBLAS_NUM_THREADS=blas, OMP_NUM_THREADS=blas)
        out = tmp_path / name
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "steerfeel.cli",
                "fit",
                str(rec),
                "--profile",
                "ci",
                "--config",
                str(tmp_path / "fit.toml"),
                "--workers",
                workers,
                "--seed",
                "3",
                "--out",
                str(out),
            ],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 0, r.stderr
        res = json.loads((out / "d1" / "result.json").read_text())
        results[name] = (res["params"], res["se"], res["vaf"])
    assert results["unset-1"] == results["four-1"] == results["unset-2"]


# -- 8. scheduler trust -------------------------------------------------------------------------------------------


def test_the_scheduler_trust_note_is_in_the_help_and_the_docs(capsys):
    assert main(["fit", "--help"]) == 0
    assert "trust" in capsys.readouterr().out
    text = (ROOT / "docs" / "reliability.md").read_text()
    assert "tls://" in text and "trust" in text
