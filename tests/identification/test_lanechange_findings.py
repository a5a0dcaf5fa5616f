"""The lane-change papers' findings on small synthetic cohorts (issue 4, "What must hold").

Per virtual-driver family: 2 drivers, scenarios 1, 3 and 4, 90 s records,
2-fold cross-validation of McRuer (direct and indirect) and Donges
(indirect) with the default delay scan.  The full 12- and 23-driver cohorts
are run by experiments/lanechange/run.py (docs/lanechange.md).

The stability finding first failed here: an indirect Donges fit of
single-loop driver 2 in scenario 4 came out unstable in closed loop
(spectral radius 1.0019 per sample, negative lateral gain b_lat, training
criterion 0.59; 0.64-0.85 with longer records).  The cause was the optimiser, not the method: that fit had been
started only from the direct estimate, whose lateral gain has the wrong sign
where the wind dominates (the direct method's bias towards the inverse
plant, 000 section 4), and the local refinement stayed in that basin.  With
a second start (a generic stable driver; the better of the two by the
indirect criterion is refined) the same fits are stable and better
(training criterion 0.37-0.50).
"""

import numpy as np
import pytest

from identification import make_engine
from identification.lanechange.fit import cross_validate, prepare
from steerfeel.lanechange import draw_virtual_drivers, simulate_lanechange

SCENARIOS = (1, 3, 4)
FITS = (("mcruer", "direct"), ("mcruer", "indirect"), ("donges", "indirect"))
SEED = 7
DURATION = 90.0  # [s]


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


WIN = 0.05
"""A win is a margin beyond 5 ME points, more than the fold-to-fold spread of most fits (docs/lanechange.md)."""


@pytest.mark.slow
def test_donges_beats_mcruer_under_wind_for_multiloop_drivers(study):
    # 000: Donges does better than McRuer with disturbances (scenarios 3 and 4 here), by more than WIN.
    # 000's "virtually the same ME" without wind (scenario 1) is not reproduced by the 12-driver
    # multiloop cohort (99.0 against 85.4 %, docs/lanechange.md), so it is not asserted here; for
    # single-loop drivers McRuer wins by construction (their structure), so nothing is asserted.
    family, res = study
    if family != "multiloop":
        pytest.skip("asserted for the multiloop family only; single-loop drivers have McRuer's structure")
    for s in SCENARIOS:
        if s == 1:
            continue
        don = np.mean([_me(res, d, s, "donges", "indirect", "closed", "mean") for d in range(2)])
        mcr = np.mean([_me(res, d, s, "mcruer", "indirect", "closed", "mean") for d in range(2)])
        assert don > mcr + WIN, f"scenario {s}: Donges {don:.3f} vs McRuer {mcr:.3f} (a win needs > {WIN})"
