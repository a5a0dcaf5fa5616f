"""The polish: the reported estimate is the criterion's minimum (identification.fit.uncertainty.polish).

References: the least-squares fit of y = a exp(-b t) is separable (for a given b the best a is
linear least squares in closed form), so its minimum is found independently of the polish by a
bounded scalar search over b (Golub and Pereyra, "The differentiation of pseudo-inverses and
nonlinear least squares problems whose variables separate", SIAM J. Numer. Anal. 10, 1973).
The local-minimum check on a fit uses the profile intervals' own tolerance: a point lower than
the estimate by more than PROFILE_RTOL times a parameter's profile threshold counts as a lower
minimum (identification.fit.uncertainty.profile_interval).
"""

import itertools
import math

import numpy as np
import pytest
import scipy.optimize

from identification import criterion_thresholds, identify, polish, profile
from identification.engine.problem import Problem
from identification.fit.checkpoint import RestoredNoiseModel
from identification.fit.objective import TrialTarget
from identification.fit.procedure import local_problem
from identification.fit.uncertainty import PROFILE_RTOL, Polish


class _Target:
    def __init__(self, n):
        self.window = (0, n)
        self.noise_model = None
        self.innovation_variance = 1.0

    def weight(self, x):
        return np.asarray(x, float)


class _Decay:
    """Objective interface of PredictionError for y = a exp(-b t) + noise (None where b is 'unstable')."""

    def __init__(self, t, y, *, unstable_above=math.inf):
        self.t, self.y = t, y
        self.targets = (_Target(len(t)),)
        self.unstable_above = unstable_above

    def residuals(self, values):
        if values["b"] > self.unstable_above:
            return None
        r = values["a"] * np.exp(-values["b"] * self.t) - self.y
        return [r / math.sqrt(len(r))]

    def __call__(self, values):
        res = self.residuals(values)
        return math.inf if res is None else float(res[0] @ res[0])


def _decay():
    rng = np.random.default_rng(8)
    t = np.linspace(0.0, 4.0, 80)
    return t, 1.0 * np.exp(-0.8 * t) + 0.1 * rng.standard_normal(len(t))


def _separable_minimum(t, y):
    def best_a(b):
        e = np.exp(-b * t)
        return float(e @ y / (e @ e))

    def sse(b):
        a = best_a(b)
        r = a * np.exp(-b * t) - y
        return float(r @ r) / len(t)

    sol = scipy.optimize.minimize_scalar(sse, bounds=(0.05, 5.0), method="bounded", options={"xatol": 1e-12})
    return {"a": best_a(sol.x), "b": float(sol.x)}, sol.fun


def test_polish_reaches_the_separable_least_squares_minimum():
    t, y = _decay()
    obj = _Decay(t, y)
    problem = Problem(["a", "b"], [0.01, 0.05], [10.0, 5.0], transforms=["log", "log"], objective=obj)
    ref, fun_ref = _separable_minimum(t, y)
    pol = polish(obj, problem, {"a": 2.0, "b": 2.0})
    assert pol.moved and pol.fun < pol.fun_start
    assert pol.values["a"] == pytest.approx(ref["a"], rel=1e-6)
    assert pol.values["b"] == pytest.approx(ref["b"], rel=1e-6)
    assert pol.fun == pytest.approx(fun_ref, rel=1e-9)
    assert pol.start == {"a": 2.0, "b": 2.0} and pol.n_evaluations > 1
    # JSON round trip
    assert Polish.from_dict(pol.to_dict()) == pol
    # from the minimum there is nothing to gain: the values stay put
    again = polish(obj, problem, pol.values)
    assert again.fun <= pol.fun * (1 + 1e-12)
    for n in ("a", "b"):
        assert again.values[n] == pytest.approx(pol.values[n], rel=1e-7)


def test_polish_refuses_a_start_where_the_criterion_is_not_finite():
    t, y = _decay()
    problem = Problem(["a", "b"], [0.01, 0.05], [10.0, 5.0], transforms=["log", "log"], objective=len)
    with pytest.raises(ArithmeticError, match="not finite at the start"):
        polish(_Decay(t, y, unstable_above=1.0), problem, {"a": 1.0, "b": 2.0})


def _lowest_move(objective, problem, values, *, sizes=(1e-3, 1e-2)):
    """The largest drop of the criterion over coordinate and pair moves in search coordinates, and the move."""
    z0 = np.asarray(problem.to_search(values), float)
    lo, hi = (np.asarray(b, float) for b in problem.search_bounds)

    def crit(z):
        res = objective.residuals(problem.from_search(np.clip(z, lo, hi)))
        return math.inf if res is None else float(sum(r @ r for r in res))

    s0 = crit(z0)
    n = len(z0)
    moves = [(i,) for i in range(n)] + list(itertools.combinations(range(n), 2))
    best = (-math.inf, None)
    for idx in moves:
        for h in sizes:
            for signs in itertools.product((-1.0, 1.0), repeat=len(idx)):
                z = z0.copy()
                for i, sgn in zip(idx, signs):
                    z[i] += sgn * h
                drop = s0 - crit(z)
                if drop > best[0]:
                    best = (drop, [(problem.names[i], sgn * h) for i, sgn in zip(idx, signs)])
    return best


@pytest.fixture(scope="module")
def polished_fit(default_short_records):
    # the ci profile with step 1 only (a short SQP: its end is not the minimum), the polish given
    # the default budget so it converges; 120 s records of trials 1-3 of the default driver
    recs = default_short_records
    cfg = profile("ci").replace(steps=(1,), per_trial=False, polish_max_nfev=50)
    res = identify(recs, config=cfg, seed=2, driver="x")
    # the fit's criterion, rebuilt from its records and its Box-Jenkins noise models
    targets = [
        TrialTarget.from_record(
            recs[n], noise_model=RestoredNoiseModel(res.box_jenkins[n]), f_c=res.config["cutoff"][str(n)]
        )
        for n in (1, 2, 3)
    ]
    return res, targets, cfg


@pytest.mark.slow
def test_the_reported_estimate_is_a_local_minimum_and_the_unpolished_one_is_not(polished_fit):
    res, targets, cfg = polished_fit
    [pol] = res.polish
    free = list(pol["names"])
    assert pol["fun"] < pol["fun_start"]
    assert {n: getattr(res.params, n) for n in free} == pol["values"]
    assert "the step-1 optimum was polished" in res.flags["polish"]
    objective, problem = local_problem(targets, res.params, free, cfg)
    assert objective(pol["values"]) == pytest.approx(pol["fun"], rel=1e-9)  # the same criterion as the fit's
    thresholds = criterion_thresholds(objective, problem, pol["values"])
    tol = PROFILE_RTOL * min(v for v in thresholds.values() if math.isfinite(v))
    drop, move = _lowest_move(objective, problem, pol["values"])
    assert drop <= tol, f"the move {move} lowers the criterion by {drop:.3g} (> {tol:.3g})"
    # the check has teeth: the step-1 optimum the polish started from fails it
    drop0, move0 = _lowest_move(objective, problem, pol["start"])
    assert drop0 > tol, f"the best move from the unpolished point lowers the criterion by only {drop0:.3g}"


def test_a_profile_minimum_clearly_below_the_estimate_is_where_the_fit_moves():
    # identify polishes again from the optimum of the profile interval whose minimum lies lowest, when it
    # lies below the estimate by more than the profile's tolerance (PROFILE_RTOL of its threshold)
    from identification.fit.procedure import _lower_profile_point

    def iv(drop, optimum):
        return {"drop": drop, "threshold": 2.0, "optimum": optimum}

    assert _lower_profile_point({"a": iv(0.9 * PROFILE_RTOL * 2.0, {"x": 1.0})}) is None
    profiles = {"a": iv(0.2, {"x": 1.0}), "b": iv(0.5, {"x": 2.0}), "c": {"name": "c", "error": "not computed"}}
    assert _lower_profile_point(profiles) == {"x": 2.0}
