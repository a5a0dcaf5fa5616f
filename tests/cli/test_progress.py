"""steerfeel.cli.progress: the progress display of the long commands (status line, plain lines, --quiet, estimates).

A fake clock drives every test, so the elapsed times and estimates are exact.
"""

import io

import pytest

from identification.fit.config import PROFILES
from identification.fit.plan import stage_plan
from identification.fit.procedure import STEP_FREE
from steerfeel.cli.progress import CountProgress, FitProgress, StatusLine, counted_map, format_duration


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Tty(io.StringIO):
    def isatty(self):
        return True


@pytest.mark.parametrize(
    ("seconds", "text"),
    [(0, "0 s"), (42.4, "42 s"), (59.6, "1 min 00 s"), (185, "3 min 05 s"), (3720, "1 h 02 min"), (float("nan"), "?")],
)
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def test_status_line_on_a_terminal_is_rewritten_in_place_and_erased():
    clock, stream = Clock(), Tty()
    line = StatusLine(stream, clock=clock)
    line.status("first, long text")
    clock.t += 1
    line.status("second")
    line.line("a lasting line")
    line.close()
    text = stream.getvalue()
    assert text.startswith("\rfirst, long text")
    assert "\rsecond" + " " * 10 in text  # the longer first status is padded away
    assert "a lasting line\nsecond" in text  # the status is redrawn below the lasting line
    assert text.endswith("\r") and "\n" not in text.split("a lasting line\n")[1]


def test_status_line_without_a_terminal_prints_plain_lines_every_interval():
    clock, stream = Clock(), io.StringIO()
    line = StatusLine(stream, clock=clock, interval=30.0)
    line.status("zero", force=True)  # nothing printed yet: a short command stays silent
    clock.t += 31
    line.status("one")
    clock.t += 10
    line.status("two")  # within 30 s of the last line: not printed
    clock.t += 25
    line.status("three")
    line.status("three", force=True)  # the same text again: not repeated
    line.status("end", force=True)  # the end of the work, once something was printed
    line.line("lasting")
    line.close()
    assert stream.getvalue() == "one\nthree\nend\nlasting\n"
    short = io.StringIO()
    quick = StatusLine(short, clock=clock, interval=30.0)
    quick.status("start")
    quick.status("end", force=True)
    assert short.getvalue() == ""


def test_quiet_writes_nothing():
    clock, stream = Clock(), Tty()
    progress = CountProgress(stream, quiet=True, clock=clock)
    progress(1, 3, "x")
    progress.done()
    fit = FitProgress(stream, quiet=True, clock=clock)
    fit({"driver": "d", "stage": "driver", "event": "failed", "message": "boom"})
    fit.close()
    assert stream.getvalue() == ""


def test_count_progress_estimates_from_the_time_per_step():
    clock, stream = Clock(), io.StringIO()
    started = CountProgress(stream, clock=clock, interval=0.0)
    started(1, 5, "driver_01 trial 1")  # step 1 starts: nothing finished, no estimate
    clock.t += 8
    started(3, 5, "driver_02 trial 1")  # 2 steps finished in 8 s: 3 left take 12 s
    finished = CountProgress(stream, clock=clock, interval=0.0, finished=True)
    finished(0, 4, "model evaluations")
    clock.t += 10
    finished(1, 4, "model evaluations")  # 1 finished in 10 s: 30 s left
    finished(4, 4, "model evaluations")
    lines = stream.getvalue().splitlines()
    assert lines == [
        "[1/5] driver_01 trial 1, 0 s elapsed",
        "[3/5] driver_02 trial 1, 8 s elapsed, about 12 s left",
        "[0/4] model evaluations, 0 s elapsed",
        "[1/4] model evaluations, 10 s elapsed, about 30 s left",
        "[4/4] model evaluations, 10 s elapsed",
    ]


def test_counted_map_keeps_the_results_and_reports_each_chunk():
    seen = []
    mapped = counted_map(lambda fn, items: [fn(x) for x in items], lambda *a: seen.append(a), chunk=3, what="runs")
    assert mapped(lambda x: x * x, range(7)) == [x * x for x in range(7)]
    assert seen == [(3, 7, "runs"), (6, 7, "runs"), (7, 7, "runs")]


def _fit_events(fit, clock, *, driver, plan, stage_seconds):
    fit({"driver": driver, "stage": "driver", "event": "start", "plan": plan})
    for name, _ in plan:
        fit({"driver": driver, "stage": name, "event": "start"})
        clock.t += stage_seconds[name]
        fit({"driver": driver, "stage": name, "event": "done", "fun": 0.5})
    fit({"driver": driver, "stage": "driver", "event": "done"})


def test_fit_progress_estimates_what_is_left_from_the_measured_speed():
    clock, stream = Clock(), io.StringIO()
    fit = FitProgress(stream, clock=clock, interval=0.0)
    fit({"driver": "", "stage": "cohort", "event": "start", "todo": ["d1", "d2"], "resumed": []})
    assert fit.estimate() == (0.0, None)  # nothing known yet
    plan = [["a", 100.0], ["b", 300.0]]
    fit({"driver": "d1", "stage": "driver", "event": "start", "plan": plan})
    fit({"driver": "d1", "stage": "a", "event": "start"})
    clock.t += 10.0
    assert fit.estimate() == (0.0, None)  # no stage finished: no speed measured
    fit({"driver": "d1", "stage": "a", "event": "done", "fun": 0.25})
    # 100 units in 10 s; left: d1's b (300) and d2 (400, the plan announced by d1) at 10 units/s
    fraction, left = fit.estimate()
    assert fraction == pytest.approx(100 / 800) and left == pytest.approx(70.0)
    fit({"driver": "d1", "stage": "b", "event": "start"})
    clock.t += 6.0
    fit({"driver": "d1", "stage": "b", "event": "progress", "part": "GA generation 3/9", "fraction": 0.4})
    # b: 40 % done by its own report (120 units; the clock alone would credit 60)
    fraction, left = fit.estimate()
    assert fraction == pytest.approx(220 / 800) and left == pytest.approx(58.0)
    fit({"driver": "d2", "stage": "driver", "event": "start", "plan": plan})
    fit({"driver": "d2", "stage": "a", "event": "start"})
    clock.t += 2.0
    # two drivers running: twice the speed; d1's b from its report (120), d2's a by the clock (20)
    fraction, left = fit.estimate()
    assert fraction == pytest.approx(240 / 800) and left == pytest.approx(560 / 20)
    fit({"driver": "d2", "stage": "driver", "event": "failed", "message": "DataError: bad record"})
    fit({"driver": "d2", "stage": "a", "event": "done"})  # a late event of a finished driver: ignored
    fit({"driver": "d1", "stage": "b", "event": "done", "fun": 0.125})
    fit({"driver": "d1", "stage": "driver", "event": "done"})
    assert fit.estimate()[0] == 1.0
    fit.close()
    text = stream.getvalue()
    assert "d1: a done in 10 s, cost 0.25\n" in text
    assert "d1: b done in 8 s, cost 0.125\n" in text
    assert "d2: FAILED: DataError: bad record\n" in text
    assert "d2: a done" not in text
    # the status when d2's stage a started: b 40 % done, a not yet
    assert "fit 28%: 0/2 drivers done | d1 b (GA generation 3/9), d2 a | 16 s elapsed | about 29 s left\n" in text
    assert text.splitlines()[-1] == "fit 100%: 2/2 drivers done | 18 s elapsed"


def test_a_stage_reloaded_from_its_checkpoint_counts_as_done_without_timing():
    # a resumed fit reports "done" for stages it loads from their checkpoints, with no "start"
    clock, stream = Clock(), io.StringIO()
    fit = FitProgress(stream, clock=clock, interval=0.0)
    fit({"driver": "", "stage": "cohort", "event": "start", "todo": ["d1"], "resumed": []})
    fit({"driver": "d1", "stage": "driver", "event": "start", "plan": [["a", 100.0], ["b", 100.0]]})
    fit({"driver": "d1", "stage": "a", "event": "done", "fun": 1.0})
    fit({"driver": "d1", "stage": "a", "event": "done", "fun": 1.0})  # counted once
    assert fit.estimate() == (0.5, None)  # half done, but no speed measured from it
    fit({"driver": "d1", "stage": "b", "event": "start"})
    clock.t += 4.0
    fit({"driver": "d1", "stage": "b", "event": "done", "fun": 1.0})
    assert fit.estimate() == (1.0, 0.0)


def test_a_driver_that_fails_before_announcing_its_stages_leaves_nothing_to_do():
    # the first driver fails on its data before any plan is known; the second announces the plan
    clock, stream = Clock(), io.StringIO()
    fit = FitProgress(stream, clock=clock, interval=0.0)
    fit({"driver": "", "stage": "cohort", "event": "start", "todo": ["d1", "d2"], "resumed": []})
    fit({"driver": "d1", "stage": "driver", "event": "failed", "message": "DataError: no trial 2"})
    fit({"driver": "d2", "stage": "driver", "event": "start", "plan": [["a", 100.0]]})
    assert fit.estimate()[0] == 0.5
    fit({"driver": "d2", "stage": "a", "event": "start"})
    clock.t += 5.0
    fit({"driver": "d2", "stage": "a", "event": "done"})
    fit({"driver": "d2", "stage": "driver", "event": "done"})
    assert fit.estimate() == (1.0, 0.0)


def test_fit_progress_without_stage_lines_shows_only_the_drivers():
    clock, stream = Clock(), io.StringIO()
    fit = FitProgress(stream, clock=clock, show_stages=False, indent="  ", interval=1e9)
    _fit_events(fit, clock, driver="d1", plan=[["a", 1.0]], stage_seconds={"a": 65.0})
    lines = stream.getvalue().splitlines()
    assert "  d1: finished, 1 min 05 s elapsed" in lines
    assert not any("a done" in line for line in lines)


def test_the_plan_names_every_stage_of_the_paper_profile():
    cfg = PROFILES["paper"].replace(profile_intervals=("c_a",))
    names = [st.name for st in stage_plan(cfg, trials=(1, 2, 3), step_free=STEP_FREE, snr_trials=(2, 3))]
    assert names == [
        "box-jenkins trial 1",
        "box-jenkins trial 2",
        "box-jenkins trial 3",
        "step1",
        "step2",
        "step3",
        "step4",
        "polish",
        "uncertainty",
        "profile_c_a",
        "trial1_fit",
        "trial1_polish",
        "trial1_uncertainty",
        "trial2_fit",
        "trial2_polish",
        "trial2_uncertainty",
        "trial3_fit",
        "trial3_polish",
        "trial3_uncertainty",
        "snr",
    ]
    unpolished = stage_plan(cfg.replace(polish_max_nfev=0), trials=(1, 2, 3), step_free=STEP_FREE)
    assert not any("polish" in st.name for st in unpolished)
    no_snr = [
        st.name for st in stage_plan(cfg.replace(snr=False), trials=(1, 2, 3), step_free=STEP_FREE, snr_trials=(2, 3))
    ]
    assert "snr" not in no_snr
    weights = {st.name: st.weight for st in stage_plan(cfg, trials=(1, 2, 3), step_free=STEP_FREE, snr_trials=(2, 3))}
    # step 1 (100 x 21 GA evaluations of 11 parameters) costs more than step 3 (8 generations, 3 parameters)
    assert weights["step1"] > weights["step2"] > weights["step3"] > 0
