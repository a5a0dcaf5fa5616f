"""The optimisation engine: a seeded genetic algorithm (DEAP), then SQP refinement (SciPy).

This is the one optimiser of the toolkit, shared by the driver
identification and later models; it knows only a :class:`~identification.engine.problem.Problem`
(a search box, transforms and an objective) and an
:class:`~identification.engine.parallel.Engine` (a parallel map).

- :func:`run_ga`: a real-coded GA in the search box — the initial
  population uniform in the box (the paper's 100 random starting points
  [1]_), tournament selection, bounded simulated-binary crossover and
  polynomial mutation [2]_, elitism; each generation's new individuals
  evaluated in one batch through ``engine.map``.
- :func:`refine_sqp`: SciPy's SLSQP with bounds from each of the best few GA
  individuals, with central finite-difference gradients evaluated in one
  batch of ``2 n`` points through ``engine.map``.
- :func:`minimize`: both, returning a JSON-serialisable :class:`FitResult`.
- :func:`refine_least_squares`: for objectives that are a sum of squared
  residuals, SciPy's trust-region-reflective least squares in the search
  box (Gauss-Newton steps with scaling from the Jacobian); far better than
  SLSQP in narrow curved valleys (the lane-change McRuer model, whose poles
  lie within 1e-3 of z = 1).

Seeding
-------
DEAP's operators draw from the module-level functions of Python's
``random`` (``random.random()``, ``random.choice``), so a private
``random.Random`` cannot be handed to them.  :func:`run_ga` gives them a
private stream anyway: around each generation's selection and variation it
swaps the state of the global generator in (``random.setstate``), runs the
DEAP operators, takes the advanced state back and restores the caller's
state.  Consequences: a run leaves the caller's ``random`` state exactly as
it was; an objective that itself uses ``random`` (evaluated outside those
blocks) cannot perturb the GA, so a serial run and a run on N workers see
the same stream; the swap is not protected against *other threads* drawing
from ``random`` during the (short) variation step.  The initial population
comes from ``numpy.random.default_rng(SeedSequence([seed, 0]))``; the DEAP
stream is seeded from ``SeedSequence([seed, 1])``.  Same seed, same problem,
same settings: identical logbook and result on any number of workers (on one
platform: evolutionary algorithms amplify last-bit differences between
platform math libraries).

Penalties
---------
An infeasible point (see :class:`~identification.engine.problem.Problem`) has the
finite objective value ``problem.penalty``; the GA simply ranks it last.  In
a finite-difference stencil, a penalised neighbour is not differenced
across: the gradient component falls back to the one-sided difference on
the feasible side, or 0 if both sides are infeasible.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, section 4.
.. [2] K. Deb and R. B. Agrawal, "Simulated binary crossover for continuous
   search space", Complex Systems 9(2), 115-148, 1995; K. Deb and M.
   Goyal, "A combined genetic adaptive search (GeneAS) for engineering
   design", Computer Science and Informatics 26(4), 30-45, 1996.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import scipy.optimize
from deap import base, tools

from identification.engine.parallel import SerialEngine
from identification.engine.problem import Problem
from steerfeel import ParameterError

__all__ = ["OptimizerConfig", "GAResult", "FitResult", "run_ga", "refine_sqp", "refine_least_squares", "minimize"]

_STREAM_POPULATION = 0
_STREAM_DEAP = 1
_LOG_FIELDS = ("gen", "nevals", "min", "median", "max", "n_penalised")


# ---------------------------------------------------------------------------
# settings


def _is_int(value):
    return not isinstance(value, bool) and isinstance(value, (int, np.integer))


def _is_real(value):
    return (
        not isinstance(value, bool)
        and isinstance(value, (int, float, np.integer, np.floating))
        and math.isfinite(float(value))
    )


@dataclass(frozen=True)
class OptimizerConfig:
    """Settings of :func:`minimize` (GA, then SQP), with their defaults.

    Higher-level profiles (``paper``, ``quick``, ``ci``) are named instances
    of this class.  Invalid values raise :class:`~steerfeel.errors.ParameterError`.
    """

    pop_size: int = 100
    """GA population size; also the number of random starting points (100 in [1]_)."""
    n_gen: int = 50
    """Generations after the initial population (0: the initial population only)."""
    cx_prob: float = 0.9
    """Probability that a pair of offspring is crossed (SBX)."""
    mut_prob: float = 1.0
    """Probability that an offspring goes through polynomial mutation."""
    mut_indpb: float | None = None
    """Per-variable mutation probability; None: ``1 / n_var``."""
    eta_cx: float = 15.0
    """Crowding degree of the SBX crossover (larger: children nearer their parents)."""
    eta_mut: float = 20.0
    """Crowding degree of the polynomial mutation."""
    n_elite: int = 2
    """Best individuals carried unchanged into the next generation."""
    tournsize: int = 3
    """Tournament size of the selection."""
    n_refine: int = 3
    """SQP starts: the best distinct individuals of the GA (0: no refinement)."""
    sqp_max_iter: int = 100
    """Maximum SLSQP iterations per start."""
    sqp_ftol: float = 1e-10
    """SLSQP's precision goal on the objective value."""
    fd_step: float = 1e-6
    """Finite-difference step per search coordinate, relative to the box width in z."""

    def __post_init__(self):
        def need(ok, name, what):
            if not ok:
                raise ParameterError(f"{name}: expected {what}, got {getattr(self, name)!r}")

        for name, low in (
            ("pop_size", 2),
            ("n_gen", 0),
            ("n_elite", 0),
            ("tournsize", 1),
            ("n_refine", 0),
            ("sqp_max_iter", 1),
        ):
            v = getattr(self, name)
            need(_is_int(v) and v >= low, name, f"a whole number >= {low}")
            object.__setattr__(self, name, int(v))
        for name in ("cx_prob", "mut_prob"):
            v = getattr(self, name)
            need(_is_real(v) and 0.0 <= v <= 1.0, name, "a probability in [0, 1]")
            object.__setattr__(self, name, float(v))
        if self.mut_indpb is not None:
            need(
                _is_real(self.mut_indpb) and 0.0 < self.mut_indpb <= 1.0, "mut_indpb", "None or a probability in (0, 1]"
            )
            object.__setattr__(self, "mut_indpb", float(self.mut_indpb))
        for name in ("eta_cx", "eta_mut"):
            v = getattr(self, name)
            need(_is_real(v) and v >= 0.0, name, "a number >= 0")
            object.__setattr__(self, name, float(v))
        need(_is_real(self.sqp_ftol) and self.sqp_ftol > 0.0, "sqp_ftol", "a number > 0")
        object.__setattr__(self, "sqp_ftol", float(self.sqp_ftol))
        need(_is_real(self.fd_step) and 0.0 < self.fd_step <= 0.1, "fd_step", "a number in (0, 0.1]")
        object.__setattr__(self, "fd_step", float(self.fd_step))
        if self.n_elite >= self.pop_size:
            raise ParameterError(f"n_elite: expected fewer elite than pop_size ({self.pop_size}), got {self.n_elite}")

    def replace(self, **changes) -> OptimizerConfig:
        """A copy with some settings changed (unknown names are refused)."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise ParameterError(f"unknown optimizer setting '{unknown[0]}'")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """The settings as a JSON-serialisable dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping) -> OptimizerConfig:
        """Settings from a dict such as :meth:`to_dict` gives (missing keys: defaults)."""
        if not isinstance(data, Mapping):
            raise ParameterError(f"optimizer settings must be a table, got {data!r}")
        return cls().replace(**dict(data))


def _check_seed(seed):
    if not _is_int(seed) or seed < 0:
        raise ParameterError(f"seed: expected a non-negative integer, got {seed!r}")
    return int(seed)


def _check_problem(problem):
    if not isinstance(problem, Problem):
        raise ParameterError(f"problem: expected an identification.Problem, got {type(problem).__name__}")


def _initial_z(problem, initial):
    """Search vectors of user-given starting points (physical values)."""
    if initial is None:
        return []
    if isinstance(initial, Mapping):
        initial = [initial]
    return [problem.to_search(values) for values in initial]


# ---------------------------------------------------------------------------
# GA


def _deap_types():
    """Fitness and individual classes of one GA run.

    Made here, not through ``deap.creator``, whose classes are global state
    shared by every DEAP user in the process.
    """

    class FitnessMin(base.Fitness):
        weights = (-1.0,)

    class Individual(list):
        def __init__(self, iterable=()):
            super().__init__(iterable)
            self.fitness = FitnessMin()

    return FitnessMin, Individual


@contextlib.contextmanager
def _deap_random(rng: random.Random):
    """Let DEAP's operators (which call the global ``random``) draw from ``rng``.

    The caller's global state is restored on exit; ``rng`` is advanced by
    exactly the draws made inside the block.
    """
    saved = random.getstate()
    random.setstate(rng.getstate())
    try:
        yield
    finally:
        rng.setstate(random.getstate())
        random.setstate(saved)


def _python_seed(seed):
    state = np.random.SeedSequence([seed, _STREAM_DEAP]).generate_state(4, np.uint32)
    return int.from_bytes(state.astype("<u4").tobytes(), "little")


@dataclass
class GAResult:
    """Outcome of :func:`run_ga` (search-space vectors ``z``).

    Attributes
    ----------
    z : ndarray
        Best point found.
    fun : float
        Its objective value (by the problem's own objective, also where the
        generations ranked by a screening objective).
    population : ndarray, shape (pop_size, n_var)
        Final population.
    fitness : ndarray, shape (pop_size,)
        Its objective values (screening values where the problem has a
        screening objective, see :func:`run_ga`).
    hall_of_fame : list of (ndarray, float)
        The best distinct points ever evaluated, best first (values as
        ``fitness``).
    logbook : deap.tools.Logbook
        Per generation: ``gen``, ``nevals`` (new evaluations), ``min``,
        ``median``, ``max`` (over the population) and ``n_penalised`` (among
        the new evaluations).
    n_evaluations, n_penalised : int
        Objective evaluations of the run, and how many were penalised.
    """

    z: np.ndarray
    fun: float
    population: np.ndarray
    fitness: np.ndarray
    hall_of_fame: list
    logbook: tools.Logbook
    n_evaluations: int
    n_penalised: int


def run_ga(
    problem: Problem,
    *,
    seed: int,
    pop_size: int = 100,
    n_gen: int = 50,
    cx_prob: float = 0.9,
    mut_prob: float = 1.0,
    mut_indpb: float | None = None,
    eta_cx: float = 15.0,
    eta_mut: float = 20.0,
    n_elite: int = 2,
    tournsize: int = 3,
    hof_size: int = 10,
    initial=None,
    engine=None,
    progress=None,
) -> GAResult:
    """Minimise ``problem`` with a seeded real-coded genetic algorithm.

    Parameters
    ----------
    problem : Problem
        The objective and its search box.
    seed : int
        Non-negative seed of every random draw of the run (see the module
        notes on seeding).
    pop_size, n_gen, cx_prob, mut_prob, mut_indpb, eta_cx, eta_mut, n_elite, tournsize
        GA settings, as documented in :class:`OptimizerConfig`.
    hof_size : int, optional
        Size of the hall of fame (default 10).
    initial : mapping or sequence of mappings, optional
        Physical starting points that replace the first random individuals
        of the initial population (e.g. the result of a previous step).
    engine : Engine, optional
        Parallel map for the evaluations (default: :class:`SerialEngine`).
    progress : callable, optional
        Called after each generation with a dict: ``stage='ga'``, ``gen``,
        ``n_gen`` and the logbook record.

    Returns
    -------
    GAResult

    Notes
    -----
    The generations only rank points.  Where the problem offers a screening
    objective (:meth:`~identification.engine.problem.Problem.screening_objective`:
    the SNR objective with its fixed points solved to 1e-6 instead of
    1e-9), the population is evaluated with it, and the best point is then
    evaluated once more with the problem's own objective for ``fun``.

    Raises
    ------
    ParameterError
        For invalid settings, or if every point of the initial population
        was penalised (the objective or the bounds are wrong).
    """
    _check_problem(problem)
    cfg = OptimizerConfig(
        pop_size=pop_size,
        n_gen=n_gen,
        cx_prob=cx_prob,
        mut_prob=mut_prob,
        mut_indpb=mut_indpb,
        eta_cx=eta_cx,
        eta_mut=eta_mut,
        n_elite=n_elite,
        tournsize=tournsize,
    )
    seed = _check_seed(seed)
    if not _is_int(hof_size) or hof_size < 1:
        raise ParameterError(f"hof_size: expected a whole number >= 1, got {hof_size!r}")
    engine = SerialEngine() if engine is None else engine
    starts = _initial_z(problem, initial)
    if len(starts) > cfg.pop_size:
        raise ParameterError(f"initial: {len(starts)} starting points exceed the population size {cfg.pop_size}")

    _, Individual = _deap_types()
    zl, zu = problem.search_bounds
    screening = problem.screening_objective()
    n = problem.n_var
    indpb = 1.0 / n if cfg.mut_indpb is None else cfg.mut_indpb
    low, up = zl.tolist(), zu.tolist()  # DEAP wants Python sequences, not arrays
    toolbox = base.Toolbox()
    toolbox.register("mate", tools.cxSimulatedBinaryBounded, eta=cfg.eta_cx, low=low, up=up)
    toolbox.register("mutate", tools.mutPolynomialBounded, eta=cfg.eta_mut, low=low, up=up, indpb=indpb)
    toolbox.register("select", tools.selTournament, tournsize=cfg.tournsize)

    rng = np.random.default_rng(np.random.SeedSequence([seed, _STREAM_POPULATION]))
    Z0 = zl + (zu - zl) * rng.random((cfg.pop_size, n))
    for i, z in enumerate(starts):
        Z0[i] = z
    population = [Individual(float(v) for v in row) for row in Z0]
    py_rng = random.Random(_python_seed(seed))

    logbook = tools.Logbook()
    logbook.header = list(_LOG_FIELDS)
    hof = tools.HallOfFame(hof_size)
    n_evals_before, n_pen_before = problem.n_evaluations, problem.n_penalised

    def evaluate(individuals):
        fresh = [ind for ind in individuals if not ind.fitness.valid]
        if not fresh:
            return 0, 0
        values, penalised = problem.evaluate_many(
            np.array(fresh, dtype=float), map_fn=engine.map, return_penalised=True, objective=screening
        )
        for ind, v in zip(fresh, values):
            ind.fitness.values = (float(v),)
        return len(fresh), int(penalised.sum())

    def record(gen, nevals, npen):
        f = np.array([ind.fitness.values[0] for ind in population])
        entry = {
            "gen": gen,
            "nevals": nevals,
            "min": float(f.min()),
            "median": float(np.median(f)),
            "max": float(f.max()),
            "n_penalised": npen,
        }
        logbook.record(**entry)
        if progress is not None:
            progress({"stage": "ga", "n_gen": cfg.n_gen, **entry})

    nevals, npen = evaluate(population)
    if npen == nevals:
        reasons = ", ".join(f"{k}: {v}" for k, v in sorted(problem.penalty_reasons.items()))
        raise ParameterError(
            f"every one of the {nevals} initial points was penalised ({reasons}); check the objective and the bounds"
        )
    hof.update(population)
    record(0, nevals, npen)

    n_offspring = cfg.pop_size - cfg.n_elite
    for gen in range(1, cfg.n_gen + 1):
        with _deap_random(py_rng):
            elite = [toolbox.clone(ind) for ind in tools.selBest(population, cfg.n_elite)]
            offspring = [toolbox.clone(ind) for ind in toolbox.select(population, n_offspring)]
            for i in range(1, n_offspring, 2):
                if random.random() < cfg.cx_prob:
                    toolbox.mate(offspring[i - 1], offspring[i])
                    del offspring[i - 1].fitness.values
                    del offspring[i].fitness.values
            for ind in offspring:
                if random.random() < cfg.mut_prob:
                    toolbox.mutate(ind)
                    del ind.fitness.values
        nevals, npen = evaluate(offspring)
        population[:] = elite + offspring
        hof.update(population)
        record(gen, nevals, npen)

    fitness = np.array([ind.fitness.values[0] for ind in population])
    best_fun = float(hof[0].fitness.values[0])
    if screening is not None:  # the reported value by the problem's own objective
        best_fun = float(problem.evaluate(np.array(hof[0], dtype=float)))
    return GAResult(
        z=np.array(hof[0], dtype=float),
        fun=best_fun,
        population=np.array(population, dtype=float),
        fitness=fitness,
        hall_of_fame=[(np.array(ind, dtype=float), float(ind.fitness.values[0])) for ind in hof],
        logbook=logbook,
        n_evaluations=problem.n_evaluations - n_evals_before,
        n_penalised=problem.n_penalised - n_pen_before,
    )


# ---------------------------------------------------------------------------
# SQP


class _CachedObjective:
    """Objective and finite-difference gradient of one SQP start, through the engine.

    Values are cached by the exact bytes of ``z``, so SLSQP's repeated calls
    at one point cost one evaluation.
    """

    def __init__(self, problem, engine, fd_step):
        self.problem = problem
        self.engine = engine
        zl, zu = problem.search_bounds
        self.zl, self.zu = zl, zu
        self.h = fd_step * (zu - zl)
        self.cache = {}

    def _evaluate(self, points, *, objective=None):
        todo = {}
        for z in points:
            key = z.tobytes()
            if key not in self.cache and key not in todo:
                todo[key] = z
        if todo:
            values, penalised = self.problem.evaluate_many(
                np.array(list(todo.values())), map_fn=self.engine.map, return_penalised=True, objective=objective
            )
            for key, v, p in zip(todo, values, penalised):
                self.cache[key] = (float(v), bool(p))
        return [self.cache[z.tobytes()] for z in points]

    def _clip(self, z):
        return np.clip(np.asarray(z, dtype=float), self.zl, self.zu)

    def fun(self, z):
        return self._evaluate([self._clip(z)])[0][0]

    def jac(self, z):
        """Central differences in z, clipped at the box, one batch of (at most) 2 n + 1 points.

        The stencil around ``z`` is evaluated with the problem's
        :meth:`~identification.engine.problem.Problem.near_objective` at
        ``z`` where the objective offers one (inner solves started from the
        centre's solution).
        """
        z = self._clip(z)
        n = z.size
        plus, minus = [], []
        for i in range(n):
            zp = z.copy()
            zp[i] = min(z[i] + self.h[i], self.zu[i])
            zm = z.copy()
            zm[i] = max(z[i] - self.h[i], self.zl[i])
            plus.append(zp)
            minus.append(zm)
        f0, p0 = self._evaluate([z])[0]
        near = None if p0 else self.problem.near_objective(z)
        results = [(f0, p0)] + self._evaluate(plus + minus, objective=near)
        grad = np.zeros(n)
        for i in range(n):
            fp, pp = results[1 + i]
            fm, pm = results[1 + n + i]
            if not pp and not pm:
                grad[i] = (fp - fm) / (plus[i][i] - minus[i][i])
            elif not p0 and not pp and plus[i][i] > z[i]:
                grad[i] = (fp - f0) / (plus[i][i] - z[i])
            elif not p0 and not pm and minus[i][i] < z[i]:
                grad[i] = (f0 - fm) / (z[i] - minus[i][i])
        return grad


def refine_sqp(
    problem: Problem,
    z0_list,
    *,
    max_iter: int = 100,
    ftol: float = 1e-10,
    fd_step: float = 1e-6,
    engine=None,
    progress=None,
) -> list:
    """Refine starting points with SLSQP in the search box.

    Parameters
    ----------
    problem : Problem
        The objective and its search box.
    z0_list : sequence of array_like
        Starting points in the search space (e.g. the best GA individuals).
    max_iter : int, optional
        Maximum SLSQP iterations per start.
    ftol : float, optional
        SLSQP's precision goal on the objective value.
    fd_step : float, optional
        Finite-difference step of coordinate ``i``: ``fd_step * (zu[i] -
        zl[i])``.  Central differences, the stencil clipped at the box (one
        sided at a bound); a penalised neighbour is not differenced across
        (see the module notes).  The default 1e-6 of the box width balances
        truncation against rounding for objectives accurate to about 1e-12
        relative.
    engine : Engine, optional
        Parallel map for the evaluations (each gradient is one batch).
    progress : callable, optional
        Called after each start with a dict: ``stage='sqp'``, ``start``,
        ``n_starts``, ``fun``, ``nit``, ``success``.

    Returns
    -------
    list of scipy.optimize.OptimizeResult
        One per start, as SLSQP returned it (``x`` in the search space),
        with ``x`` clipped onto the box, ``fun`` the objective at ``x``, and
        the extra fields ``z0``, ``n_evaluations`` and ``n_penalised``.
    """
    _check_problem(problem)
    cfg = OptimizerConfig(sqp_max_iter=max_iter, sqp_ftol=ftol, fd_step=fd_step)
    engine = SerialEngine() if engine is None else engine
    zl, zu = problem.search_bounds
    bounds = scipy.optimize.Bounds(zl, zu)
    starts = [problem._check_z(z0) for z0 in z0_list]
    results = []
    for k, z0 in enumerate(starts):
        n_evals, n_pen = problem.n_evaluations, problem.n_penalised
        obj = _CachedObjective(problem, engine, cfg.fd_step)
        res = scipy.optimize.minimize(
            obj.fun,
            z0,
            jac=obj.jac,
            method="SLSQP",
            bounds=bounds,
            options={"maxiter": cfg.sqp_max_iter, "ftol": cfg.sqp_ftol},
        )
        res.x = np.clip(np.asarray(res.x, dtype=float), zl, zu)
        res.fun = obj.fun(res.x)
        res.z0 = z0
        res.n_evaluations = problem.n_evaluations - n_evals
        res.n_penalised = problem.n_penalised - n_pen
        results.append(res)
        if progress is not None:
            progress(
                {
                    "stage": "sqp",
                    "start": k,
                    "n_starts": len(starts),
                    "fun": float(res.fun),
                    "nit": int(res.nit),
                    "success": bool(res.success),
                }
            )
    return results


def refine_least_squares(
    problem: Problem,
    z0_list,
    *,
    residuals,
    max_iter: int = 100,
    xtol: float = 1e-12,
    ftol: float = 1e-14,
    gtol: float = 1e-14,
    diff_step: float = 1e-8,
) -> list:
    """Refine starting points by bounded nonlinear least squares in the search box.

    Parameters
    ----------
    problem : Problem
        The search box and transforms (its objective should equal the sum of
        squared ``residuals``; it is evaluated once at each result for
        ``fun``).
    z0_list : sequence of array_like
        Starting points in the search space.
    residuals : callable
        ``residuals(values: dict[str, float]) -> 1-D array`` on physical
        values.  Non-finite entries (or an exception listed in
        ``problem.penalise``) make the trial step be rejected.
    max_iter : int
        Limit on least_squares' function evaluations (``max_nfev``; the
        trust-region method makes about one per iteration, plus n more per
        finite-difference Jacobian, which it does not count).
    xtol, ftol, gtol : float
        scipy.optimize.least_squares tolerances.
    diff_step : float
        Relative finite-difference step of the Jacobian (forward differences).

    Returns
    -------
    list of scipy.optimize.OptimizeResult
        One per start, ``x`` in the search space (clipped onto the box),
        ``fun`` the problem's objective at ``x``, ``z0``, ``nit`` (function
        evaluations of least_squares), ``n_evaluations``.
    """
    _check_problem(problem)
    zl, zu = problem.search_bounds
    n_out = [None]

    def res_z(z):
        values = problem.from_search(np.clip(z, zl, zu))
        try:
            r = np.asarray(residuals(values), dtype=float).ravel()
        except problem.penalise:
            r = None
        if r is None or not np.all(np.isfinite(r)):
            if n_out[0] is None:
                raise ParameterError("refine_least_squares: residuals are not finite at the starting point")
            return np.full(n_out[0], 1e100)
        n_out[0] = r.size
        return r

    results = []
    for z0 in (problem._check_z(z) for z in z0_list):
        n_out[0] = None
        # a start exactly on a bound is moved inside (least_squares needs a strictly feasible start)
        width = zu - zl
        z_start = np.clip(z0, zl + 1e-10 * width, zu - 1e-10 * width)
        with np.errstate(over="ignore", invalid="ignore"):  # rejected steps may be astronomically bad
            sol = scipy.optimize.least_squares(
                res_z,
                z_start,
                bounds=(zl, zu),
                method="trf",
                x_scale="jac",
                xtol=xtol,
                ftol=ftol,
                gtol=gtol,
                diff_step=diff_step,
                max_nfev=max_iter,
            )
        x = np.clip(sol.x, zl, zu)
        out = scipy.optimize.OptimizeResult(
            x=x,
            fun=problem.evaluate(x),
            z0=z0,
            nit=int(sol.nfev),
            n_evaluations=int(sol.nfev) + 1,
            success=bool(sol.success),
            status=int(sol.status),
            message=str(sol.message),
        )
        results.append(out)
    return results


# ---------------------------------------------------------------------------
# GA + SQP


def _floats(z):
    return [float(v) for v in z]


@dataclass
class FitResult:
    """Outcome of :func:`minimize`; JSON round trip through :meth:`to_dict` / :meth:`from_dict`.

    Attributes
    ----------
    names : tuple of str
        Variable names, the order of ``z``.
    x : dict of str to float
        Physical values of the best point.
    z : list of float
        Its search vector.
    fun : float
        Its objective value.
    source : str
        Where it came from: ``'ga'`` or ``'sqp[k]'`` (start ``k``).
    ga_best : dict
        The GA's best point: ``x``, ``z``, ``fun``.
    sqp : list of dict
        Per SQP start: ``start`` and ``x`` (physical values), ``fun``,
        ``nit``, ``n_evaluations``, ``success``, ``status``, ``message``.
    logbook : list of dict
        The GA logbook (see :class:`GAResult`).
    n_evaluations, n_penalised : int
        Objective evaluations of the whole run, and how many were penalised.
    penalty_reasons : dict of str to int
        Penalised evaluations by cause.
    seed : int
    settings : dict
        :meth:`OptimizerConfig.to_dict`, plus ``initial`` (the physical
        starting points given, or None).
    bounds : dict of str to (float, float)
        Physical bounds.
    transforms : dict of str to str
    sqp_results : list of scipy.optimize.OptimizeResult
        The raw SLSQP results (not serialised, not compared).
    """

    names: tuple
    x: dict
    z: list
    fun: float
    source: str
    ga_best: dict
    sqp: list
    logbook: list
    n_evaluations: int
    n_penalised: int
    penalty_reasons: dict
    seed: int
    settings: dict
    bounds: dict
    transforms: dict
    sqp_results: list = field(default_factory=list, repr=False, compare=False)

    def to_dict(self) -> dict:
        """A JSON-serialisable dict of every field except ``sqp_results``."""
        out = {
            f.name: copy.deepcopy(getattr(self, f.name)) for f in dataclasses.fields(self) if f.name != "sqp_results"
        }
        out["names"] = list(self.names)
        out["bounds"] = {k: list(v) for k, v in self.bounds.items()}
        return out

    @classmethod
    def from_dict(cls, data: Mapping) -> FitResult:
        """The inverse of :meth:`to_dict` (e.g. after ``json.load``)."""
        fields = [f.name for f in dataclasses.fields(cls) if f.name != "sqp_results"]
        if not isinstance(data, Mapping):
            raise ParameterError(f"a fit result must be a table, got {type(data).__name__}")
        missing = [k for k in fields if k not in data]
        if missing:
            raise ParameterError(f"fit result: missing field '{missing[0]}'")
        unknown = sorted(set(data) - set(fields))
        if unknown:
            raise ParameterError(f"fit result: unknown field '{unknown[0]}'")
        values = {k: data[k] for k in fields}
        values["names"] = tuple(values["names"])
        values["bounds"] = {k: tuple(float(b) for b in v) for k, v in values["bounds"].items()}
        return cls(**values)


def minimize(
    problem: Problem,
    *,
    seed: int,
    config: OptimizerConfig | None = None,
    pop_size: int | None = None,
    n_gen: int | None = None,
    n_refine: int | None = None,
    initial=None,
    engine=None,
    progress=None,
) -> FitResult:
    """Minimise ``problem``: a seeded GA, then SLSQP from its best few points.

    Parameters
    ----------
    problem : Problem
        The objective and its search box.
    seed : int
        Non-negative seed; with the same problem and settings, the result is
        identical on any number of workers.
    config : OptimizerConfig, optional
        All settings (default: ``OptimizerConfig()``).
    pop_size, n_gen, n_refine : int, optional
        Override those settings of ``config``.
    initial : mapping or sequence of mappings, optional
        Physical starting points placed in the initial population.
    engine : Engine, optional
        Parallel map (default: :class:`SerialEngine`).  The caller owns it
        (and closes it).
    progress : callable, optional
        Called with a dict after each GA generation (``stage='ga'``) and
        each SQP start (``stage='sqp'``); see :func:`run_ga`, :func:`refine_sqp`.

    Returns
    -------
    FitResult
        The best of the GA's best point and the SQP results.
    """
    _check_problem(problem)
    seed = _check_seed(seed)
    cfg = OptimizerConfig() if config is None else config
    if not isinstance(cfg, OptimizerConfig):
        raise ParameterError(f"config: expected an OptimizerConfig, got {type(cfg).__name__}")
    overrides = {k: v for k, v in (("pop_size", pop_size), ("n_gen", n_gen), ("n_refine", n_refine)) if v is not None}
    cfg = cfg.replace(**overrides)
    engine = SerialEngine() if engine is None else engine
    starts = _initial_z(problem, initial)  # validates before the long run
    n_evals, n_pen = problem.n_evaluations, problem.n_penalised
    reasons_before = dict(problem.penalty_reasons)

    ga = run_ga(
        problem,
        seed=seed,
        pop_size=cfg.pop_size,
        n_gen=cfg.n_gen,
        cx_prob=cfg.cx_prob,
        mut_prob=cfg.mut_prob,
        mut_indpb=cfg.mut_indpb,
        eta_cx=cfg.eta_cx,
        eta_mut=cfg.eta_mut,
        n_elite=cfg.n_elite,
        tournsize=cfg.tournsize,
        hof_size=max(10, cfg.n_refine),
        initial=initial,
        engine=engine,
        progress=progress,
    )
    sqp_starts = [z for z, _ in ga.hall_of_fame[: cfg.n_refine]]
    sqp = (
        refine_sqp(
            problem,
            sqp_starts,
            max_iter=cfg.sqp_max_iter,
            ftol=cfg.sqp_ftol,
            fd_step=cfg.fd_step,
            engine=engine,
            progress=progress,
        )
        if sqp_starts
        else []
    )

    best_z, best_fun, source = ga.z, ga.fun, "ga"
    for k, res in enumerate(sqp):
        if res.fun < best_fun:
            best_z, best_fun, source = res.x, float(res.fun), f"sqp[{k}]"

    reasons = {
        k: v - reasons_before.get(k, 0) for k, v in problem.penalty_reasons.items() if v - reasons_before.get(k, 0) > 0
    }
    settings = cfg.to_dict()
    settings["initial"] = [problem.from_search(z) for z in starts] or None
    return FitResult(
        names=tuple(problem.names),
        x=problem.from_search(best_z),
        z=_floats(best_z),
        fun=float(best_fun),
        source=source,
        ga_best={"x": problem.from_search(ga.z), "z": _floats(ga.z), "fun": float(ga.fun)},
        sqp=[
            {
                "start": problem.from_search(r.z0),
                "x": problem.from_search(r.x),
                "fun": float(r.fun),
                "nit": int(r.nit),
                "n_evaluations": int(r.n_evaluations),
                "success": bool(r.success),
                "status": int(r.status),
                "message": str(r.message),
            }
            for r in sqp
        ],
        logbook=[{k: rec[k] for k in _LOG_FIELDS} for rec in ga.logbook],
        n_evaluations=problem.n_evaluations - n_evals,
        n_penalised=problem.n_penalised - n_pen,
        penalty_reasons=reasons,
        seed=seed,
        settings=settings,
        bounds=problem.bounds,
        transforms=dict(zip(problem.names, problem.transforms)),
        sqp_results=sqp,
    )
