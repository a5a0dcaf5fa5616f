"""Bounded optimisation problems in physical units, searched in a transformed box.

A :class:`Problem` couples an objective that works on named *physical*
values with the box the optimisers search.  Each variable has a transform
between its physical value ``x`` and its search coordinate ``z``:

``'log'``
    ``z = log(x)``; the lower bound must be > 0.  Positive parameters whose
    plausible range spans decades (damping, noise stds, weights).
``'log1p'``
    ``z = log(1 + x)``; the lower bound must be > -1.  Non-negative
    parameters whose range includes 0 (the stretch-reflex gain ``k_r``).
``'linear'``
    ``z = x``.  Parameters that may change sign (the aim-point shift ``t_s``).

The optimisers (:mod:`identification.engine.optimize`) know only the search vector
``z``, the box ``search_bounds`` and :meth:`Problem.evaluate`; nothing here
knows about drivers, except the convenience constructor
:meth:`Problem.from_params` that reads transforms and default bounds from the
field metadata of :class:`steerfeel.DriverParams`.

Infeasible points are not errors: an objective that raises
:class:`steerfeel.errors.SteerfeelError` (e.g. ``UnstableClosedLoop``) or
:class:`ArithmeticError`, or returns a non-finite value, is given the finite
``penalty`` value instead and counted in :attr:`Problem.n_penalised`.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from steerfeel import ParameterError, SteerfeelError

__all__ = ["Problem", "TRANSFORMS", "DEFAULT_PENALTY"]

TRANSFORMS = ("log", "log1p", "linear")
"""tuple of str: the transforms between a physical value and its search coordinate."""

DEFAULT_PENALTY = 1e6
"""float: default objective value given to an infeasible point.

It must exceed every value the objective takes at a feasible point; the
prediction-error objectives of :mod:`identification` are normalised by the
innovation variance and are of order 1 to 100.
"""

_DEFAULT_PENALISE = (SteerfeelError, ArithmeticError)

# relative slack when checking physical values against the bounds, so that
# from_search(to_search(x)) round trips at the box edges are accepted
_BOUND_RTOL = 1e-9


# transform -> (physical to search, search to physical); any other transform is the identity
_TRANSFORM_MAPS = {"log": (np.log, np.exp), "log1p": (np.log1p, np.expm1)}


def _transformed(transform, value, *, inverse):
    maps = _TRANSFORM_MAPS.get(transform)
    if maps is None:
        return np.asarray(value, dtype=float)
    return maps[1 if inverse else 0](value)


def _to_search(transform, x):
    return _transformed(transform, x, inverse=False)


def _from_search(transform, z):
    return _transformed(transform, z, inverse=True)


def _as_float(value, what):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{what} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f"{what} must be finite, got {value!r}")
    return value


def _check_names(names, what="names"):
    if isinstance(names, str) or not isinstance(names, (Sequence, np.ndarray)):
        raise ParameterError(f"{what} must be a sequence of variable names, got {names!r}")
    names = tuple(names)
    if not names:
        raise ParameterError(f"{what} must name at least one variable")
    for n in names:
        if not isinstance(n, str) or not n:
            raise ParameterError(f"{what}: every name must be a non-empty string, got {n!r}")
    seen = set()
    for n in names:
        if n in seen:
            raise ParameterError(f"{what}: variable '{n}' is given twice")
        seen.add(n)
    return names


class Problem:
    """A bounded minimisation problem over named physical values.

    Parameters
    ----------
    names : sequence of str
        Variable names, in the order of the search vector ``z``.
    lower, upper : sequence of float
        Physical bounds of each variable, ``lower < upper`` [units of the
        variable].
    transforms : sequence of str or mapping of str to str, optional
        Transform of each variable (``'log'``, ``'log1p'`` or ``'linear'``),
        aligned with ``names`` or keyed by name (names left out are
        ``'linear'``).  Default: all ``'linear'``.
    objective : callable
        ``objective(values: dict[str, float]) -> float`` on *physical*
        values.  It must be picklable to run on process or Dask workers:
        pass a module-level function or an instance of a module-level class
        with ``__call__``, not a lambda or a nested function (those work with
        :class:`~identification.engine.parallel.SerialEngine` only, and with Dask only
        through cloudpickle).
    penalty : float, optional
        Value given to an infeasible point (default :data:`DEFAULT_PENALTY`).
        It must exceed every feasible objective value.
    penalise : tuple of exception types, optional
        Exceptions of the objective that mark a point infeasible (default
        ``(SteerfeelError, ArithmeticError)``); any other exception
        propagates, since it is a bug rather than an infeasible point.

    Attributes
    ----------
    names : tuple of str
    lower, upper : ndarray
        Physical bounds.
    transforms : tuple of str
    n_evaluations : int
        Objective evaluations made through this object (in this process: the
        counts of :meth:`evaluate_many` include points evaluated on workers).
    n_penalised : int
        How many of those were given the penalty.
    penalty_reasons : dict of str to int
        Count of penalised evaluations by cause (exception class name, or
        ``'non-finite'``).

    Notes
    -----
    Points ``z`` outside the search box are clipped onto it before they are
    evaluated, and physical values are clipped onto ``[lower, upper]`` after
    the inverse transform (a box edge maps to its bound exactly), so the
    objective never sees a value outside the bounds because of rounding.
    """

    def __init__(
        self,
        names,
        lower,
        upper,
        *,
        transforms=None,
        objective: Callable,
        penalty: float = DEFAULT_PENALTY,
        penalise: tuple | None = None,
    ):
        names = _check_names(names)
        n = len(names)
        lower = self._check_vector(lower, n, "lower")
        upper = self._check_vector(upper, n, "upper")
        transforms = self._check_transforms(transforms, names)
        for name, lo, hi, tr in zip(names, lower, upper, transforms):
            if not lo < hi:
                raise ParameterError(f"bounds of '{name}' must satisfy lower < upper, got ({lo}, {hi})")
            if tr == "log" and lo <= 0.0:
                raise ParameterError(f"lower bound of '{name}' must be > 0 for a 'log' transform, got {lo}")
            if tr == "log1p" and lo <= -1.0:
                raise ParameterError(f"lower bound of '{name}' must be > -1 for a 'log1p' transform, got {lo}")
        if not callable(objective):
            raise ParameterError(f"objective must be callable, got {objective!r}")
        penalty = _as_float(penalty, "penalty")
        if penalise is None:
            penalise = _DEFAULT_PENALISE
        if isinstance(penalise, type):
            penalise = (penalise,)
        penalise = tuple(penalise)
        if not all(isinstance(e, type) and issubclass(e, BaseException) for e in penalise):
            raise ParameterError(f"penalise must be a tuple of exception classes, got {penalise!r}")

        self.names = names
        self.lower = lower
        self.upper = upper
        self.transforms = transforms
        self.objective = objective
        self.penalty = penalty
        self.penalise = penalise
        self._zl = np.array([float(_to_search(t, v)) for t, v in zip(transforms, lower)])
        self._zu = np.array([float(_to_search(t, v)) for t, v in zip(transforms, upper)])
        self.n_evaluations = 0
        self.n_penalised = 0
        self.penalty_reasons = {}

    # -- construction ----------------------------------------------------
    @staticmethod
    def _check_vector(values, n, what):
        try:
            arr = np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"{what} bounds must be numbers, got {values!r}") from None
        if arr.shape != (n,):
            raise ParameterError(f"{what} bounds must have one value per variable ({n}), got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ParameterError(f"{what} bounds must be finite, got {arr.tolist()}")
        return arr

    @staticmethod
    def _check_transforms(transforms, names):
        if transforms is None:
            return ("linear",) * len(names)
        if isinstance(transforms, Mapping):
            unknown = sorted(set(transforms) - set(names))
            if unknown:
                raise ParameterError(f"transform given for unknown variable '{unknown[0]}'")
            result = tuple(transforms.get(n, "linear") for n in names)
        elif isinstance(transforms, str) or not isinstance(transforms, Sequence):
            raise ParameterError(f"transforms must be a sequence or a mapping, got {transforms!r}")
        else:
            result = tuple(transforms)
            if len(result) != len(names):
                raise ParameterError(f"transforms must have one entry per variable ({len(names)}), got {len(result)}")
        for n, t in zip(names, result):
            if t not in TRANSFORMS:
                raise ParameterError(f"unknown transform {t!r} for '{n}' (known: {', '.join(TRANSFORMS)})")
        return result

    @classmethod
    def from_params(
        cls, free, *, bounds=None, objective: Callable, penalty: float = DEFAULT_PENALTY, penalise: tuple | None = None
    ) -> Problem:
        """A problem over some identified parameters of :class:`steerfeel.DriverParams`.

        Transforms come from the field metadata
        (``steerfeel.parameter_info(name)['transform']``) and bounds from
        :func:`steerfeel.default_bounds`, overridden by ``bounds``.

        Parameters
        ----------
        free : sequence of str
            The identified parameters to search, in the order of ``z``.
        bounds : mapping of str to (float, float), optional
            Replacement physical bounds ``(lower, upper)`` [SI].  Keys may
            name any identified parameter; those not in ``free`` are ignored,
            so one bounds table can serve several steps of a procedure.
        objective : callable
            ``objective(values) -> float`` with ``values`` a dict over
            ``free`` in SI units; see :class:`Problem`.
        penalty, penalise
            As for :class:`Problem`.

        Returns
        -------
        Problem

        Raises
        ------
        ParameterError
            For an unknown or non-identified name, or bounds that are not
            ``lower < upper`` or leave the parameter's physical range (e.g.
            a lower bound <= 0 for a positive parameter).
        """
        from steerfeel import IDENTIFIED, DriverParams, default_bounds, parameter_info

        free = _check_names(free, "free parameters")
        for name in free:
            if name not in IDENTIFIED:
                parameter_info(name)  # raises for an unknown name
                raise ParameterError(
                    f"parameter '{name}' is not an identified parameter (identified: {', '.join(IDENTIFIED)})"
                )
        table = default_bounds()
        if bounds is not None:
            if not isinstance(bounds, Mapping):
                raise ParameterError(f"bounds must be a mapping name -> (lower, upper), got {bounds!r}")
            for name, bnd in bounds.items():
                if name not in IDENTIFIED:
                    parameter_info(name)
                    raise ParameterError(f"no bounds for '{name}': it is not an identified parameter")
                try:
                    lo, hi = bnd
                except (TypeError, ValueError):
                    raise ParameterError(f"bounds of '{name}' must be a pair (lower, upper), got {bnd!r}") from None
                table[name] = (_as_float(lo, f"lower bound of '{name}'"), _as_float(hi, f"upper bound of '{name}'"))
        base = DriverParams()
        for name in free:
            lo, hi = table[name]
            if not lo < hi:
                raise ParameterError(f"bounds of '{name}' must satisfy lower < upper, got ({lo}, {hi})")
            for which, value in (("lower", lo), ("upper", hi)):
                try:
                    base.replace(**{name: value})
                except ParameterError as exc:
                    raise ParameterError(f"{which} bound of '{name}' is outside its physical range ({exc})") from None
        transforms = tuple(parameter_info(n)["transform"] for n in free)
        return cls(
            free,
            [table[n][0] for n in free],
            [table[n][1] for n in free],
            transforms=transforms,
            objective=objective,
            penalty=penalty,
            penalise=penalise,
        )

    # -- mapping ---------------------------------------------------------
    @property
    def n_var(self) -> int:
        """Number of search variables."""
        return len(self.names)

    @property
    def search_bounds(self) -> tuple:
        """The search box ``(zl, zu)``, two arrays of length :attr:`n_var` (copies)."""
        return self._zl.copy(), self._zu.copy()

    @property
    def bounds(self) -> dict:
        """Physical bounds as ``{name: (lower, upper)}``."""
        return {n: (float(lo), float(hi)) for n, lo, hi in zip(self.names, self.lower, self.upper)}

    def to_search(self, values) -> np.ndarray:
        """Search vector ``z`` of physical values.

        Parameters
        ----------
        values : mapping of str to float or sequence of float
            Physical values, by name (exactly the problem's names) or in the
            order of :attr:`names`.

        Returns
        -------
        ndarray
            ``z``, inside the search box.

        Raises
        ------
        ParameterError
            For missing or unknown names, or a value outside the bounds.
        """
        if isinstance(values, Mapping):
            missing = [n for n in self.names if n not in values]
            if missing:
                raise ParameterError(f"no value for '{missing[0]}'")
            unknown = sorted(set(values) - set(self.names))
            if unknown:
                raise ParameterError(f"unknown variable '{unknown[0]}' (known: {', '.join(self.names)})")
            x = [values[n] for n in self.names]
        else:
            x = list(values)
            if len(x) != self.n_var:
                raise ParameterError(f"expected {self.n_var} values, got {len(x)}")
        x = np.array([_as_float(v, f"value of '{n}'") for n, v in zip(self.names, x)])
        slack = _BOUND_RTOL * np.maximum(np.abs(self.lower), np.abs(self.upper))
        for n, v, lo, hi, s in zip(self.names, x, self.lower, self.upper, slack):
            if not lo - s <= v <= hi + s:
                raise ParameterError(f"value {v!r} of '{n}' is outside its bounds [{lo}, {hi}]")
        x = np.clip(x, self.lower, self.upper)
        z = np.array([float(_to_search(t, v)) for t, v in zip(self.transforms, x)])
        return np.clip(z, self._zl, self._zu)

    def from_search(self, z) -> dict:
        """Physical values of a search vector.

        Parameters
        ----------
        z : array_like
            Search vector of length :attr:`n_var` (clipped onto the box).

        Returns
        -------
        dict of str to float
            ``{name: value}`` inside the physical bounds.
        """
        z = self._check_z(z)
        x = np.array([float(_from_search(t, v)) for t, v in zip(self.transforms, z)])
        # the box edges map to the bounds exactly (exp(log(0.1)) is 0.10000000000000002)
        x = np.where(z <= self._zl, self.lower, np.where(z >= self._zu, self.upper, x))
        x = np.clip(x, self.lower, self.upper)
        return {n: float(v) for n, v in zip(self.names, x)}

    def _check_z(self, z):
        z = np.asarray(z, dtype=float)
        if z.shape != (self.n_var,):
            raise ParameterError(f"search vector must have length {self.n_var}, got shape {z.shape}")
        if not np.all(np.isfinite(z)):
            raise ParameterError(f"search vector must be finite, got {z.tolist()}")
        return np.clip(z, self._zl, self._zu)

    # -- evaluation ------------------------------------------------------
    def _evaluate_point(self, z):
        """``(value, reason)``: the objective at ``z``, or the penalty and why.

        Pure (no counters), so it can run on a worker; ``reason`` is None for
        a feasible point.
        """
        values = self.from_search(z)
        try:
            value = self.objective(values)
        except self.penalise as exc:
            return self.penalty, type(exc).__name__
        value = float(value)
        if not math.isfinite(value):
            return self.penalty, "non-finite"
        return value, None

    def _count(self, reasons):
        for reason in reasons:
            self.n_evaluations += 1
            if reason is not None:
                self.n_penalised += 1
                self.penalty_reasons[reason] = self.penalty_reasons.get(reason, 0) + 1

    def evaluate(self, z) -> float:
        """Objective at one search point, always finite.

        Parameters
        ----------
        z : array_like
            Search vector (clipped onto the box).

        Returns
        -------
        float
            The objective value, or :attr:`penalty` if the objective raised
            one of :attr:`penalise` or returned a non-finite value.
        """
        value, reason = self._evaluate_point(self._check_z(z))
        self._count([reason])
        return value

    def evaluate_many(self, Z, *, map_fn=None, return_penalised: bool = False, objective=None):
        """Objective at each row of ``Z``, through a parallel map.

        Parameters
        ----------
        Z : array_like, shape (m, n_var)
            Search points, one per row.
        map_fn : callable, optional
            ``map_fn(fn, items) -> iterable of results in input order``, e.g.
            ``engine.map`` of an :class:`~identification.engine.parallel.Engine`.
            Default: the built-in ``map`` (serial, in this process).
        return_penalised : bool, optional
            Also return a boolean array marking the penalised rows.
        objective : callable, optional
            Evaluate this batch with another objective than
            :attr:`objective` (the same function, prepared for these points:
            see :meth:`near_objective`); counted here all the same.

        Returns
        -------
        values : ndarray, shape (m,)
            Finite objective values (penalty where infeasible).
        penalised : ndarray of bool, shape (m,)
            Only if ``return_penalised``.
        """
        Z = np.asarray(Z, dtype=float)
        if Z.ndim != 2 or Z.shape[1] != self.n_var:
            raise ParameterError(f"search points must be an array of shape (m, {self.n_var}), got {Z.shape}")
        rows = [self._check_z(z) for z in Z]
        mapper = map if map_fn is None else map_fn
        evaluator = self
        if objective is not None:
            evaluator = copy.copy(self)
            evaluator.objective = objective
        results = list(mapper(evaluator._evaluate_point, rows)) if rows else []
        values = np.array([r[0] for r in results], dtype=float)
        reasons = [r[1] for r in results]
        self._count(reasons)
        if return_penalised:
            return values, np.array([r is not None for r in reasons], dtype=bool)
        return values

    def near_objective(self, z):
        """The objective prepared for points close to ``z`` (a finite-difference stencil), or None.

        An objective that solves an inner problem at each evaluation (the
        SNR fixed points of :class:`identification.fit.snr.SNRPredictionError`)
        may define ``near(values)``, returning an objective that gives the
        same values to its inner tolerance and starts its inner solves from
        the solution at ``values``.  The result depends only on ``z``, so a
        batch evaluated with it gives the same numbers on any number of
        workers.  None: no such method, or ``z`` is infeasible.
        """
        near = getattr(self.objective, "near", None)
        if near is None:
            return None
        try:
            return near(self.from_search(z))
        except self.penalise:
            return None

    def screening_objective(self):
        """The objective to rank a GA's population by, or None for :attr:`objective` itself.

        An objective that solves an inner problem at each evaluation may
        define ``screening()``, returning the same function with that inner
        problem solved to a looser tolerance: enough to rank points, not to
        difference them (:func:`identification.engine.optimize.run_ga` uses
        it; the SQP and every reported value use :attr:`objective`).
        """
        screening = getattr(self.objective, "screening", None)
        return None if screening is None else screening()

    def __repr__(self):
        parts = ", ".join(
            f"{n} in [{lo:g}, {hi:g}] ({t})"
            for n, lo, hi, t in zip(self.names, self.lower, self.upper, self.transforms)
        )
        return f"Problem({parts})"
