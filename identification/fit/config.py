"""Settings of the identification procedure, the named profiles and the TOML config file.

Every setting of ``steerfeel fit`` lives in :class:`FitConfig`; a profile
(``paper``, ``quick``, ``ci``) is a named instance, and a TOML file
(``--config fit.toml``) overrides any of its settings.  The documented
default file is ``docs/fit.toml``.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import steerfeel as sf
from identification.engine.optimize import OptimizerConfig

__all__ = ["FitConfig", "PROFILES", "load_config", "profile", "MAX_BJ_ORDER", "MAX_BJ_DELAY"]

MAX_BJ_ORDER = 30
"""int: largest Box-Jenkins polynomial order accepted in a config."""
MAX_BJ_DELAY = 1000
"""int: largest Box-Jenkins input delay searched [samples]."""


def _is_list(value):
    return isinstance(value, (list, tuple))


def _whole(value, name, *, low, high=None):
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        what = f"a whole number >= {low}" + (f" and <= {high}" if high is not None else "")
        raise sf.ParameterError(f"{name}: expected {what}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class FitConfig:
    """All settings of the identification procedure.

    Attributes
    ----------
    optimizer : OptimizerConfig
        GA and SQP settings of step 1 (the paper's 100 starting points).
    later_n_gen : int
        GA generations in steps 2-4 and the per-trial fits (their initial
        population includes the previous step's optimum).
    steps : tuple of int
        Steps of the single-set procedure to run (paper Table 2: 1-4).
    per_trial : bool
        Also identify a parameter set per trial (paper section 4.2).
    trials : tuple of int or None
        Trials the fit uses (every driver must have them); None (default):
        the experiment's ``[fit] trials``.
    bj_orders : tuple of int
        Box-Jenkins ``(nb, nc, nd, nf)`` (MATLAB's ``bj`` counting).
    bj_delay_range : tuple of int
        Input delays searched [samples].
    bj_focus : {"simulation", "prediction"}
        Box-Jenkins criterion.  ``"simulation"`` (default): B/F by output
        error, then C/D by an ARMA fit of the residual; ``"prediction"``:
        MATLAB's one-step prediction-error fit of all polynomials together.
        On 100 Hz steering records the prediction criterion barely constrains
        the low-frequency input model and stalls at VAFs of 15-88 %
        (docs/identification.md).
    cutoff : dict
        Low-pass cut-off f_c [Hz] per trial, overriding the experiment's
        (:attr:`steerfeel.Experiment.cutoff`; default none).
    bounds : dict
        ``name -> (lower, upper)`` overrides of the search bounds (over the
        experiment's ``[bounds]``, over :func:`steerfeel.default_bounds`).
    averaged : bool
        Also fit the averaged driver (cohorts of two or more drivers).
    averaged_W : {"scaled", "mean"}
        W of the averaged driver after step 1: scaled to its own residual
        (the paper's main route) or the mean of the individual drivers'
        scaled W (the alternative of its section 4.4).
    sensitivity_step : float
        Finite-difference step of the uncertainty analysis (search coordinates).
    snr : bool
        Also re-identify with SNR noise parameters (paper section 5) from the
        experiment's ``snr_trials`` (trials 2 and 3 in the paper's); skipped
        with a note where the experiment has none.
    profile_intervals : tuple of str
        Parameters of the single set (not W) that also get a 95 %
        profile-likelihood interval
        (:func:`identification.fit.uncertainty.profile_interval`), for those
        whose linearised interval is unreliable: ``("tau_theta_a",
        "V_theta_a")`` is the pair docs/validation.md finds undercovered.
        About a minute per parameter and driver on 300 s trials; off by
        default.
    polish_max_nfev : int
        Budget of the final polish (:func:`identification.fit.uncertainty.polish`):
        after the steps, every parameter but W is re-minimised by
        trust-region least squares, at most this many residual evaluations
        (plus one Jacobian per iteration), so the reported set is the
        criterion's minimum; 0 turns the polish off (the paper's procedure
        ends at step 4).
    """

    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    later_n_gen: int = 10
    steps: tuple = (1, 2, 3, 4)
    per_trial: bool = True
    trials: tuple = None
    bj_orders: tuple = (6, 5, 5, 5)
    bj_delay_range: tuple = (0, 40)
    bj_focus: str = "simulation"
    cutoff: dict = field(default_factory=dict)
    bounds: dict = field(default_factory=dict)
    averaged: bool = True
    averaged_W: str = "scaled"
    sensitivity_step: float = 1e-4
    snr: bool = True
    profile_intervals: tuple = ()
    polish_max_nfev: int = 50

    def __post_init__(self):
        # a typed schema: bools are bools, whole numbers are whole numbers, every range is checked
        if not isinstance(self.optimizer, OptimizerConfig):
            raise sf.ParameterError(f"optimizer: expected an optimizer table, got {self.optimizer!r}")
        for name in ("per_trial", "averaged", "snr"):
            if not isinstance(getattr(self, name), bool):
                raise sf.ParameterError(f"{name}: expected true or false, got {getattr(self, name)!r}")
        object.__setattr__(self, "later_n_gen", _whole(self.later_n_gen, "later_n_gen", low=0))
        object.__setattr__(self, "polish_max_nfev", _whole(self.polish_max_nfev, "polish_max_nfev", low=0))
        if isinstance(self.profile_intervals, str) or not _is_list(self.profile_intervals):
            raise sf.ParameterError(
                f"profile_intervals: expected a list of parameter names, got {self.profile_intervals!r}"
            )
        names = tuple(self.profile_intervals)
        for name in names:
            if not isinstance(name, str) or name not in sf.IDENTIFIED or name == "W":
                raise sf.ParameterError(
                    f"profile_intervals: {name!r} is not an identified parameter other than W "
                    f"(known: {', '.join(n for n in sf.IDENTIFIED if n != 'W')})"
                )
        if len(set(names)) != len(names):
            raise sf.ParameterError(f"profile_intervals: a parameter is given twice in {list(names)}")
        object.__setattr__(self, "profile_intervals", names)
        if not _is_list(self.steps):
            raise sf.ParameterError(f"steps: expected an increasing subset of 1-4 starting at 1, got {self.steps!r}")
        steps = tuple(_whole(v, "steps", low=1) for v in self.steps)
        if not steps or any(s not in (1, 2, 3, 4) for s in steps) or list(steps) != sorted(set(steps)) or steps[0] != 1:
            raise sf.ParameterError(f"steps: expected an increasing subset of 1-4 starting at 1, got {self.steps!r}")
        object.__setattr__(self, "steps", steps)
        if self.trials is not None:
            trials = self.trials
            if not _is_list(trials):
                raise sf.ParameterError(f"trials: expected a list of trial numbers, got {trials!r}")
            trials = tuple(trials)
            if (
                not trials
                or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in trials)
                or len(set(trials)) != len(trials)
            ):
                raise sf.ParameterError(f"trials: expected distinct positive trial numbers, got {list(trials)!r}")
            object.__setattr__(self, "trials", trials)
        if self.bj_focus not in ("simulation", "prediction"):
            raise sf.ParameterError(f"bj_focus: expected 'simulation' or 'prediction', got {self.bj_focus!r}")
        if self.averaged_W not in ("scaled", "mean"):
            raise sf.ParameterError(f"averaged_W: expected 'scaled' or 'mean', got {self.averaged_W!r}")
        if not _is_list(self.bj_orders) or len(self.bj_orders) != 4:
            raise sf.ParameterError(
                f"bj_orders: expected [nb >= 1, nc, nd, nf] (whole numbers up to "
                f"{MAX_BJ_ORDER}), got {self.bj_orders!r}"
            )
        orders = tuple(_whole(o, "bj_orders", low=0, high=MAX_BJ_ORDER) for o in self.bj_orders)
        if orders[0] < 1:
            raise sf.ParameterError(f"bj_orders: nb must be >= 1, got {list(orders)}")
        object.__setattr__(self, "bj_orders", orders)
        if not _is_list(self.bj_delay_range) or len(self.bj_delay_range) != 2:
            raise sf.ParameterError(
                f"bj_delay_range: expected [lowest, highest] in samples, got {self.bj_delay_range!r}"
            )
        lo, hi = (_whole(v, "bj_delay_range", low=0, high=MAX_BJ_DELAY) for v in self.bj_delay_range)
        if lo > hi:
            raise sf.ParameterError(f"bj_delay_range: lowest {lo} is above highest {hi}")
        object.__setattr__(self, "bj_delay_range", (lo, hi))
        if (
            not isinstance(self.sensitivity_step, (int, float))
            or isinstance(self.sensitivity_step, bool)
            or not 0.0 < self.sensitivity_step <= 0.1
        ):
            raise sf.ParameterError(f"sensitivity_step: expected a number in (0, 0.1], got {self.sensitivity_step!r}")
        object.__setattr__(self, "sensitivity_step", float(self.sensitivity_step))
        if not isinstance(self.cutoff, dict):
            raise sf.ParameterError(f"cutoff: expected a table of trial number = f_c [Hz], got {self.cutoff!r}")
        cutoff = {}
        for key, value in self.cutoff.items():
            n = key if isinstance(key, int) and not isinstance(key, bool) else None
            if isinstance(key, str) and key.strip().isdigit():
                n = int(key)
            if n is None or n < 1:
                raise sf.ParameterError(f"cutoff: key {key!r} is not a trial number")
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise sf.ParameterError(f"cutoff {n}: expected a positive number of Hz, got {value!r}")
            cutoff[n] = float(value)
        object.__setattr__(self, "cutoff", cutoff)
        if not isinstance(self.bounds, dict):
            raise sf.ParameterError(f"bounds: expected a table of name = [low, high], got {self.bounds!r}")
        bounds = {}
        for name, bnd in self.bounds.items():
            if (
                not _is_list(bnd)
                or len(bnd) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in bnd)
            ):
                raise sf.ParameterError(f"bounds {name}: expected [low, high], got {bnd!r}")
            bounds[name] = (float(bnd[0]), float(bnd[1]))
        sf.default_bounds(**bounds)  # unknown names / lower >= upper: one-line error
        for name, (lo, hi) in bounds.items():
            try:  # the physical range of each parameter (e.g. c_a > 0, k_r >= 0)
                sf.DriverParams().replace(**{name: lo})
                sf.DriverParams().replace(**{name: hi})
            except sf.ParameterError as exc:
                raise sf.ParameterError(f"bounds: {exc}") from None
        object.__setattr__(self, "bounds", bounds)

    def replace(self, **changes) -> FitConfig:
        """Copy with some settings changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON/TOML-friendly dict of every setting."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["optimizer"] = self.optimizer.to_dict()
        d["steps"] = list(self.steps)
        d["trials"] = None if self.trials is None else list(self.trials)
        d["bj_orders"] = list(self.bj_orders)
        d["bj_delay_range"] = list(self.bj_delay_range)
        d["cutoff"] = {str(k): v for k, v in self.cutoff.items()}
        d["bounds"] = {k: list(v) for k, v in self.bounds.items()}
        d["profile_intervals"] = list(self.profile_intervals)
        return d

    @classmethod
    def from_dict(cls, data, *, base=None, source="config") -> FitConfig:
        """Settings from a dict (as written by :meth:`to_dict`), over ``base``."""
        base = FitConfig() if base is None else base
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise sf.ParameterError(f"{source}: unknown setting '{unknown[0]}' (known: {', '.join(sorted(known))})")
        changes = dict(data)
        if "optimizer" in changes:
            opt = changes["optimizer"]
            if not isinstance(opt, dict):
                raise sf.ParameterError(f"{source}: [optimizer] must be a table")
            merged = base.optimizer.to_dict()
            bad = sorted(set(opt) - set(merged))
            if bad:
                raise sf.ParameterError(
                    f"{source}: unknown optimizer setting '{bad[0]}' (known: {', '.join(sorted(merged))})"
                )
            merged.update(opt)
            try:
                changes["optimizer"] = OptimizerConfig.from_dict(merged)
            except sf.ParameterError as exc:
                raise sf.ParameterError(f"{source}: [optimizer] {exc}") from None
        try:
            return dataclasses.replace(base, **changes)
        except sf.ParameterError as exc:
            raise sf.ParameterError(f"{source}: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise sf.ParameterError(f"{source}: {exc}") from None


PROFILES = {
    "paper": FitConfig(optimizer=OptimizerConfig(pop_size=100, n_gen=20, n_refine=3, sqp_max_iter=100), later_n_gen=8),
    "quick": FitConfig(optimizer=OptimizerConfig(pop_size=30, n_gen=5, n_refine=1, sqp_max_iter=30), later_n_gen=2),
    "ci": FitConfig(
        optimizer=OptimizerConfig(pop_size=16, n_gen=2, n_refine=1, sqp_max_iter=12),
        later_n_gen=1,
        bj_delay_range=(0, 30),
        snr=False,
        polish_max_nfev=10,
    ),
}
"""dict of str to FitConfig: named profiles.

``paper`` (default)
    The paper's 100 random starting points, 20 GA generations in step 1, 8
    in the later steps, SQP from the best 3.
``quick``
    For the demo: 30 individuals, 5 generations (2 later), SQP (30 iterations) from the best one.
``ci``
    For tests: 16 individuals, 2 generations, one short SQP, a short polish.
"""


def profile(name: str) -> FitConfig:
    """A named profile (``paper``, ``quick``, ``ci``)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise sf.ParameterError(f"--profile: unknown profile {name!r} (known: {', '.join(PROFILES)})") from None


def load_config(path, *, base: FitConfig | None = None) -> FitConfig:
    """Read a TOML config file over ``base`` (a profile); unknown keys are refused."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise sf.ParameterError(f"{path}: config file not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise sf.ParameterError(f"{path}: not valid TOML ({str(exc).splitlines()[0]})") from None
    return FitConfig.from_dict(data, base=base, source=str(path))
