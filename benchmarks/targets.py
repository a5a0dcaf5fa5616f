"""The trial targets the objective benchmarks share: records of a driver, each with its Box-Jenkins noise model.

One definition for ``bench_objective.py``, ``bench_snr_objective.py`` and
``bench_snr_sqp.py`` (imported as ``targets`` from the benchmarks folder,
which Python puts first on the path of a script run from it).
"""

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
