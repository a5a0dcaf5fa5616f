"""``steerfeel demo``: build, plot and summarise a small synthetic cohort, then identify it."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from identification.demo import DEMO_DIR, DEMO_DRIVERS, DEMO_SEED, DEMO_TRIALS
from steerfeel.cli.common import (
    EXIT_OK,
    add_command,
    drivers_type,
    out,
    quiet_option,
    seed_type,
)
from steerfeel.cli.report import print_report_location
from steerfeel.errors import SteerfeelError

__all__ = ["EPILOG", "add_parser", "run", "demo_fit"]  # the DEMO_* constants: identification.demo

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
    quiet_option(p)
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
    from identification.demo import build_demo
    from steerfeel.cli.progress import CountProgress
    from steerfeel.cohort import trial_file_name

    directory = Path(args.out)
    n_drivers = args.drivers
    progress = CountProgress(quiet=args.quiet, finished=True)

    def show_summary(lines):  # on screen as soon as the records exist, before the figures are drawn
        progress.done()
        for line in lines:
            out(line)
        sys.stdout.flush()

    try:
        demo = build_demo(directory, n_drivers=n_drivers, seed=args.seed, progress=progress, on_summary=show_summary)
    finally:
        progress.done()
    example = directory / "cohort" / trial_file_name(demo.drivers[0], 3)
    out("")
    out(f"Files in {directory}{os.sep}:")
    out(
        f"  cohort{os.sep}{'':<13}{demo.n_records} records driver_XX_trial_N.csv, true parameters truth.csv "
        f"and driver_XX.toml, manifest.json"
    )
    for name, n in zip(demo.figures, DEMO_TRIALS):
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
    return demo_fit(directory, demo.truth, args.seed, profile_name=args.profile, quiet=args.quiet)


def demo_fit(directory, truth, seed, *, resume=False, profile_name="quick", quiet=False) -> int:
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
    quiet : bool
        No progress display on stderr.

    Returns
    -------
    int
        0 when every driver was fitted and the report written, else 1.
    """
    from identification.demo import fit_demo
    from steerfeel.cli.progress import FitProgress
    from steerfeel.parameters import IDENTIFIED, parameter_info

    directory = Path(directory)
    out("")
    out(
        f"Identifying the {len(truth)} driver{'s and the averaged driver' if len(truth) > 1 else ''} "
        f"({profile_name} profile, 2 workers; "
        f"{'a few minutes' if profile_name == 'quick' else 'a minute or two'}) ..."
    )
    progress = FitProgress(quiet=quiet, show_stages=False, indent="  ")
    try:
        fit = fit_demo(directory, seed=seed, resume=resume, profile_name=profile_name, progress=progress)
    finally:
        progress.close()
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
    from identification.demo import write_demo_report

    try:
        page = write_demo_report(directory)
    except SteerfeelError as exc:
        out(f"Report not written: {' '.join(str(exc).split())}")
        return 1
    out("")
    print_report_location(page)
    return EXIT_OK if not fit.failed else 1
