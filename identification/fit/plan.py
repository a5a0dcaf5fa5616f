"""The stages of one driver's fit and their expected relative cost, for progress displays.

:func:`~identification.fit.procedure.identify` reports each stage it runs
(``{"driver", "stage", "event": "start" | "progress" | "done"}``, see
:class:`~identification.fit.procedure.FitContext`).  :func:`stage_plan`
lists the stages the same settings will report, in order, each with its
expected cost in *trial evaluations* (one closed-loop build and prediction of
one record, the unit of docs/performance.md), so that a display can say
how much of a fit is done and estimate what is left from the speed it
observes.  The weights are estimates from the settings (population sizes,
generations, free parameters, trials), not measurements: an SQP search stops
when it converges, and an SNR evaluation costs a multiple of a plain one
(:data:`SNR_EVALUATION_COST`).  Only the order and the rough proportions
matter; the display calibrates the speed itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import steerfeel as sf
from identification.fit.config import FitConfig

__all__ = [
    "PlannedStage",
    "stage_plan",
    "SNR_EVALUATION_COST",
    "BOX_JENKINS_COST",
    "SQP_ITERATIONS",
    "POLISH_ITERATIONS",
]

BOX_JENKINS_COST = 250.0
"""float: one trial's Box-Jenkins fit, in trial evaluations (about 3 s at about 10 ms each, docs/performance.md)."""
SNR_EVALUATION_COST = 15.0
"""float: one SNR objective evaluation per trial, in plain trial evaluations (its fixed point builds 5-7 models)."""
SQP_ITERATIONS = 10
"""int: expected SLSQP iterations of one start (fewer than ``sqp_max_iter`` when it converges)."""
POLISH_ITERATIONS = 10
"""int: expected least-squares iterations of a polish (fewer than ``polish_max_nfev`` when it converges)."""

# estimates of the free parameters of the per-trial fits (most are seen in one trial) and the SNR fit
_PER_TRIAL_FREE = len(sf.IDENTIFIED) - 3
_SNR_FREE = len(sf.IDENTIFIED) - 3


@dataclass(frozen=True)
class PlannedStage:
    """One stage a fit reports: its event name and its expected cost [trial evaluations]."""

    name: str
    weight: float


def _search(config: FitConfig, *, n_gen: int, n_free: int) -> float:
    """Objective evaluations of one GA + SQP search."""
    opt = config.optimizer
    ga = opt.pop_size * (n_gen + 1)
    sqp = opt.n_refine * min(opt.sqp_max_iter, SQP_ITERATIONS) * (2 * n_free + 1)
    return float(ga + sqp)


def _polish(config: FitConfig, *, n_free: int) -> float:
    """Objective evaluations of one polish: per iteration a residual vector and a forward-difference Jacobian."""
    return float(min(config.polish_max_nfev, POLISH_ITERATIONS) * (n_free + 1))


def _uncertainty(n_free: int) -> float:
    """Objective evaluations of the standard errors (a residual Jacobian) and the W noise equation, roughly."""
    return float(4 * (2 * n_free + 1))


def stage_plan(config: FitConfig, *, trials, step_free, snr_trials=()) -> tuple:
    """The stages one driver's fit reports, in order, with their expected costs.

    Parameters
    ----------
    config : FitConfig
        The effective settings of the fit (steps, per-trial sets, SNR,
        profile intervals, optimiser).
    trials : sequence of int
        The trials fitted.
    step_free : dict of int to sequence of str
        The parameters each step identifies
        (:data:`identification.fit.procedure.STEP_FREE`).
    snr_trials : sequence of int, optional
        The trials of the SNR re-identification (empty: no SNR stage).

    Returns
    -------
    tuple of PlannedStage
        Names as in the fit's progress events (``"box-jenkins trial 1"``,
        ``"step1"`` ... ``"step4"``, ``"polish"``, ``"uncertainty"``,
        ``"profile_c_a"``, ``"trial1_fit"``, ``"trial1_polish"``,
        ``"trial1_uncertainty"``, ``"snr"``), weights in trial evaluations.
        A second polish, where a profile interval meets a lower point, is
        not planned.
    """
    trials = tuple(int(n) for n in trials)
    nt = len(trials)
    stages = [PlannedStage(f"box-jenkins trial {n}", BOX_JENKINS_COST) for n in trials]
    for k in config.steps:
        n_gen = config.optimizer.n_gen if k == 1 else config.later_n_gen
        stages.append(PlannedStage(f"step{k}", nt * _search(config, n_gen=n_gen, n_free=len(step_free[k]))))
    n_unc = len(sf.IDENTIFIED) - 1
    if config.polish_max_nfev > 0:
        stages.append(PlannedStage("polish", nt * _polish(config, n_free=n_unc)))
    stages.append(PlannedStage("uncertainty", nt * _uncertainty(n_unc)))
    for name in config.profile_intervals:
        # about 10 profile points, each a short SQP search of the other parameters
        stages.append(PlannedStage(f"profile_{name}", nt * 10 * 4 * (2 * n_unc - 1)))
    if config.per_trial:
        for n in trials:
            stages.append(
                PlannedStage(f"trial{n}_fit", _search(config, n_gen=config.later_n_gen, n_free=_PER_TRIAL_FREE))
            )
            if config.polish_max_nfev > 0:
                stages.append(PlannedStage(f"trial{n}_polish", _polish(config, n_free=_PER_TRIAL_FREE)))
            stages.append(PlannedStage(f"trial{n}_uncertainty", _uncertainty(_PER_TRIAL_FREE)))
    snr_trials = tuple(int(n) for n in snr_trials)
    if config.snr and snr_trials:
        evaluations = _search(config, n_gen=config.later_n_gen, n_free=_SNR_FREE) + _uncertainty(_SNR_FREE)
        stages.append(PlannedStage("snr", len(snr_trials) * SNR_EVALUATION_COST * evaluations))
    return tuple(stages)
