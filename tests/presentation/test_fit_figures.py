"""Fit figures (VAF, parameter sets, time histories), result tables (LaTeX, pandas) and their glue.

Everything runs on hand-made results (made-up numbers, no fit) and 60 s
synthetic records, so the module takes seconds.
"""

import builtins
import dataclasses
import json
import math
import re

import numpy as np
import pytest
from made_up import made_up_result
from matplotlib.figure import Figure

import steerfeel as sf
from identification.fit import runner
from identification.fit.procedure import IdentificationResult
from identification.report.figures import plot_fit_time_history, plot_parameter_sets, plot_vaf
from identification.report.results import (
    MAX_TIME_HISTORY_DRIVERS,
    latex_table,
    round_to_se,
    time_history_drivers,
    write_fit_figures,
)
from steerfeel.plots.time_history import save_figure

PNG = b"\x89PNG\r\n\x1a\n"
TRIALS = (1, 2, 3)
WINDOWS = {"discard": [0.0, 10.0], "identification": [10.0, 50.0], "validation": [50.0, 60.0]}


def fake_result(driver, shift=0.0, *, unseen=(), at_bound=(), per_trial=True, nan_se=("W",)):
    """An IdentificationResult with made-up numbers (no fit; made_up.py gives the rules)."""
    return made_up_result(
        driver,
        params=sf.DriverParams().replace(c_a=2.0 + shift, k_r=5.0 + shift, q_e=100.0 + 10 * shift),
        se_floor=1e-4,
        nan_se=nan_se,
        vaf_identification_drop=5 * shift,
        per_trial=per_trial,
        per_trial_unseen=("k_r",),
        unseen=unseen,
        at_bound=at_bound,
    )


def _reloaded(result):
    """``result`` as read back from its result.json (IdentificationResult.from_dict)."""
    return IdentificationResult.from_dict(json.loads(json.dumps(result.to_dict())))


@pytest.fixture(scope="module")
def results():
    """Two drivers and the averaged driver, as read back from result.json."""
    res = {
        "driver_01": fake_result("driver_01", 0.0, at_bound=["q_e"]),
        "driver_02": fake_result("driver_02", 1.0, unseen=["V_theta_a", "tau_theta_a"]),
        "averaged": fake_result("averaged", 0.5, unseen=["V_theta_a"]),
    }
    return {d: _reloaded(r) for d, r in res.items()}


@pytest.fixture(scope="module")
def records():
    """Short synthetic records per driver and trial, windows shortened to 10-50 s / 50-60 s."""
    out = {}
    for d in ("driver_01", "driver_02", "averaged"):
        out[d] = {}
        for n in TRIALS:
            rec = sf.simulate(sf.DriverParams(), sf.trial(n, duration=60.0), seed=1, driver=d)
            rec.metadata["windows"] = {k: list(v) for k, v in WINDOWS.items()}
            out[d][n] = rec
    return out


def _is_png(path):
    with open(path, "rb") as fh:
        return fh.read(8) == PNG


def _lines(ax, label):
    return [ln for ln in ax.get_lines() if ln.get_label() == label]


# -- plot_vaf --------------------------------------------------------------------------------------------------


def test_plot_vaf_one_panel_per_trial_and_a_marker_per_driver(results, tmp_path):
    fig = plot_vaf(results)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == len(TRIALS)
    for ax, n in zip(fig.axes, TRIALS):
        assert ax.get_ylabel() == f"trial {n}\nVAF [%]"
        for label in (
            "Box-Jenkins",
            "single set",
            "per-trial sets",
            "single set, validation",
            "per-trial sets, validation",
        ):
            (line,) = _lines(ax, label)
            assert len(line.get_xdata()) == 3  # one marker per driver
        (single,) = _lines(ax, "single set")
        # drivers sorted, the averaged one last
        np.testing.assert_allclose(single.get_ydata(), [80.0 - n, 75.0 - n, 77.5 - n])
        (val,) = _lines(ax, "single set, validation")
        assert val.get_markerfacecolor() == "none"  # validation: open markers
    assert [t.get_text() for t in fig.axes[-1].get_xticklabels()] == ["1", "2", "averaged"]
    assert fig.axes[-1].get_xlabel() == "driver"
    path = tmp_path / "vaf.png"
    save_figure(fig, path)
    assert _is_png(path)


def test_plot_vaf_skips_missing_sets_and_unstable_values_and_accepts_axes(results):
    res = dict(results)
    res["driver_01"] = dataclasses.replace(res["driver_01"], per_trial={})
    res["driver_02"] = _reloaded(res["driver_02"])
    res["driver_02"].vaf[2]["vaf_identification"] = None  # unstable loop
    fig = Figure()
    axes = fig.subplots(3, 1)
    assert plot_vaf(res, ax=axes) is fig
    (pt,) = _lines(axes[0], "per-trial sets")
    assert len(pt.get_xdata()) == 2
    (single,) = _lines(axes[1], "single set")
    assert len(single.get_xdata()) == 2
    with pytest.raises(sf.ParameterError, match="one per trial"):
        plot_vaf(res, ax=axes[0])
    with pytest.raises(sf.ParameterError):
        plot_vaf({})


# -- plot_parameter_sets ---------------------------------------------------------------------------------------


def test_plot_parameter_sets_panels_crosses_bars_averaged_line_and_unseen(results, tmp_path):
    fig = plot_parameter_sets(results)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == len(sf.IDENTIFIED)
    by_name = {ax.get_ylabel().split(" [")[0]: ax for ax in fig.axes}
    assert set(by_name) == set(sf.IDENTIFIED)
    for name, ax in by_name.items():
        unit = sf.parameter_info(name)["unit"]
        assert ax.get_ylabel().startswith(f"{name} [")
        assert ax.get_ylabel().endswith("]") and unit.split("^")[0] in ax.get_ylabel()
        crosses = sum(len(ln.get_xdata()) for ln in _lines(ax, "driver"))
        grey = sum(len(ln.get_xdata()) for ln in _lines(ax, "unseen"))
        assert crosses + grey == 2  # one marker per individual driver
        averaged = _lines(ax, "averaged") + _lines(ax, "averaged, unseen")
        assert len(averaged) == 1  # the averaged driver is a horizontal line
        texts = [t.get_text() for t in ax.texts]
        if name in ("V_theta_a", "tau_theta_a"):  # unseen for driver_02
            assert grey == 1 and "unseen" in texts
            assert _lines(ax, "unseen")[0].get_markerfacecolor() == "none"
        else:
            assert grey == 0
        # error bars wherever se is finite and the parameter seen (W: se nan)
        n_bars = len(ax.containers)
        assert n_bars == (0 if name == "W" else 2 - grey)
    assert _lines(by_name["V_theta_a"], "averaged, unseen")
    assert "averaged: unseen" in [t.get_text() for t in by_name["V_theta_a"].texts]
    assert "at bound" in [t.get_text() for t in by_name["q_e"].texts]
    (line,) = _lines(by_name["c_a"], "averaged")
    assert line.get_ydata()[0] == pytest.approx(2.5)
    # bars are +-1.96 se
    seg = by_name["c_a"].containers[0].lines[2][0].get_segments()[0]
    assert seg[1][1] - seg[0][1] == pytest.approx(2 * 1.96 * results["driver_01"].se["c_a"])
    path = tmp_path / "parameters.png"
    save_figure(fig, path)
    assert _is_png(path)


def test_plot_parameter_sets_names_and_errors(results):
    fig = plot_parameter_sets(results, names=["c_a", "k_r"])
    assert len(fig.axes) == 2
    with pytest.raises(sf.ParameterError, match="unknown parameter"):
        plot_parameter_sets(results, names=["nope"])
    with pytest.raises(sf.ParameterError):
        plot_parameter_sets(results, names=[])


# -- plot_fit_time_history -------------------------------------------------------------------------------------


def test_plot_fit_time_history_measured_simulated_and_vaf(tmp_path):
    t = np.arange(0.0, 20.0, 0.01)
    y = np.sin(t)
    s = 0.9 * np.sin(t)
    fig = plot_fit_time_history(t, y, s, window=(5.0, 15.0), title="driver_01, trial 3")
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    ax = fig.axes[0]
    meas, sim = ax.get_lines()
    assert meas.get_label() == "measured" and sim.get_label().startswith("simulated (VAF 99.0 %")
    assert meas.get_xdata().min() >= 5.0 and meas.get_xdata().max() < 15.0
    assert "[rad]" in ax.get_ylabel() and ax.get_xlabel() == "time [s]"
    assert fig._suptitle.get_text() == "driver_01, trial 3"
    path = tmp_path / "th.png"
    save_figure(fig, path)
    assert _is_png(path)
    with pytest.raises(sf.ParameterError):
        plot_fit_time_history(t, y, s[:-1])
    with pytest.raises(sf.DataError):
        plot_fit_time_history(t, y, s, window=(30.0, 40.0))


# -- write_fit_figures -----------------------------------------------------------------------------------------


def test_write_fit_figures_writes_every_figure(results, records, tmp_path):
    paths = write_fit_figures(tmp_path, results, records)
    names = [p.name for p in paths]
    expected = ["vaf.png", "parameters.png"] + [
        f"timehistory_{d}_trial{n}.png" for d in ("driver_01", "driver_02", "averaged") for n in TRIALS
    ]
    assert names == expected
    assert all(p.parent == tmp_path / "figures" and _is_png(p) for p in paths)
    assert sorted(p.name for p in (tmp_path / "figures").iterdir()) == sorted(expected)  # no temporary files
    # no records: no time histories
    assert [p.name for p in write_fit_figures(tmp_path / "b", results)] == ["vaf.png", "parameters.png"]


def test_time_history_drivers_in_a_large_cohort(results):
    many = {f"driver_{i:02d}": results["driver_01"] for i in range(1, MAX_TIME_HISTORY_DRIVERS + 2)}
    many["averaged"] = results["averaged"]
    recs = {d: {} for d in many}
    assert time_history_drivers(many, recs) == ["driver_01", "averaged"]
    assert time_history_drivers(results, {"driver_02": {}}) == ["driver_02"]


def test_a_failing_figure_is_reported_and_the_others_written(results, records, tmp_path):
    bad = dict(results)
    short = results["driver_02"].params.replace(tau_vi=0.005)  # shorter than 2 samples: no closed loop
    bad["driver_02"] = dataclasses.replace(results["driver_02"], params=short)  # its time histories fail
    paths = write_fit_figures(tmp_path, bad, records)
    assert "timehistory_driver_01_trial1.png" in [p.name for p in paths]
    assert not any("driver_02" in p.name for p in paths)
    err = (tmp_path / "figures" / "error.txt").read_text()
    assert err.splitlines()[0].startswith("timehistory_driver_02_trial1.png: ParameterError")
    # a later clean run removes the stale error file
    write_fit_figures(tmp_path, results, records)
    assert not (tmp_path / "figures" / "error.txt").exists()


def test_fit_cohort_reports_figure_failures_without_losing_results(results, tmp_path, monkeypatch):
    import identification.report.results as report

    def boom(*args, **kwargs):
        raise RuntimeError("no figures today")

    monkeypatch.setattr(report, "write_fit_figures", boom)
    failed = {}
    runner._write_figures(tmp_path, results, {}, failed)
    assert "no figures today" in failed["figures"] and "results are complete" in failed["figures"]
    assert (tmp_path / "figures" / "error.txt").read_text().startswith("RuntimeError: no figures today")
    monkeypatch.undo()
    failed = {}
    runner._write_figures(tmp_path, results, {}, failed)
    assert failed == {} and not (tmp_path / "figures" / "error.txt").exists()


# -- tables ----------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value, se, expected",
    [
        (2.34567, 0.0123, ("2.346", "0.012")),
        (2345.6, 123.0, ("2350", "120")),
        (5.0, 0.0996, ("5.00", "0.10")),
        (1.2e-5, 3e-6, ("1.20e-05", "3.0e-06")),
        (3.0, float("nan"), ("3", None)),
    ],
)
def test_round_to_se(value, se, expected):
    assert round_to_se(value, se) == expected


def test_to_latex_is_a_booktabs_table_with_rounded_numbers():
    res = fake_result("driver_01", unseen=["k_r"], at_bound=["q_e"])
    res.params = res.params.replace(c_a=2.34567)
    res.se["c_a"] = 0.0123
    text = res.to_latex()
    lines = text.strip().splitlines()
    assert lines[0].startswith(r"\begin{tabular}") and lines[-1] == r"\end{tabular}"
    assert lines[1] == r"\toprule" and lines[3] == r"\midrule" and lines[-2] == r"\bottomrule"
    body = lines[4:-2]
    assert len(body) == len(sf.IDENTIFIED)
    for row in body:
        cells = [c.strip() for c in row.rstrip("\\ ").split("&")]
        assert len(cells) == 5
        assert cells[3] == "--" or re.fullmatch(r"\\num\{[-+0-9.e]+\}", cells[3])
        assert re.fullmatch(r"\\num\{[-+0-9.e]+\}", cells[2])
    assert r"\num{2.346} & \num{0.012} & identified" in body[0]
    assert body[0].startswith(r"$c_\mathrm{a}$ & N\,m\,s/rad")
    assert body[2].endswith(r"unseen \\") and body[7].endswith(r"at bound \\")
    assert "& -- &" in body[3]  # W: se nan
    assert text == latex_table(_reloaded(res))  # the same from result.json


def test_to_frame_without_pandas_is_a_one_line_error(monkeypatch):
    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    with pytest.raises(sf.ParameterError, match="pip install pandas") as info:
        fake_result("driver_01").to_frame()
    assert "\n" not in str(info.value)


def test_to_frame_with_pandas():
    pd = pytest.importorskip("pandas")
    res = fake_result("driver_01", unseen=["k_r"])
    frame = res.to_frame()
    assert isinstance(frame, pd.DataFrame)
    assert list(frame.index) == list(sf.IDENTIFIED) and list(frame.columns) == ["value", "se", "crb", "unit", "status"]
    assert frame.loc["k_r", "status"] == "unseen" and frame.loc["c_a", "unit"] == "N m s/rad"
    assert math.isnan(frame.loc["W", "se"])


def test_result_plot_is_the_parameter_figure():
    fig = fake_result("driver_01").plot(names=["c_a", "W", "q_e"])
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    assert all(len(_lines(ax, "driver")[0].get_xdata()) == 1 for ax in fig.axes)
