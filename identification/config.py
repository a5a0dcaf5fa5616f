"""Settings of the identification procedure, the named profiles and the TOML config file.

Every setting of ``steerfeel fit`` lives in :class:`FitConfig`; a profile
(``paper``, ``quick``, ``ci``) is a named instance, and a TOML file
(``--config fit.toml``) overrides any of its settings.  The documented
default file is ``docs/fit.toml``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import steerfeel as sf

from .optimize import OptimizerConfig

__all__ = ["FitConfig", "PROFILES", "load_config", "profile"]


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
        (:func:`identification.uncertainty.profile_interval`), for those
        whose linearised interval is unreliable: ``("tau_theta_a",
        "V_theta_a")`` is the pair docs/validation.md finds undercovered.
        About a minute per parameter and driver on 300 s trials; off by
        default.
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

    def __post_init__(self):
        if isinstance(self.profile_intervals, str):
            raise sf.ParameterError(f"profile_intervals: expected a list of parameter names, "
                                    f"got {self.profile_intervals!r}")
        names = tuple(self.profile_intervals)
        for name in names:
            if name not in sf.IDENTIFIED or name == "W":
                raise sf.ParameterError(f"profile_intervals: '{name}' is not an identified parameter other than W "
                                        f"(known: {', '.join(n for n in sf.IDENTIFIED if n != 'W')})")
        if len(set(names)) != len(names):
            raise sf.ParameterError(f"profile_intervals: a parameter is given twice in {list(names)}")
        object.__setattr__(self, "profile_intervals", names)
        steps = tuple(int(s) for s in self.steps)
        if not steps or any(s not in (1, 2, 3, 4) for s in steps) or list(steps) != sorted(set(steps)) \
                or steps[0] != 1:
            raise sf.ParameterError(f"steps: expected an increasing subset of 1-4 starting at 1, got {self.steps!r}")
        object.__setattr__(self, "steps", steps)
        if self.trials is not None:
            trials = self.trials
            if isinstance(trials, (str, bytes)) or not hasattr(trials, "__iter__"):
                raise sf.ParameterError(f"trials: expected a list of trial numbers, got {trials!r}")
            trials = tuple(trials)
            if not trials or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in trials) \
                    or len(set(trials)) != len(trials):
                raise sf.ParameterError(f"trials: expected distinct positive trial numbers, got {list(trials)!r}")
            object.__setattr__(self, "trials", trials)
        if self.bj_focus not in ("simulation", "prediction"):
            raise sf.ParameterError(f"bj_focus: expected 'simulation' or 'prediction', got {self.bj_focus!r}")
        if self.averaged_W not in ("scaled", "mean"):
            raise sf.ParameterError(f"averaged_W: expected 'scaled' or 'mean', got {self.averaged_W!r}")
        if len(self.bj_orders) != 4 or any(int(o) < 0 for o in self.bj_orders) or int(self.bj_orders[0]) < 1:
            raise sf.ParameterError(f"bj_orders: expected (nb >= 1, nc, nd, nf >= 0), got {self.bj_orders!r}")
        object.__setattr__(self, "bj_orders", tuple(int(o) for o in self.bj_orders))
        object.__setattr__(self, "bj_delay_range", tuple(int(o) for o in self.bj_delay_range))
        object.__setattr__(self, "cutoff", {int(k): float(v) for k, v in dict(self.cutoff).items()})
        bounds = {k: tuple(float(x) for x in v) for k, v in dict(self.bounds).items()}
        sf.default_bounds(**bounds)  # unknown names / lower >= upper: one-line error
        for name, (lo, hi) in bounds.items():
            try:  # the physical range of each parameter (e.g. c_a > 0, k_r >= 0)
                sf.DriverParams().replace(**{name: lo})
                sf.DriverParams().replace(**{name: hi})
            except sf.ParameterError as exc:
                raise sf.ParameterError(f"bounds: {exc}") from None
        object.__setattr__(self, "bounds", bounds)
        if int(self.later_n_gen) < 0:
            raise sf.ParameterError(f"later_n_gen must be >= 0, got {self.later_n_gen!r}")

    def replace(self, **changes) -> "FitConfig":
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
    def from_dict(cls, data, *, base=None, source="config") -> "FitConfig":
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
                raise sf.ParameterError(f"{source}: unknown optimizer setting '{bad[0]}' "
                                        f"(known: {', '.join(sorted(merged))})")
            merged.update(opt)
            changes["optimizer"] = OptimizerConfig.from_dict(merged)
        if "cutoff" in changes:
            changes["cutoff"] = {int(k): v for k, v in changes["cutoff"].items()}
        try:
            return dataclasses.replace(base, **changes)
        except sf.ParameterError as exc:
            raise sf.ParameterError(f"{source}: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise sf.ParameterError(f"{source}: {exc}") from None


PROFILES = {
    "paper": FitConfig(optimizer=OptimizerConfig(pop_size=100, n_gen=20, n_refine=3, sqp_max_iter=100),
                       later_n_gen=8),
    "quick": FitConfig(optimizer=OptimizerConfig(pop_size=30, n_gen=5, n_refine=1, sqp_max_iter=30),
                       later_n_gen=2),
    "ci": FitConfig(optimizer=OptimizerConfig(pop_size=16, n_gen=2, n_refine=1, sqp_max_iter=12),
                    later_n_gen=1, bj_delay_range=(0, 30), snr=False),
}
"""dict of str to FitConfig: named profiles.

``paper`` (default)
    The paper's 100 random starting points, 20 GA generations in step 1, 8
    in the later steps, SQP from the best 3.
``quick``
    For the demo: 30 individuals, 5 generations (2 later), SQP (30 iterations) from the best one.
``ci``
    For tests: 16 individuals, 2 generations, one short SQP.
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
