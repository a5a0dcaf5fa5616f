"""The same record as a raw log gives the same fit (issue 11).

A driver (draw_population(1, seed=11) in the study of tests/model/test_logs.py)
simulated in trials 1 and 2; the records fitted as they are, and the same
records written as raw logs at 5x the analysis rate (ms, degrees positive to
the right, cm, a units row, ';'-separated) with a 2 degree handwheel-angle
offset removed by ``offsets = ["theta_sw"]``, read back and fitted with the
same ``ci`` settings and seed.  Criterion (decided before the first run):
every identified parameter with a finite standard error moves by less than
one standard error of the record's fit, "a fraction of a standard error".
The log's inputs lose their content above 0.8 of the analysis Nyquist
frequency (the decimation's passband edge) and the handwheel angle its mean
over the discard window, so the fits are not identical; docs/experiment.md
gives the measured shifts.
"""

import math

import numpy as np
import pytest
from log_study import STUDY, write_log

import steerfeel as sf
from identification import identify, profile
from steerfeel.cohort import draw_population


@pytest.mark.slow
def test_a_raw_log_gives_the_records_fit_within_a_fraction_of_a_standard_error(tmp_path):
    exp = sf.Experiment.from_toml(STUDY)
    truth = draw_population(1, seed=11, experiment=exp).params[0]
    recs = {n: sf.simulate(truth, n, seed=11, experiment=exp, driver="P1") for n in (1, 2)}
    cfg = profile("ci").replace(per_trial=False, snr=False)
    ref = identify(recs, config=cfg, seed=3)
    logs = {
        n: exp.read_log(write_log(tmp_path / f"P1_{n}.csv", recs[n], factor=5, offset_deg=2.0), driver="P1", trial=n)
        for n in (1, 2)
    }
    for n in (1, 2):
        assert logs[n].metadata["offsets"]["theta_sw"] == pytest.approx(
            np.mean(recs[n].theta_sw[recs[n].time < 20.0]) - math.radians(2.0), abs=1e-6
        )
    fit = identify(logs, config=cfg, seed=3)
    shifts = {
        name: (getattr(fit.params, name) - getattr(ref.params, name)) / ref.se[name]
        for name in sf.IDENTIFIED
        if np.isfinite(ref.se[name]) and ref.se[name] > 0
    }
    assert len(shifts) >= 9
    assert max(abs(v) for v in shifts.values()) < 1.0, shifts
