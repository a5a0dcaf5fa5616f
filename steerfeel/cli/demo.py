"""``steerfeel demo``: build, plot and summarise a small synthetic cohort, then identify it."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from steerfeel import __version__
from steerfeel.cli.common import (
    EXIT_OK,
    Progress,
    add_command,
    drivers_type,
    out,
    seed_type,
    summary_lines,
)
from steerfeel.cli.report import print_report_location
from steerfeel.errors import SteerfeelError

__all__ = [
    "DEMO_DRIVERS",
    "DEMO_TRIALS",
    "DEMO_SEED",
    "DEMO_DIR",
    "DEMO_MARKER",
    "EPILOG",
    "add_parser",
    "run",
    "demo_fit",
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

EPILOG = f"""\
Builds {DEMO_DRIVERS} synthetic drivers (or --drivers N) in trials 1-3 into ./{DEMO_DIR}/ (or --out),
plots their time histories (one PNG per trial) and prints the RMS path error,
handwheel angle and lateral acceleration per trial, with the trial 2 vs
trial 3 comparison.  Then identifies every driver and the averaged driver
(the four-step procedure, quick profile, 2 workers), prints true vs identified
parameters with standard errors and VAF, and writes the HTML report of that
fit.  An earlier demo directory is replaced.

Examples:
  steerfeel demo
  steerfeel demo --out /tmp/demo --seed 7
  steerfeel demo --no-fit          cohort, figures and summary only (seconds)
"""


def add_parser(subparsers):
    """Register ``demo``."""
    p = add_command(subparsers, "demo", "build, plot and summarise a small synthetic cohort", EPILOG)
    p.add_argument("--out", default=DEMO_DIR, metavar="DIR", help=f"output directory (default ./{DEMO_DIR})")
    p.add_argument("--seed", type=seed_type, default=DEMO_SEED, metavar="S", help=f"random seed (default {DEMO_SEED})")
    p.add_argument(
        "--drivers",
        type=drivers_type,
        default=DEMO_DRIVERS,
        metavar="N",
        help=f"synthetic drivers (default {DEMO_DRIVERS}; the averaged driver needs 2 or more)",
    )
    p.add_argument("--no-fit", action="store_true", help="simulate and plot only (skip the identification)")
    p.add_argument(
        "--profile",
        choices=("quick", "ci"),
        default="quick",
        help="identification settings: quick (default, a few minutes) or ci (the tests' tiny GA and "
        "short SQP: a minute or two, rougher estimates)",
    )
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Build the demo directory (cohort, figures, summary), print it, then identify it (unless --no-fit)."""
    from steerfeel.cohort import make_cohort, trial_file_name
    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS
    from steerfeel.files import atomic_directory
    from steerfeel.io import read_trial_data
    from steerfeel.plots.time_history import plot_time_histories, save_figure

    cohort_experiment = EXPERIMENTS[DEFAULT_EXPERIMENT]
    directory = Path(args.out)
    seed = args.seed
    n_drivers = args.drivers
    progress = Progress()
    n_steps = n_drivers * len(DEMO_TRIALS) + len(DEMO_TRIALS)
    figures = []
    try:
        with atomic_directory(directory, overwrite=True, marker=DEMO_MARKER, also=("fit", "report")) as tmp:
            cohort = make_cohort(
                tmp / "cohort",
                n_drivers=n_drivers,
                seed=seed,
                trials=DEMO_TRIALS,
                progress=lambda step, total, text: progress(step, n_steps, text),
            )
            drivers = list(cohort.params)
            for i, n in enumerate(DEMO_TRIALS):
                progress(len(cohort.files) + i + 1, n_steps, f"figure of trial {n}")
                records = [read_trial_data(cohort.out_dir / trial_file_name(d, n)) for d in drivers]
                fig = plot_time_histories(
                    records, window="validation", title=f"trial {n}: {n_drivers} synthetic drivers, validation window"
                )
                name = f"figure_trial_{n}.png"
                save_figure(fig, tmp / name)
                figures.append(name)
            summary = cohort.summary()
            lines = [
                f"steerfeel {__version__} demo: {n_drivers} synthetic drivers drawn around the default "
                f"driver, trials {', '.join(map(str, DEMO_TRIALS))}, seed {seed}",
                f"(unstable draws redrawn: {cohort.redraws})",
                "",
            ]
            lines += summary_lines(summary, n_drivers, cohort_experiment)
            (tmp / "summary.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
            marker = {
                "steerfeel_version": __version__,
                "seed": seed,
                "drivers": drivers,
                "trials": list(DEMO_TRIALS),
                "figures": figures,
                "cohort": "cohort",
                "summary": {str(k): v for k, v in summary.items()},
            }
            (tmp / DEMO_MARKER).write_text(json.dumps(marker, indent=2) + "\n", encoding="utf-8")
    finally:
        progress.done()
    for line in lines:
        out(line)
    example = directory / "cohort" / trial_file_name(drivers[0], 3)
    out("")
    out(f"Files in {directory}{os.sep}:")
    out(
        f"  cohort{os.sep}{'':<13}{len(cohort.files)} records driver_XX_trial_N.csv, true parameters truth.csv "
        f"and driver_XX.toml, manifest.json"
    )
    for name, n in zip(figures, DEMO_TRIALS):
        out(f"  {name:<20}trial {n}: time histories of the {n_drivers} drivers, 240-300 s")
    out(f"  {'summary.txt':<20}this summary")
    out("")
    out("Next steps:")
    out(f"  steerfeel plot {example} --window 100:130 --out trial3.png")
    out("  steerfeel simulate --trial 3 --set-param k_r=10 --seed 1 --out mine.csv")
    out("  steerfeel cohort --drivers 13 --seed 1 --out cohort13")
    if args.no_fit:
        out("Identify the eleven driver parameters from these records:")
        out(f"  steerfeel fit {directory / 'cohort'} --profile quick --workers 2 --out {directory}-fit")
        return EXIT_OK
    return demo_fit(directory, dict(cohort.params), seed, profile_name=args.profile)


def _fit_progress(ev):
    if ev.get("stage") == "driver" and ev.get("event") in ("done", "failed"):
        print(f"  {ev['driver']}: {ev['event']}", file=sys.stderr, flush=True)


def demo_fit(directory, truth, seed, *, resume=False, profile_name="quick") -> int:
    """The demo's identification: quick profile (or ci) on the embedded cohort, true vs identified.

    Parameters
    ----------
    directory : path
        The demo directory: its ``cohort`` is fitted into ``fit``, whose report goes to ``report``.
    truth : dict
        The true :class:`~steerfeel.parameters.DriverParams` of each driver.
    seed : int
        Seed of the fit.
    resume : bool
        Continue an interrupted fit.
    profile_name : {"quick", "ci"}
        Settings of the fit.

    Returns
    -------
    int
        0 when every driver was fitted and the report written, else 1.
    """
    from identification.fit.config import profile
    from identification.fit.runner import fit_cohort
    from steerfeel.parameters import IDENTIFIED, parameter_info

    directory = Path(directory)
    config = profile(profile_name).replace(per_trial=False, snr=False)
    out("")
    out(
        f"Identifying the {len(truth)} driver{'s and the averaged driver' if len(truth) > 1 else ''} "
        f"({profile_name} profile, 2 workers; "
        f"{'a few minutes' if profile_name == 'quick' else 'a minute or two'}) ..."
    )
    fit = fit_cohort(
        directory / "cohort",
        directory / "fit",
        config=config,
        seed=seed,
        workers=2,
        progress=_fit_progress,
        resume=resume,
    )
    for driver in sorted(fit.results, key=lambda d: (d == "averaged", d)):
        res = fit.results[driver]
        out("")
        out(f"{driver}: true vs identified (value +- standard error)")
        out(f"  {'parameter':12s} {'unit':10s} {'true':>10s} {'identified':>12s} {'+- se':>10s}  status")
        for name in IDENTIFIED:
            true = f"{getattr(truth[driver], name):10.4g}" if driver in truth else f"{'-':>10s}"
            status = (
                "unseen: kept at its start, not identified"
                if name in res.flags.get("unseen", ())
                else "at a bound"
                if name in res.flags.get("at_bound", ())
                else ""
            )
            out(
                f"  {name:12s} {parameter_info(name)['unit']:10s} {true} {getattr(res.params, name):12.4g} "
                f"{res.se.get(name, float('nan')):10.2g}  {status}"
            )
        vafs = ", ".join(
            f"trial {n} {v['vaf_identification']:.1f} % (Box-Jenkins {v['bj_vaf_identification']:.1f}, "
            f"validation {v['vaf_validation']:.1f})"
            for n, v in sorted(res.vaf.items())
        )
        out(f"  VAF: {vafs}")
    for driver, msg in sorted(fit.failed.items()):
        out(f"FAILED {driver}: {msg}")
    out("")
    out(f"Fit results in {directory / 'fit'}{os.sep} (summary.csv, <driver>/result.json). The paper's full settings:")
    out(f"  steerfeel fit {directory / 'cohort'} --workers 2 --out {directory}-fit")
    from identification.report.html import write_report

    try:
        page = write_report(directory / "fit", directory / "report", workers=2)
    except SteerfeelError as exc:
        out(f"Report not written: {' '.join(str(exc).split())}")
        return 1
    out("")
    print_report_location(page)
    return EXIT_OK if not fit.failed else 1
