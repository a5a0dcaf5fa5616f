"""The demo: a small synthetic cohort, its figures and summary, then its identification and report.

What ``steerfeel demo`` does, as three public steps (the command parses,
calls them and prints):

1. :func:`build_demo` simulates :data:`DEMO_DRIVERS` synthetic drivers in
   trials :data:`DEMO_TRIALS` into ``DIR/cohort`` (:func:`steerfeel.cohort.make_cohort`),
   draws one time-history figure per trial (``DIR/figure_trial_N.png``,
   :func:`steerfeel.plots.time_history.plot_time_histories`) and writes the
   RMS summary (``DIR/summary.txt``) and the marker ``DIR/demo.json``; the
   directory is built beside its target and swapped in
   (:func:`steerfeel.files.atomic_directory`), replacing an earlier demo.
2. :func:`fit_demo` identifies every driver and the averaged driver of
   ``DIR/cohort`` into ``DIR/fit`` (:func:`identification.fit.runner.fit_cohort`,
   the ``quick`` or ``ci`` profile without the per-trial and SNR stages).
3. :func:`write_demo_report` writes the HTML report of that fit into
   ``DIR/report`` (:func:`identification.report.html.write_report`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from steerfeel import __version__

# the rest is imported where it is used: the command line imports this module (its constants) at
# start-up, and the demo's cohort, figures, fit and report are needed only when the demo runs

__all__ = [
    "DEMO_DRIVERS",
    "DEMO_TRIALS",
    "DEMO_SEED",
    "DEMO_DIR",
    "DEMO_MARKER",
    "DEMO_WORKERS",
    "Demo",
    "build_demo",
    "fit_demo",
    "write_demo_report",
]

DEMO_DRIVERS = 3
"""int: synthetic drivers of the demo (--drivers)."""
DEMO_TRIALS = (1, 2, 3)
"""tuple of int: trials of the demo."""
DEMO_SEED = 2024
"""int: seed of the demo (--seed)."""
DEMO_DIR = "steerfeel-demo"
"""str: directory of the demo (--out)."""
DEMO_MARKER = "demo.json"
"""str: the file that marks a directory as the demo's (it may be replaced)."""
DEMO_WORKERS = 2
"""int: local worker processes of the demo's fit and report."""


@dataclass(frozen=True)
class Demo:
    """What :func:`build_demo` wrote.

    Attributes
    ----------
    directory : pathlib.Path
        The demo directory.
    drivers : tuple of str
        The synthetic drivers (``driver_01`` ...).
    truth : dict of str to DriverParams
        Their true parameters.
    n_records : int
        Trial records written into ``directory / "cohort"``.
    redraws : int
        Unstable draws rejected while drawing the drivers.
    figures : tuple of str
        The figure files, one per trial of :data:`DEMO_TRIALS`, relative to ``directory``.
    summary : dict
        Per trial, the RMS of the summary signals averaged over the drivers
        (:meth:`steerfeel.cohort.Cohort.summary`) [signal units].
    lines : tuple of str
        The lines of ``summary.txt``.
    """

    directory: Path
    drivers: tuple
    truth: dict
    n_records: int
    redraws: int
    figures: tuple
    summary: dict
    lines: tuple


def build_demo(
    directory,
    *,
    n_drivers: int = DEMO_DRIVERS,
    seed: int = DEMO_SEED,
    progress: Callable | None = None,
    on_summary: Callable | None = None,
) -> Demo:
    """Build the demo directory: cohort, one figure per trial, summary and marker.

    Parameters
    ----------
    directory : str or os.PathLike
        The demo directory; an earlier demo there (marked by
        :data:`DEMO_MARKER`) is replaced, anything else is refused.
    n_drivers : int
        Synthetic drivers [-] (the averaged driver of :func:`fit_demo` needs 2 or more).
    seed : int
        Seed of the drivers, disturbances and noises.
    progress : callable, optional
        ``progress(step, total, text)`` after each record and figure.
    on_summary : callable, optional
        Called with the summary lines (:attr:`Demo.lines`) as soon as the
        records are simulated, before the figures are drawn (the CLI prints
        them then).

    Returns
    -------
    Demo

    Raises
    ------
    SteerfeelError
        The directory cannot be built (it is then left as it was).
    """
    from steerfeel.cohort import make_cohort, rms_summary_lines
    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS
    from steerfeel.files import atomic_directory, atomic_write_text
    from steerfeel.plots.time_history import plot_time_histories, save_figure

    experiment = EXPERIMENTS[DEFAULT_EXPERIMENT]
    directory = Path(directory)
    n_steps = n_drivers * len(DEMO_TRIALS) + len(DEMO_TRIALS)

    def report(step, total, text):
        if progress is not None:
            progress(step, n_steps, text)

    figures = []
    simulated = {}  # (driver, trial) -> the record as written (the CSV round-trips float64 exactly)
    with atomic_directory(directory, overwrite=True, marker=DEMO_MARKER, also=("fit", "report")) as tmp:
        cohort = make_cohort(
            tmp / "cohort",
            n_drivers=n_drivers,
            seed=seed,
            trials=DEMO_TRIALS,
            progress=report,
            on_record=lambda d, n, rec: simulated.__setitem__((d, n), rec),
        )
        drivers = list(cohort.params)
        summary = cohort.summary()
        lines = [
            f"steerfeel {__version__} demo: {n_drivers} synthetic drivers drawn around the default "
            f"driver, trials {', '.join(map(str, DEMO_TRIALS))}, seed {seed}",
            f"(unstable draws redrawn: {cohort.redraws})",
            "",
        ]
        lines += rms_summary_lines(summary, n_drivers=n_drivers, experiment=experiment)
        atomic_write_text(tmp / "summary.txt", "\n".join(lines) + "\n")
        if on_summary is not None:
            on_summary(tuple(lines))
        for i, n in enumerate(DEMO_TRIALS):
            report(len(cohort.files) + i + 1, n_steps, f"figure of trial {n}")
            fig = plot_time_histories(
                [simulated[(d, n)] for d in drivers],
                window="validation",
                title=f"trial {n}: {n_drivers} synthetic drivers, validation window",
            )
            name = f"figure_trial_{n}.png"
            save_figure(fig, tmp / name)
            figures.append(name)
        marker = {
            "steerfeel_version": __version__,
            "seed": seed,
            "drivers": drivers,
            "trials": list(DEMO_TRIALS),
            "figures": figures,
            "cohort": "cohort",
            "summary": {str(k): v for k, v in summary.items()},
        }
        atomic_write_text(tmp / DEMO_MARKER, json.dumps(marker, indent=2) + "\n")
    return Demo(
        directory=directory,
        drivers=tuple(drivers),
        truth=dict(cohort.params),
        n_records=len(cohort.files),
        redraws=cohort.redraws,
        figures=tuple(figures),
        summary=summary,
        lines=tuple(lines),
    )


def fit_demo(
    directory, *, seed: int, resume: bool = False, profile_name: str = "quick", progress: Callable | None = None
):
    """Identify the demo's cohort: every driver and the averaged driver, into ``directory / "fit"``.

    Parameters
    ----------
    directory : str or os.PathLike
        The demo directory (:func:`build_demo`): its ``cohort`` is fitted.
    seed : int
        Seed of the fit.
    resume : bool
        Continue an interrupted fit.
    profile_name : {"quick", "ci"}
        Settings of the fit (:func:`identification.fit.config.profile`),
        without the per-trial and SNR stages.
    progress : callable, optional
        Called with each progress event of :func:`identification.fit.runner.fit_cohort`.

    Returns
    -------
    identification.fit.runner.CohortFit
        The fit (its ``failed`` names the drivers that could not be fitted).
    """
    from identification.fit.config import profile
    from identification.fit.runner import fit_cohort

    directory = Path(directory)
    config = profile(profile_name).replace(per_trial=False, snr=False)
    return fit_cohort(
        directory / "cohort",
        directory / "fit",
        config=config,
        seed=seed,
        workers=DEMO_WORKERS,
        progress=progress,
        resume=resume,
    )


def write_demo_report(directory) -> Path:
    """Write the HTML report of the demo's fit into ``directory / "report"``.

    Parameters
    ----------
    directory : str or os.PathLike
        The demo directory, after :func:`fit_demo`.

    Returns
    -------
    pathlib.Path
        The page, ``directory / "report" / "index.html"``.

    Raises
    ------
    SteerfeelError
        The report cannot be written (e.g. no driver was fitted).
    """
    from identification.report.html import write_report

    directory = Path(directory)
    return write_report(directory / "fit", directory / "report", workers=DEMO_WORKERS)
