"""Parameter recovery with the ``paper`` profile (the identification issue's slow CI test).

One synthetic driver drawn from the cohort population (``draw_population(1,
seed=11)``: not the defaults, stable by construction; the seed was fixed
before the test was first run, not chosen for its outcome), the three
default trials with all noises on, the four-step procedure of paper Table 2
with the paper's 100 starting points.  What must hold (issue 3, "Parameter
recovery"):

* every parameter within 3 standard errors of the truth, or 3 Cramer-Rao
  bounds where those are larger;
* the well-determined ones also within 25 % (c_a, I_arm, q_e, tau_vi) or
  0.1 s (t_s);
* the validation VAF within 2 points of the VAF the true parameters achieve
  on the same data.

The 20-driver study behind the same criteria is docs/validation.md
(experiments/recovery/run.py).  About 5 minutes on 2 cores.
"""

import math

import numpy as np
import pytest

import steerfeel as sf
from identification import identify, make_engine, profile
from identification.fit.procedure import validation_table
from steerfeel.cohort import draw_population

SEED = 11
WELL_DETERMINED = ("c_a", "I_arm", "q_e", "tau_vi")


@pytest.fixture(scope="module")
def recovery():
    pop = draw_population(1, seed=SEED)
    driver, truth = pop.drivers[0], pop.params[0]
    recs = {n: sf.simulate(truth, sf.trial(n), seed=SEED, driver=driver) for n in (1, 2, 3)}
    cfg = profile("paper").replace(per_trial=False, snr=False)
    with make_engine(workers=2) as engine:
        res = identify(recs, config=cfg, seed=SEED, engine=engine, driver=driver)
    return truth, recs, res


@pytest.mark.slow
def test_every_parameter_within_three_standard_errors(recovery):
    truth, _, res = recovery
    misses = []
    for name in sf.IDENTIFIED:
        t, e = getattr(truth, name), getattr(res.params, name)
        width = np.nanmax([res.se.get(name, math.nan), res.crb.get(name, math.nan)])
        assert np.isfinite(width) and width > 0, f"{name}: no finite standard error"
        if abs(e - t) > 3 * width:
            misses.append(f"{name}: truth {t:.4g}, estimate {e:.4g}, se/CRB {width:.3g}")
    assert not misses, "; ".join(misses)


@pytest.mark.slow
def test_well_determined_parameters_within_tolerance(recovery):
    truth, _, res = recovery
    for name in WELL_DETERMINED:
        t, e = getattr(truth, name), getattr(res.params, name)
        assert abs(e - t) <= 0.25 * abs(t), f"{name}: truth {t:.4g}, estimate {e:.4g}"
        assert name not in res.flags.get("unseen", ()), f"{name} flagged unseen"
    assert abs(res.params.t_s - truth.t_s) <= 0.1


@pytest.mark.slow
def test_validation_vaf_within_two_points_of_the_truth(recovery):
    truth, recs, res = recovery
    true_vaf = validation_table(truth, recs)
    for n in (1, 2, 3):
        est, ref = res.vaf[n]["vaf_validation"], true_vaf[n]["vaf_validation"]
        assert est >= ref - 2.0, f"trial {n}: validation VAF {est:.2f} % vs {ref:.2f} % with the truth"
        # the Box-Jenkins model is fitted beside it: within a few points of the parametric model
        assert abs(res.vaf[n]["bj_vaf_identification"] - res.vaf[n]["vaf_identification"]) < 5.0
