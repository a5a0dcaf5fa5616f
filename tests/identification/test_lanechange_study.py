"""The lane-change study runner: tasks, checkpoints, resume, tables, figures and the CLI."""

import json

import pytest

from identification.lanechange.study import StudySpec, run_study, summary_latex, write_report
from steerfeel.cli import main
from steerfeel.errors import ParameterError

SPEC = dict(paper="001", family="multiloop", n_drivers=1, scenarios=(2,), seed=3, duration=90.0)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study") / "s001"
    seen = []
    summary = run_study(StudySpec(**SPEC), out, progress=lambda done, total, name, sec: seen.append(name))
    return out, summary, seen


def test_every_task_is_written_and_summarised(study):
    out, summary, seen = study
    assert sorted(seen) == ["driver_01_scenario_2_mcruer_direct", "driver_01_scenario_2_mcruer_indirect"]
    assert sorted(p.name for p in (out / "tasks").iterdir()) == [f"{n}.json" for n in sorted(seen)]
    assert summary["n_done"] == summary["n_tasks"] == 2
    rows = {r["method"]: r for r in summary["rows"]}
    assert set(rows) == {"direct", "indirect"}
    assert rows["direct"]["open_theta_sw"] is not None
    task = json.loads((out / "tasks" / "driver_01_scenario_2_mcruer_indirect.json").read_text())
    assert task["truth"] and len(task["fits"]) == 2 and task["model"] == "mcruer"


def test_resume_skips_finished_tasks_and_refuses_other_settings(study):
    out, summary, _ = study
    seen = []
    again = run_study(StudySpec(**SPEC), out, resume=True, progress=lambda *a: seen.append(a))
    assert seen == [] and again["rows"] == summary["rows"]
    with pytest.raises(ParameterError, match="not empty"):
        run_study(StudySpec(**SPEC), out)
    with pytest.raises(ParameterError, match="different settings"):
        run_study(StudySpec(**{**SPEC, "seed": 4}), out, resume=True)


def test_report_writes_tables_and_figures(study):
    out, summary, _ = study
    files = write_report(out)
    names = {p.name for p in files}
    assert {
        "summary.md",
        "summary.tex",
        "me_mean.png",
        "me_theta_sw.png",
        "params_mcruer.png",
        "validation_driver_01_scenario2.png",
    } <= names
    tex = summary_latex(summary)
    assert tex.count(r"\\") >= 3 and r"\toprule" in tex and r"\bottomrule" in tex
    md = (out / "summary.md").read_text()
    assert "| 2 | mcruer | direct |" in md


def test_bad_study_options_fail_fast(tmp_path, capsys):
    assert (
        main(
            [
                "lanechange",
                "study",
                "--paper",
                "001",
                "--family",
                "multiloop",
                "--scenarios",
                "5",
                "--out",
                str(tmp_path / "x"),
            ]
        )
        == 2
    )
    assert "--scenarios" in capsys.readouterr().err
    assert (
        main(
            [
                "lanechange",
                "study",
                "--paper",
                "001",
                "--family",
                "multiloop",
                "--drivers",
                "0",
                "--out",
                str(tmp_path / "y"),
            ]
        )
        == 2
    )
    assert "--drivers" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
