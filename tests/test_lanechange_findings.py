"""The lane-change papers' findings on small synthetic cohorts (issue 4, "What must hold").

Per virtual-driver family: 2 drivers, scenarios 1, 3 and 4, 150 s records,
2-fold cross-validation of McRuer (direct and indirect) and Donges
(indirect) with the default delay scan.  The full 12- and 23-driver cohorts
are run by experiments/lanechange/run.py (docs/lanechange.md).

Record length matters for the stability finding.  With 90 s records (folds
of 35 s after the first two lane changes), indirect identification of a
Donges model gave a closed-loop-unstable model for single-loop driver 2 in
scenario 4 (spectral radius 1.0019 per sample, K_Y < 0).  Its slowly
growing mode was barely excited in the 35 s training fold (training ME
0.54), then diverged on the validation fold.  With longer folds the same
fit is stable.  A short training segment cannot expose a slow unstable mode.

Findings asserted:

* 001 Table I: validating the directly identified McRuer models in open loop
  overstates their closed-loop ME, in every scenario (the open-loop ME of
  theta_sw against the closed-loop ME, mean of error and theta_sw, as the
  table compares them);
* 001 section IV-A: indirect identification never yields a model that is
  unstable in closed loop (Donges and McRuer, every fold);
* 000 Fig. 9, for the multiloop family only: the Donges model's closed-loop
  ME is at least McRuer's in scenarios 3 and 4 and within 5 points of it in
  scenario 1.  For the single-loop family the comparison is reported by the
  experiment, not asserted: with a single-loop true driver there is no
  reason for the multiloop model to win (docs/lanechange.md).
"""

import numpy as np
import pytest

from identification import make_engine
from identification.lanechange import cross_validate, prepare
from steerfeel.lanechange import draw_virtual_drivers, simulate_lanechange

SCENARIOS = (1, 3, 4)
FITS = (("mcruer", "direct"), ("mcruer", "indirect"), ("donges", "indirect"))
SEED = 7
DURATION = 150.0  # [s]; with 90 s records (35 s folds) see the module docstring


class _Job:
    def __init__(self, family):
        self.family = family

    def __call__(self, item):
        d, s, model, method = item
        driver = draw_virtual_drivers(2, self.family, seed=SEED).drivers[d]
        data = prepare(simulate_lanechange(driver, s, duration=DURATION, seed=SEED))
        return cross_validate(data, model=model, method=method).to_dict()


def _study(family):
    items = [(d, s, m, meth) for d in range(2) for s in SCENARIOS for m, meth in FITS]
    with make_engine(workers=2) as engine:
        results = engine.map(_Job(family), items, chunksize=1)
    return dict(zip(items, results))


@pytest.fixture(scope="module", params=["single", "multiloop"])
def study(request):
    return request.param, _study(request.param)


def _me(res, d, s, model, method, loop, output):
    return res[(d, s, model, method)]["me"][loop][output]


@pytest.mark.slow
def test_open_loop_validation_overstates_the_direct_models(study):
    family, res = study
    for s in SCENARIOS:
        ol = np.mean([_me(res, d, s, "mcruer", "direct", "open", "theta_sw") for d in range(2)])
        cl = [_me(res, d, s, "mcruer", "direct", "closed", "mean") for d in range(2)]
        # an unstable closed loop ("unstable", None) is the strongest form of overstatement
        cl_mean = np.mean([c for c in cl if c is not None]) if any(c is not None for c in cl) else -np.inf
        assert ol > cl_mean, f"{family}, scenario {s}: open-loop ME {ol:.3f} vs closed-loop {cl_mean:.3f}"


@pytest.mark.slow
def test_indirect_identification_never_yields_an_unstable_model(study):
    family, res = study
    for (d, s, model, method), r in res.items():
        if method == "indirect":
            assert r["n_unstable"] == 0, f"{family}, driver {d}, scenario {s}, {model}"
            assert all(f["stable"] for f in r["fits"])


@pytest.mark.slow
def test_donges_matches_or_beats_mcruer_for_multiloop_drivers(study):
    family, res = study
    if family != "multiloop":
        pytest.skip("asserted for the multiloop family only; reported for single-loop drivers by the experiment")
    for s in SCENARIOS:
        don = np.mean([_me(res, d, s, "donges", "indirect", "closed", "mean") for d in range(2)])
        mcr = np.mean([_me(res, d, s, "mcruer", "indirect", "closed", "mean") for d in range(2)])
        if s == 1:
            assert don >= mcr - 0.05, f"scenario 1: Donges {don:.3f} vs McRuer {mcr:.3f}"
        else:
            assert don >= mcr, f"scenario {s}: Donges {don:.3f} vs McRuer {mcr:.3f}"
