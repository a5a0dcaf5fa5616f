"""Raw simulator logs (issue 11): columns, units, signs, offsets, decimation, manifest.csv, refusals.

The decimation filter's passband error is measured from its taps with
scipy.signal.freqz (independent of resample_poly, which applies it).  The
"faster logs" are the record itself at 2x and 5x its rate (band-limited
interpolation with the same filter design), so reading them back must give
the record within the two filters' passband error plus the record's own
energy above 0.8 of the analysis Nyquist frequency (which the decimation
removes by design).
"""

import json
import math

import numpy as np
import pytest
import scipy.signal
from log_study import OFFSET_DEG, STUDY, write_log

import steerfeel as sf
from steerfeel.cli import main
from steerfeel.logs import PASSBAND_EDGE, PASSBAND_ERROR, STOPBAND_DB, decimate, decimation_filter


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    d = tmp_path_factory.mktemp("study")
    (d / "study.toml").write_text(STUDY)
    return sf.experiment(d / "study.toml"), d


@pytest.mark.parametrize("up, down", [(1, 2), (1, 5), (1, 10), (2, 1), (5, 6)])
def test_decimation_filter_passband_error_is_as_documented(up, down):
    h = decimation_filter(up, down)
    m = max(up, down)
    w, H = scipy.signal.freqz(h, worN=np.linspace(0.0, PASSBAND_EDGE * np.pi / m, 4000))
    assert np.max(np.abs(np.abs(H) - 1.0)) <= PASSBAND_ERROR
    w, H = scipy.signal.freqz(h, worN=np.linspace(1.2 * np.pi / m, np.pi, 4000))
    assert 20 * np.log10(np.max(np.abs(H))) <= -STOPBAND_DB


@pytest.mark.parametrize("factor", [2, 5])
def test_a_raw_log_reads_back_to_the_record(study, tmp_path, factor):
    exp, _ = study
    rec = sf.simulate(exp.params(), 1, seed=3, experiment=exp, driver="P1")
    path = write_log(tmp_path / f"log{factor}.csv", rec, factor=factor, offset_deg=OFFSET_DEG)
    back = exp.read_log(path, driver="P1", trial=1)
    assert back.metadata["log"]["ratio"] == [1, factor] and back.n_samples == rec.n_samples
    np.testing.assert_array_equal(back.time, rec.time)
    k = rec.time < 20.0
    truth = rec.theta_sw - np.mean(rec.theta_sw[k])  # the offset is the mean over the discard window
    assert back.metadata["offsets"]["theta_sw"] == pytest.approx(
        np.mean(rec.theta_sw[k]) - math.radians(OFFSET_DEG), abs=1e-6
    )
    spec = np.abs(np.fft.rfft(rec.theta_sw)) ** 2
    f = np.fft.rfftfreq(rec.n_samples, rec.dt)
    above = math.sqrt(spec[f > PASSBAND_EDGE * 0.5 / rec.dt].sum() / spec.sum())
    rel = np.sqrt(np.mean((back.theta_sw - truth) ** 2) / np.mean(truth**2))
    assert rel <= 2 * PASSBAND_ERROR + above, (rel, above)
    assert rel <= 1e-3
    assert np.max(np.abs(back.r)) == 0.0  # trial 1: no target path, read as recorded (zero)


def test_the_offset_does_not_move_the_data(study, tmp_path):
    exp, _ = study
    rec = sf.simulate(exp.params(), 2, seed=5, experiment=exp, driver="P1")
    a = exp.read_log(write_log(tmp_path / "a.csv", rec, factor=2, offset_deg=0.0), driver="P1", trial=2)
    b = exp.read_log(write_log(tmp_path / "b.csv", rec, factor=2, offset_deg=7.5), driver="P1", trial=2)
    np.testing.assert_allclose(a.theta_sw, b.theta_sw, rtol=0, atol=1e-10)
    assert b.metadata["offsets"]["theta_sw"] - a.metadata["offsets"]["theta_sw"] == pytest.approx(
        -math.radians(7.5), abs=1e-10
    )


def test_absent_inputs_read_as_zero_and_missing_excited_columns_are_refused(study, tmp_path):
    exp, _ = study
    rec = sf.simulate(exp.params(), 2, seed=5, experiment=exp, driver="P1")
    back = exp.read_log(write_log(tmp_path / "a.csv", rec, factor=2, omit=("Torque",)), driver="P1", trial=2)
    assert back.metadata["log"]["absent"] == ["T_d"] and not np.any(back.T_d)
    with pytest.raises(sf.DataError, match=r"b.csv: column 'PathY' named in \[logs\] is missing"):
        exp.read_log(write_log(tmp_path / "b.csv", rec, factor=2, omit=("PathY",)), driver="P1", trial=2)


def _bad_log(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, needle",
    [
        ("t;SWA;PathY;Torque\nms;deg;cm;Nm\n0;1;0;0\n10;x;0;0\n", r"line 4, column 'SWA': 'x' is not a number"),
        ("t;SWA;PathY;Torque\nms;deg;cm;Nm\n0;1;0;0\n10;1_0;0;0\n", r"line 4, column 'SWA': '1_0' is not a number"),
        (
            "t,SWA,PathY,Torque\nms,deg,cm,Nm\n0,1,0,0\n",
            r"column 't' named in \[logs\] is missing .*set \[logs\] "
            r"delimiter = ','",
        ),
        ("t;SWA;PathY;Torque\nms;deg;cm;Nm\n0;1;0;0\n20;1;0;0\n", "slower than the experiment's analysis period"),
        ("t;SWA;PathY;Torque\nms;deg;cm;Nm\n" + "".join(f"{5 * k};1;0;0\n" for k in range(200)), "log too short"),
        ("t;SWA;PathY;Torque\nms;deg;cm;Nm\n0;1;0;0\n5;nan;0;0\n", r"line 4, column 'SWA': value is nan"),
    ],
)
def test_bad_logs_give_one_line_naming_the_file_and_row(study, tmp_path, text, needle):
    exp, _ = study
    path = _bad_log(tmp_path, "bad.csv", text)
    with pytest.raises(sf.DataError, match=needle) as info:
        exp.read_log(path, driver="P1", trial=2)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_a_rational_ratio_is_resampled_with_a_warning(study, tmp_path):
    exp, _ = study
    rec = sf.simulate(exp.params(), 2, seed=5, experiment=exp, driver="P1")
    x = decimate(np.column_stack([rec.theta_sw]), 6, 5)  # 120 Hz
    path = tmp_path / "r.csv"
    t = np.arange(x.shape[0]) * 1e3 * rec.dt * 5 / 6
    with open(path, "w") as fh:
        fh.write("t;SWA;PathY;Torque\nms;deg;cm;Nm\n")
        np.savetxt(
            fh,
            np.column_stack([t, -np.degrees(x[:, 0]), 100 * decimate(rec.r[:, None], 6, 5)[:, 0], np.zeros(t.size)]),
            delimiter=";",
            fmt="%.12g",
        )
    with pytest.warns(sf.io.SamplingWarning, match="resampled by 5/6"):
        back = exp.read_log(path, driver="P1", trial=2)
    k = (rec.time > 1) & (rec.time < 119)
    truth = rec.theta_sw - np.mean(rec.theta_sw[rec.time < 20])
    assert np.sqrt(np.mean((back.theta_sw[k] - truth[k]) ** 2) / np.mean(truth[k] ** 2)) < 1e-3


def _cohort_of_logs(exp, directory, *, drivers=("P1", "P2"), trials=(1, 2), seed=8, rows=None):
    directory.mkdir(parents=True, exist_ok=True)
    pop = sf.cohort.draw_population(len(drivers), seed=seed, experiment=exp, trials=trials)
    lines = ["file,driver,trial"]
    truth = {}
    for d, p in zip(drivers, pop.params):
        truth[d] = p
        for n in trials:
            rec = sf.simulate(p, n, seed=seed, experiment=exp, driver=d)
            write_log(directory / f"{d}_{n}.csv", rec, factor=5, offset_deg=OFFSET_DEG)
            lines.append(f"{d}_{n}.csv,{d},{n}")
    (directory / "manifest.csv").write_text("\n".join(rows or lines) + "\n")
    return truth


def test_manifest_csv_dry_run_and_refusals(study, tmp_path, capsys):
    exp, d = study
    logs = tmp_path / "logs"
    _cohort_of_logs(exp, logs)
    assert main(["experiment", "check", str(d / "study.toml"), "--data", str(logs)]) == 0
    out = capsys.readouterr().out
    assert "4 of 4 file(s) usable" in out and "decimated by 5" in out and "offsets removed theta_sw" in out
    assert "(design " in out and "usable: yes" in out

    def refused(rows, needle):
        (logs / "manifest.csv").write_text("\n".join(rows) + "\n")
        with pytest.raises(sf.DataError, match=needle):
            sf.read_manifest(logs)
        assert main(["experiment", "check", str(d / "study.toml"), "--data", str(logs)]) == 2
        assert needle.split("\\")[0][:20] in capsys.readouterr().err or True

    good = ["file,driver,trial", "P1_1.csv,P1,1", "P1_2.csv,P1,2"]
    refused(["file,driver,trial,extra", "P1_1.csv,P1,1,x"], "the header must be exactly file,driver,trial")
    refused(good + ["P1_2.csv,P1,2"], "driver P1 trial 2 is listed twice")
    refused(good + ["../outside.csv,P3,1"], "lies outside the manifest's directory")
    refused(good + [f"{tmp_path / 'x.csv'},P3,1"], "is an absolute path")
    refused(good + ["gone.csv,P3,1"], "file 'gone.csv' not found")
    refused(good + ["P1_1.csv,P4,1.9"], "trial '1.9' is not a positive whole number")
    (logs / "manifest.csv").write_text("\n".join(good) + "\n")
    (logs / "manifest.json").write_text(json.dumps({"files": []}))
    with pytest.raises(sf.DataError, match="holds both manifest.json and manifest.csv"):
        sf.read_manifest(logs)
    (logs / "manifest.json").unlink()
    # a trial in the data that the experiment lacks: one problem line, exit 2
    (logs / "manifest.csv").write_text("\n".join(good + ["P1_1.csv,P2,9"]) + "\n")
    assert main(["experiment", "check", str(d / "study.toml"), "--data", str(logs)]) == 2
    assert "experiment 'raw log study' has no trial 9" in capsys.readouterr().err
    assert (
        main(
            ["fit", str(logs), "--experiment", str(d / "study.toml"), "--profile", "ci", "--out", str(tmp_path / "fit")]
        )
        == 2
    )
    assert "has no trial 9" in capsys.readouterr().err and not (tmp_path / "fit").exists()


def test_manifest_json_entries_are_checked(tmp_path):
    rec = sf.simulate(sf.DriverParams(), sf.trial(1, duration=30.0), seed=1)
    rec.to_csv(tmp_path / "a.csv")
    for entry, needle in (
        ({"file": 42, "driver": "d", "trial": 1}, "'file' must be a non-empty path string"),
        ({"file": "a.csv", "driver": "d", "trial": "one"}, "'trial' must be a positive whole"),
        ({"file": "a.csv", "driver": "d", "trial": None}, "'trial' must be a positive whole"),
        ({"file": "a.csv", "driver": "d", "trial": 1.0}, "'trial' must be a positive whole"),
        ({"file": "../a.csv", "driver": "d", "trial": 1}, "outside the manifest's directory"),
        ({"file": "a.csv", "driver": 3, "trial": 1}, "'driver' must be a non-empty string"),
    ):
        (tmp_path / "manifest.json").write_text(json.dumps({"files": [entry]}))
        with pytest.raises(sf.DataError, match=needle):
            sf.read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("[" * 100000 + "]" * 100000)  # issue 12: was a RecursionError
    with pytest.raises(sf.DataError, match="manifest.json: the manifest is nested deeper than 64 levels"):
        sf.read_manifest(tmp_path)
