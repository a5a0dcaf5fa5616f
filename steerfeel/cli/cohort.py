"""``steerfeel cohort``: a synthetic cohort of drivers in the trials."""

from __future__ import annotations

from steerfeel.cli.common import (
    EXIT_OK,
    MAX_DRIVERS,
    add_command,
    drivers_type,
    experiment_from_args,
    experiment_option,
    fit_trials_option,
    out,
    quiet_option,
    seed_type,
)

__all__ = ["EPILOG", "add_parser", "run"]

EPILOG = """\
Per-driver values of the eleven identified parameters are drawn around the
defaults (log-normal, 25 % coefficient of variation; 10 % for the delays;
t_s normal with sd 0.15 s; clipped into the default bounds); drivers whose
closed loop is unstable in a trial are redrawn and counted.  DIR receives
driver_XX_trial_N.csv, driver_XX.toml, truth.csv and manifest.json, all at
once (it is built in a temporary directory and renamed into place).

Examples:
  steerfeel cohort --drivers 13 --seed 1 --out cohort
  steerfeel cohort --drivers 5 --seed 7 --trials 2 3 --out small
  steerfeel cohort --drivers 13 --seed 1 --out cohort --overwrite
  steerfeel cohort --experiment mystudy.toml --drivers 6 --seed 1 --out mine
"""


def add_parser(subparsers):
    """Register ``cohort``."""
    p = add_command(subparsers, "cohort", "simulate a synthetic cohort of drivers in the trials", EPILOG)
    p.add_argument(
        "--drivers",
        type=drivers_type,
        default=13,
        metavar="N",
        help=f"number of drivers (default 13, at most {MAX_DRIVERS})",
    )
    p.add_argument("--seed", type=seed_type, required=True, metavar="S", help="random seed")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (must not exist or be empty)")
    fit_trials_option(p, option="--trials")
    experiment_option(p)
    p.add_argument("--no-noise", action="store_true", help="noise-free responses")
    p.add_argument("--overwrite", action="store_true", help="replace an existing cohort directory")
    quiet_option(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Build the cohort, print where it is and its RMS summary."""
    from steerfeel.cli.progress import CountProgress
    from steerfeel.cohort import make_cohort, rms_summary_lines

    exp = experiment_from_args(args)
    progress = CountProgress(quiet=args.quiet)
    try:
        result = make_cohort(
            args.out,
            n_drivers=args.drivers,
            seed=args.seed,
            trials=args.trials,
            noise=not args.no_noise,
            overwrite=args.overwrite,
            progress=progress,
            experiment=exp,
        )
    finally:
        progress.done()
    n_trials = len(result.files) // max(len(result.params), 1)
    out(
        f"wrote cohort {result.out_dir}: experiment {exp.name}, {len(result.params)} drivers x {n_trials} "
        f"trial(s) = {len(result.files)} records, seed {args.seed}"
    )
    out(f"  true parameters: {result.truth} and driver_XX.toml; index: {result.manifest}")
    out(f"  unstable draws redrawn: {result.redraws}")
    for reason in result.redraw_reasons:
        out(f"    {reason}")
    out("")
    for line in rms_summary_lines(result.summary(), n_drivers=len(result.params), experiment=exp):
        out(line)
    return EXIT_OK
