"""Tests of identification.engine.problem and identification.engine.optimize: transforms, penalties, GA + SQP.

Objectives are module-level functions or callable objects, so that Dask
workers can unpickle them.  Every run is seeded.  The Dask comparison uses a
2-worker LocalCluster started once for the module.
"""

import dataclasses
import inspect
import json
import math
import random

import deap.creator
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from identification.engine.optimize import FitResult, OptimizerConfig, _CachedObjective, minimize, refine_sqp, run_ga
from identification.engine.parallel import DaskEngine, SerialEngine
from identification.engine.problem import DEFAULT_PENALTY, Problem
from steerfeel.errors import ParameterError, UnstableClosedLoop
from steerfeel.parameters import default_bounds

# ---------------------------------------------------------------------------
# test objectives (module level: picklable by reference)

ROSEN_NAMES = ("a", "b", "c", "d")
ROSEN_SHIFT = np.array([0.5, -0.3, 1.2, 0.8])
ROSEN_OPTIMUM = ROSEN_SHIFT + 1.0


def rosenbrock_shifted(values):
    """Rosenbrock's function [1] in 4 dims, shifted: minimum 0 at x = shift + 1.

    f(y) = sum_i 100 (y_{i+1} - y_i^2)^2 + (1 - y_i)^2 with y = x - shift; every
    term is >= 0 and all vanish only at y = (1, ..., 1), so that point is the
    unique global minimiser, f = 0.
    [1] H. H. Rosenbrock, Computer Journal 3(3), 175-184, 1960.
    """
    y = np.array([values[k] for k in ROSEN_NAMES]) - ROSEN_SHIFT
    return float(np.sum(100.0 * (y[1:] - y[:-1] ** 2) ** 2 + (1.0 - y[:-1]) ** 2))


RASTRIGIN_OPTIMUM = {"p": 2.0, "q": 0.7, "r": 3.0}


def rastrigin_transformed(values):
    """Rastrigin's function [2] of u(x), 3 dims: minimum 0 at x = (2, 0.7, 3).

    f = 30 + sum_i (u_i^2 - 10 cos(2 pi u_i)) with u = (log(p / 2), q - 0.7,
    log1p(r) - log1p(3)); each term u^2 + 10 (1 - cos 2 pi u) is >= 0 and zero
    only at u = 0, so the global minimiser is unique; local minima sit near
    every integer u.  p is searched in log space, r in log1p space.
    [2] H. Muehlenbein, M. Schomisch, J. Born, Parallel Computing 17,
    619-632, 1991 (the n-dimensional form of Rastrigin's function).
    """
    u = np.array([math.log(values["p"] / 2.0), values["q"] - 0.7, math.log1p(values["r"]) - math.log1p(3.0)])
    return float(10.0 * u.size + np.sum(u**2 - 10.0 * np.cos(2.0 * np.pi * u)))


class PatchySphere:
    """A sphere with minimum 0 at (1, 0.5), infeasible in two corners of the box.

    x > 2.5 raises UnstableClosedLoop, y < -1 returns NaN, and x == 0 exactly
    would divide by zero.  A callable object, as objectives holding data are.
    """

    def __init__(self, centre=(1.0, 0.5)):
        self.centre = centre

    def __call__(self, values):
        x, y = values["x"], values["y"]
        if x > 2.5:
            raise UnstableClosedLoop("unstable corner", spectral_radius=1.2)
        if y < -1.0:
            return float("nan")
        return (x - self.centre[0]) ** 2 + (y - self.centre[1]) ** 2


def sphere_using_random(values):
    """The PatchySphere objective, drawing from the global ``random`` on the side."""
    random.random()
    return PatchySphere()(values)


def broken_objective(values):
    raise KeyError("a bug, not an infeasible point")


def always_unstable(values):
    raise UnstableClosedLoop("never stable")


def sphere_xy(values):
    return values["x"] ** 2 + values["y"] ** 2


NEAR_CALLS = []
"""(kind, values, start) of each WarmStartSphere evaluation in this process."""


class WarmStartSphere:
    """A sphere whose value carries a trace (1e-13 relative) of the start of its "inner solve".

    ``near(values)`` returns the same objective started at ``values``, as an
    objective with an inner iteration (the SNR fixed points) offers for a
    finite-difference stencil.
    """

    def __init__(self, start=None):
        self.start = start

    def near(self, values):
        return WarmStartSphere(start=dict(values))

    def __call__(self, values):
        NEAR_CALLS.append(("near" if self.start else "plain", dict(values), self.start))
        f = (values["x"] - 1.0) ** 2 + (values["y"] - 0.5) ** 2 + 1.0
        if self.start is not None:
            f *= 1.0 + 1e-13 * math.tanh(abs(values["x"] - self.start["x"]) + abs(values["y"] - self.start["y"]))
        return f


def rosen_problem():
    return Problem(ROSEN_NAMES, ROSEN_OPTIMUM - 2.0, ROSEN_OPTIMUM + 1.5, objective=rosenbrock_shifted)


def rastrigin_problem():
    return Problem(
        ("p", "q", "r"),
        [0.05, -3.0, 0.0],
        [50.0, 4.0, 20.0],
        transforms=("log", "linear", "log1p"),
        objective=rastrigin_transformed,
    )


def patchy_problem():
    return Problem(("x", "y"), [-3.0, -3.0], [3.0, 3.0], objective=PatchySphere())


QUICK = OptimizerConfig(pop_size=40, n_gen=15, n_refine=2)


@pytest.fixture(scope="module")
def dask_engine():
    engine = DaskEngine(n_workers=2)
    yield engine
    engine.close()


# ---------------------------------------------------------------------------
# Problem: transforms and validation


def test_transforms_round_trip_and_map_to_the_documented_coordinates():
    p = Problem(
        ("g", "k", "t"), [0.1, 0.0, -1.0], [20.0, 20.0, 2.0], transforms=("log", "log1p", "linear"), objective=sphere_xy
    )
    zl, zu = p.search_bounds
    np.testing.assert_allclose(zl, [math.log(0.1), 0.0, -1.0], rtol=0, atol=0)
    np.testing.assert_allclose(zu, [math.log(20.0), math.log(21.0), 2.0], rtol=1e-15)
    for values in ({"g": 0.1, "k": 0.0, "t": -1.0}, {"g": 20.0, "k": 20.0, "t": 2.0}, {"g": 2.0, "k": 5.0, "t": 0.5}):
        z = p.to_search(values)
        np.testing.assert_allclose(z, [math.log(values["g"]), math.log1p(values["k"]), values["t"]], rtol=1e-15)
        back = p.from_search(z)
        assert back.keys() == values.keys()
        for name in values:
            assert back[name] == pytest.approx(values[name], rel=1e-14, abs=1e-300)
    assert p.from_search(zl)["k"] == 0.0  # log1p keeps its zero lower bound exactly
    # physical values never leave the bounds, even for z outside the box
    assert p.from_search(zl - 1.0) == {"g": 0.1, "k": 0.0, "t": -1.0}
    assert p.to_search([2.0, 5.0, 0.5]).tolist() == p.to_search({"g": 2.0, "k": 5.0, "t": 0.5}).tolist()


@settings(max_examples=60, deadline=None)
@given(u=st.lists(st.floats(0.0, 1.0), min_size=3, max_size=3))
def test_round_trip_anywhere_in_the_box(u):
    p = Problem(
        ("g", "k", "t"),
        [1e-3, 0.0, -1.0],
        [50.0, 20.0, 2.0],
        transforms={"g": "log", "k": "log1p"},
        objective=sphere_xy,
    )
    assert p.transforms == ("log", "log1p", "linear")
    zl, zu = p.search_bounds
    z = zl + (zu - zl) * np.array(u)
    x = p.from_search(z)
    np.testing.assert_allclose(p.to_search(x), z, rtol=1e-12, atol=1e-12)
    for name, (lo, hi) in p.bounds.items():
        assert lo <= x[name] <= hi


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(lower=[1.0, 0.0], upper=[1.0, 1.0]), "lower < upper"),
        (dict(lower=[2.0, 0.0], upper=[1.0, 1.0]), "lower < upper"),
        (dict(lower=[0.0, 0.0], upper=[1.0, 1.0], transforms=("log", "linear")), "> 0 for a 'log'"),
        (dict(lower=[-1.0, 0.0], upper=[1.0, 1.0], transforms=("log1p", "linear")), "> -1 for a 'log1p'"),
        (dict(lower=[0.1, 0.0], upper=[1.0, 1.0], transforms=("sqrt", "linear")), "unknown transform"),
        (dict(lower=[0.1, 0.0], upper=[1.0, 1.0], transforms=("log",)), "one entry per variable"),
        (dict(lower=[0.1, 0.0], upper=[1.0, 1.0], transforms={"z": "log"}), "unknown variable 'z'"),
        (dict(lower=[0.1], upper=[1.0, 1.0]), "one value per variable"),
        (dict(lower=[0.1, -np.inf], upper=[1.0, 1.0]), "finite"),
        (dict(lower=[0.1, 0.0], upper=[1.0, 1.0], objective=3.0), "callable"),
        (dict(lower=[0.1, 0.0], upper=[1.0, 1.0], penalty=float("inf")), "penalty"),
    ],
)
def test_problem_validation(kwargs, match):
    kwargs = {"objective": sphere_xy, **kwargs}
    with pytest.raises(ParameterError, match=match) as info:
        Problem(("x", "y"), **kwargs)
    assert "\n" not in str(info.value)


def test_names_and_values_validation():
    for names, match in ((("x", "x"), "twice"), ((), "at least one"), ("xy", "sequence")):
        with pytest.raises(ParameterError, match=match):
            Problem(names, [0.0] * len(names), [1.0] * len(names), objective=sphere_xy)
    p = Problem(("x", "y"), [0.0, 0.0], [1.0, 1.0], objective=sphere_xy)
    with pytest.raises(ParameterError, match="no value for 'y'"):
        p.to_search({"x": 0.5})
    with pytest.raises(ParameterError, match="unknown variable 'w'"):
        p.to_search({"x": 0.5, "y": 0.5, "w": 1.0})
    with pytest.raises(ParameterError, match="outside its bounds"):
        p.to_search({"x": 1.5, "y": 0.5})
    with pytest.raises(ParameterError, match="length 2"):
        p.from_search([0.1, 0.2, 0.3])


def test_from_params_takes_transforms_and_bounds_from_the_metadata():
    p = Problem.from_params(("c_a", "k_r", "t_s", "W"), objective=sphere_xy)
    assert p.names == ("c_a", "k_r", "t_s", "W")
    assert p.transforms == ("log", "log1p", "linear", "log")
    defaults = default_bounds()
    assert p.bounds == {n: defaults[n] for n in p.names}
    zl, zu = p.search_bounds
    np.testing.assert_allclose(zl, [math.log(0.1), 0.0, -1.0, math.log(1e-3)], rtol=1e-15)
    np.testing.assert_allclose(zu, [math.log(20.0), math.log(21.0), 2.0, math.log(50.0)], rtol=1e-15)
    # overrides; bounds of identified parameters that are not free are ignored
    q = Problem.from_params(["c_a"], bounds={"c_a": (0.5, 5.0), "q_e": (1.0, 10.0)}, objective=sphere_xy)
    assert q.bounds == {"c_a": (0.5, 5.0)}


@pytest.mark.parametrize(
    "free, bounds, match",
    [
        (["c_aa"], None, "unknown parameter 'c_aa'"),
        (["m"], None, "not an identified parameter"),
        (["c_a"], {"m": (1.0, 2.0)}, "not an identified parameter"),
        (["c_a"], {"c_a": (0.0, 5.0)}, "lower bound of 'c_a' is outside its physical range"),
        (["c_a"], {"c_a": (-1.0, 5.0)}, "lower bound of 'c_a' is outside its physical range"),
        (["k_r"], {"k_r": (-0.5, 5.0)}, "lower bound of 'k_r' is outside its physical range"),
        (["t_s"], {"t_s": (1.0, 0.5)}, "lower < upper"),
        (["c_a"], {"c_a": (1.0, float("nan"))}, "finite"),
        (["c_a"], {"c_a": 3.0}, "pair"),
        (["c_a", "c_a"], None, "twice"),
        ("c_a", None, "sequence"),
    ],
)
def test_from_params_validation(free, bounds, match):
    with pytest.raises(ParameterError, match=match) as info:
        Problem.from_params(free, bounds=bounds, objective=sphere_xy)
    assert "\n" not in str(info.value)


# ---------------------------------------------------------------------------
# Problem: penalties


def test_infeasible_points_get_a_finite_counted_penalty():
    p = Problem(("x", "y"), [-3.0, -3.0], [3.0, 3.0], objective=PatchySphere(), penalty=1e3)
    assert p.evaluate([1.0, 0.5]) == 0.0
    assert p.evaluate([2.9, 0.0]) == 1e3  # raises UnstableClosedLoop
    assert p.evaluate([0.0, -2.0]) == 1e3  # returns NaN
    assert (p.n_evaluations, p.n_penalised) == (3, 2)
    assert p.penalty_reasons == {"UnstableClosedLoop": 1, "non-finite": 1}
    values, penalised = p.evaluate_many(
        [[1.0, 0.5], [2.9, 0.0], [0.0, 0.5]], map_fn=SerialEngine().map, return_penalised=True
    )
    assert values.tolist() == [0.0, 1e3, 1.0]
    assert penalised.tolist() == [False, True, False]
    assert (p.n_evaluations, p.n_penalised) == (6, 3)


def test_arithmetic_errors_are_penalised_and_bugs_are_not():
    def divide(values):
        return 1.0 / values["x"]

    p = Problem(("x",), [0.0], [1.0], objective=divide)
    assert p.evaluate([0.0]) == DEFAULT_PENALTY
    assert p.penalty_reasons == {"ZeroDivisionError": 1}
    bug = Problem(("x",), [0.0], [1.0], objective=broken_objective)
    with pytest.raises(KeyError):
        bug.evaluate([0.5])
    inf = Problem(("x",), [0.0], [1.0], objective=lambda values: -math.inf)
    assert inf.evaluate([0.5]) == DEFAULT_PENALTY


# ---------------------------------------------------------------------------
# settings


def test_config_defaults_match_run_ga_and_refine_sqp_signatures():
    cfg = OptimizerConfig()
    ga = inspect.signature(run_ga).parameters
    for name in ("pop_size", "n_gen", "cx_prob", "mut_prob", "mut_indpb", "eta_cx", "eta_mut", "n_elite", "tournsize"):
        assert ga[name].default == getattr(cfg, name), name
    sqp = inspect.signature(refine_sqp).parameters
    assert (sqp["max_iter"].default, sqp["ftol"].default, sqp["fd_step"].default) == (
        cfg.sqp_max_iter,
        cfg.sqp_ftol,
        cfg.fd_step,
    )
    assert cfg.pop_size == 100  # the paper's 100 random starting points
    assert OptimizerConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"pop_size": 1}, "pop_size"),
        ({"pop_size": 10.0}, "pop_size"),
        ({"n_gen": -1}, "n_gen"),
        ({"cx_prob": 1.5}, "cx_prob"),
        ({"mut_indpb": 0.0}, "mut_indpb"),
        ({"eta_cx": -1.0}, "eta_cx"),
        ({"n_elite": 100}, "n_elite"),
        ({"fd_step": 0.0}, "fd_step"),
        ({"sqp_ftol": float("nan")}, "sqp_ftol"),
        ({"popsize": 10}, "unknown optimizer setting 'popsize'"),
    ],
)
def test_config_validation(changes, match):
    with pytest.raises(ParameterError, match=match):
        OptimizerConfig().replace(**changes)


def test_seed_and_problem_validation():
    p = rosen_problem()
    for seed in (-1, 1.5, None, True):
        with pytest.raises(ParameterError, match="seed"):
            minimize(p, seed=seed, config=QUICK)
    with pytest.raises(ParameterError, match="problem"):
        run_ga(rosenbrock_shifted, seed=0)


# ---------------------------------------------------------------------------
# recovery of known optima


def test_recovers_shifted_rosenbrock_in_4_dims():
    p = rosen_problem()
    result = minimize(p, seed=1, config=OptimizerConfig(pop_size=60, n_gen=30, sqp_ftol=1e-12))
    # max error over 20 seeds was 1e-7 (1e-12 the objective's precision goal)
    np.testing.assert_allclose(result.z, ROSEN_OPTIMUM, rtol=0, atol=1e-6)
    assert result.fun < 1e-12
    assert result.source.startswith("sqp")
    assert result.fun <= result.ga_best["fun"]
    assert all(s["success"] for s in result.sqp)
    assert result.n_evaluations == p.n_evaluations and result.n_penalised == 0


def test_recovers_multimodal_rastrigin_with_log_and_log1p_variables():
    p = rastrigin_problem()
    result = minimize(p, seed=3, config=OptimizerConfig(pop_size=100, n_gen=40, sqp_ftol=1e-12))
    # the GA found the global basin for each of 20 seeds tried; max error then 3e-7
    for name, value in RASTRIGIN_OPTIMUM.items():
        assert result.x[name] == pytest.approx(value, rel=1e-6), name
    assert result.fun < 1e-10


def test_penalised_regions_still_give_a_finite_optimum():
    p = patchy_problem()
    result = minimize(p, seed=5, config=QUICK)
    assert math.isfinite(result.fun)
    assert result.x["x"] == pytest.approx(1.0, abs=1e-6)
    assert result.x["y"] == pytest.approx(0.5, abs=1e-6)
    assert result.n_penalised > 0
    assert set(result.penalty_reasons) == {"UnstableClosedLoop", "non-finite"}
    assert sum(result.penalty_reasons.values()) == result.n_penalised
    assert sum(rec["n_penalised"] for rec in result.logbook) <= result.n_penalised
    assert all(math.isfinite(rec["max"]) for rec in result.logbook)


def test_a_wholly_infeasible_box_is_refused():
    p = Problem(("x",), [0.0], [1.0], objective=always_unstable)
    with pytest.raises(ParameterError, match="every one of the 40 initial points was penalised"):
        minimize(p, seed=0, config=QUICK)


def test_fd_gradient_does_not_difference_across_a_penalty():
    p = patchy_problem()  # x > 2.5 is infeasible
    obj = _CachedObjective(p, SerialEngine(), 1e-6)
    h = obj.h[0]
    z = np.array([2.5 - h / 2, 0.0])  # the +h neighbour in x is infeasible
    grad = obj.jac(z)
    np.testing.assert_allclose(grad, [2 * (z[0] - 1.0), 2 * (0.0 - 0.5)], rtol=1e-5)
    at_bound = obj.jac(np.array([-3.0, 3.0]))  # one-sided at the box edges
    np.testing.assert_allclose(at_bound, [2 * (-3.0 - 1.0), 2 * (3.0 - 0.5)], rtol=1e-5)
    n_before = p.n_evaluations
    obj.fun(np.array([-3.0, 3.0]))  # cached by the gradient's batch
    assert p.n_evaluations == n_before


def test_initial_points_enter_the_population():
    p = rosen_problem()
    ga = run_ga(p, seed=0, pop_size=20, n_gen=0, initial={k: float(v) for k, v in zip(ROSEN_NAMES, ROSEN_OPTIMUM)})
    assert ga.fun == pytest.approx(0.0, abs=1e-25)
    np.testing.assert_allclose(ga.z, ROSEN_OPTIMUM, rtol=1e-15)
    assert [rec["gen"] for rec in ga.logbook] == [0]
    with pytest.raises(ParameterError, match="outside its bounds"):
        run_ga(p, seed=0, pop_size=20, n_gen=0, initial={k: 100.0 for k in ROSEN_NAMES})


def test_logbook_and_progress_events():
    events = []
    p = rosen_problem()
    result = minimize(p, seed=2, config=QUICK, progress=events.append)
    assert [rec["gen"] for rec in result.logbook] == list(range(QUICK.n_gen + 1))
    assert result.logbook[0]["nevals"] == QUICK.pop_size
    assert all(rec["nevals"] <= QUICK.pop_size - QUICK.n_elite for rec in result.logbook[1:])
    assert all(rec["min"] <= rec["median"] <= rec["max"] for rec in result.logbook)
    mins = [rec["min"] for rec in result.logbook]
    assert mins == sorted(mins, reverse=True)  # elitism: the best never gets worse
    assert [e["gen"] for e in events if e["stage"] == "ga"] == list(range(QUICK.n_gen + 1))
    assert [e["start"] for e in events if e["stage"] == "sqp"] == list(range(QUICK.n_refine))
    assert (
        sum(rec["nevals"] for rec in result.logbook) + sum(s["n_evaluations"] for s in result.sqp)
        == result.n_evaluations
    )


# ---------------------------------------------------------------------------
# determinism, global state, serialisation


def test_same_seed_same_result_and_different_seed_different_trajectory():
    a = minimize(patchy_problem(), seed=11, config=QUICK)
    b = minimize(patchy_problem(), seed=11, config=QUICK)
    assert a == b
    assert a.to_dict() == b.to_dict()
    c = minimize(patchy_problem(), seed=12, config=QUICK)
    assert c.logbook != a.logbook
    assert c.ga_best != a.ga_best


def test_serial_and_dask_engines_give_identical_results(dask_engine):
    serial = minimize(rastrigin_problem(), seed=4, config=QUICK, engine=SerialEngine())
    parallel = minimize(rastrigin_problem(), seed=4, config=QUICK, engine=dask_engine)
    assert parallel.to_dict() == serial.to_dict()
    patchy = minimize(patchy_problem(), seed=4, config=QUICK, engine=dask_engine)
    assert patchy == minimize(patchy_problem(), seed=4, config=QUICK)


def test_runs_leave_deap_creator_and_global_random_state_alone():
    creator_before = set(vars(deap.creator))
    random.seed(1234)
    random_before = random.getstate()
    numpy_before = np.random.get_state()[1].copy()
    minimize(patchy_problem(), seed=0, config=QUICK)
    assert set(vars(deap.creator)) == creator_before
    assert random.getstate() == random_before
    np.testing.assert_array_equal(np.random.get_state()[1], numpy_before)


def test_objective_drawing_from_global_random_does_not_perturb_the_ga():
    plain = minimize(patchy_problem(), seed=7, config=QUICK)
    noisy = minimize(Problem(("x", "y"), [-3.0, -3.0], [3.0, 3.0], objective=sphere_using_random), seed=7, config=QUICK)
    assert noisy == plain


def test_fit_result_json_round_trip():
    result = minimize(patchy_problem(), seed=3, config=QUICK, initial=[{"x": 0.0, "y": 0.0}])
    text = json.dumps(result.to_dict())
    back = FitResult.from_dict(json.loads(text))
    assert back == result
    assert back.bounds == {"x": (-3.0, 3.0), "y": (-3.0, 3.0)}
    assert back.settings["initial"] == [{"x": 0.0, "y": 0.0}]
    assert back.settings["pop_size"] == QUICK.pop_size
    assert len(result.sqp_results) == QUICK.n_refine  # raw OptimizeResults kept, not serialised
    data = result.to_dict()
    data["extra"] = 1
    with pytest.raises(ParameterError, match="unknown field 'extra'"):
        FitResult.from_dict(data)
    del data["extra"], data["fun"]
    with pytest.raises(ParameterError, match="missing field 'fun'"):
        FitResult.from_dict(data)
    assert {f.name for f in dataclasses.fields(FitResult)} - set(result.to_dict()) == {"sqp_results"}


def test_without_refinement_the_ga_best_is_the_result():
    result = minimize(patchy_problem(), seed=1, config=QUICK, n_refine=0, n_gen=5)
    assert result.sqp == [] and result.source == "ga"
    assert result.fun == result.ga_best["fun"] and result.x == result.ga_best["x"]
    assert result.settings["n_refine"] == 0 and len(result.logbook) == 6


# least-squares refinement (used by the lane-change identification)


class _ShiftedRosenbrockResiduals:
    """Rosenbrock as residuals: r = (10 (x2 - x1^2), 1 - x1), minimum at (1, 1) (reference: its definition)."""

    def residuals(self, v):
        return np.array([10.0 * (v["x2"] - v["x1"] ** 2), 1.0 - v["x1"]])

    def __call__(self, v):
        r = self.residuals(v)
        return float(r @ r)


def test_least_squares_refinement_finds_the_rosenbrock_valley_minimum():
    from identification.engine.optimize import refine_least_squares

    f = _ShiftedRosenbrockResiduals()
    p = Problem(["x1", "x2"], [-2.0, -1.0], [2.0, 3.0], objective=f)
    (res,) = refine_least_squares(p, [p.to_search({"x1": -1.2, "x2": 1.0})], residuals=f.residuals)
    np.testing.assert_allclose(p.from_search(res.x)["x1"], 1.0, atol=1e-9)
    np.testing.assert_allclose(p.from_search(res.x)["x2"], 1.0, atol=1e-9)
    assert res.fun < 1e-18 and res.success


def test_least_squares_refinement_respects_the_box_and_rejects_non_finite_steps():
    from identification.engine.optimize import refine_least_squares

    class Res:
        def residuals(self, v):
            # NaN beyond x1 = 1.5 (an "unstable" region); constrained minimum on the bound x2 = 0.5
            if v["x1"] > 1.5:
                return np.array([np.nan, np.nan])
            return np.array([v["x1"] - 1.0, v["x2"] - 0.0])

        def __call__(self, v):
            r = self.residuals(v)
            return float(r @ r)

    f = Res()
    p = Problem(["x1", "x2"], [-2.0, 0.5], [2.0, 3.0], objective=f)
    (res,) = refine_least_squares(p, [p.to_search({"x1": 1.4, "x2": 2.0})], residuals=f.residuals)
    v = p.from_search(res.x)
    assert v["x1"] == pytest.approx(1.0, abs=1e-8) and v["x2"] == pytest.approx(0.5, abs=1e-12)


def test_the_stencil_is_evaluated_by_the_objective_prepared_at_its_centre(dask_engine):
    # refine_sqp's central differences around z use problem.near_objective(z): every stencil point is
    # evaluated by the objective started at the centre, the centre and line-search points by the plain one
    problem = Problem(("x", "y"), [-3.0, -3.0], [3.0, 3.0], objective=WarmStartSphere())
    NEAR_CALLS.clear()
    serial = refine_sqp(problem, [problem.to_search({"x": -2.0, "y": 2.0})], max_iter=20)[0]
    near = [c for c in NEAR_CALLS if c[0] == "near"]
    plain = [c for c in NEAR_CALLS if c[0] == "plain"]
    assert len(near) >= 4 and plain  # up to 2 n = 4 new stencil points per gradient (fewer at a bound)
    centres = {tuple(sorted(c[2].items())) for c in near}
    assert centres <= {tuple(sorted(c[1].items())) for c in plain}  # every start is an evaluated centre
    for _kind, values, start in near:
        assert sum(values[k] != start[k] for k in ("x", "y")) == 1  # one coordinate moved
    assert serial.x == pytest.approx(problem.to_search({"x": 1.0, "y": 0.5}), abs=1e-6)
    # the starts depend only on the centre: the same numbers on two Dask workers
    parallel = refine_sqp(problem, [problem.to_search({"x": -2.0, "y": 2.0})], max_iter=20, engine=dask_engine)[0]
    np.testing.assert_array_equal(parallel.x, serial.x)
    assert parallel.fun == serial.fun and parallel.nit == serial.nit
    # an objective without near(): the stencil as before, and evaluate_many(objective=...) counts here
    assert Problem(("x", "y"), [-3.0, -3.0], [3.0, 3.0], objective=sphere_xy).near_objective(np.zeros(2)) is None
    before = problem.n_evaluations
    values = problem.evaluate_many(np.zeros((3, 2)), objective=WarmStartSphere(start={"x": 0.0, "y": 0.0}))
    assert problem.n_evaluations == before + 3 and values.shape == (3,)


class ScreenedSphere:
    """(x - 1)^2 + (y - 0.5)^2, with a screening version offset by exactly 1 (so its values are recognisable)."""

    def __init__(self, offset=0.0):
        self.offset = offset

    def __call__(self, values):
        return (values["x"] - 1.0) ** 2 + (values["y"] - 0.5) ** 2 + self.offset

    def screening(self):
        return ScreenedSphere(offset=self.offset + 1.0)


def test_ga_ranks_by_the_screening_objective_and_reports_its_own_value():
    # run_ga evaluates the population with Problem.screening_objective() (the SNR objective's looser fixed
    # points), and the best point once more with the problem's own objective for GAResult.fun
    problem = Problem(["x", "y"], [-2.0, -2.0], [3.0, 3.0], objective=ScreenedSphere())
    res = run_ga(problem, seed=5, pop_size=12, n_gen=4)
    own = ScreenedSphere()(problem.from_search(res.z))
    assert res.fun == own
    assert res.hall_of_fame[0][1] == pytest.approx(own + 1.0, abs=1e-12)
    assert np.all(res.fitness >= 1.0)
    assert res.n_evaluations == problem.n_evaluations  # the extra evaluation is counted
    # without a screening objective nothing changes: fun is the population's own best value
    plain = Problem(["x", "y"], [-2.0, -2.0], [3.0, 3.0], objective=PatchySphere())
    assert plain.screening_objective() is None
    res = run_ga(plain, seed=5, pop_size=12, n_gen=4)
    assert res.fun == res.hall_of_fame[0][1]
