"""Paper tables of a fit (``identification.report.tables``, ``steerfeel table``).

Everything runs on hand-made results (made-up numbers, no fit) saved with
``IdentificationResult.save`` into temporary directories, so the module takes
seconds; the LaTeX test compiles with pdflatex or lualatex when one is on the
PATH and is skipped otherwise.

Reference numbers: means and standard deviations are recomputed with numpy
(``np.mean``, ``np.std(ddof=1)``) from the known inputs; the rounded strings
are worked out by hand from the rule of ``identification.report.results.round_to_se``
(two significant digits of the uncertainty, the value to that decimal
place) with the uncertainty of a mean ``std / sqrt(n)``, as written in each
test.
"""

import csv
import io
import json
import math
import re
import shutil
import subprocess

import numpy as np
import pytest
from made_up import made_up_result

import steerfeel as sf
from identification.fit.procedure import IdentificationResult
from identification.fit.snr import SNRResult
from identification.report import tables
from steerfeel import cli

TRIALS = (1, 2, 3)
# c_a [N m s/rad] of the individual drivers, and of the averaged driver, chosen far from their mean so that
# including it would move the mean
C_A = {"driver_01": 2.0, "driver_02": 3.0, "driver_10": 5.0}
C_A_AVERAGED = 40.0
# q_e [N^2]: driver_02 at its bound (kept in the mean)
Q_E = {"driver_01": 100.0, "driver_02": 1000.0, "driver_10": 300.0}
# k_r [N m/rad]: unseen for driver_10 (left out of the mean)
K_R = {"driver_01": 4.0, "driver_02": 7.0, "driver_10": 50.0}
PAPER_KEYS = {"Hoult2009", "NashCole2019", "NashCole2020", "NashColeBigler2016"}  # refs 27, 16, 12, 28 of [002]


def make_result(driver, *, c_a, q_e=100.0, k_r=5.0, unseen=(), at_bound=(), per_trial=True, snr=None, vaf_shift=0.0):
    """An IdentificationResult with made-up numbers (no fit); se 5 % of each value, W's nan (made_up.py)."""
    return made_up_result(
        driver,
        params=sf.DriverParams().replace(c_a=c_a, q_e=q_e, k_r=k_r),
        vaf_identification_drop=vaf_shift,
        vaf_validation_drop=vaf_shift,
        per_trial=per_trial,
        unseen=unseen,
        at_bound=at_bound,
        snr=snr,
    )


def make_snr(params, snr_W, *, unstable_trial3=False):
    """An SNR re-identification result (trials 2 and 3) with made-up numbers; V_theta_a kept (unseen)."""
    vaf3 = {"vaf_identification": None if unstable_trial3 else 83.0, "vaf_validation": 81.5}
    return SNRResult(
        snr={"SNR_W": snr_W, "SNR_e": 12.0, "SNR_psi": 3.1},
        params={2: params, 3: params},
        implied_snr={2: {}, 3: {}},
        rms={2: {}, 3: {}},
        vaf={2: {"vaf_identification": 85.0, "vaf_validation": 84.25}, 3: vaf3},
        se={"SNR_W": 0.02, "SNR_e": 1.1, "SNR_psi": 0.3, "c_a": 0.1},
        crb={},
        fit={},
        flags={"unseen": ["k_r", "tau_theta_a", "V_theta_a"], "fixed": [], "at_bound": [], "poorly_identified": []},
        start={},
        trials=[2, 3],
    ).to_dict()


def _cohort(snr=False):
    res = {}
    for d in C_A:
        res[d] = make_result(
            d,
            c_a=C_A[d],
            q_e=Q_E[d],
            k_r=K_R[d],
            unseen=["k_r"] if d == "driver_10" else (),
            at_bound=["q_e"] if d == "driver_02" else (),
        )
    res["averaged"] = make_result("averaged", c_a=C_A_AVERAGED, unseen=["V_theta_a"])
    if snr:
        for k, d in enumerate(("driver_01", "driver_02")):
            res[d].snr = make_snr(res[d].params, 0.40 + 0.1 * k, unstable_trial3=(d == "driver_02"))
        res["averaged"].snr = make_snr(res["averaged"].params, 0.47)
        res["driver_10"].snr = {"error": "SNR re-identification failed: no fixed point"}
    return res


@pytest.fixture
def fit_dir(tmp_path):
    """A fit directory: driver_01, driver_02, driver_10, averaged (result.json each), plus figures/."""
    out = tmp_path / "fit"
    for d, r in _cohort().items():
        (out / d).mkdir(parents=True)
        r.save(out / d)
    (out / "figures").mkdir()  # no result.json: not a driver
    return out


@pytest.fixture(scope="module")
def results():
    return _cohort()


@pytest.fixture(scope="module")
def results_snr():
    return _cohort(snr=True)


def _csv(text):
    return list(csv.DictReader(io.StringIO(text)))


def _md_rows(text):
    """Markdown table rows as lists of cells (header first, separator left out)."""
    rows = [ln for ln in text.splitlines() if ln.startswith("| ")]
    return [[c.strip() for c in ln.strip("|").split(" | ")] for i, ln in enumerate(rows) if i != 1]


# -- loading -----------------------------------------------------------------------------------------------------


def test_load_results_sorts_naturally_with_averaged_last(fit_dir):
    res = tables.load_results(fit_dir)
    assert list(res) == ["driver_01", "driver_02", "driver_10", "averaged"]
    assert all(isinstance(r, IdentificationResult) for r in res.values())
    assert res["driver_10"].params.c_a == 5.0
    one = tables.load_results(fit_dir / "driver_02")  # one driver's directory
    assert list(one) == ["driver_02"]


def test_load_results_errors_name_the_directory_or_file(tmp_path, fit_dir):
    with pytest.raises(sf.DataError, match=re.escape(str(tmp_path / "nope")) + ": no such results directory"):
        tables.load_results(tmp_path / "nope")
    empty = tmp_path / "empty"
    (empty / "figures").mkdir(parents=True)
    with pytest.raises(sf.DataError, match=re.escape(str(empty)) + ": no results"):
        tables.load_results(empty)
    (fit_dir / "driver_02" / "result.json").write_text("{not json")
    with pytest.raises(sf.DataError, match=re.escape(str(fit_dir / "driver_02" / "result.json")) + ": unreadable"):
        tables.load_results(fit_dir)
    (fit_dir / "driver_02" / "result.json").write_text(json.dumps({"driver": "x"}))  # keys missing
    with pytest.raises(sf.DataError, match="unreadable result"):
        tables.load_results(fit_dir)


# -- parameter table ---------------------------------------------------------------------------------------------


def test_parameter_table_csv_mean_std_against_numpy_averaged_excluded_unseen_counted(results):
    rows = {r["parameter"]: r for r in _csv(tables.parameter_table(results, fmt="csv"))}
    assert list(rows) == list(sf.IDENTIFIED)
    c = rows["c_a"]
    values = list(C_A.values())  # the averaged driver's 40.0 is not among them
    assert int(c["n"]) == 3 and int(c["n_drivers"]) == 3 and int(c["n_unseen"]) == 0
    assert float(c["mean"]) == pytest.approx(np.mean(values), rel=1e-15)
    assert float(c["std"]) == pytest.approx(np.std(values, ddof=1), rel=1e-15)
    assert float(c["se_mean"]) == pytest.approx(np.std(values, ddof=1) / math.sqrt(3), rel=1e-15)
    assert float(c["averaged"]) == C_A_AVERAGED and float(c["averaged_se"]) == pytest.approx(0.05 * C_A_AVERAGED)
    assert c["unit"] == "N m s/rad" and c["averaged_status"] == "identified"
    # k_r unseen for driver_10: left out (its 50.0 would dominate), n = 2
    k = rows["k_r"]
    assert (int(k["n"]), int(k["n_unseen"])) == (2, 1)
    assert float(k["mean"]) == pytest.approx(np.mean([4.0, 7.0]), rel=1e-15)
    assert float(k["std"]) == pytest.approx(np.std([4.0, 7.0], ddof=1), rel=1e-15)
    # q_e at a bound for driver_02: kept, counted
    q = rows["q_e"]
    assert (int(q["n"]), int(q["n_at_bound"])) == (3, 1)
    assert float(q["mean"]) == pytest.approx(np.mean(list(Q_E.values())), rel=1e-15)
    # the averaged driver's flag is reported, and it is still shown
    assert rows["V_theta_a"]["averaged_status"] == "unseen" and int(rows["V_theta_a"]["n"]) == 3
    # equal values: zero spread, not floating-point noise (0.1 + 0.1 + 0.1 != 0.3)
    assert float(rows["I_arm"]["std"]) == 0.0
    # W has no standard error: empty cell, not a number
    assert rows["W"]["averaged_se"] == ""
    assert rows["c_a"]["citations"] == "Hoult2009" and rows["tau_vi"]["citations"] == "NashColeBigler2016"


def test_parameter_table_significant_figures_from_the_standard_errors(results):
    md = tables.parameter_table(results, fmt="markdown")
    rows = {r[0]: r for r in _md_rows(md)}
    assert rows["Parameter"] == ["Parameter", "Unit", "n", "Mean", "Std", "Averaged driver", "Literature"]
    # c_a: mean 3.3333, std 1.5275, std/sqrt(3) = 0.8819 -> 2 significant digits at 0.01 -> 3.33, 1.53;
    # averaged 40.0 +- 2.0 (5 %) -> 40.0 ± 2.0
    assert rows["`c_a`"][1:6] == ["N m s/rad", "3", "3.33", "1.53", "40.0 ± 2.0"]
    # q_e: mean 466.67, std 472.58, std/sqrt(3) = 272.84 -> 2 digits at the tens -> 470, 470; b: at bound kept
    assert rows["`q_e`"][2:5] == ["3", "470ᵇ", "470"]
    # k_r over two drivers: mean 5.5, std 2.1213, /sqrt(2) = 1.5 -> 2 digits at 0.1 -> 5.5, 2.1
    assert rows["`k_r`"][2:5] == ["2", "5.5", "2.1"]
    # equal values: no uncertainty -> 4 significant digits (round_to_se), std 0
    assert rows["`tau_vi`"][3:5] == ["0.205", "0"]
    # averaged driver flagged unseen: shown, marked u; W without se: value only
    assert rows["`V_theta_a`"][5] == "0.00500 ± 0.00025ᵘ"
    assert rows["`W`"][5] == "6"
    assert rows["`c_a`"][6] == "[Hoult2009]" and rows["`q_e`"][6] == "--"
    # the footnote says what n counts
    assert "not flagged unseen" in md and "averaged driver is not part of the mean" in md
    assert "ddof = 1" in md


def test_parameter_table_one_driver_no_std_and_none_seen(results):
    res = {"driver_01": results["driver_01"], "driver_10": results["driver_10"]}
    rows = {r[0]: r for r in _md_rows(tables.parameter_table(res, fmt="markdown", literature=[]))}
    # k_r: driver_10 unseen -> n = 1: mean with 4 significant digits, no std
    assert rows["`k_r`"][2:5] == ["1", "4", "--"]
    assert rows["Parameter"] == ["Parameter", "Unit", "n", "Mean", "Std"]  # no averaged driver, no literature
    csv_rows = {r["parameter"]: r for r in _csv(tables.parameter_table(res, fmt="csv", literature=[]))}
    assert csv_rows["k_r"]["std"] == "" and float(csv_rows["k_r"]["mean"]) == 4.0


def test_parameter_table_snr_sets(results_snr, results):
    rows = {r["parameter"]: r for r in _csv(tables.parameter_table(results_snr, fmt="csv", sets="snr"))}
    assert list(rows) == [
        "SNR_W",
        "SNR_e",
        "SNR_psi",
        "SNR_theta_a",
        "c_a",
        "I_arm",
        "k_r",
        "q_e",
        "t_s",
        "tau_vi",
        "tau_theta_a",
    ]
    # driver_10's SNR fit failed: two drivers count
    assert int(rows["SNR_W"]["n_drivers"]) == 2 and int(rows["SNR_W"]["n"]) == 2
    assert float(rows["SNR_W"]["mean"]) == pytest.approx(np.mean([0.40, 0.50]), rel=1e-15)
    assert float(rows["SNR_W"]["std"]) == pytest.approx(np.std([0.40, 0.50], ddof=1), rel=1e-15)
    assert float(rows["SNR_W"]["averaged"]) == 0.47
    # V_theta_a kept, k_r and tau_theta_a unseen in the SNR fit: nobody counts
    for name in ("SNR_theta_a", "k_r", "tau_theta_a"):
        assert int(rows[name]["n"]) == 0 and rows[name]["mean"] == ""
    assert rows["SNR_W"]["citations"] == "NashCole2019;NashCole2020"
    note = tables.parameter_table(results, fmt="markdown", sets="snr")  # no SNR results at all
    assert note.startswith("No result has SNR re-identification")


def test_format_and_sets_are_checked(results):
    for fn in (tables.parameter_table, tables.driver_table, tables.vaf_table, tables.snr_table):
        with pytest.raises(sf.ParameterError, match="--format: unknown table format 'html'"):
            fn(results, fmt="html")
    with pytest.raises(sf.ParameterError, match="--sets"):
        tables.parameter_table(results, fmt="csv", sets="per_trial")
    with pytest.raises(sf.DataError, match="no results"):
        tables.vaf_table({}, fmt="csv")


# -- driver, VAF, SNR tables -------------------------------------------------------------------------------------


def test_driver_table_values_and_marks(results):
    rows = _csv(tables.driver_table(results, fmt="csv"))
    assert len(rows) == 4 * len(sf.IDENTIFIED)
    by = {(r["driver"], r["parameter"]): r for r in rows}
    assert float(by["driver_10", "c_a"]["value"]) == 5.0 and float(by["driver_10", "c_a"]["se"]) == 0.25
    assert by["driver_10", "k_r"]["status"] == "unseen" and by["driver_02", "q_e"]["status"] == "at_bound"
    assert by["driver_01", "W"]["se"] == ""
    md = _md_rows(tables.driver_table(results, fmt="markdown"))
    assert md[0][:2] == ["Driver", "`c_a` [N m s/rad]"]
    assert [r[0] for r in md[1:]] == ["driver_01", "driver_02", "driver_10", "averaged"]
    col = md[0].index("`k_r` [N m/rad]")
    assert md[3][col] == "50.0 ± 2.5ᵘ"  # driver_10: 50 +- 2.5 -> 2 digits at 0.1
    assert md[2][md[0].index("`q_e` [N^2]")] == "1000 ± 50ᵇ"


def test_vaf_table_csv_parses_back_to_the_numbers(results):
    res = dict(results)
    d = json.loads(json.dumps(res["driver_02"].to_dict()))
    d["vaf"]["2"]["vaf_identification"] = None  # unstable closed loop in trial 2
    res["driver_02"] = d  # a result.json dict is accepted too
    rows = _csv(tables.vaf_table(res, fmt="csv"))
    assert [(r["driver"], int(r["trial"])) for r in rows] == [
        (dr, n) for dr in ("driver_01", "driver_02", "driver_10", "averaged") for n in TRIALS
    ]
    for r in rows:
        n = int(r["trial"])
        src = results[r["driver"]]
        for key in ("bj_vaf_identification", "vaf_validation", "bj_vaf_validation"):
            assert float(r[key]) == src.vaf[n][key]
        assert float(r["per_trial_vaf_identification"]) == src.per_trial[n]["vaf"]["vaf_identification"]
        assert float(r["per_trial_vaf_validation"]) == src.per_trial[n]["vaf"]["vaf_validation"]
        if (r["driver"], n) == ("driver_02", 2):
            assert r["vaf_identification"] == "" and r["notes"] == "unstable: vaf_identification"
        else:
            assert float(r["vaf_identification"]) == src.vaf[n]["vaf_identification"] and r["notes"] == ""
    md = _md_rows(tables.vaf_table(res, fmt="markdown"))
    assert md[0] == ["Driver", "Trial", "BJ", "single", "per-trial", "single, val.", "per-trial, val.", "BJ, val."]
    assert md[5][:4] == ["driver_02", "2", "88.0", "unstable"]
    # without per-trial sets, their columns are left out
    bare = {"driver_01": make_result("driver_01", c_a=2.0, per_trial=False)}
    assert "per_trial" not in tables.vaf_table(bare, fmt="csv").splitlines()[0]


def test_snr_table_values_and_graceful_absence(results_snr, results):
    rows = {r["driver"]: r for r in _csv(tables.snr_table(results_snr, fmt="csv"))}
    assert list(rows) == ["driver_01", "driver_02", "averaged"]  # driver_10's SNR fit failed
    assert float(rows["driver_02"]["SNR_W"]) == pytest.approx(0.5) and float(rows["driver_02"]["se_SNR_W"]) == 0.02
    assert rows["driver_01"]["SNR_theta_a"] == "" and rows["driver_01"]["status_SNR_theta_a"] == "unseen"
    assert float(rows["averaged"]["trial2_vaf_validation"]) == 84.25
    assert rows["driver_02"]["trial3_vaf_identification"] == ""
    assert rows["driver_02"]["notes"] == "unstable: trial3_vaf_identification"
    md = tables.snr_table(results_snr, fmt="markdown")
    assert "failed for: driver_10" in md
    cells = {r[0]: r for r in _md_rows(md)}
    assert cells["averaged"][1:5] == ["0.470 ± 0.020", "12.0 ± 1.1", "3.10 ± 0.30", "--ᵘ"]
    assert cells["averaged"][5:] == ["85.0", "83.0", "84.2", "81.5"]  # 84.25 -> 84.2 (binary 84.25, half-even)
    # no SNR anywhere: a note, no table; CSV: just a header
    assert tables.snr_table(results, fmt="markdown").startswith("No result has SNR")
    assert tables.snr_table(results, fmt="latex").startswith("% No result has SNR")
    assert _csv(tables.snr_table(results, fmt="csv")) == []


# -- LaTeX -------------------------------------------------------------------------------------------------------


def test_latex_structure_escaping_and_units(results):
    res = dict(results)
    res["drv_#1&x%"] = make_result("drv_#1&x%", c_a=2.5)
    tex = tables.driver_table(res, fmt="latex")
    assert tex.startswith(r"\begin{tabular}") and tex.count(r"\end{tabular}") == 1
    notes = tex.split(r"\end{tabular}")[1]  # below the tabular, in footnote size
    assert notes.lstrip().startswith(r"\par\smallskip") and r"\footnotesize" in notes and "unseen" in notes
    assert tex.index(r"\toprule") < tex.index(r"\midrule") < tex.index(r"\bottomrule")
    assert r"drv\_\#1\&x\%" in tex and "drv_#1" not in tex
    assert r"\si{N.m.s/rad}" in tex and r"\si{kg.m^2}" in tex
    assert r"\num{2.00} $\pm$ \num{0.10}" in tex
    par = tables.parameter_table(results, fmt="latex")
    assert r"\cite{Hoult2009}" in par and r"\num{3.33} & \num{1.53}" in par


def _tex_engine():
    for name in ("pdflatex", "lualatex"):
        if shutil.which(name):
            return shutil.which(name)
    return None


def test_latex_compiles_in_a_minimal_document(results_snr, tmp_path):
    engine = _tex_engine()
    if engine is None:
        pytest.skip("no TeX engine (pdflatex or lualatex) on the PATH")
    res = dict(results_snr)
    res["drv_#1&x%"] = make_result("drv_#1&x%", c_a=2.5)
    lit = [
        {
            "parameter": "c_a",
            "unit": "N m s/rad",
            "low": 0.5,
            "high": 3.0,
            "value": None,
            "source": "",
            "citation": "Key_2009",
        }
    ]
    body = [
        tables.parameter_table(res, fmt="latex", literature=lit),
        tables.parameter_table(res, fmt="latex", sets="snr"),
        tables.driver_table(res, fmt="latex"),
        tables.vaf_table(res, fmt="latex"),
        tables.snr_table(res, fmt="latex"),
        tables.snr_table({"d": res["driver_10"]}, fmt="latex"),
    ]
    assert all(part.isascii() for part in body)  # \pm, --, not raw unicode: any engine and font encoding
    doc = (
        "\\documentclass{article}\n\\usepackage{booktabs,siunitx}\n\\begin{document}\n"
        + "\n\\bigskip\n".join(body)
        + "\\end{document}\n"
    )
    (tmp_path / "t.tex").write_text(doc, encoding="utf-8")
    proc = subprocess.run(
        [engine, "-interaction=nonstopmode", "-halt-on-error", "-no-shell-escape", "t.tex"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        errors="replace",
        timeout=120,
        check=False,
    )
    log = (tmp_path / "t.log").read_text(errors="replace")
    errors = [ln for ln in log.splitlines() if ln.startswith("!")]
    assert proc.returncode == 0 and not errors, errors or proc.stdout[-2000:]
    assert (tmp_path / "t.pdf").stat().st_size > 1000


# -- literature --------------------------------------------------------------------------------------------------


def test_shipped_literature_cites_the_papers_references_without_invented_numbers():
    rows = tables.load_literature()
    assert {r["parameter"] for r in rows} == {
        "c_a",
        "I_arm",
        "k_r",
        "tau_vi",
        "tau_theta_a",
        "SNR_W",
        "SNR_e",
        "SNR_psi",
    }
    assert {r["citation"] for r in rows} <= PAPER_KEYS
    # Niu & Cole 2024 name the works Table 3 compares with, but their text gives no literature numbers
    # (section 5): the shipped file carries none
    assert all(r[k] is None for r in rows for k in ("low", "high", "value"))
    assert all(r["source"] for r in rows)


def test_literature_file_errors_and_rendering(tmp_path, results):
    good = tmp_path / "lit.csv"
    good.write_text(
        "parameter,unit,low,high,value,source,citation\n"
        "c_a,N m s/rad,0.5,3,,my range,Me2020\n"
        "tau_vi,s,,,0.2,my value,You2021\n"
    )
    md = {r[0]: r for r in _md_rows(tables.parameter_table(results, fmt="markdown", literature=good))}
    assert md["`c_a`"][-1] == "0.5–3 [Me2020]" and md["`tau_vi`"][-1] == "0.2 [You2021]"
    tex = tables.parameter_table(results, fmt="latex", literature=str(good))
    assert r"\num{0.5}--\num{3} \cite{Me2020}" in tex
    with pytest.raises(sf.DataError, match="literature file .*nope.csv: no such file"):
        tables.load_literature(tmp_path / "nope.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("parameter,unit,low,high,value,source\nc_a,N m s/rad,1,2,,x\n")
    with pytest.raises(sf.DataError, match="missing column 'citation'"):
        tables.load_literature(bad)
    for line, match in (
        ("tau_vi,ms,,,200,x,K", "unit 'ms' of tau_vi"),
        ("c_a,N m s/rad,3,1,,x,K", "low 3.0 > high"),
        ("c_a,N m s/rad,a,,,x,K", "column 'low' is not a number"),
        ("nope,-,,,1,x,K", "unknown parameter 'nope'"),
        ("c_a,N m s/rad,,,1,x,", "empty 'citation'"),
    ):
        bad.write_text("parameter,unit,low,high,value,source,citation\n" + line + "\n")
        with pytest.raises(sf.DataError, match=match):
            tables.load_literature(bad)


# -- writing and the CLI -----------------------------------------------------------------------------------------


def test_write_tables_every_table_every_format_atomically(results_snr, results, tmp_path):
    paths = tables.write_tables(results_snr, tmp_path / "tables")
    names = sorted(p.name for p in paths)
    assert names == sorted(
        f"{s}.{e}" for s in ("parameters", "drivers", "vaf", "parameters_snr", "snr") for e in ("tex", "md", "csv")
    )
    assert sorted(p.name for p in (tmp_path / "tables").iterdir()) == names  # no temporary files left
    assert (tmp_path / "tables" / "vaf.csv").read_text() == tables.vaf_table(results_snr, fmt="csv")
    assert (tmp_path / "tables" / "parameters_snr.md").read_text(encoding="utf-8") == tables.parameter_table(
        results_snr, fmt="markdown", sets="snr"
    )
    plain = tables.write_tables(results, tmp_path / "plain")  # no SNR results: no SNR files
    assert sorted(p.name for p in plain) == sorted(
        f"{s}.{e}" for s in ("parameters", "drivers", "vaf") for e in ("tex", "md", "csv")
    )


def _run(argv, capsys):
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_table_prints_and_writes(fit_dir, tmp_path, capsys):
    code, out, err = _run(["table", fit_dir, "--kind", "parameters", "--format", "csv"], capsys)
    assert code == 0 and err == ""
    rows = {r["parameter"]: r for r in _csv(out)}
    assert float(rows["c_a"]["mean"]) == pytest.approx(np.mean(list(C_A.values())), rel=1e-15)
    code, out, err = _run(["table", fit_dir], capsys)  # default: every table, markdown
    assert code == 0
    assert "## Parameters" in out and "## VAF" in out and "No result has SNR" in out
    target = tmp_path / "t3.tex"
    code, out, err = _run(["table", fit_dir, "--kind", "parameters", "--format", "latex", "--out", target], capsys)
    assert code == 0 and out.strip() == f"wrote {target}"
    results = tables.load_results(fit_dir)
    assert target.read_text(encoding="utf-8") == (
        tables.experiment_line(results, fmt="latex") + tables.parameter_table(results, fmt="latex")
    )
    assert tables.experiment_line(results, fmt="latex") == (
        f"% experiment: niu_cole_2024 ({sf.EXPERIMENTS['niu_cole_2024'].short_hash})\n"
    )


def test_cli_table_errors_are_one_line_exit_2(fit_dir, tmp_path, capsys):
    bad = tmp_path / "lit.csv"
    bad.write_text("parameter,unit,low,high,value,source\n")
    for argv, match in (
        ([tmp_path / "missing"], "no such results directory"),
        ([fit_dir, "--format", "html"], "--format"),
        ([fit_dir, "--literature", bad], "missing column 'citation'"),
        ([fit_dir, "--literature", tmp_path / "none.csv"], "no such file"),
        ([fit_dir, "--out", tmp_path / "no" / "dir.md"], "--out"),
    ):
        code, out, err = _run(["table", *argv], capsys)
        assert code == 2 and out == ""
        assert len(err.strip().splitlines()) == 1 and err.startswith("steerfeel: error: ") and match in err
        assert "Traceback" not in err
