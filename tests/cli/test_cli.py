"""The steerfeel command line, run in-process through ``cli.main``."""

import io
import json

import numpy as np
import pytest

import steerfeel as sf
from steerfeel import cli
from steerfeel.io import read_trial_data
from steerfeel.simulation import simulate

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# unstable in trial 2 (spectral radius 1.0025): low damping and inertia, large reflex gain
UNSTABLE_ARGS = [
    "--set-param",
    "c_a=0.197",
    "--set-param",
    "I_arm=0.024",
    "--set-param",
    "k_r=11.241",
    "--set-param",
    "W=0.066",
    "--set-param",
    "V_e=0.254",
    "--set-param",
    "V_psi=0.007",
    "--set-param",
    "V_theta_a=0.111",
    "--set-param",
    "q_e=45.9",
    "--set-param",
    "t_s=0.805",
    "--set-param",
    "tau_vi=0.097",
    "--set-param",
    "tau_theta_a=0.097",
]


def run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    """A trial-3 record written by the library (driver and trial in its header)."""
    path = tmp_path_factory.mktemp("rec") / "d1_t3.csv"
    simulate(sf.DriverParams(), sf.trial(3), seed=4, driver="D1").to_csv(path)
    return path


def test_simulate_writes_a_readable_csv_equal_to_the_library(tmp_path, capsys):
    out = tmp_path / "t2.csv"
    code, stdout, err = run(capsys, "simulate", "--trial", 2, "--seed", 3, "--driver", "D7", "--out", out)
    assert code == 0, err
    assert err == ""
    assert f"wrote {out}" in stdout and "theta_sw" in stdout
    data = read_trial_data(out, require_ids=True)
    assert (data.metadata["trial"], data.metadata["driver"], data.metadata["seed"]) == (2, "D7", 3)
    assert data.n_samples == 30000
    expected = simulate(sf.DriverParams(), sf.trial(2), seed=3, driver="D7")
    np.testing.assert_array_equal(data["theta_sw"], expected["theta_sw"])
    np.testing.assert_array_equal(data["r"], expected["r"])


def test_simulate_mat_with_parameter_set_and_changes(tmp_path, capsys):
    out = tmp_path / "t1.mat"
    code, _, err = run(
        capsys,
        "simulate",
        "--trial",
        1,
        "--set",
        "cocontracted",
        "--set-param",
        "k_r=6.5",
        "--seed",
        2,
        "--no-noise",
        "--out",
        out,
    )
    assert code == 0, err
    data = read_trial_data(out)
    assert data.metadata["noise"] is False and data.metadata["trial"] == 1
    params = sf.PARAMETER_SETS["cocontracted"].replace(k_r=6.5)
    expected = simulate(params, sf.trial(1), seed=2, noise=False, driver="default")
    np.testing.assert_array_equal(data["theta_sw"], expected["theta_sw"])


def test_params_round_trip_through_toml(tmp_path, capsys):
    toml = tmp_path / "me.toml"
    code, stdout, _ = run(capsys, "params", "--set-param", "q_e=300", "--out", toml)
    assert code == 0 and f"wrote {toml}" in stdout
    assert sf.load_params(toml) == sf.DriverParams(q_e=300.0)
    code, stdout, _ = run(capsys, "params", "--params", toml)
    assert code == 0
    line = next(ln for ln in stdout.splitlines() if ln.startswith("q_e "))
    assert "300" in line and "N^2" in line
    out = tmp_path / "t3.csv"
    code, _, err = run(capsys, "simulate", "--trial", 3, "--params", toml, "--seed", 1, "--out", out)
    assert code == 0, err
    expected = simulate(sf.DriverParams(q_e=300.0), sf.trial(3), seed=1)
    np.testing.assert_array_equal(read_trial_data(out)["theta_sw"], expected["theta_sw"])


def test_params_prints_the_table(capsys):
    code, stdout, _ = run(capsys, "params", "--set", "cocontracted")
    assert code == 0
    assert stdout.splitlines()[0].split() == ["name", "value", "unit", "ident.", "meaning"]
    assert any(ln.split()[:2] == ["c_a", "5"] for ln in stdout.splitlines())


@pytest.mark.parametrize("ext, signature", [(".png", PNG_SIGNATURE), (".pdf", b"%PDF"), (".svg", b"<?xml")])
def test_plot_writes_a_figure(tmp_path, capsys, record, ext, signature):
    other = record.with_name("d2_t3.mat")
    if not other.exists():
        simulate(sf.DriverParams(k_r=8.0), sf.trial(3), seed=4, driver="D2").to_mat(other)
    out = tmp_path / f"fig{ext}"
    code, stdout, err = run(capsys, "plot", record, other, "--window", "validation", "--out", out)
    assert code == 0, err
    content = out.read_bytes()
    assert content.startswith(signature)
    assert len(content) > 20_000
    assert "2 record(s)" in stdout and "theta_sw" in stdout
    assert [p.name for p in tmp_path.iterdir()] == [f"fig{ext}"]  # no temporary files


def test_plot_signals_and_time_window(tmp_path, capsys, record):
    out = tmp_path / "fig.png"
    code, stdout, err = run(
        capsys,
        "plot",
        record,
        "--signals",
        "theta_sw",
        "a_y",
        "--window",
        "100:130",
        "--sampling",
        "mean",
        "--out",
        out,
    )
    assert code == 0, err
    assert "signals theta_sw, a_y" in stdout
    assert out.read_bytes().startswith(PNG_SIGNATURE)


def test_plot_warns_about_irregular_sampling_in_one_line(tmp_path, capsys):
    rng = np.random.default_rng(0)
    time = np.cumsum(0.01 * (1.0 + 0.05 * rng.standard_normal(500)))  # 5 % jitter: resampled
    rows = "\n".join(f"{t:.17g},0,{np.sin(t):.17g},{0.1 * np.sin(t):.17g}" for t in time)
    path = tmp_path / "jitter.csv"
    path.write_text("time,r,T_d,theta_sw\n" + rows + "\n")
    out = tmp_path / "fig.png"
    code, stdout, err = run(capsys, "plot", path, "--out", out)
    assert code == 0
    assert err.count("\n") == 1 and err.startswith("steerfeel: warning: ")
    assert "jitter.csv: sampling jitter" in err and "resampled" in err
    assert out.read_bytes().startswith(PNG_SIGNATURE)
    assert "1 record(s)" in stdout


def test_plot_function_labels_units_and_window(record):
    from steerfeel.plots.time_history import plot_time_histories

    data = read_trial_data(record)
    fig = plot_time_histories([data], window=(100.0, 130.0))
    labels = [ax.get_ylabel() for ax in fig.axes]
    # trial 3 has no torque disturbance: T_d (all zero) is left out of the default set
    assert labels == ["handwheel angle\ntheta_sw [rad]", "target path\nr [m]", "path error\ne [m]"]
    line = fig.axes[0].get_lines()[0]
    assert line.get_label() == "D1"
    x = line.get_xdata()
    assert x[0] == pytest.approx(100.0) and x[-1] == pytest.approx(130.0)
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert "trial 3" in fig._suptitle.get_text()


def _write_csv_without_theta_sw(path):
    rows = "\n".join(f"{k * 0.01:.2f},0,0" for k in range(200))
    path.write_text('# trial: 2\n# driver: "D1"\ntime,r,T_d\n' + rows + "\n")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A good trial-2 record and a CSV without the theta_sw column."""
    tmp = tmp_path_factory.mktemp("inputs")
    no_theta = tmp / "no_theta.csv"
    _write_csv_without_theta_sw(no_theta)
    good = tmp / "good.csv"
    simulate(sf.DriverParams(), sf.trial(2), seed=0).to_csv(good)
    return good, no_theta


def _cases(tmp, good, no_theta):
    """(name, argv, text the message must contain, file that must not appear)."""
    busy = tmp / "busy"
    busy.mkdir()
    (busy / "x.txt").write_text("x")
    out_csv, out_png = tmp / "out.csv", tmp / "out.png"
    return [
        (
            "unknown trial",
            ["simulate", "--trial", "9", "--seed", "1", "--out", out_csv],
            "--trial: experiment 'niu_cole_2024' has no trial 9",
            out_csv,
        ),
        (
            "missing params file",
            ["simulate", "--trial", "1", "--params", tmp / "missing.toml", "--seed", "1", "--out", out_csv],
            "missing.toml: file not found",
            out_csv,
        ),
        (
            "unknown --set-param name",
            ["simulate", "--trial", "1", "--set-param", "k_rr=3", "--seed", "1", "--out", out_csv],
            "--set-param: unknown parameter 'k_rr'",
            out_csv,
        ),
        (
            "bad --set-param value",
            ["simulate", "--trial", "1", "--set-param", "k_r=lots", "--seed", "1", "--out", out_csv],
            "--set-param k_r=lots: value 'lots' is not a number",
            out_csv,
        ),
        (
            "unknown --set",
            ["simulate", "--trial", "1", "--set", "expert", "--seed", "1", "--out", out_csv],
            "--set: unknown parameter set 'expert'",
            out_csv,
        ),
        (
            "bad --out type",
            ["simulate", "--trial", "1", "--seed", "1", "--out", tmp / "out.xlsx"],
            "out.xlsx: unknown file type '.xlsx'",
            tmp / "out.xlsx",
        ),
        ("negative seed", ["simulate", "--trial", "1", "--seed", "-3", "--out", out_csv], "argument --seed", out_csv),
        (
            "unstable driver",
            ["simulate", "--trial", "2", *UNSTABLE_ARGS, "--seed", "1", "--out", out_csv],
            "trial 2: closed loop unstable: spectral radius 1.00",
            out_csv,
        ),
        (
            "bad --sampling value",
            ["plot", good, "--sampling", "median", "--out", out_png],
            "argument --sampling: invalid choice: 'median'",
            out_png,
        ),
        (
            "plot CSV missing theta_sw",
            ["plot", no_theta, "--out", out_png],
            "no_theta.csv: missing required column 'theta_sw'",
            out_png,
        ),
        (
            "plot non-existent file",
            ["plot", good, tmp / "nowhere.csv", "--out", out_png],
            "nowhere.csv: file not found",
            out_png,
        ),
        (
            "plot unknown signal",
            ["plot", good, "--signals", "theta_SW", "--out", out_png],
            "--signals: signal 'theta_SW' is in none of the records",
            out_png,
        ),
        (
            "plot bad window",
            ["plot", good, "--window", "30:10", "--out", out_png],
            "--window: need START < END",
            out_png,
        ),
        (
            "plot unknown window",
            ["plot", good, "--window", "warmup", "--out", out_png],
            "good.csv: --window: unknown window 'warmup'",
            out_png,
        ),
        (
            "plot bad figure type",
            ["plot", good, "--out", tmp / "fig.gif"],
            "fig.gif: unknown file type '.gif'",
            tmp / "fig.gif",
        ),
        (
            "cohort into a non-empty directory",
            ["cohort", "--drivers", "1", "--seed", "1", "--trials", "1", "--out", busy],
            "busy: directory exists and is not empty",
            busy / "manifest.json",
        ),
        (
            "cohort unknown trial",
            ["cohort", "--drivers", "1", "--seed", "1", "--trials", "1", "6", "--out", tmp / "c"],
            "--trials: experiment 'niu_cole_2024' has no trial 6",
            tmp / "c",
        ),
        (
            "cohort zero drivers",
            ["cohort", "--drivers", "0", "--seed", "1", "--out", tmp / "c"],
            "argument --drivers",
            tmp / "c",
        ),
        (
            "demo into a foreign directory",
            ["demo", "--out", busy],
            "busy: not a steerfeel output directory",
            busy / "demo.json",
        ),
        ("unknown command", ["frobnicate", "x.csv"], "argument COMMAND: invalid choice: 'frobnicate'", None),
    ]


CASE_NAMES = [
    "unknown trial",
    "missing params file",
    "unknown --set-param name",
    "bad --set-param value",
    "unknown --set",
    "bad --out type",
    "negative seed",
    "unstable driver",
    "bad --sampling value",
    "plot CSV missing theta_sw",
    "plot non-existent file",
    "plot unknown signal",
    "plot bad window",
    "plot unknown window",
    "plot bad figure type",
    "cohort into a non-empty directory",
    "cohort unknown trial",
    "cohort zero drivers",
    "demo into a foreign directory",
    "unknown command",
]


@pytest.mark.parametrize("name", CASE_NAMES)
def test_bad_input_gives_one_line_error_exit_2_and_no_output(tmp_path, capsys, inputs, name):
    cases = {c[0]: c[1:] for c in _cases(tmp_path, *inputs)}
    assert set(cases) == set(CASE_NAMES)
    argv, expected, must_not_exist = cases[name]
    before = sorted(p.name for p in tmp_path.iterdir())
    code, stdout, err = run(capsys, *argv)
    assert code == 2
    assert stdout == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("steerfeel: error: ")
    assert expected in lines[0]
    assert "Traceback" not in err
    if must_not_exist is not None:
        assert not must_not_exist.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing new, no temporary files


@pytest.mark.parametrize("command", ["simulate", "cohort", "plot", "params", "demo"])
def test_help_of_each_command_has_examples(capsys, command):
    code, stdout, _ = run(capsys, command, "--help")
    assert code == 0
    assert "Example" in stdout
    assert f"steerfeel {command}" in stdout


def test_main_help_version_and_no_command(capsys):
    code, stdout, _ = run(capsys, "--help")
    assert code == 0 and "steerfeel demo" in stdout and "Example" in stdout
    code, stdout, _ = run(capsys, "--version")
    assert code == 0 and stdout.strip() == f"steerfeel {sf.__version__}"
    code, stdout, err = run(capsys)
    assert code == 2 and stdout == "" and "usage: steerfeel" in err


def test_cohort_command(tmp_path, capsys):
    out = tmp_path / "c"
    code, stdout, err = run(capsys, "cohort", "--drivers", 2, "--seed", 5, "--trials", 2, "--out", out)
    assert code == 0, err
    assert err == ""  # progress only on a terminal
    assert "2 drivers x 1 trial(s) = 2 records" in stdout
    assert "unstable draws redrawn: 0" in stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert [e["file"] for e in manifest["files"]] == ["driver_01_trial_2.csv", "driver_02_trial_2.csv"]
    # the same command again is refused, then allowed with --overwrite
    code, _, err = run(capsys, "cohort", "--drivers", 2, "--seed", 5, "--trials", 2, "--out", out)
    assert code == 2 and "--overwrite" in err
    code, _, err = run(capsys, "cohort", "--drivers", 1, "--seed", 6, "--trials", 1, "--out", out, "--overwrite")
    assert code == 0, err
    assert sorted(p.name for p in out.glob("*.csv")) == ["driver_01_trial_1.csv", "truth.csv"]


def test_progress_line_on_a_terminal():
    from steerfeel.cli.progress import CountProgress

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    progress = CountProgress(stream)
    progress(1, 9, "driver_01 trial 1")
    progress(9, 9, "driver_03 trial 3")
    progress.done()
    text = stream.getvalue()
    assert "\r[1/9] driver_01 trial 1, 0 s elapsed" in text and "\r[9/9] driver_03 trial 3" in text
    assert text.endswith("\r")
    silent = io.StringIO()
    CountProgress(silent, tty=False, quiet=True)(1, 2, "x")
    assert silent.getvalue() == ""


@pytest.mark.slow
def test_demo_end_to_end(tmp_path, capsys):
    out = tmp_path / "demo"
    code, stdout, err = run(capsys, "demo", "--out", out, "--seed", 3, "--no-fit")
    assert code == 0, err
    for n in (1, 2, 3):
        fig = out / f"figure_trial_{n}.png"
        assert fig.read_bytes().startswith(PNG_SIGNATURE)
        assert fig.stat().st_size > 20_000
    manifest = json.loads((out / "cohort" / "manifest.json").read_text())
    assert len(manifest["files"]) == 9 and manifest["seed"] == 3
    assert "RMS after the discard window" in stdout
    assert "Trial 3 (trail d = 0.03 m" in stdout and "0.401 -> 0.370 m" in stdout
    assert "steerfeel fit" in stdout and "true vs identified" not in stdout
    assert str(out) in stdout
    summary = json.loads((out / "demo.json").read_text())["summary"]
    rows = {ln.split()[0]: ln.split() for ln in stdout.splitlines() if ln.split()[:1] in (["1"], ["2"], ["3"])}
    for n in ("1", "2", "3"):
        assert float(rows[n][1]) == pytest.approx(summary[n]["e"], abs=6e-4)
        assert float(rows[n][2]) == pytest.approx(summary[n]["theta_sw"], abs=6e-4)
        assert 0 < summary[n]["a_y"] < 2.0  # the trials' design: RMS lateral acceleration below 2 m/s^2
    assert (out / "summary.txt").read_text().splitlines()[0].startswith("steerfeel")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demo"]


@pytest.mark.slow
def test_demo_runs_the_identification(tmp_path, capsys):
    # the main job: cohort -> plots -> fit of every driver and the averaged driver -> report.  With the
    # ci profile and 2 drivers (the default, quick profile and 3 drivers, took 6 min under CI's load, and
    # ci with 3 drivers 3 min, over the 3-minute test budget; the profiles run the same code with
    # different GA sizes and SQP iterations)
    out = tmp_path / "demo"
    code, stdout, err = run(capsys, "demo", "--out", out, "--profile", "ci", "--drivers", 2)
    assert code == 0, err
    assert "driver_03" not in stdout
    for d in ("driver_01", "driver_02", "averaged"):
        assert f"{d}: true vs identified" in stdout
        res = json.loads((out / "fit" / d / "result.json").read_text())
        assert all(np.isfinite(res["vaf"][str(n)]["vaf_identification"]) for n in (1, 2, 3))
    # ... and ends with the report of that fit (the issue on reports, item 8)
    page = out / "report" / "index.html"
    assert f"Report: {page}" in stdout and page.stat().st_size > 100_000
    assert "<img" in page.read_text()
    truth = {ln.split(",")[0]: ln.split(",") for ln in (out / "cohort" / "truth.csv").read_text().splitlines()}
    header = truth.pop("driver")
    res = json.loads((out / "fit" / "driver_01" / "result.json").read_text())
    # the well-determined parameters come back close to the truth even with the ci profile
    for name, tol in (("I_arm", 0.15), ("q_e", 0.25), ("tau_vi", 0.25)):
        true = float(truth["driver_01"][header.index(name)])
        assert abs(res["params"][name] - true) < tol * true, (name, res["params"][name], true)
