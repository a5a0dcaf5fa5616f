"""The identification procedure of Niu & Cole [1]_ for one driver.

:func:`identify` takes one driver's trial records and runs:

0. a Box-Jenkins fit per trial (the trial's excited input only) over the
   identification window: the upper bound on VAF and the noise model of the
   weighted prediction error (eq. 3);
1. step 1 (Table 2): all eleven parameters, GA then SQP; then W is scaled to
   the prediction error (:mod:`identification.fit.noise`);
2. step 2: W fixed, the other ten;
3. step 3: the neuromuscular three (``c_a``, ``I_arm``, ``k_r``), the rest
   fixed at step 2;
4. step 4: ``W``, ``t_s`` from step 2, ``c_a``, ``I_arm``, ``k_r`` from
   step 3, the remaining six identified;
5. a polish: every parameter but W re-minimised by least squares from the
   step-4 optimum (:func:`~identification.fit.uncertainty.polish`), so
   the reported set is the criterion's minimum; then the uncertainty of the
   single set (sandwich standard errors, Cramér-Rao bounds, correlations,
   flags for unseen parameters and parameters at a bound; W's standard
   error from its noise equation) and the configured profile intervals; a
   profile meeting a lower point moves the estimate there and this stage
   runs again (at most twice);
6. per-trial sets: from the single set, W from that trial's noise equation,
   ``I_arm`` and ``t_s`` fixed, the rest identified (GA, SQP, polish)
   except parameters the trial cannot see (Cramér-Rao bound above
   magnitude), which keep their single-set values and are flagged;
7. validation: VAF (eq. 4) and model efficiency on the identification and
   validation windows for every set and trial, beside the Box-Jenkins VAF.

Each stage can be checkpointed (``checkpoint=`` a directory): finished
stages are written atomically and reloaded on the next call with the same
data, settings and seed, so an interrupted fit resumes where it stopped and
gives the same numbers as an uninterrupted one.

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024, sections 4 and 5, Table 2.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import steerfeel as sf
from identification import metrics
from identification.engine.optimize import FitResult, minimize
from identification.engine.problem import Problem
from identification.estimator.boxjenkins import box_jenkins
from identification.fit.checkpoint import Checkpoint, RestoredNoiseModel, derived_seed, fingerprint, software_versions
from identification.fit.config import FitConfig
from identification.fit.noise import propagate_W_uncertainty, scale_process_noise
from identification.fit.objective import PredictionError, TrialTarget, identification_window, trial_for_record
from identification.fit.plan import stage_plan
from identification.fit.uncertainty import PROFILE_RTOL, assess_uncertainty, polish, profile_interval
from identification.fit.validation import validation_table
from steerfeel.files import atomic_write_json, atomic_write_text, json_default
from steerfeel.threads import DEFAULT_BLAS_THREADS, blas_limits

__all__ = [
    "STEP_FREE",
    "NEUROMUSCULAR",
    "identify",
    "IdentificationResult",
    "excited_inputs",
    "effective_config",
    "fit_box_jenkins",
    "box_jenkins_summary",
    "local_problem",
    "validation_table",
]

NEUROMUSCULAR = ("c_a", "I_arm", "k_r")
STEP_FREE = {
    1: tuple(sf.IDENTIFIED),
    2: tuple(n for n in sf.IDENTIFIED if n != "W"),
    3: NEUROMUSCULAR,
    4: ("V_e", "V_psi", "V_theta_a", "q_e", "tau_vi", "tau_theta_a"),
}
"""dict of int to tuple: the parameters identified in each step (paper Table 2)."""

PER_TRIAL_FIXED = ("I_arm", "t_s", "W")
MAX_REPOLISH = 2
"""int: polishes of the single set after the first, where a profile interval meets a lower point."""


def excited_inputs(record) -> tuple:
    """The inputs a record's trial excites (``("T_d",)``, ``("r",)``...), from its experiment."""
    return trial_for_record(record).excited_inputs


def fit_box_jenkins(record, config: FitConfig):
    """Box-Jenkins fit of one trial on its identification window, its excited inputs only.

    Returns the fit and the input name (a list of names when the trial
    excites several: a multi-input fit).
    """
    k0, k1 = identification_window(record)
    names = excited_inputs(record)
    nb, nc, nd, nf = config.bj_orders
    y = np.asarray(record.theta_sw, float)
    u = _bj_input(record, names)
    res = box_jenkins(
        y[k0:k1],
        u[k0:k1],
        nb=nb,
        nc=nc,
        nd=nd,
        nf=nf,
        delays=None,
        delay_range=config.bj_delay_range,
        focus=config.bj_focus,
    )
    return res, names[0] if len(names) == 1 else list(names)


def _bj_input(record, name):
    names = [name] if isinstance(name, str) else list(name)
    cols = [np.asarray(record[n], float) for n in names]
    return cols[0] if len(cols) == 1 else np.column_stack(cols)


def box_jenkins_summary(record, bj, name) -> dict:
    """What a fit keeps of one trial's Box-Jenkins model: its polynomials, delays, noise variance and VAF.

    Parameters
    ----------
    record : steerfeel.TrialData
        The prepared record (its ``theta_sw`` [rad] and windows).
    bj : identification.estimator.boxjenkins.BoxJenkinsResult
        The fit (:func:`fit_box_jenkins`).
    name : str or list of str
        The input (inputs) of the fit.

    Returns
    -------
    dict
        ``input``, ``delays`` [samples], ``noise_variance`` [rad^2], ``B``,
        ``F``, ``C``, ``D`` (coefficients; the checkpointed form, restored
        by :class:`identification.fit.checkpoint.RestoredNoiseModel`) and
        ``vaf_identification`` / ``vaf_validation`` [%] for the windows the
        record declares.
    """
    y = np.asarray(record.theta_sw, float)
    u = _bj_input(record, name)
    sim = bj.simulate(u)
    out = {
        "input": name,
        "delays": list(bj.delays),
        "noise_variance": float(bj.noise_variance),
        "B": [list(map(float, b)) for b in bj.B],
        "F": [list(map(float, f)) for f in bj.F],
        "C": list(map(float, bj.C)),
        "D": list(map(float, bj.D)),
    }
    for win in ("identification", "validation"):
        if win in (record.metadata.get("windows") or {}):
            k0, k1 = identification_window(record, win)
            out[f"vaf_{win}"] = metrics.vaf(y[k0:k1], sim[k0:k1])
    return out


def profile_interval_text(name, iv) -> str:
    """One line for a profile interval of :attr:`IdentificationResult.profile_intervals`."""
    if "error" in iv:
        return f"{name}: {iv['error']}"
    ends = (
        f"{iv['lower']:.4g}{' (open: bound)' if iv['lower_open'] else ''} .. "
        f"{iv['upper']:.4g}{' (open: bound)' if iv['upper_open'] else ''}"
    )
    return (
        f"{name}: {100 * iv['level']:.0f} % profile-likelihood interval {ends} "
        f"(linearised {iv['linear_lower']:.4g} .. {iv['linear_upper']:.4g})"
        f"{', disjoint: the hull of several basins' if iv.get('disjoint') else ''}"
        f"{'' if iv['converged'] else ', not converged'}"
    )


@dataclass
class IdentificationResult:
    """Outcome of :func:`identify` for one driver.

    Attributes
    ----------
    driver : str
    params : steerfeel.DriverParams
        The single parameter set (step 4, polished), feeds straight into
        ``simulate``.
    se : dict
        Standard error per identified parameter [its unit] (nan where not
        estimated).
    crb : dict
        Cramér-Rao lower bound per parameter.
    flags : dict
        ``unseen`` (parameters the data cannot pin down), ``at_bound``,
        ``W_scaling`` (the noise-scaling message), ``W_uncertainty``,
        ``uncertainty`` (messages), ``correlated`` (pairs of estimates with
        ``|correlation| > 0.95``, whose linearised intervals are unreliable:
        ``{"names", "correlation", "message"}`` each).
    correlation : dict
        ``names`` and ``matrix`` of the estimates' correlation.
    vaf : dict
        :func:`validation_table` of the single set.
    box_jenkins : dict
        Per trial: delays, noise variance, VAF on both windows.
    steps : list of dict
        Per step: free parameters, optimum, cost, evaluations, GA logbook,
        SQP summaries.
    polish : list of dict
        :meth:`identification.fit.uncertainty.Polish.to_dict` of each polish
        of the single set (one, or more where a profile interval met a lower
        point; ``{"error": ...}`` where not computable); empty when
        ``config.polish_max_nfev`` is 0.
    per_trial : dict
        ``trial -> {params, se, vaf, flags}``.
    config : dict
    seed : int
    versions : dict
    snr : dict
        The SNR re-identification (paper section 5), when run.
    profile_intervals : dict
        ``name -> ProfileInterval.to_dict()`` for the parameters of
        ``config.profile_intervals`` (95 % profile-likelihood intervals of
        the single set; ``{"error": ...}`` where not computable).
    experiment : dict
        The experiment of the fit: ``name``, ``hash``, ``toml`` (its whole
        definition, :meth:`steerfeel.Experiment.to_toml`) and
        ``record_stds`` (``trial -> {input: std}`` estimated for the
        disturbances declared ``std = "record"``); :meth:`rebuild_experiment`
        rebuilds it.  ``config`` holds the effective settings (trials,
        cut-offs, search bounds).
    """

    driver: str
    params: object
    se: dict
    crb: dict
    flags: dict
    correlation: dict
    vaf: dict
    box_jenkins: dict
    steps: list
    per_trial: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    seed: int = 0
    versions: dict = field(default_factory=dict)
    snr: dict = field(default_factory=dict)
    profile_intervals: dict = field(default_factory=dict)
    experiment: dict = field(default_factory=dict)
    polish: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-serialisable dict (``params`` as a dict of every field)."""
        out = {
            k: getattr(self, k)
            for k in (
                "driver",
                "se",
                "crb",
                "flags",
                "correlation",
                "vaf",
                "box_jenkins",
                "steps",
                "config",
                "seed",
                "versions",
                "snr",
                "profile_intervals",
                "experiment",
                "polish",
            )
        }
        out["params"] = self.params.as_dict()
        out["per_trial"] = {str(n): {**v, "params": v["params"].as_dict()} for n, v in self.per_trial.items()}
        out["vaf"] = {str(k): v for k, v in self.vaf.items()}
        out["box_jenkins"] = {str(k): v for k, v in self.box_jenkins.items()}
        return json.loads(json.dumps(out, default=json_default))

    @classmethod
    def from_dict(cls, d) -> IdentificationResult:
        """Inverse of :meth:`to_dict`."""
        per_trial = {int(n): {**v, "params": sf.DriverParams(**v["params"])} for n, v in d.get("per_trial", {}).items()}
        return cls(
            driver=d["driver"],
            params=sf.DriverParams(**d["params"]),
            se=d["se"],
            crb=d["crb"],
            flags=d["flags"],
            correlation=d["correlation"],
            vaf={int(k): v for k, v in d["vaf"].items()},
            box_jenkins={int(k): v for k, v in d["box_jenkins"].items()},
            steps=d["steps"],
            per_trial=per_trial,
            config=d.get("config", {}),
            seed=d.get("seed", 0),
            versions=d.get("versions", {}),
            snr=d.get("snr", {}),
            profile_intervals=d.get("profile_intervals", {}),
            experiment=d.get("experiment", {}),
            polish=d.get("polish", []),
        )

    def rebuild_experiment(self):
        """The :class:`steerfeel.Experiment` of the fit (``niu_cole_2024`` for results that predate experiments)."""
        if not self.experiment:
            return sf.EXPERIMENTS[sf.DEFAULT_EXPERIMENT]
        return sf.experiment_from_header(self.experiment, source=f"result of {self.driver}")

    def _status(self, name, *, unseen, at_bound):
        # a parameter's status, by the flags: the label given for unseen or at its bound, else "identified"
        if name in self.flags.get("unseen", ()):
            return unseen
        if name in self.flags.get("at_bound", ()):
            return at_bound
        return "identified"

    def save(self, directory) -> None:
        """Write ``result.json`` and ``params.csv`` (name, value, se, crb, unit, status) atomically."""
        directory = Path(directory)
        atomic_write_json(directory / "result.json", self.to_dict(), parents=True)
        lines = ["name,value,se,crb,unit,status"]
        for name in sf.IDENTIFIED:
            status = self._status(name, unseen="unseen", at_bound="at_bound")
            unit = sf.parameter_info(name)["unit"]
            lines.append(
                f"{name},{getattr(self.params, name)!r},{self.se.get(name, float('nan'))!r},"
                f"{self.crb.get(name, float('nan'))!r},{unit},{status}"
            )
        atomic_write_text(directory / "params.csv", "\n".join(lines) + "\n")

    @classmethod
    def load(cls, directory) -> IdentificationResult:
        """Read ``result.json`` from a directory."""
        return cls.from_dict(json.loads((Path(directory) / "result.json").read_text()))

    def table(self) -> str:
        """Plain-text table of the single set: value ± se, CRB, status."""
        rows = [f"{'name':12s} {'value':>12s} {'se':>10s} {'CRB':>10s}  status"]
        for name in sf.IDENTIFIED:
            status = self._status(name, unseen="unseen (kept, not identified)", at_bound="at bound")
            rows.append(
                f"{name:12s} {getattr(self.params, name):12.5g} {self.se.get(name, float('nan')):10.3g} "
                f"{self.crb.get(name, float('nan')):10.3g}  {status}"
            )
        rows += [profile_interval_text(name, iv) for name, iv in self.profile_intervals.items()]
        return "\n".join(rows)

    def to_frame(self):
        """The parameter table as a :class:`pandas.DataFrame` (pandas is optional).

        One row per identified parameter (index ``parameter``), columns
        ``value`` [unit], ``se`` [unit], ``crb``, ``unit``, ``status``
        (``identified``, ``unseen``, ``at_bound``).

        Raises
        ------
        steerfeel.ParameterError
            pandas is not installed.
        """
        from identification.report.results import result_frame

        return result_frame(self)

    def to_latex(self) -> str:
        r"""The parameter table as a booktabs LaTeX ``tabular`` (needs booktabs and siunitx).

        Columns parameter, unit, value, standard error, status; numbers in
        ``\num{}``, the se to 2 significant digits and the value to the same
        decimal place (:func:`identification.report.results.round_to_se`).
        """
        from identification.report.results import latex_table

        return latex_table(self)

    def plot(self, *, names=None):
        """Figure of this result's parameter set (:func:`identification.report.figures.plot_parameter_sets`).

        Parameters
        ----------
        names : sequence of str, optional
            Parameters to show (default the eleven identified ones).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from identification.report.figures import plot_parameter_sets

        return plot_parameter_sets({self.driver: self}, names=names)


def local_problem(targets, params, free, config):
    """The weighted prediction error over ``targets`` around ``params``, ``free`` searched in the config's bounds.

    Parameters
    ----------
    targets : list of identification.fit.objective.TrialTarget
        The trials.
    params : steerfeel.DriverParams
        The base set (the parameters not in ``free`` keep its values).
    free : sequence of str
        The parameters searched.
    config : identification.fit.config.FitConfig
        Its ``bounds`` give the search bounds [each parameter's unit].

    Returns
    -------
    tuple
        ``(objective, problem)``: the
        :class:`~identification.fit.objective.PredictionError` and the
        :class:`~identification.engine.problem.Problem` over ``free``.
    """
    objective = PredictionError(targets, base=params)
    bounds = sf.default_bounds(**config.bounds)
    return objective, Problem.from_params(list(free), bounds={n: bounds[n] for n in free}, objective=objective)


@dataclass(frozen=True)
class FitContext:
    """What every stage of one driver's fit shares (internal to :func:`identify`).

    Attributes
    ----------
    config : FitConfig
        The effective settings (:func:`effective_config`).
    seed : int
        The user's seed; each stage draws from
        :func:`~identification.fit.checkpoint.derived_seed` of it.
    engine : identification.engine.parallel.Engine or None
        Parallel map for objective evaluations (None: serial).
    progress : callable or None
        Called with a dict at the start and end of a stage.
    checkpoint : identification.fit.checkpoint.Checkpoint
        Where finished stages are saved and reloaded.
    driver : str
        Driver id, for the progress reports.
    """

    config: FitConfig
    seed: int
    engine: object
    progress: object
    checkpoint: Checkpoint
    driver: str

    def report(self, stage, event, **info) -> None:
        """Send ``{"driver", "stage", "event", **info}`` to :attr:`progress`, if any."""
        if self.progress:
            self.progress({"driver": self.driver, "stage": stage, "event": event, **info})

    def search_progress(self, stage):
        """The optimiser's progress callback for ``stage``: ``"progress"`` events with ``fraction`` done.

        A GA generation ``g`` of ``n_gen`` counts as ``(g + 1) / (n_gen + 1)``
        of the search's first half, SQP start ``k`` of ``n`` finished as
        ``(k + 1) / n`` of its second half (a display's estimate only).
        """

        def forward(ev):
            if ev.get("stage") == "ga":
                gen, n_gen = int(ev.get("gen") or 0), int(ev.get("n_gen") or 0)
                fraction = 0.5 * (gen + 1) / (n_gen + 1)
                self.report(stage, "progress", part=f"GA generation {gen}/{n_gen}", fraction=fraction)
            elif ev.get("stage") == "sqp":
                k, n = int(ev.get("start", 0)), max(int(ev.get("n_starts", 1)), 1)
                self.report(stage, "progress", part=f"SQP start {k + 1}/{n}", fraction=0.5 + 0.5 * (k + 1) / n)

        return forward


def _run_step(ctx: FitContext, stage, *, free, base, targets, seed_key, initial, n_gen):
    """One GA + SQP search of ``free`` from ``initial``, seeded by ``derived_seed(ctx.seed, seed_key)``."""
    ckpt, config = ctx.checkpoint, ctx.config
    saved = ckpt.load(stage)
    if saved is not None:
        fit = FitResult.from_dict(saved)
    else:
        ctx.report(stage, "start", free=list(free))
        _, problem = local_problem(targets, base, free, config)
        bounds = problem.bounds
        fit = minimize(
            problem,
            seed=derived_seed(ctx.seed, seed_key),
            config=config.optimizer,
            n_gen=n_gen,
            initial=[{n: min(max(initial[n], bounds[n][0]), bounds[n][1]) for n in free}],
            engine=ctx.engine,
            progress=ctx.search_progress(stage) if ctx.progress else None,
        )
        ckpt.save(stage, fit.to_dict())
    ctx.report(stage, "done", fun=fit.fun)
    summary = {
        "stage": stage,
        "free": list(free),
        "x": fit.x,
        "fun": fit.fun,
        "source": fit.source,
        "n_evaluations": fit.n_evaluations,
        "n_penalised": fit.n_penalised,
        "logbook": fit.logbook,
        "sqp": fit.sqp,
        "ga_best": fit.ga_best,
    }
    return base.replace(**fit.x), summary


def _polish(ctx: FitContext, stage, *, targets, params, free):
    """``params`` polished over ``free`` (checkpointed): ``(params, summary)``.

    The summary is :meth:`Polish.to_dict`, or ``{"error": ...}`` where the
    criterion is not finite at ``params`` (then ``params`` is returned as
    it is).
    """
    ckpt, config = ctx.checkpoint, ctx.config
    saved = ckpt.load(stage)
    if saved is None:
        ctx.report(stage, "start", free=list(free))
        objective, problem = local_problem(targets, params, free, config)
        try:
            saved = polish(
                objective, problem, {n: getattr(params, n) for n in free}, max_nfev=config.polish_max_nfev
            ).to_dict()
        except ArithmeticError as exc:
            saved = {"error": f"polish not done: {exc}"}
        ckpt.save(stage, saved)
        ctx.report(stage, "done", fun=saved.get("fun", float("nan")))
    if "error" in saved or not saved["fun"] < saved["fun_start"]:
        return params, saved
    return params.replace(**saved["values"]), saved


def _polish_message(rounds, *, last_step) -> str:
    """One line on what the polish of the single set changed (``last_step``: the step it started from)."""
    done = [r for r in rounds if "error" not in r]
    if not done:
        return rounds[-1]["error"] if rounds else ""
    first, last = done[0], done[-1]
    start, end = first["start"], last["values"]
    rel = {n: abs(end[n] - start[n]) / max(abs(start[n]), 1e-300) for n in start}
    big = sorted(rel, key=rel.get, reverse=True)[:3]
    moves = ", ".join(f"{n} {start[n]:.4g} -> {end[n]:.4g}" for n in big if rel[n] > 1e-3)
    again = f" in {len(done)} polishes (a profile interval met a lower point)" if len(done) > 1 else ""
    return (
        f"the step-{last_step} optimum was polished{again}: criterion {first['fun_start']:.6g} -> {last['fun']:.6g}"
        + (f"; largest moves: {moves}" if moves else "; no parameter moved by more than 0.1 %")
    )


def _lower_profile_point(profiles):
    """The optimum of the profile interval whose minimum lies clearly below the estimate, or None."""
    best = None
    for iv in profiles.values():
        if "error" in iv or not iv.get("optimum"):
            continue
        if iv["drop"] > PROFILE_RTOL * iv["threshold"] and (best is None or iv["drop"] > best["drop"]):
            best = iv
    return None if best is None else best["optimum"]


def _scale_W(ctx: FitContext, stage, *, targets, params):
    """W scaled to the prediction error of ``targets`` at ``params`` (checkpointed)."""
    ckpt = ctx.checkpoint
    saved = ckpt.load(stage)
    if saved is None:
        ns = scale_process_noise(targets, params, bounds=sf.default_bounds(**ctx.config.bounds)["W"])
        saved = {
            "W": ns.W,
            "se": ns.se,
            "bracketed": ns.bracketed,
            "message": ns.message,
            "model_variance": ns.model_variance,
            "residual_variance": ns.residual_variance,
        }
        ckpt.save(stage, saved)
    return saved


def _uncertainty(ctx: FitContext, stage, *, targets, params, free):
    """Standard errors, Cramér-Rao bounds and correlations of ``free`` at ``params`` (checkpointed)."""
    ckpt, config = ctx.checkpoint, ctx.config
    saved = ckpt.load(stage)
    if saved is None:
        ctx.report(stage, "start", free=list(free))
        objective, problem = local_problem(targets, params, free, config)
        values = {n: getattr(params, n) for n in free}
        try:
            unc = assess_uncertainty(objective, problem, values, step=config.sensitivity_step, engine=ctx.engine)
            saved = {
                "se": unc.se,
                "crb": unc.crb,
                "unseen": list(unc.unseen),
                "at_bound": list(unc.at_bound),
                "correlation": {"names": list(unc.names), "matrix": np.asarray(unc.correlation).tolist()},
                "message": "",
            }
        except ArithmeticError as exc:
            nan = {n: float("nan") for n in free}
            saved = {
                "se": nan,
                "crb": nan,
                "unseen": [],
                "at_bound": [],
                "correlation": {"names": list(free), "matrix": []},
                "message": f"uncertainty not computed: {exc}",
            }
        ckpt.save(stage, saved)
        ctx.report(stage, "done", fun=float("nan"))
    return saved


def _W_uncertainty(ctx: FitContext, stage, *, targets, params, scaling, unc):
    """se of W with the other estimates' covariance propagated (identification.fit.noise)."""
    if not math.isfinite(scaling.get("se", float("nan"))):
        return {"se": scaling.get("se", float("nan")), "message": ""}  # W at a bound or fixed by the user
    ckpt = ctx.checkpoint
    saved = ckpt.load(stage)
    if saved is None:
        names = list(unc["correlation"]["names"])
        corr = np.asarray(unc["correlation"]["matrix"], float)
        sd = np.array([unc["se"].get(n, float("nan")) for n in names], float)
        cov = corr * np.outer(sd, sd) if corr.shape == (len(names), len(names)) else np.full((0, 0), np.nan)
        saved = propagate_W_uncertainty(
            targets,
            params,
            names=names,
            cov=np.nan_to_num(cov, nan=0.0) if np.isfinite(sd).all() else cov,
            bounds=sf.default_bounds(**ctx.config.bounds),
        )
        W, Wr = float(params.W), saved["W_resolved"]
        saved["message"] = (
            f"se(W) {saved['se']:.3g} N m: {saved['se_sampling']:.3g} from the residual "
            f"variance, {saved['se_parameters']:.3g} propagated from the other estimates; the "
            f"equation at the final set gives W = {Wr:.4g} N m"
        )
        if math.isfinite(saved["se"]) and math.isfinite(Wr) and abs(Wr - W) > 2.0 * saved["se"]:
            saved["message"] += f" ({abs(Wr - W) / saved['se']:.1f} se from the W kept since step 1)"
        ckpt.save(stage, saved)
    return saved


CORRELATED = 0.95
"""float: |correlation| above which a pair of estimates is flagged ``correlated``."""


def _correlated_pairs(correlation, *, profiled=()):
    """Flag entries ``{"names", "correlation", "message"}`` for pairs with |correlation| > :data:`CORRELATED`."""
    names = list(correlation.get("names") or ())
    corr = np.asarray(correlation.get("matrix") or [], float)
    if corr.shape != (len(names), len(names)):
        return []
    out = []
    for i in range(len(names)):
        for k in range(i + 1, len(names)):
            c = corr[i, k]
            if math.isfinite(c) and abs(c) > CORRELATED:
                pair = [names[i], names[k]]
                missing = [n for n in pair if n not in profiled]
                hint = (
                    f"; profile-likelihood intervals not computed for {', '.join(missing)} (config profile_intervals)"
                    if missing
                    else "; see their profile-likelihood intervals"
                )
                out.append(
                    {
                        "names": pair,
                        "correlation": float(c),
                        "message": f"{pair[0]} and {pair[1]} correlated ({c:+.3f}): their linearised "
                        f"intervals can be far too narrow (docs/validation.md){hint}",
                    }
                )
    return out


def _profile_interval(ctx: FitContext, stage, *, targets, params, free, name):
    """Profile-likelihood interval of one parameter of the single set (checkpointed)."""
    ckpt = ctx.checkpoint
    saved = ckpt.load(stage)
    if saved is None:
        ctx.report(stage, "start", free=[name])
        objective, problem = local_problem(targets, params, free, ctx.config)
        try:
            saved = profile_interval(
                objective,
                problem,
                {n: getattr(params, n) for n in free},
                name,
                step=ctx.config.sensitivity_step,
                engine=ctx.engine,
            ).to_dict()
        except ArithmeticError as exc:
            saved = {"name": name, "error": f"profile interval not computed: {exc}"}
        ckpt.save(stage, saved)
        ctx.report(stage, "done", fun=float("nan"))
    return saved


def _crb_unseen(ctx: FitContext, *, targets, params, candidates):
    """Parameters among ``candidates`` whose Cramér-Rao bound on these trials exceeds their magnitude."""
    objective, problem = local_problem(targets, params, candidates, ctx.config)
    unc = assess_uncertainty(
        objective,
        problem,
        {n: getattr(params, n) for n in candidates},
        step=ctx.config.sensitivity_step,
        engine=ctx.engine,
    )
    return list(unc.unseen), unc.crb


def effective_config(config: FitConfig, experiment) -> FitConfig:
    """The settings a fit in an experiment runs with: every default the experiment sets filled in.

    ``trials`` (the config's, else the experiment's fit trials, each
    declared), ``cutoff`` (the config's over the experiment's, for every
    declared trial) and ``bounds`` (every identified parameter: the
    config's over the experiment's over :func:`steerfeel.default_bounds`).

    Raises
    ------
    steerfeel.ParameterError
        A configured trial or cut-off the experiment does not declare, or a
        cut-off not below the Nyquist frequency.
    """
    trials = experiment.fit_trials if config.trials is None else config.trials
    for n in trials:
        if n not in experiment.trials:
            raise sf.ParameterError(
                f"config trials: trial {n} is not a trial of experiment {experiment.name!r} "
                f"(trials: {', '.join(map(str, sorted(experiment.trials)))})"
            )
    cutoff = dict(experiment.cutoff)
    for n, f in config.cutoff.items():
        if n not in experiment.trials:
            raise sf.ParameterError(f"config cutoff: trial {n} is not a trial of experiment {experiment.name!r}")
        if not 0.0 < f < 0.5 / experiment.dt:
            raise sf.ParameterError(
                f"config cutoff {n} = {f:g} Hz: must lie in (0, Nyquist = {0.5 / experiment.dt:g} Hz)"
            )
        cutoff[n] = f
    bounds = experiment.search_bounds(**config.bounds)
    return config.replace(trials=tuple(trials), cutoff=cutoff, bounds=bounds)


def identify(
    records,
    *,
    experiment=None,
    config: FitConfig | None = None,
    seed: int = 0,
    engine=None,
    progress=None,
    checkpoint=None,
    W_after_step1=None,
    driver=None,
    blas_threads: int = DEFAULT_BLAS_THREADS,
) -> IdentificationResult:
    """Identify one driver's parameters from their trial records.

    Parameters
    ----------
    records : dict or sequence of steerfeel.TrialData
        One driver's records (``trial -> TrialData`` or a list whose headers
        give the trial numbers); at least the trials the fit uses.
    experiment : steerfeel.Experiment, str or os.PathLike, optional
        The experiment: the fixed parameters of the apparatus, the trial
        definitions, the fit trials, cut-offs and bounds.  Default: the one
        the records carry when they all agree, ``niu_cole_2024`` for records
        that carry none (:func:`steerfeel.resolve_experiment`); an explicit
        experiment that disagrees with a record raises one
        :class:`steerfeel.DataError` naming the file and the field.
    config : FitConfig, optional
        Settings (default: the ``paper`` profile); its ``trials``,
        ``cutoff`` and ``bounds`` override the experiment's
        (:func:`effective_config`).
    seed : int
        Seed of every random draw of the fit (each stage gets its own
        stream from it).
    engine : identification.engine.parallel.Engine, optional
        Parallel map for objective evaluations (default serial).
    progress : callable, optional
        Called with a dict at the start and end of each stage.
    checkpoint : str or os.PathLike, optional
        Directory for stage checkpoints (resume).
    W_after_step1 : float, optional
        Fix W to this value after step 1 instead of scaling it (the
        averaged driver's alternative: the mean of the individual drivers'
        scaled W).
    driver : str, optional
        Driver id (default: from the records' metadata).
    blas_threads : int, optional
        BLAS threads of this process while it fits (default 1,
        :mod:`steerfeel.threads`): the same seed then gives the same numbers
        whatever the environment and on any number of workers.

    Returns
    -------
    IdentificationResult
    """
    with blas_limits(blas_threads):
        return _identify(
            records,
            experiment=experiment,
            config=config,
            seed=seed,
            engine=engine,
            progress=progress,
            checkpoint=checkpoint,
            W_after_step1=W_after_step1,
            driver=driver,
        )


def _identify(records, *, experiment, config, seed, engine, progress, checkpoint, W_after_step1, driver):
    from identification.fit.config import PROFILES

    config = PROFILES["paper"] if config is None else config
    if not isinstance(records, dict):
        records = list(records)
        for r in records:
            if r.metadata.get("trial") is None:
                raise sf.DataError(f"{r.metadata.get('file', '<record>')}: the record has no trial number")
        records = {int(r.metadata["trial"]): r for r in records}
    exp = sf.resolve_experiment(records.values(), experiment=experiment)
    config = effective_config(config, exp)
    missing = sorted(set(config.trials) - set(records))
    if missing:
        raise sf.DataError(f"driver {driver}: trial {missing[0]} missing (needed: {list(config.trials)})")
    records = {n: exp.prepare(records[n]) for n in config.trials}
    driver = driver or str(next(iter(records.values())).metadata.get("driver"))
    for rec in records.values():
        identification_window(rec)
    ckpt = Checkpoint(checkpoint, fingerprint(records, config, seed))
    ctx = FitContext(config=config, seed=seed, engine=engine, progress=progress, checkpoint=ckpt, driver=driver)
    # the trials of the SNR re-identification (paper section 5: trials 2 and 3), step 8
    snr_trials = tuple(n for n in exp.snr_trials if n in records)
    if progress:
        plan = stage_plan(config, trials=config.trials, step_free=STEP_FREE, snr_trials=snr_trials)
        ctx.report("driver", "start", plan=[[st.name, st.weight] for st in plan])
    record_stds = {n: exp.record_stds(rec) for n, rec in records.items()}
    exp_info = {**exp.header(), "record_stds": {str(n): v for n, v in record_stds.items() if v}}

    # 0. Box-Jenkins per trial: noise models and the VAF upper bound
    bj_summ, noise_models = {}, {}
    for n, rec in records.items():
        saved = ckpt.load(f"bj_trial{n}")
        if saved is None:
            if progress:
                progress({"driver": driver, "stage": f"box-jenkins trial {n}", "event": "start"})
            bj, name = fit_box_jenkins(rec, config)
            saved = box_jenkins_summary(rec, bj, name)
            ckpt.save(f"bj_trial{n}", saved)
        bj_summ[n] = saved
        noise_models[n] = RestoredNoiseModel(saved)
    targets = {
        n: TrialTarget.from_record(rec, noise_model=noise_models[n], f_c=config.cutoff[n], experiment=exp)
        for n, rec in records.items()
    }
    all_targets = [targets[n] for n in config.trials]

    steps = []
    base = exp.params()
    # 1. all eleven
    p, summ = _run_step(
        ctx,
        "step1",
        free=STEP_FREE[1],
        base=base,
        targets=all_targets,
        seed_key=1,
        initial=base.identified(),
        n_gen=None,
    )
    steps.append(summ)
    if W_after_step1 is None:
        scaling = _scale_W(ctx, "step1_W", targets=all_targets, params=p)
    else:
        scaling = {
            "W": float(W_after_step1),
            "se": float("nan"),
            "bracketed": False,
            "message": f"W fixed at {float(W_after_step1):.4g} N m (mean of the individual drivers' scaled W)",
        }
    p = p.replace(W=scaling["W"])
    steps[-1]["W_scaling"] = scaling
    # 2.-4. each later step starts from the previous one's result (a step not configured is skipped)
    final = p
    for k in (2, 3, 4):
        if k in config.steps:
            final, summ = _run_step(
                ctx,
                f"step{k}",
                free=STEP_FREE[k],
                base=final,
                targets=all_targets,
                seed_key=k,
                initial=final.identified(),
                n_gen=config.later_n_gen,
            )
            steps.append(summ)

    # the polish, then the uncertainty of the single set: every parameter but W jointly; W from its noise
    # equation; a profile interval that meets a lower point moves the estimate there (polished again)
    free = tuple(n for n in sf.IDENTIFIED if n != "W")
    polishes = []
    for round_ in range(1 + MAX_REPOLISH):
        tag = "" if round_ == 0 else f"_{round_ + 1}"
        if config.polish_max_nfev > 0:
            final, pol = _polish(ctx, f"polish{tag}", targets=all_targets, params=final, free=free)
            polishes.append(pol)
        unc = _uncertainty(ctx, f"uncertainty{tag}", targets=all_targets, params=final, free=free)
        w_unc = _W_uncertainty(ctx, f"uncertainty_W{tag}", targets=all_targets, params=final, scaling=scaling, unc=unc)
        profiles = {
            name: _profile_interval(
                ctx, f"profile_{name}{tag}", targets=all_targets, params=final, free=free, name=name
            )
            for name in config.profile_intervals
        }
        lower = _lower_profile_point(profiles) if config.polish_max_nfev > 0 else None
        if lower is None:
            break
        if round_ < MAX_REPOLISH:
            final = final.replace(**lower)
    se = dict(unc["se"])
    se["W"] = w_unc["se"]
    crb = dict(unc["crb"])
    crb["W"] = float("nan")
    flags = {
        "unseen": unc["unseen"],
        "at_bound": unc["at_bound"],
        "W_scaling": scaling["message"],
        "W_uncertainty": w_unc["message"],
        "uncertainty": unc["message"],
        "correlated": _correlated_pairs(unc["correlation"], profiled=config.profile_intervals),
    }
    if polishes:
        flags["polish"] = _polish_message(polishes, last_step=config.steps[-1])
    if lower is not None:
        flags["polish"] += (
            f"; a profile interval still meets a lower point after {1 + MAX_REPOLISH} polishes: "
            f"the estimate is not the criterion's minimum"
        )

    result = IdentificationResult(
        driver=driver,
        params=final,
        se=se,
        crb=crb,
        flags=flags,
        correlation=unc["correlation"],
        vaf=validation_table(final, records, bj_summ),
        box_jenkins=bj_summ,
        steps=steps,
        config=config.to_dict(),
        seed=int(seed),
        versions=software_versions(),
        profile_intervals=profiles,
        experiment=exp_info,
        polish=polishes,
    )

    # 6. per-trial sets
    if config.per_trial:
        for n in config.trials:
            result.per_trial[n] = _per_trial(
                ctx, n, target=targets[n], record=records[n], single=final, bj_summ=bj_summ
            )

    # 8. SNR re-identification from the experiment's SNR trials (paper section 5: trials 2 and 3)
    if config.snr and not snr_trials:
        result.flags["snr"] = (
            f"SNR re-identification skipped: experiment {exp.name!r} declares no SNR trials among "
            f"the fitted ones ([fit] snr_trials; by default the trials exciting only r, when "
            f"there are at least two)"
        )
    elif config.snr:
        from identification.fit.snr import identify_snr

        unseen = sorted(
            {x for n in snr_trials if n in result.per_trial for x in result.per_trial[n]["flags"]["unseen"]}
            or {"k_r", "tau_theta_a", "V_theta_a"}
        )
        unseen = [x for x in unseen if x not in ("W",)]
        if progress:
            progress({"driver": driver, "stage": "snr", "event": "start", "free": []})
        try:
            snr = identify_snr(
                {n: records[n] for n in snr_trials},
                final,
                trials=snr_trials,
                unseen=unseen,
                targets={n: targets[n] for n in snr_trials},
                bj_summaries=bj_summ,
                config=config,
                seed=derived_seed(seed, 30),
                engine=engine,
                checkpoint=checkpoint,
            )
            result.snr = snr.to_dict()
        except (sf.SteerfeelError, ArithmeticError) as exc:
            result.snr = {"error": f"SNR re-identification failed: {str(exc).splitlines()[0]}"}
        if progress:
            fit_summary = result.snr.get("fit")
            fun = fit_summary.get("fun", float("nan")) if isinstance(fit_summary, dict) else float("nan")
            progress({"driver": driver, "stage": "snr", "event": "done", "fun": fun})
    return result


def _per_trial(ctx: FitContext, n, *, target, record, single, bj_summ):
    """Trial ``n``'s own set, from the single set ``single`` (step 6)."""
    ckpt, config = ctx.checkpoint, ctx.config
    stage = f"trial{n}"
    scaling = _scale_W(ctx, f"{stage}_W", targets=[target], params=single)
    start = single.replace(W=scaling["W"])
    candidates = tuple(x for x in sf.IDENTIFIED if x not in PER_TRIAL_FIXED)
    saved = ckpt.load(f"{stage}_visible")
    if saved is None:
        try:
            unseen, crb = _crb_unseen(ctx, targets=[target], params=start, candidates=candidates)
        except ArithmeticError:
            unseen, crb = [], {}
        saved = {"unseen": unseen, "crb": crb}
        ckpt.save(f"{stage}_visible", saved)
    unseen = saved["unseen"]
    free = tuple(x for x in candidates if x not in unseen)
    params, summ = _run_step(
        ctx,
        f"{stage}_fit",
        free=free,
        base=start,
        targets=[target],
        seed_key=20 + n,
        initial=start.identified(),
        n_gen=config.later_n_gen,
    )
    fun, pol = summ["fun"], None
    if config.polish_max_nfev > 0 and free:
        params, pol = _polish(ctx, f"{stage}_polish", targets=[target], params=params, free=free)
        fun = pol.get("fun", fun)
    unc = _uncertainty(ctx, f"{stage}_uncertainty", targets=[target], params=params, free=free)
    se = {x: float("nan") for x in sf.IDENTIFIED}
    se.update(unc["se"])
    se["W"] = _W_uncertainty(ctx, f"{stage}_uncertainty_W", targets=[target], params=params, scaling=scaling, unc=unc)[
        "se"
    ]
    flags = {
        "unseen": unseen + [x for x in unc["unseen"] if x not in unseen],
        "fixed": list(PER_TRIAL_FIXED),
        "at_bound": unc["at_bound"],
        "W_scaling": scaling["message"],
    }
    return {
        "params": params,
        "se": se,
        "crb": {**saved["crb"], **unc["crb"]},
        "flags": flags,
        "vaf": validation_table(params, {n: record}, bj_summ)[n],
        "fun": fun,
        "n_evaluations": summ["n_evaluations"],
        **({"polish": pol} if pol is not None else {}),
    }
