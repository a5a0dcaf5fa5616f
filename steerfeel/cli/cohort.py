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

With --trial-change N:NAME=FACTOR[,NAME=FACTOR...] (repeatable) every
driver steers trial N with its drawn set times the factors (drivers whose
strategy changes between trials; not clipped into the search bounds); the
parameters of each changed trial go to driver_XX_trial_N.toml and
truth_per_trial.csv.

Examples:
  steerfeel cohort --drivers 13 --seed 1 --out cohort
  steerfeel cohort --drivers 13 --seed 1 --trial-change 1:q_e=10,c_a=1.5,k_r=1.5 --out adapting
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
    p.add_argument(
        "--trial-change",
        type=trial_change_type,
        action="append",
        default=None,
        metavar="N:NAME=FACTOR,...",
        help="in trial N every driver's NAME is multiplied by FACTOR (repeatable; e.g. 1:q_e=10,c_a=1.5)",
    )
    p.add_argument("--no-noise", action="store_true", help="noise-free responses")
    p.add_argument("--overwrite", action="store_true", help="replace an existing cohort directory")
    quiet_option(p)
    p.set_defaults(func=run)
    return p


def trial_change_type(text):
    """``N:NAME=FACTOR,NAME=FACTOR`` -> ``(N, {NAME: FACTOR})`` (argparse type; a bad value is a one-line error)."""
    import argparse
    import math

    trial, sep, rest = text.partition(":")
    try:
        n = int(trial)
    except ValueError:
        n = None
    if not sep or n is None or n < 1 or not rest:
        raise argparse.ArgumentTypeError(f"expected N:NAME=FACTOR[,NAME=FACTOR...], got {text!r}")
    factors = {}
    for item in rest.split(","):
        name, eq, value = item.partition("=")
        try:
            f = float(value)
        except ValueError:
            f = math.nan
        if not eq or not name.strip() or not math.isfinite(f) or f <= 0:
            raise argparse.ArgumentTypeError(f"{item!r} in {text!r}: expected NAME=FACTOR with a positive factor")
        factors[name.strip()] = f
    return n, factors


def run(args) -> int:
    """Build the cohort, print where it is and its RMS summary."""
    from steerfeel.cli.progress import CountProgress
    from steerfeel.cohort import make_cohort, rms_summary_lines

    exp = experiment_from_args(args)
    changes = {}
    for n, factors in args.trial_change or ():
        changes.setdefault(n, {}).update(factors)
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
            trial_changes=changes or None,
        )
    finally:
        progress.done()
    n_trials = len(result.files) // max(len(result.params), 1)
    out(
        f"wrote cohort {result.out_dir}: experiment {exp.name}, {len(result.params)} drivers x {n_trials} "
        f"trial(s) = {len(result.files)} records, seed {args.seed}"
    )
    out(f"  true parameters: {result.truth} and driver_XX.toml; index: {result.manifest}")
    for n, factors in sorted(changes.items()):
        what = ", ".join(f"{k} x{v:g}" for k, v in factors.items())
        out(f"  trial {n}: strategy changed ({what}): driver_XX_trial_{n}.toml, truth_per_trial.csv")
    out(f"  unstable draws redrawn: {result.redraws}")
    for reason in result.redraw_reasons:
        out(f"    {reason}")
    out("")
    for line in rms_summary_lines(result.summary(), n_drivers=len(result.params), experiment=exp):
        out(line)
    return EXIT_OK
