"""The cohort report (``steerfeel report``): the page in real headless Chromium, its figures, failures, the CLI.

The results directory is hand-made (made-up numbers, no fit, as in
tests/presentation/test_fit_figures.py): results saved with ``IdentificationResult.save``,
a ``fit.json`` listing short simulated records (60 s, windows shortened to
10-50 s and 50-60 s) of two drivers in trials 2-4, and SNR re-identification
blocks, so every figure of the page has data.  Only the first report is built
with records (about 10 s); the others use a copy whose records are gone.  The browser test needs the
Debian packages ``chromium`` and ``chromium-driver`` and the Python package
``selenium``; without them it is skipped with the reason.
"""

import dataclasses
import json
import math
import os
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from made_up import made_up_result

import steerfeel as sf
from identification.fit.procedure import IdentificationResult
from identification.report import html as html_report
from identification.report.figures import plot_signal_noise, plot_snr_parameters, plot_validation_vaf, validation_vaf
from identification.report.html import load_fit_records, markdown_table_html, write_report
from identification.studies import signal_noise
from steerfeel.cli import main

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
PNG = b"\x89PNG\r\n\x1a\n"
TRIALS = (2, 3, 4)  # 2 and 3: the SNR trials; 3 and 4: Figure 8(c) (trial 3 and a variant)
WINDOWS = {"discard": [0.0, 10.0], "identification": [10.0, 50.0], "validation": [50.0, 60.0]}
DRIVERS = ("driver_01", "driver_02")
SECTIONS = ("notes", "flags", "tables", "fig6", "fig7", "fig8", "fig9", "fig10", "fig11", "frequency", "sensitivity")


# -- a results directory without a fit --------------------------------------------------------------------------


def _snr_block(params, shift, *, unstable_trial=None):
    """An SNR re-identification block (SNRResult.to_dict() layout) with made-up numbers."""
    vaf = {}
    for n in (2, 3):
        vaf[str(n)] = {
            "vaf_identification": 82.0 - 4 * shift - n,
            "vaf_validation": 80.0 - 4 * shift - n,
            "bj_vaf_identification": 90.0 - n,
            "me_identification": 0.8,
            "me_validation": 0.78,
        }
    if unstable_trial is not None:
        vaf[str(unstable_trial)]["vaf_identification"] = None
        vaf[str(unstable_trial)]["vaf_validation"] = None
    snr = {"SNR_W": 0.45 + 0.1 * shift, "SNR_e": 12.0 + shift, "SNR_psi": 6.0 - shift}
    implied = {
        str(n): {"SNR_W": snr["SNR_W"], "SNR_e": snr["SNR_e"], "SNR_psi": snr["SNR_psi"], "SNR_theta_a": 40.0 + n}
        for n in (2, 3)
    }
    return {
        "snr": snr,
        "se": {"SNR_W": 0.02, "SNR_e": 1.0, "SNR_psi": 0.5, "c_a": 0.1},
        "crb": {},
        "params": {str(n): params.as_dict() for n in (2, 3)},
        "implied_snr": implied,
        "rms": {},
        "vaf": vaf,
        "fit": {},
        "start": {},
        "trials": [2, 3],
        "fixed_point": {},
        "cost": {},
        "config": {},
        "seed": 0,
        "flags": {
            "unseen": ["k_r", "tau_theta_a", "V_theta_a"],
            "fixed": [],
            "at_bound": ["q_e"],
            "poorly_identified": [],
            "kept": {},
            "kept_stds": {},
            "snr_W": "scaled",
            "uncertainty": "sandwich",
        },
    }


def fake_result(driver, shift=0.0, *, unseen=(), at_bound=(), snr=True, unstable_snr_trial=None):
    """An IdentificationResult with made-up numbers (no fit; made_up.py gives the rules), with SNR and BJ blocks."""
    p = sf.DriverParams().replace(c_a=2.0 + shift, k_r=5.0 + shift, q_e=100.0 + 10 * shift, W=0.5 + 0.2 * shift)
    # a first-order Box-Jenkins input model per trial (B/F with a 5-sample delay; C = D = 1)
    bj = {
        n: {
            "input": "T_d" if n == 1 else "r",
            "delays": [5],
            "noise_variance": 1e-4,
            "B": [[0.0, 0.02]],
            "F": [[1.0, -0.98]],
            "C": [1.0],
            "D": [1.0],
            "vaf_identification": 90.0 - n,
        }
        for n in TRIALS
    }
    return made_up_result(
        driver,
        params=p,
        se_floor=1e-4,
        vaf_identification_drop=5 * shift,
        per_trial_params=lambda n: p.replace(V_e=p.V_e * (1.0 + 0.2 * (n - 3))),
        per_trial_unseen=("k_r",),
        unseen=unseen,
        at_bound=at_bound,
        box_jenkins=bj,
        seed=3,
        snr=_snr_block(p, shift, unstable_trial=unstable_snr_trial) if snr else {},
        trials=TRIALS,
    )


def additive(values):
    """y = x1 + 2 x2 (x uniform on [0, 1]): Sobol' S1 = 1/5 and 4/5 exactly (variances 1/12 and 4/12)."""
    return values["x1"] + 2.0 * values["x2"]


def make_sensitivity(directory: Path) -> Path:
    """Sobol' and Morris results of :func:`additive` (identification.studies.sensitivity), and one broken file."""
    from identification.studies.sensitivity import FunctionOutputs, SensitivityWarning, morris_analysis, sobol_analysis

    ev = FunctionOutputs(additive, outputs=("y",))
    ranges = {"x1": (0.0, 1.0), "x2": (0.0, 1.0)}
    scales = {"x1": "linear", "x2": "linear"}
    for name, run, n in (("sobol", sobol_analysis, 64), ("morris", morris_analysis, 10)):
        (directory / name).mkdir(parents=True)
        with warnings.catch_warnings():  # n = 64 is too small for the Sobol' intervals: the page shows the warning
            warnings.simplefilter("ignore", SensitivityWarning)
            result = run(ev, names=("x1", "x2"), ranges=ranges, scales=scales, n=n, seed=1)
        result.write_json(directory / name / "sensitivity.json")
    (directory / "broken").mkdir()
    (directory / "broken" / "sensitivity.json").write_text("{not json")
    return directory


def make_results(root: Path) -> Path:
    """``root/cohort`` (records) and ``root/fit`` (results, fit.json, summary.json); returns the fit dir."""
    cohort, fit = root / "cohort", root / "fit"
    cohort.mkdir(parents=True)
    files = {}
    for d in DRIVERS:
        files[d] = {}
        for n in TRIALS:
            rec = sf.simulate(sf.DriverParams(), sf.trial(n, duration=60.0), seed=1, driver=d)
            rec.metadata["windows"] = {k: list(v) for k, v in WINDOWS.items()}
            path = cohort / f"{d}_trial_{n}.csv"
            sf.write_trial_data(rec, path)
            files[d][str(n)] = str(path)
    results = {
        "driver_01": fake_result("driver_01", 0.0, at_bound=["q_e"]),
        "driver_02": fake_result("driver_02", 1.0, unseen=["V_theta_a", "tau_theta_a"], unstable_snr_trial=3),
        "averaged": fake_result("averaged", 0.5, unseen=["V_theta_a"]),
    }
    for d, res in results.items():
        (fit / d).mkdir(parents=True)
        res.save(fit / d)
    (fit / "driver_03").mkdir()
    (fit / "driver_03" / "error.txt").write_text("DataError: driver_03: trial 2 missing\n\ntraceback")
    (fit / "fit.json").write_text(
        json.dumps(
            {
                "seed": 3,
                "config": {"trials": list(TRIALS), "snr": True},
                "drivers": [*DRIVERS, "averaged"],
                "files": files,
                "versions": {},
            }
        )
    )
    (fit / "summary.json").write_text(
        json.dumps({"drivers": [], "failed": {"driver_03": "DataError: trial 2 missing"}})
    )
    return fit


@pytest.fixture(autouse=True)
def few_draws(monkeypatch):
    """Frequency-response bands from 6 draws instead of 100 (the tests check the plumbing, not the band)."""
    monkeypatch.setattr(html_report, "FREQUENCY_DRAWS", 6)


@pytest.fixture(scope="module")
def fit_dir(tmp_path_factory):
    return make_results(tmp_path_factory.mktemp("cohort"))


@pytest.fixture(scope="module")
def light_fit_dir(fit_dir, tmp_path_factory):
    """A copy of the fit whose records are gone (fit.json points at missing files): a quick report."""
    fit = tmp_path_factory.mktemp("light") / "fit"
    shutil.copytree(fit_dir, fit)
    manifest = json.loads((fit / "fit.json").read_text())
    manifest["files"] = {
        d: {n: str(fit.parent / "gone" / Path(p).name) for n, p in v.items()} for d, v in manifest["files"].items()
    }
    (fit / "fit.json").write_text(json.dumps(manifest))
    return fit


@pytest.fixture
def quick_figures(monkeypatch):
    """Tiny stand-ins for the page's figures, for tests about the directory, not the figures."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def tiny(*args, **kwargs):
        fig = Figure(figsize=(1.0, 1.0))
        FigureCanvasAgg(fig)
        fig.add_subplot().plot([0, 1])
        return fig

    for name in ("plot_vaf", "plot_parameter_sets", "plot_signal_noise", "plot_snr_parameters", "plot_validation_vaf"):
        monkeypatch.setattr(html_report, name, tiny)
    monkeypatch.setattr(html_report, "_frequency_section", lambda *args: ("<p>frequency responses</p>", []))


@pytest.fixture
def no_frequency(monkeypatch):
    """The frequency section as a stub (tests of other sections; it costs a few seconds per report)."""
    monkeypatch.setattr(html_report, "_frequency_section", lambda *args: ("<p>frequency responses</p>", []))


@pytest.fixture(scope="module")
def report(fit_dir):
    """The report of the hand-made fit with sensitivity results: (page path, report.json)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(html_report, "FREQUENCY_DRAWS", 6)
        page = write_report(
            fit_dir, fit_dir.parent / "report", sensitivity_dir=make_sensitivity(fit_dir.parent / "sensitivity")
        )
    return page, json.loads((page.parent / "report.json").read_text())


# -- headless Chromium --------------------------------------------------------------------------------------------


def _browser():
    """A headless Chromium WebDriver with the browser log, or skip with the reason."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.path.exists(p)]
    if missing:
        pytest.skip(f"headless browser test needs {' and '.join(missing)} (Debian packages chromium, chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver", reason="the browser test needs selenium")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--disable-gpu",
        "--window-size=1280,1000",
    ):
        opts.add_argument(arg)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


@pytest.fixture(scope="module")
def browser():
    drv = _browser()
    yield drv
    drv.quit()


def _load(browser, page):
    """Open a page; returns (title, [(complete, naturalWidth, alt)] per <img>, SEVERE log entries)."""
    from selenium.webdriver.support.ui import WebDriverWait

    browser.get(Path(page).absolute().as_uri())
    WebDriverWait(browser, 60).until(
        lambda d: d.execute_script(
            "return document.readyState === 'complete' && Array.from(document.images).every(i => i.complete);"
        )
    )
    images = browser.execute_script("return Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.alt]);")
    severe = [e for e in browser.get_log("browser") if e.get("level") == "SEVERE"]
    return browser.title, images, severe


def test_the_browser_checks_catch_a_broken_page(browser, tmp_path):
    """Negative control: a missing image and a console error are seen by the same checks."""
    page = tmp_path / "broken.html"
    page.write_text(
        "<!DOCTYPE html><html><head><title>broken</title></head><body>"
        "<img src='nope.png' alt='x'><script>console.error('boom')</script></body></html>"
    )
    title, images, severe = _load(browser, page)
    assert title == "broken"
    assert images == [[True, 0, "x"]]  # complete (failed) but no pixels
    assert len(severe) == 2 and any("boom" in e["message"] for e in severe)


def test_report_renders_in_headless_chromium(browser, report, fit_dir):
    from selenium.webdriver.common.by import By

    page, meta = report
    title, images, severe = _load(browser, page)
    assert title == f"steerfeel report: {fit_dir.name}"
    assert severe == []
    for sid in SECTIONS:
        assert browser.find_element(By.ID, sid).is_displayed()
    # every image decoded: complete with pixels; one per figure written
    assert images and all(c and w > 0 for c, w, _ in images), images
    pngs = sorted(p.stem for p in (page.parent / "figures").glob("*.png"))
    assert len(images) == len(pngs) == len(meta["figures"])
    assert sorted(meta["figures"]) == pngs
    # the paper figures are all there: 6, 7, 8, 9, 10 and 11 (2 drivers + averaged, 3 trials)
    expected = {
        "vaf",
        "parameters",
        "signal_noise",
        "snr_parameters",
        "validation_vaf",
        "frequency_closed_loop_averaged",
        "frequency_driver_averaged",
        "sensitivity_sobol_sobol",
        "sensitivity_morris_morris",
    }
    expected |= {f"timehistory_{d}_trial{n}" for d in (*DRIVERS, "averaged") for n in TRIALS}
    assert expected <= set(pngs)
    assert meta["failed_figures"] == {}
    # the flags are visible on the page, not dropped
    flags = browser.find_element(By.ID, "flags").text
    assert "driver_03" in flags and "FAILED" in flags  # failed driver
    assert "q_e" in flags  # at bound (driver_01)
    assert "tau_theta_a" in flags and "V_theta_a" in flags  # unseen (driver_02)
    assert "SNR set, trial 3" in flags  # unstable closed loop (driver_02, SNR set)
    # tables of identification.report.tables rendered as HTML tables
    assert len(browser.find_elements(By.CSS_SELECTOR, "#tables table")) >= 4
    # frequency responses: band draws counted, margins of every driver and fitted trial
    freq = browser.find_element(By.ID, "frequency").text
    assert "of 6 draws unstable" in freq
    margins = browser.find_elements(By.CSS_SELECTOR, "#frequency table tbody tr")
    assert len(margins) == 3 * len(TRIALS)
    # sensitivity: both results drawn and tabulated, the broken file listed
    sens = browser.find_element(By.ID, "sensitivity").text
    assert "sum of S1" in sens and "mu*" in sens and "broken" in sens and "unreadable" in sens
    assert "increase n" in sens  # the too-small-sample warning of the Sobol' result is shown
    assert any("broken/sensitivity.json: unreadable" in n for n in meta["notes"])


def test_page_is_self_contained(report):
    page, _ = report
    text = page.read_text(encoding="utf-8")
    assert "<script" not in text.lower() and "<link" not in text.lower() and "@import" not in text
    srcs = re.findall(r"""src=['"]([^'"]*)""", text)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert not re.search(r"""(href|src)=['"](https?:)?//""", text)  # nothing from the network
    # links point only at the report's own files, which exist
    for href in re.findall(r"""href=['"]([^'"#][^'"]*)""", text):
        assert (page.parent / href).is_file(), href


def test_every_figure_is_written_as_png_and_pdf(report):
    page, meta = report
    fig_dir = page.parent / "figures"
    for stem in meta["figures"]:
        assert (fig_dir / f"{stem}.png").read_bytes()[:8] == PNG
        assert (fig_dir / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    assert not (fig_dir / "error.txt").exists()
    assert not [p for p in page.parent.parent.iterdir() if p.name.startswith(".report.")]  # no temporary dirs


def test_embedded_images_are_the_png_files(report):
    import base64

    page, meta = report
    text = page.read_text(encoding="utf-8")
    data = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", text)
    files = {base64.b64encode((page.parent / "figures" / f"{s}.png").read_bytes()).decode() for s in meta["figures"]}
    assert set(data) == files


def test_a_failing_figure_is_listed_and_the_others_written(light_fit_dir, tmp_path, monkeypatch, browser, no_frequency):
    def boom(*args, **kwargs):
        raise RuntimeError("no parameter figure today")

    monkeypatch.setattr(html_report, "plot_parameter_sets", boom)
    page = write_report(light_fit_dir, tmp_path / "rep")
    fig_dir = page.parent / "figures"
    assert not (fig_dir / "parameters.png").exists() and not (fig_dir / "parameters.pdf").exists()
    for stem in ("vaf", "snr_parameters", "validation_vaf"):
        assert (fig_dir / f"{stem}.png").read_bytes()[:8] == PNG
    err = (fig_dir / "error.txt").read_text()
    assert err.splitlines()[0] == "parameters: RuntimeError: no parameter figure today"
    assert "Traceback" in err
    meta = json.loads((page.parent / "report.json").read_text())
    assert meta["failed_figures"] == {"parameters": "RuntimeError: no parameter figure today"}
    text = page.read_text(encoding="utf-8")
    assert "no parameter figure today" in text and "id='fig-parameters'" in text
    _, images, severe = _load(browser, page)  # the page still renders cleanly
    assert severe == [] and all(c and w > 0 for c, w, _ in images)


def test_an_unreadable_result_is_listed(light_fit_dir, tmp_path, quick_figures):
    bad = tmp_path / "fit"
    shutil.copytree(light_fit_dir, bad)
    d = json.loads((bad / "driver_02" / "result.json").read_text())
    d["params"]["k_r"] = -1.0  # not a valid parameter set
    (bad / "driver_02" / "result.json").write_text(json.dumps(d))
    with pytest.raises(sf.ParameterError):  # the result itself cannot be loaded: driver left out, listed
        IdentificationResult.load(bad / "driver_02")
    page = write_report(bad, tmp_path / "rep")
    meta = json.loads((page.parent / "report.json").read_text())
    assert "driver_02" in meta["failed_drivers"] and "driver_02" not in meta["drivers"]
    assert "unreadable result" in page.read_text(encoding="utf-8")


def test_records_gone_leave_out_time_histories_with_a_note(light_fit_dir, tmp_path, no_frequency):
    page = write_report(light_fit_dir, tmp_path / "rep")
    meta = json.loads((page.parent / "report.json").read_text())
    assert not any(s.startswith("timehistory_") for s in meta["figures"]) and "signal_noise" not in meta["figures"]
    assert {"vaf", "parameters", "snr_parameters", "validation_vaf"} <= set(meta["figures"])
    assert meta["failed_figures"] == {}
    assert any("driver_01: records not available" in n and "not found" in n for n in meta["notes"])
    text = page.read_text(encoding="utf-8")
    assert "Time histories left out" in text and "Figure 8 left out" in text


def test_figure_8_leaves_out_an_unstable_driver_with_a_note(fit_dir, monkeypatch):
    import identification.studies.signal_noise as signal_noise

    real = signal_noise.signal_dependent_noise

    def unstable_for_driver_02(entries, **kwargs):
        if "driver_02" in entries:
            raise sf.UnstableClosedLoop("closed loop unstable in trial 3")
        return real(entries, **kwargs)

    monkeypatch.setattr(signal_noise, "signal_dependent_noise", unstable_for_driver_02)
    results = {d: IdentificationResult.load(fit_dir / d) for d in (*DRIVERS, "averaged")}
    records, notes = load_fit_records(fit_dir, drivers=results)
    assert notes == []
    noise, measurement, section = html_report._signal_noise(results, records)
    assert [d.driver for d in noise.drivers] == ["driver_01"]  # the averaged driver is not one of the drivers
    assert section[0] == "driver driver_02 left out: UnstableClosedLoop: closed loop unstable in trial 3"
    # one driver: the mean SNR is its SNR, the line through the origin passes through its point (W / RMS)
    (d1,) = noise.drivers
    assert noise.mean_snr == pytest.approx(d1.rms_T_a / d1.W)
    assert noise.line.slope == pytest.approx(d1.W / d1.rms_T_a)
    # panel (c): the averaged driver's per-trial sets of trials 3 and 4, their V_e (made 1.0 and 1.2 x V_e)
    assert [t.trial for t in measurement.trials] == [3, 4]
    v_e = results["averaged"].params.V_e
    assert [t.stds["V_e"] for t in measurement.trials] == pytest.approx([v_e, 1.2 * v_e])


def test_records_found_relative_to_the_results_directory(fit_dir, tmp_path, monkeypatch):
    """fit.json paths relative to another working directory are found from the results' parent."""
    root = tmp_path / "proj"
    shutil.copytree(fit_dir.parent / "cohort", root / "cohort")
    shutil.copytree(fit_dir, root / "fit")
    manifest = json.loads((root / "fit" / "fit.json").read_text())
    manifest["files"] = {
        d: {n: f"somewhere/cohort/{Path(p).name}" for n, p in v.items()} for d, v in manifest["files"].items()
    }
    (root / "fit" / "fit.json").write_text(json.dumps(manifest))
    monkeypatch.chdir(tmp_path)
    records, notes = load_fit_records(root / "fit", drivers=["driver_01", "driver_02", "averaged"])
    assert notes == [] and sorted(records) == ["averaged", "driver_01", "driver_02"]
    assert sorted(records["averaged"]) == list(TRIALS)
    # the averaged driver is the sample mean of the drivers' handwheel angles
    np.testing.assert_allclose(
        records["averaged"][3].theta_sw, 0.5 * (records["driver_01"][3].theta_sw + records["driver_02"][3].theta_sw)
    )


def test_report_replaces_an_earlier_report_and_refuses_other_directories(
    light_fit_dir, tmp_path, monkeypatch, quick_figures
):
    fit_dir = light_fit_dir
    out = tmp_path / "rep"
    write_report(fit_dir, out)
    write_report(fit_dir, out)  # an earlier report is replaced
    (out / "notes.txt").write_text("the user's own notes, kept beside the report")
    with pytest.raises(sf.SteerfeelError, match="holds 'notes.txt', which steerfeel did not write there"):
        write_report(fit_dir, out)  # issue 12: never delete what steerfeel did not make
    assert (out / "notes.txt").is_file() and (out / "index.html").is_file()
    (out / "notes.txt").unlink()
    other = tmp_path / "mine"
    other.mkdir()
    (other / "thesis.tex").write_text("precious")
    with pytest.raises(sf.SteerfeelError, match="not a steerfeel report"):
        write_report(fit_dir, other)
    assert (other / "thesis.tex").read_text() == "precious"
    with pytest.raises(sf.SteerfeelError, match="would replace the results"):
        write_report(fit_dir, fit_dir)
    with pytest.raises(sf.SteerfeelError, match="would replace the results"):
        write_report(fit_dir, fit_dir.parent)
    # a failure while building leaves the earlier report untouched and no temporary directory
    before = (out / "index.html").read_bytes()

    def broken_page(*args, **kwargs):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(html_report, "_page", broken_page)
    with pytest.raises(RuntimeError, match="disk on fire"):
        write_report(fit_dir, out)
    assert (out / "index.html").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "rep"]


def test_missing_results_and_sensitivity_are_one_line_errors(tmp_path, fit_dir):
    with pytest.raises(sf.DataError, match="no such results directory"):
        write_report(tmp_path / "nope", tmp_path / "rep")
    (tmp_path / "empty").mkdir()
    with pytest.raises(sf.DataError, match="no results"):
        write_report(tmp_path / "empty", tmp_path / "rep")
    with pytest.raises(sf.DataError, match="--sensitivity"):
        write_report(fit_dir, tmp_path / "rep", sensitivity_dir=tmp_path / "nope")
    assert not (tmp_path / "rep").exists()


# -- CLI ------------------------------------------------------------------------------------------------------------


def test_cli_report_prints_where_to_open_it(light_fit_dir, tmp_path, capsys, quick_figures):
    out = tmp_path / "rep"
    assert main(["report", str(light_fit_dir), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert f"Report: {out / 'index.html'}" in stdout
    assert (out / "index.html").as_uri() in stdout


def test_demo_ends_with_the_report_of_its_fit(light_fit_dir, tmp_path, monkeypatch, capsys, quick_figures):
    """The demo's fit (here a stand-in returning the hand-made results) is followed by its report."""
    import identification.fit.runner as runner
    from steerfeel.cli.demo import demo_fit

    out = tmp_path / "demo"
    shutil.copytree(light_fit_dir, out / "fit")
    results = {d: IdentificationResult.load(out / "fit" / d) for d in (*DRIVERS, "averaged")}

    def fake_fit_cohort(data, out_dir, **kwargs):
        assert Path(out_dir) == out / "fit"
        return runner.CohortFit(out_dir=Path(out_dir), results=results, failed={}, resumed=())

    monkeypatch.setattr(runner, "fit_cohort", fake_fit_cohort)
    truth = {d: sf.DriverParams() for d in DRIVERS}
    assert demo_fit(out, truth, 1) == 0
    stdout = capsys.readouterr().out
    assert stdout.rstrip().splitlines()[-2] == f"Report: {out / 'report' / 'index.html'}"
    assert (out / "report" / "index.html").is_file()


@pytest.mark.parametrize(
    "args, message",
    [
        (["report", "{tmp}/nope", "--out", "{tmp}/rep"], "no such results directory"),
        (["report", "{tmp}/empty", "--out", "{tmp}/rep"], "no results"),
        (["report", "{fit}", "--out", "{tmp}/rep", "--sensitivity", "{tmp}/nope"], "--sensitivity"),
        (["report", "{fit}"], "--out"),
    ],
)
def test_cli_report_errors_exit_2_with_one_line(args, message, fit_dir, tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    argv = [a.format(tmp=tmp_path, fit=fit_dir) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("steerfeel: error: ") and message in err
    assert "Traceback" not in err and not (tmp_path / "rep").exists()


# -- the new figures (Figures 8, 9, 10) ------------------------------------------------------------------------------


def _lines(ax, label):
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


def _reloaded(result):
    """``result`` as read back from its result.json (IdentificationResult.from_dict)."""
    return IdentificationResult.from_dict(json.loads(json.dumps(result.to_dict())))


def test_plot_signal_noise_points_origin_line_and_mean_snr():
    # W = 2 RMS(T_a) exactly: the line through the origin has slope 2 and R^2 = 1; SNR 0.5 for every driver
    noise = signal_noise.SignalDependentNoise(
        drivers=(
            signal_noise.DriverNoise(driver="driver_01", W=0.2, rms_T_a=0.1, snr=0.5, rms_by_trial={}, n_samples=0),
            signal_noise.DriverNoise(driver="driver_02", W=0.6, rms_T_a=0.3, snr=0.5, rms_by_trial={}, n_samples=0),
        ),
        line=signal_noise.OriginLine(slope=2.0, slope_se=0.0, r_squared=1.0, n=2),
        mean_snr=0.5,
        snr_std=0.0,
    )
    fig = plot_signal_noise(noise)
    ax_a, ax_b = fig.axes
    (pts,) = _lines(ax_a, "driver")
    np.testing.assert_allclose(pts.get_xdata(), [0.1, 0.3])
    np.testing.assert_allclose(pts.get_ydata(), [0.2, 0.6])
    (line,) = [ln for ln in ax_a.get_lines() if ln.get_label().startswith("line through origin")]
    assert line.get_xdata()[0] == 0.0 and line.get_ydata()[0] == 0.0
    assert line.get_ydata()[1] == pytest.approx(2.0 * line.get_xdata()[1])
    (mean,) = _lines(ax_b, "mean SNR 0.5")
    assert mean.get_ydata()[0] == 0.5
    measurement = signal_noise.MeasurementNoiseSignal(
        trials=tuple(
            signal_noise.TrialNoise(
                trial=n,
                target_std=0.0,
                stds={"V_e": 0.01 * k, "V_psi": 0.02 * k, "V_theta_a": 0.03 * k},
                rms={"e": 0.1 * k, "psi": 0.1 * k, "theta_a": 0.1 * k},
            )
            for n, k in ((3, 1.0), (4, 2.0), (5, 0.5))
        ),
        lines={
            c: signal_noise.OriginLine(slope=slope, slope_se=0.0, r_squared=1.0, n=3)
            for c, slope in (("e", 0.1), ("psi", 0.2), ("theta_a", 0.3))
        },
    )
    fig = plot_signal_noise(noise, measurement=measurement)
    assert len(fig.axes) == 5
    assert [ax.get_ylabel() for ax in fig.axes[2:]] == ["V_e [m]", "V_psi [rad]", "V_theta_a [rad]"]
    with pytest.raises(sf.DataError):
        plot_signal_noise(dataclasses.replace(noise, drivers=()))


def test_validation_vaf_is_the_mean_over_trials_with_unstable_trials_flagged():
    res = {
        "driver_01": _reloaded(fake_result("driver_01", 0.0)),
        "driver_02": _reloaded(fake_result("driver_02", 1.0, unstable_snr_trial=3)),
        "averaged": _reloaded(fake_result("averaged", 0.5)),
    }
    table = validation_vaf(res)
    # driver_01: identification VAF 82 - 2 = 80 and 82 - 3 = 79 -> mean 79.5; Box-Jenkins (88 + 87) / 2
    assert table["driver_01"]["vaf_identification"] == pytest.approx(79.5)
    assert table["driver_01"]["bj_vaf_identification"] == pytest.approx(87.5)
    assert table["driver_01"]["vaf_validation"] == pytest.approx(77.5)
    assert table["driver_02"]["unstable"] == [3] and math.isnan(table["driver_02"]["vaf_identification"])
    fig = plot_validation_vaf(res)
    ax = fig.axes[0]
    (par,) = _lines(ax, "parametric model, identification data")
    np.testing.assert_allclose(par.get_ydata(), [79.5, np.nan, 77.5])  # averaged last: 82 - 2 - 2.5
    assert par.get_color() == "tab:red" and par.get_linestyle() == "-"
    (val,) = _lines(ax, "parametric model, validation data")
    assert val.get_linestyle() == "--"
    assert [t.get_text() for t in ax.get_xticklabels()] == ["1", "2", "averaged"]
    assert any(t.get_text() == "unstable: trial 3" for t in ax.texts)
    single = validation_vaf(res, source="single")  # the single sets over trials 2-4: 80 - mean(2, 3, 4) = 77
    assert single["driver_01"]["vaf_identification"] == pytest.approx(77.0)
    with pytest.raises(sf.DataError):
        plot_validation_vaf({d: dataclasses.replace(r, snr={}) for d, r in res.items()})


def test_plot_snr_parameters_panels_unseen_and_mean_snr_w_line():
    res = {
        "driver_01": _reloaded(fake_result("driver_01", 0.0)),
        "driver_02": _reloaded(fake_result("driver_02", 1.0)),
        "averaged": _reloaded(fake_result("averaged", 0.5)),
        "driver_04": _reloaded(fake_result("driver_04", snr=False)),
    }
    fig = plot_snr_parameters(res)
    by_name = {ax.get_ylabel().split(" [")[0]: ax for ax in fig.axes}
    assert list(by_name) == [
        "c_a",
        "I_arm",
        "k_r",
        "SNR_W",
        "SNR_e",
        "SNR_psi",
        "SNR_theta_a",
        "q_e",
        "t_s",
        "tau_vi",
        "tau_theta_a",
    ]
    # mean of the drivers' SNR_W: (0.45 + 0.55) / 2 = 0.5 (the averaged driver is not in it)
    (mean,) = _lines(by_name["SNR_W"], "mean of the drivers' SNR_W")
    assert mean.get_ydata()[0] == pytest.approx(0.5) and mean.get_linestyle() == "--"
    (avg,) = _lines(by_name["SNR_W"], "averaged")
    assert avg.get_ydata()[0] == pytest.approx(0.5)
    # V_theta_a kept: SNR_theta_a is the geometric mean of the implied 42 and 43, drawn as unseen
    unseen = _lines(by_name["SNR_theta_a"], "unseen")
    assert len(unseen) == 2 and unseen[0].get_ydata()[0] == pytest.approx(math.sqrt(42.0 * 43.0))
    assert _lines(by_name["k_r"], "unseen") and not _lines(by_name["k_r"], "driver")
    assert "at bound" in [t.get_text() for t in by_name["q_e"].texts]
    assert "no SNR result: driver_04" in fig._suptitle.get_text()
    with pytest.raises(sf.DataError):
        plot_snr_parameters({"driver_04": res["driver_04"]})


def test_markdown_tables_become_html_tables():
    text = (
        "| Parameter | Unit | Mean |\n| :--- | :--- | ---: |\n| `c_a` | N m s/rad | 2.5 ± 0.1 |\n"
        "| `a\\|b` | - | <1> |\n\nA note & more.\n"
    )
    out = markdown_table_html(text)
    assert out.count("<tr>") == 3 and "<code>c_a</code>" in out and "<code>a|b</code>" in out
    assert "text-align:right'>2.5 ± 0.1" in out and "&lt;1&gt;" in out
    assert "<p class='note'>A note &amp; more.</p>" in out
    assert markdown_table_html("No result has SNR results.\n") == "<p class='note'>No result has SNR results.</p>"


def test_profile_intervals_of_a_result_appear_in_the_flags(light_fit_dir, tmp_path, quick_figures):
    fit = tmp_path / "fit"
    shutil.copytree(light_fit_dir, fit)
    path = fit / "driver_01" / "result.json"
    res = json.loads(path.read_text())
    res["profile_intervals"] = {
        "V_theta_a": {
            "name": "V_theta_a",
            "level": 0.95,
            "estimate": 0.004,
            "lower": 0.0021,
            "upper": 0.0093,
            "lower_open": False,
            "upper_open": True,
            "linear_lower": 0.0031,
            "linear_upper": 0.0049,
            "threshold": 1e-4,
            "adjustment": 2.6e-5,
            "min_rise": 0.0,
            "points": [],
            "converged": True,
            "n_evaluations": 40,
        },
        "k_r": {"name": "k_r", "error": "profile interval not computed: unstable"},
    }
    path.write_text(json.dumps(res))
    page = write_report(fit, tmp_path / "rep").read_text()
    assert (
        "V_theta_a: 95 % profile-likelihood interval 0.0021 .. 0.0093 (open: bound) (linearised 0.0031 .. 0.0049)"
    ) in page
    assert "k_r: profile interval not computed: unstable" in page
