"""Virtual lane-change drivers (steerfeel.lanechange.virtual).

Sources: "000" = "A Simple State-Space Model of Human Driver Applicable to
Windy Conditions" (12 drivers, four wind scenarios, sections 3-5; the first
two lane changes are removed); "001" = "Comparison of Direct and Indirect
Identification of a Human Driver Model" (23 drivers, plant eq. 1).
"""

import json
import math
import os
import pickle

import control
import numpy as np
import pytest
import scipy.signal

from steerfeel.errors import ParameterError, UnstableClosedLoop
from steerfeel.io import LaneChangeRecord, read_lanechange_data
from steerfeel.lanechange.plant import K_S, LaneChangePlant, U
from steerfeel.lanechange.simulation import loop_stability
from steerfeel.lanechange.virtual import (
    ACCEPTANCE,
    FAMILIES,
    PARAMETERS,
    POPULATIONS,
    ParameterRange,
    VirtualCohort,
    VirtualDriver,
    assess_driver,
    draw_virtual_drivers,
    lanechange_cohort,
    remnant_noise,
    simulate_lanechange,
    write_lanechange_cohort,
)

TS = 0.007


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


@pytest.fixture(scope="module")
def cohorts():
    """12-driver cohorts (as in 000) of both families, seed 0."""
    return {f: draw_virtual_drivers(12, f, seed=0) for f in FAMILIES}


@pytest.fixture(scope="module")
def scenario_runs(cohorts):
    """Scenario 1 and 3 records of the first three drivers of each family (seed 11)."""
    return {
        (f, d.driver_id, s): simulate_lanechange(d, s, seed=11)
        for f in FAMILIES
        for d in cohorts[f].drivers[:3]
        for s in (1, 3)
    }


def _freq(poly, w, Ts=TS):
    q = np.exp(-1j * w * Ts)
    A = np.polyval(poly.A[::-1], q)
    return {k: np.polyval(B[::-1], q) / A for k, B in poly.B.items()}


# --------------------------------------------------------------------------- discrete equivalent


@pytest.mark.parametrize("family", FAMILIES)
def test_zoh_frequency_response_matches_continuous(cohorts, family):
    for driver in cohorts[family].drivers[:4]:
        poly = driver.polynomials(TS)
        w = np.logspace(-2, math.log10(3.0), 60)
        Hd = _freq(poly, w)
        Hc = driver.frequency_response(w)  # continuous, exact delay
        assert set(Hd) == set(Hc) == ({"error"} if family == "single" else {"error", "psi"})
        for name in Hd:
            rel = np.abs(Hd[name] / Hc[name] - 1.0)
            # the ZOH adds about half a sample of delay: relative error O(w Ts)
            assert np.all(rel <= 2.0 * w * TS + 1e-9), (name, rel.max())
            # and it is that half sample: corrected, the rest is O((w Ts)^2)
            rel_half = np.abs(Hd[name] / (Hc[name] * np.exp(-0.5j * w * TS)) - 1.0)
            assert rel_half.max() < 2e-3, (name, rel_half.max())


@pytest.mark.parametrize("family", FAMILIES)
def test_zoh_equivalent_is_exact_at_the_samples(cohorts, family):
    """ZOH equivalence: the discrete step response is the sampled continuous one."""
    driver = cohorts[family].drivers[0]
    poly = driver.polynomials(TS)
    d = driver.delay_samples(TS)
    n = 1500
    t = np.arange(n) * TS
    for name, G in driver.continuous_channels().items():
        yd = scipy.signal.lfilter(poly.B[name], poly.A, np.ones(n))
        _, yc = control.step_response(G, T=t)
        yc = np.concatenate([np.zeros(d), yc[: n - d]])
        assert np.max(np.abs(yd - yc)) <= 1e-9 * np.max(np.abs(yc))


def test_polynomial_structure():
    s = VirtualDriver("single", dict(K_p=0.001, T_L=12.0, T_I=0.15, T_N=0.1, tau=0.196, remnant_rms=0.0, T_rem=0.2))
    m = VirtualDriver("multiloop", dict(K_Y=0.006, T=0.3, K_psi=0.4, T_N=0.1, tau=0.203, remnant_rms=0.0, T_rem=0.2))
    for drv, d in ((s, 28), (m, 29)):
        poly = drv.polynomials(TS)
        assert poly.A[0] == 1.0
        assert len(poly.A) == 3  # minimal common denominator: the lag T_N is shared, not doubled
        np.testing.assert_allclose(
            np.sort(np.roots(poly.A).real),
            np.sort(np.exp(-TS / np.array([drv.params["T_N"], drv.params.get("T_I", drv.params.get("T"))]))),
        )
        for B in poly.B.values():
            assert np.all(B[: d + 1] == 0.0) and B[d + 1] != 0.0  # delay + the ZOH's own sample
    # static gains: K_p, K_Y on the error; -K_psi on the heading
    sp, mp = s.polynomials(TS), m.polynomials(TS)
    assert sp.B["error"].sum() / sp.A.sum() == pytest.approx(0.001, rel=1e-9)
    assert mp.B["error"].sum() / mp.A.sum() == pytest.approx(0.006, rel=1e-9)
    assert mp.B["psi"].sum() / mp.A.sum() == pytest.approx(-0.4, rel=1e-9)


# --------------------------------------------------------------------------- population


@pytest.mark.parametrize("family", FAMILIES)
@pytest.mark.parametrize("n, seed", [(12, 0), (23, 1)])
def test_drawn_drivers_are_stable_and_acceptable(family, n, seed):
    cohort = draw_virtual_drivers(n, family, seed=seed)
    assert isinstance(cohort, VirtualCohort) and len(cohort) == n
    assert [d.driver_id for d in cohort] == [f"driver_{i:02d}" for i in range(1, n + 1)]
    assert cohort.redraws == sum(cohort.rejections.values())
    plant = LaneChangePlant(TS)
    pop = POPULATIONS[family]
    for d, a in zip(cohort.drivers, cohort.assessments):
        assert d.family == family and tuple(d.params) == PARAMETERS[family]
        assert loop_stability(d.polynomials(TS), plant).stable
        assert a.stable and a.failures() == ()
        assert a.phase_margin >= ACCEPTANCE["phase_margin"] and a.gain_margin >= ACCEPTANCE["gain_margin"]
        assert a.overshoot <= ACCEPTANCE["overshoot"] and a.settling_time <= ACCEPTANCE["settling_time"]
        assert 0.5 <= a.crossover <= 1.5  # rad/s
        p = d.params
        assert p["tau"] / TS == pytest.approx(round(p["tau"] / TS), abs=1e-9)
        assert pop["tau"].low - TS / 2 <= p["tau"] <= pop["tau"].high + TS / 2
        for name in ("T_N", "remnant_rms", "T_rem"):
            assert pop[name].low <= p[name] <= pop[name].high
        if family == "single":
            assert pop["T_L"].low <= p["T_L"] <= pop["T_L"].high
            assert pop["omega_c"].low <= p["K_p"] * K_S * p["T_L"] <= pop["omega_c"].high
        else:
            assert pop["K_psi"].low <= p["K_psi"] <= pop["K_psi"].high
            assert pop["T_p"].low <= p["K_psi"] / (U * p["K_Y"]) <= pop["T_p"].high


def test_draws_are_seeded(cohorts):
    again = draw_virtual_drivers(12, "single", seed=0)
    assert again.drivers == cohorts["single"].drivers
    assert draw_virtual_drivers(5, "single", seed=0).drivers == cohorts["single"].drivers[:5]
    other = draw_virtual_drivers(12, "single", seed=1)
    assert all(a.params != b.params for a, b in zip(other, cohorts["single"]))
    # different family: different parameters, including the ones they share
    for a, b in zip(cohorts["single"], cohorts["multiloop"]):
        assert set(a.params) != set(b.params)
        assert all(a.params[k] != b.params[k] for k in ("T_N", "remnant_rms", "T_rem"))
    # drivers of a cohort differ
    assert len({d.params["T_N"] for d in cohorts["multiloop"]}) == 12


def test_redraws_are_counted():
    pop = dict(POPULATIONS["single"])
    pop["omega_c"] = ParameterRange(0.7, 1.8, "uniform", "rad/s", "too wide: many poor draws")
    cohort = draw_virtual_drivers(6, "single", seed=3, population=pop)
    assert cohort.redraws > 0 and cohort.redraws == sum(cohort.rejections.values())
    assert all(a.failures() == () for a in cohort.assessments)
    # an impossible population gives up with a one-line error
    pop["omega_c"] = ParameterRange(3.0, 4.0, "uniform", "rad/s", "unstable")
    with pytest.raises(ParameterError, match="max_redraws") as exc:
        draw_virtual_drivers(2, "single", seed=0, population=pop, max_redraws=5)
    assert "\n" not in str(exc.value)


def test_margins_are_consistent_with_stability(cohorts):
    """Gain margin: scaling the driver by it is the edge of stability; phase margin: so is the extra delay."""
    plant = LaneChangePlant(TS)
    for family in FAMILIES:
        d = cohorts[family].drivers[0]
        a = assess_driver(d)
        poly = d.polynomials(TS)
        scaled = lambda k: type(poly)(poly.A, {n: k * B for n, B in poly.B.items()})  # noqa: E731
        assert loop_stability(scaled(0.98 * a.gain_margin), plant).stable
        assert not loop_stability(scaled(1.02 * a.gain_margin), plant).stable
        extra = math.radians(a.phase_margin) / a.crossover  # [s]
        for k, stable in ((0.9, True), (1.1, False)):
            slower = VirtualDriver(family, {**d.params, "tau": d.params["tau"] + k * extra}, d.driver_id)
            assert loop_stability(slower.polynomials(TS), plant).stable is stable


# --------------------------------------------------------------------------- simulation


def test_simulation_is_deterministic_and_shares_the_scenario(cohorts, scenario_runs):
    d0, d1 = cohorts["multiloop"].drivers[:2]
    r = scenario_runs[("multiloop", d0.driver_id, 3)]
    again = simulate_lanechange(d0, 3, seed=11)
    for name in ("lane", "wind", "error", "theta_sw", "remnant"):
        np.testing.assert_array_equal(r[name], again[name])
    # every driver of a cohort (either family) sees the same lanes and wind; remnants differ
    for s in (1, 3):
        runs = [v for (f, _, sc), v in scenario_runs.items() if sc == s]
        for other in runs[1:]:
            np.testing.assert_array_equal(other.lane, runs[0].lane)
            np.testing.assert_array_equal(other.wind, runs[0].wind)
            assert not np.array_equal(other.remnant, runs[0].remnant)
    r1 = scenario_runs[("multiloop", d1.driver_id, 3)]
    assert not np.allclose(r.theta_sw, r1.theta_sw)
    # another seed: another course
    short = simulate_lanechange(d0, 3, seed=12, duration=60.0)
    assert not np.array_equal(short.wind, r.wind[: short.n_samples])
    assert not np.array_equal(short.lane, r.lane[: short.n_samples])


def test_scenarios(scenario_runs):
    for (f, d, s), r in scenario_runs.items():
        assert isinstance(r, LaneChangeRecord)
        if s == 1:
            assert np.all(r.wind == 0.0)
        else:
            assert 0.5 * 0.008 < rms(r.wind) < 1.5 * 0.008  # scenario 3's default RMS
        # the lane sequence is the same in every scenario of a seed
        np.testing.assert_array_equal(r.lane, scenario_runs[(f, d, 1)].lane)
    r = next(iter(scenario_runs.values()))
    assert r.lane[0] == 0.0 and set(np.unique(r.lane)) == {0.0, 3.5}
    assert r.n_samples == round(200.0 / TS)


@pytest.mark.parametrize("family", FAMILIES)
def test_driver_follows_the_lanes(cohorts, family):
    """Scenario 1: just before each lane change the car is back near the lane centre."""
    for d in cohorts[family].drivers:
        r = simulate_lanechange(d, 1, seed=0)
        y = r.lane - r.error
        np.testing.assert_allclose(r.y, y, atol=1e-12)
        per_change = []
        for t in r.metadata["change_times"]:
            m = (r.time >= t - 1.0) & (r.time < t)
            per_change.append(rms(r.error[m]))
        per_change = np.array(per_change)
        assert np.all(per_change < 0.5 * 3.5 / 2), d.driver_id  # never further than a quarter lane
        assert np.percentile(per_change, 90) < 0.5, d.driver_id
        assert np.median(per_change) < 0.25, d.driver_id


def test_record_contents(cohorts, scenario_runs):
    d = cohorts["single"].drivers[1]
    r = scenario_runs[("single", d.driver_id, 3)]
    assert r.names == ["lane", "wind", "error", "theta_sw", "y", "h", "psi", "remnant"]
    m = r.metadata
    assert m["driver"] == d.driver_id and m["trial"] == m["scenario"] == 3 and m["family"] == "single"
    assert m["seed"] == 11 and m["dt"] == TS
    assert m["params"] == dict(d.params) and m["delay_samples"] == d.delay_samples(TS)
    ct = np.array(m["change_times"])
    assert np.all(np.diff(ct) >= 6.0 - 1e-9) and np.all(np.diff(ct) <= 12.0 + 1e-9)
    np.testing.assert_allclose(ct, r.time[np.flatnonzero(np.diff(r.lane)) + 1])
    assert m["fit_start"] == pytest.approx(0.5 * (ct[1] + ct[2]))  # first two lane changes removed (000)
    assert m["windows"]["fit"] == [m["fit_start"], pytest.approx(r.n_samples * TS)] == [m["fit_start"], m["duration"]]
    assert m["remnant_rms"] == d.params["remnant_rms"] and m["noise"] is True
    np.testing.assert_allclose(r.psi, r.h / U)
    # a short record without three lane changes has no fit part
    short = simulate_lanechange(d, 1, seed=11, duration=10.0)
    assert short.metadata["fit_start"] is None
    assert "windows" not in short.metadata


def test_csv_round_trip(tmp_path, scenario_runs):
    r = scenario_runs[("multiloop", "driver_02", 3)]
    path = tmp_path / "run.csv"
    r.to_csv(path)
    back = read_lanechange_data(path)
    assert isinstance(back, LaneChangeRecord)
    assert back.names == r.names
    for name in r.names:
        np.testing.assert_array_equal(back[name], r[name])
    for key in ("driver", "trial", "scenario", "family", "seed", "params", "change_times", "fit_start"):
        assert back.metadata[key] == r.metadata[key]
    assert back.window("fit").time[0] >= r.metadata["fit_start"]


def test_remnant_noise_rms_and_colour():
    rng = np.random.default_rng(5)
    x = remnant_noise(300_000, TS, rms=0.002, T_rem=0.3, rng=rng)
    assert rms(x) == pytest.approx(0.002, rel=0.04)
    a = math.exp(-TS / 0.3)
    for lag in (1, 20, 43):  # autocorrelation of the first-order low pass
        assert np.mean(x[lag:] * x[:-lag]) / np.mean(x * x) == pytest.approx(a**lag, abs=0.02)
    # stationary from the first sample (no transient): many short records
    starts = np.array([remnant_noise(3, TS, rms=1.0, T_rem=0.3, rng=rng)[0] for _ in range(4000)])
    assert np.std(starts) == pytest.approx(1.0, rel=0.05)
    assert np.all(remnant_noise(10, TS, rms=0.0, T_rem=0.3, rng=rng) == 0.0)


def test_remnant_in_records(cohorts, scenario_runs):
    for (f, did, _s), r in scenario_runs.items():
        d = next(x for x in cohorts[f].drivers if x.driver_id == did)
        assert rms(r.remnant) == pytest.approx(d.params["remnant_rms"], rel=0.15)
    d = cohorts["single"].drivers[0]
    quiet = simulate_lanechange(d, 1, seed=11, remnant_rms=0.0)
    assert np.all(quiet.remnant == 0.0) and quiet.metadata["noise"] is False
    loud = simulate_lanechange(d, 1, seed=11, remnant_rms=0.003)
    assert rms(loud.remnant) == pytest.approx(0.003, rel=0.15)
    # same white-noise stream, scaled
    np.testing.assert_allclose(
        loud.remnant / 0.003, scenario_runs[("single", d.driver_id, 1)].remnant / d.params["remnant_rms"]
    )


# --------------------------------------------------------------------------- cohorts and files


def test_cohort_and_writer(tmp_path):
    cohort = lanechange_cohort(2, "multiloop", scenarios=(1, 4), seed=2, duration=40.0)
    assert list(cohort) == [("driver_01", 1), ("driver_01", 4), ("driver_02", 1), ("driver_02", 4)]
    np.testing.assert_array_equal(cohort[("driver_01", 4)].wind, cohort[("driver_02", 4)].wind)
    target = tmp_path / "out"
    target.mkdir()  # an empty directory may be replaced
    assert write_lanechange_cohort(cohort, target) == target
    manifest = json.loads((target / "manifest.json").read_text())
    assert manifest["files"] == [
        {"file": f"{d}_trial_{s}.csv", "driver": d, "trial": s, "family": "multiloop"} for d, s in cohort
    ]
    for entry in manifest["files"]:
        back = read_lanechange_data(target / entry["file"])
        np.testing.assert_array_equal(back.theta_sw, cohort[(entry["driver"], entry["trial"])].theta_sw)
    assert sorted(os.listdir(tmp_path)) == ["out"]  # no temporary directory left behind
    with pytest.raises(ParameterError, match="not empty"):
        write_lanechange_cohort(cohort, target)
    with pytest.raises(ParameterError, match="cohort"):
        write_lanechange_cohort({("driver_01", 1): "x"}, tmp_path / "other")
    assert not (tmp_path / "other").exists()


# --------------------------------------------------------------------------- validation


def test_virtual_driver_is_immutable_and_hashable(cohorts):
    d = cohorts["multiloop"].drivers[0]
    with pytest.raises(TypeError):
        d.params["K_Y"] = 1.0
    with pytest.raises(AttributeError):
        d.family = "single"
    assert hash(d) == hash(pickle.loads(pickle.dumps(d))) and pickle.loads(pickle.dumps(d)) == d
    assert d.without_remnant().params["remnant_rms"] == 0.0 and d.params["remnant_rms"] > 0.0


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda d: VirtualDriver("double", {}), "family"),
        (lambda d: VirtualDriver("single", {**d.params, "K_psi": 1.0}), "unknown: K_psi"),
        (lambda d: VirtualDriver("single", {k: v for k, v in d.params.items() if k != "T_L"}), "missing: T_L"),
        (lambda d: VirtualDriver("single", {**d.params, "T_N": 0.0}), "T_N"),
        (lambda d: VirtualDriver("single", {**d.params, "tau": float("nan")}), "tau"),
        (lambda d: draw_virtual_drivers(0, "single", seed=0), "n = 0"),
        (lambda d: draw_virtual_drivers(2, "single", seed=-1), "seed"),
        (lambda d: draw_virtual_drivers(2, "single", seed=0, population={"T_L": 1}), "population"),
        (lambda d: simulate_lanechange(d, 5, seed=0), "scenario 5"),
        (lambda d: simulate_lanechange(d, 1, seed=0, wind_rms=0.01), "wind_rms"),
        (lambda d: simulate_lanechange(d, 2, seed=0, wind_rms=-0.01), "wind_rms"),
        (lambda d: simulate_lanechange(d, 1, seed=0, remnant_rms=-1.0), "remnant_rms"),
        (lambda d: simulate_lanechange(d, 1, seed=1.5), "seed"),
        (lambda d: simulate_lanechange(d, 1, seed=0, Ts=0.0), "Ts"),
        (lambda d: simulate_lanechange(d, 1, seed=0, duration=-1.0), "duration"),
        (lambda d: simulate_lanechange(d, 1, seed=0, hold=(5.0, 1.0)), "simulate_lanechange: lane_sequence: hold"),
        (lambda d: simulate_lanechange(d, 1, seed=0, lane_width=0.0), "lane_width"),
        (lambda d: simulate_lanechange("driver_01", 1, seed=0), "VirtualDriver"),
        (lambda d: lanechange_cohort(2, "single", scenarios=(1, 1), seed=0), "distinct"),
    ],
)
def test_bad_arguments(cohorts, call, match):
    with pytest.raises(ParameterError, match=match) as exc:
        call(cohorts["single"].drivers[0])
    assert "\n" not in str(exc.value)


def test_unstable_driver_is_refused():
    d = VirtualDriver("single", dict(K_p=0.05, T_L=1.0, T_I=0.1, T_N=0.1, tau=0.2, remnant_rms=0.0, T_rem=0.2))
    assert not assess_driver(d).stable and assess_driver(d).failures() == ("unstable",)
    with pytest.raises(UnstableClosedLoop):
        simulate_lanechange(d, 1, seed=0, duration=20.0)
