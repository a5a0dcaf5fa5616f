"""``steerfeel fit``: identify the driver parameters of every driver of a cohort or of trial files."""

from __future__ import annotations

import sys

from steerfeel.cli.common import (
    EXIT_OK,
    add_command,
    engine_settings,
    out,
    quiet_option,
    sampling_option,
    seed_type,
    workers_options,
)
from steerfeel.errors import ParameterError

__all__ = ["EPILOG", "add_parser", "run"]

EPILOG = """\
Runs the identification of Niu & Cole (2024) on every driver: Box-Jenkins fit per
trial (VAF upper bound, noise model), the four-step procedure of their Table 2
(GA with DEAP, then SLSQP), the W noise scaling, standard errors and Cramer-Rao
bounds, flags for parameters the data cannot see, per-trial parameter sets and
validation on the last minute.  With two or more drivers sharing their
disturbance histories, the averaged driver too.

Profiles (--profile):
  paper   the paper's 100 random starting points, full procedure (default)
  quick   30 individuals, 5 generations (the demo)
  ci      tiny GA and short SQP (tests)
--config FILE.toml overrides any setting of the profile (keys: see docs/fit.toml).

Results: OUT/<driver>/result.json and params.csv (averaged driver: OUT/averaged/),
OUT/summary.csv, OUT/summary.json, OUT/fit.json.  Every finished stage is
checkpointed; after an interruption, the same command with --resume continues
and gives the same numbers as an uninterrupted run.

Examples:
  steerfeel fit cohort13 --out fit13
  steerfeel fit cohort13 --out fit13 --resume
  steerfeel fit cohort13 --only driver_01,driver_02 --profile quick --workers 2 --out fit_quick
  steerfeel fit d01_t1.csv d01_t2.csv d01_t3.csv --profile ci --out fit_d01
  steerfeel fit cohort13 --scheduler tcp://10.0.0.5:8786 --out fit13
  steerfeel fit mylogs --experiment mystudy.toml --out fit_mine     (mylogs/manifest.csv: file,driver,trial)
"""


def add_parser(subparsers):
    """Register ``fit``."""
    p = add_command(subparsers, "fit", "identify driver parameters from trial records", EPILOG)
    p.add_argument("data", nargs="+", metavar="DATA", help="a cohort directory (manifest.json) or trial files")
    p.add_argument("--out", required=True, metavar="RESULTS", help="results directory")
    p.add_argument("--profile", default="paper", metavar="NAME", help="paper (default), quick or ci")
    p.add_argument("--config", metavar="FILE.toml", help="settings overriding the profile")
    p.add_argument(
        "--experiment",
        metavar="NAME|FILE.toml",
        help="the experiment (default: the one the cohort or its records carry, else niu_cole_2024; "
        "needed to read raw logs listed in a manifest.csv)",
    )
    p.add_argument("--only", metavar="DRIVER,...", help="fit only these drivers")
    p.add_argument("--steps", metavar="1,2,3,4", help="steps of the single-set procedure (default all)")
    sampling_option(p, help_="force the time base of the records (default: by jitter)")
    workers_options(p)
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in RESULTS")
    p.add_argument("--seed", type=seed_type, default=0, metavar="S", help="random seed of the fit (default 0)")
    quiet_option(p)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Fit every driver (checkpointed; SIGTERM and Ctrl-C stop with exit 130), print each result."""
    import signal

    from identification.fit.config import load_config, profile
    from identification.fit.runner import fit_cohort
    from steerfeel.cli.progress import FitProgress

    config = profile(args.profile)
    if args.config:
        config = load_config(args.config, base=config)
    if args.steps:
        try:
            steps = tuple(int(s) for s in args.steps.split(","))
        except ValueError:
            raise ParameterError(f"--steps: expected e.g. 1,2,3,4, got {args.steps!r}") from None
        try:
            config = config.replace(steps=steps)
        except ParameterError as exc:
            raise ParameterError(f"--steps: {exc}") from None
    only = [d.strip() for d in args.only.split(",") if d.strip()] if args.only else None
    if args.workers < 1:
        raise ParameterError(f"--workers: expected a positive integer, got {args.workers}")
    engine = engine_settings(args)

    def on_term(signum, frame):  # SIGTERM: stop like Ctrl-C; finished stages are on disk
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_term)
    progress = FitProgress(quiet=args.quiet)
    try:
        fit = fit_cohort(
            args.data,
            args.out,
            config=config,
            experiment=args.experiment,
            seed=args.seed,
            resume=args.resume,
            only=only,
            sampling=args.sampling,
            progress=progress,
            **engine,
        )
    except KeyboardInterrupt:
        progress.close()
        print(
            f"steerfeel: interrupted; finished stages are kept in {args.out}: continue with --resume", file=sys.stderr
        )
        return 130
    finally:
        progress.close()
    exp = fit.experiment
    out(f"experiment {exp.name} ({exp.short_hash}): trials {', '.join(map(str, fit.config.trials))}")
    for driver in sorted(fit.results, key=lambda d: (d == "averaged", d)):
        res = fit.results[driver]
        out(f"== {driver} ==")
        out(res.table())
        vafs = ", ".join(
            f"trial {n}: {v.get('vaf_identification', float('nan')):.1f} "
            f"(BJ {v.get('bj_vaf_identification', float('nan')):.1f}, "
            f"validation {v.get('vaf_validation', float('nan')):.1f})"
            for n, v in sorted(res.vaf.items())
        )
        out(f"VAF [%] single set, identification window: {vafs}")
        if res.flags.get("unseen"):
            out(
                f"not pinned down by these data (kept at their start values, not identified): "
                f"{', '.join(res.flags['unseen'])}"
            )
        for pair in res.flags.get("correlated") or ():
            out(pair["message"])
        if res.flags.get("snr"):
            out(res.flags["snr"])
        for n, stds in sorted((res.experiment.get("record_stds") or {}).items()):
            out(
                f"trial {n}: disturbance std estimated from the record (std = 'record'): "
                + ", ".join(f"{k} {v:.4g}" for k, v in stds.items())
            )
        out(f"W: {res.flags.get('W_scaling', '')}")
        out()
    for note in fit.notes:
        out(f"note: {note}")
    if fit.resumed:
        out(f"kept from the interrupted run: {', '.join(fit.resumed)}")
    for driver, msg in sorted(fit.failed.items()):
        out(f"FAILED {driver}: {msg}")
    out(f"results in {fit.out_dir}/ (summary.csv, <driver>/result.json)")
    return EXIT_OK if not fit.failed else 1
