"""Fits in an experiment (issue 11): the paper's gives today's numbers; another car is recovered as well.

* The paper's experiment reproduces the fit made before experiments existed:
  the reference values below were computed by steerfeel at commit 95c97a1
  (identify without an experiment; the same script, the same seed), with
  the final polish added since (issue 15) switched off (``polish_max_nfev=0``).
* A driver simulated in a non-default experiment (experiments/own_study:
  another car, speed, steering ratio and disturbance design) and fitted in it
  is recovered by the same criteria as the same driver in the paper's
  experiment: the well-determined parameters (c_a, I_arm, q_e, tau_vi within
  25 %, t_s within 0.1 s: the identification issue's tolerances) and each of
  them within 3 standard errors.  The driver (draw_population(1, seed=11)) and
  the criteria are those of tests/identification/test_recovery.py, fixed before this test was
  first run; the profile is ``ci``.
* The same records fitted in the wrong experiment are refused, naming the
  file and the field.
"""

from pathlib import Path

import pytest

import steerfeel as sf
from identification import identify, profile
from steerfeel.cohort import draw_population

OWN = Path(__file__).resolve().parents[2] / "experiments" / "own_study" / "own_study.toml"
WINDOWS = {"discard": [0.0, 20.0], "identification": [20.0, 100.0], "validation": [100.0, 120.0]}

# identify(...) of the records below, steerfeel at commit 95c97a1 (before experiments), ci profile, seed 4
BEFORE = {
    "c_a": 2.7320127285141633,
    "I_arm": 0.10620640538976382,
    "k_r": 8.047256224027086,
    "W": 6.5438598050555274,
    "V_e": 0.05993079946267959,
    "V_psi": 0.00487773974923437,
    "V_theta_a": 0.005030761194867633,
    "q_e": 174.48771554488323,
    "t_s": 0.5468297203708629,
    "tau_vi": 0.19628167530311957,
    "tau_theta_a": 0.055087750165825525,
}
BEFORE_VAF = {1: 88.21112264376762, 2: 88.5187171682824, 3: 92.18882610067234}
# the same code (commit a636242) on an AMD EPYC with OpenBLAS's Haswell kernel (numpy 2.4.6): a ci fit is
# far from converged, so its GA and SQP path turns on the last bits of the BLAS kernels (see
# test_renovation_fixture.py); the result must equal one of the machines' recordings
BEFORE_HASWELL = {
    "c_a": 2.780372510249036,
    "I_arm": 0.1070878380183319,
    "k_r": 9.229990412790803,
    "W": 6.571780477865302,
    "V_e": 0.06569904130444087,
    "V_psi": 0.004617602434100979,
    "V_theta_a": 0.005065569808932945,
    "q_e": 180.30881381332233,
    "t_s": 0.5499833763614483,
    "tau_vi": 0.19227901490608335,
    "tau_theta_a": 0.05680255077683892,
}
BEFORE_HASWELL_VAF = {1: 88.23629849965499, 2: 88.51293882665937, 3: 92.1947399982123}
RECORDED = {
    "the recording machine": (BEFORE, BEFORE_VAF),
    "AMD EPYC, Haswell kernel": (BEFORE_HASWELL, BEFORE_HASWELL_VAF),
}


@pytest.mark.slow
def test_the_paper_experiment_gives_the_fit_made_before_experiments():
    truth = sf.DriverParams(c_a=2.5, k_r=6.0, q_e=150.0)
    recs = {}
    for n in (1, 2, 3):
        rec = sf.simulate(truth, sf.trial(n, duration=120.0), seed=7, driver="ref")
        rec.metadata["windows"] = WINDOWS
        recs[n] = rec
    cfg = profile("ci").replace(per_trial=False, bj_delay_range=(0, 25), polish_max_nfev=0)
    res = identify(recs, config=cfg, seed=4)
    assert res.experiment["name"] == "niu_cole_2024" and res.experiment["hash"] == sf.EXPERIMENTS["niu_cole_2024"].hash

    def matches(params, vaf):
        return all(getattr(res.params, n) == pytest.approx(v, rel=1e-9) for n, v in params.items()) and all(
            res.vaf[n]["vaf_identification"] == pytest.approx(v, rel=1e-9) for n, v in vaf.items()
        )

    assert any(matches(*rec) for rec in RECORDED.values()), (
        f"c_a {res.params.c_a!r}: no recording matches ({', '.join(RECORDED)})"
    )
    assert res.config["trials"] == [1, 2, 3] and res.config["cutoff"] == {
        "1": 5.0,
        "2": 3.0,
        "3": 3.0,
        "4": 3.0,
        "5": 3.0,
    }
    assert res.config["bounds"] == {k: list(v) for k, v in sf.default_bounds().items()}


def _recover(exp, seed=11):
    truth = draw_population(1, seed=seed, experiment=exp).params[0]
    recs = {n: sf.simulate(truth, n, seed=seed, experiment=exp, driver="d") for n in exp.fit_trials}
    return truth, recs, identify(recs, config=profile("ci").replace(per_trial=False), seed=seed)


@pytest.fixture(scope="module")
def fits():
    return {name: _recover(sf.experiment(e)) for name, e in (("paper", "niu_cole_2024"), ("own", OWN))}


@pytest.mark.slow
@pytest.mark.parametrize("which", ["paper", "own"])
def test_another_car_is_recovered_as_well_as_the_papers(fits, which):
    truth, _, res = fits[which]
    misses = []
    for name, tol in (("c_a", 0.25), ("I_arm", 0.25), ("q_e", 0.25), ("tau_vi", 0.25), ("t_s", None)):
        t, e, se = getattr(truth, name), getattr(res.params, name), res.se[name]
        err = abs(e - t) if tol is None else abs(e - t) / abs(t)
        if err > (0.1 if tol is None else tol) or abs(e - t) > 3 * se:
            misses.append(f"{name}: truth {t:.4g}, estimate {e:.4g} +- {se:.3g}")
    assert not misses, f"{which}: " + "; ".join(misses)
    assert res.params.U == sf.experiment(OWN if which == "own" else "niu_cole_2024").apparatus["U"]


@pytest.mark.slow
def test_records_fitted_in_the_wrong_experiment_are_refused(fits):
    _, recs, res = fits["own"]
    assert res.experiment["name"] == "own_study_example" and res.params.G == 14.0
    assert sf.Experiment.from_toml(res.experiment["toml"]) == sf.experiment(OWN)
    with pytest.raises(
        sf.DataError,
        match=r"header apparatus m = 1250 kg, but experiment 'niu_cole_2024' has "
        r"m = 1564 kg",
    ):
        identify(recs, experiment="niu_cole_2024", config=profile("ci"))
