"""What the benchmarks share: routes timed in turns, and trial targets with their Box-Jenkins noise models.

Imported as ``common`` from the benchmarks folder, which Python puts first
on the path of a script run from it.
"""

import statistics
import time

import steerfeel as sf
from identification.fit.checkpoint import RestoredNoiseModel
from identification.fit.config import PROFILES
from identification.fit.objective import TrialTarget
from identification.fit.procedure import box_jenkins_summary, fit_box_jenkins


def prewhitened_targets(params, trials, *, seed, driver="bench"):
    """``{n: TrialTarget}``: 300 s records of ``params`` in ``trials``, prewhitened by their Box-Jenkins models.

    The records come from ``steerfeel.simulate`` (seed ``seed``, driver ``driver``); the noise models from the
    ``paper`` profile's Box-Jenkins search, as a fit makes them.
    """
    out = {}
    for n in trials:
        rec = sf.simulate(params, sf.trial(n), seed=seed, driver=driver)
        bj, name = fit_box_jenkins(rec, PROFILES["paper"])
        out[n] = TrialTarget.from_record(rec, noise_model=RestoredNoiseModel(box_jenkins_summary(rec, bj, name)))
    return out


def in_turns(calls, repeat, *, warm_up=True):
    """Per call, the median time [s] over ``repeat`` rounds in which every call runs once, in turns.

    Timed in turns, a slow spell of the machine hits every route alike.  ``warm_up``: one untimed call of
    each first.
    """
    if warm_up:
        for call in calls:
            call()
    out = [[] for _ in calls]
    for _ in range(repeat):
        for i, call in enumerate(calls):
            t0 = time.perf_counter()
            call()
            out[i].append(time.perf_counter() - t0)
    return [statistics.median(t) for t in out]
