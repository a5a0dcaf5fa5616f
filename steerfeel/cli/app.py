"""The ``steerfeel`` parser (one subparser per command module) and :func:`main`."""

from __future__ import annotations

import argparse
import sys
import warnings

from steerfeel import __version__
from steerfeel.cli import (
    cohort,
    demo,
    experiment,
    fit,
    lanechange,
    params,
    plot,
    report,
    sensitivity,
    simulate,
    sweep,
    table,
)
from steerfeel.cli.common import EXIT_USAGE, Formatter, Parser, UsageError, count_type, error
from steerfeel.errors import SteerfeelError
from steerfeel.threads import blas_limits

__all__ = ["COMMANDS", "MAIN_EPILOG", "build_parser", "main"]

COMMANDS = (simulate, cohort, plot, params, fit, table, report, lanechange, sweep, sensitivity, experiment, demo)
"""tuple of module: the command modules, in the order of ``steerfeel --help``."""

MAIN_EPILOG = """\
Start here:
  steerfeel demo                       build a small synthetic cohort, plot and summarise it

Examples:
  steerfeel simulate --trial 3 --seed 1 --out trial3.csv
  steerfeel cohort --drivers 13 --seed 1 --out cohort
  steerfeel plot cohort/driver_01_trial_3.csv --out t3.png --window validation
  steerfeel params --set cocontracted
  steerfeel fit cohort --profile quick --workers 2 --out fit
  steerfeel table fit --kind parameters --format latex
  steerfeel report fit --out fit-report
  steerfeel sensitivity --method sobol --params c_a,k_r,q_e --trial 3 --n 256 --out sens
  steerfeel sweep k_r --range 0:15:16 --trial 1 --out sweep_kr

Your own study (docs/experiment.md, "Fit your own study"):
  steerfeel experiment show > mystudy.toml             edit: car, speed, steering, trials, [logs]
  steerfeel experiment check mystudy.toml --data logs  dry run: every log read, problems listed
  steerfeel fit logs --experiment mystudy.toml --out fit

Errors are reported as one line on stderr with exit status 2.
"""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``steerfeel`` command."""
    parser = Parser(
        prog="steerfeel",
        formatter_class=Formatter,
        allow_abbrev=False,
        description="Neuromuscular LQG driver steering model with torque feedback "
        "(Niu & Cole 2024): simulate, cohorts, plots, identification.",
        epilog=MAIN_EPILOG,
    )
    parser.add_argument("--version", action="version", version=f"steerfeel {__version__}")
    parser.add_argument(
        "--blas-threads",
        type=count_type,
        default=1,
        metavar="N",
        help="BLAS/OpenMP threads of this process and of every worker (default 1: the same seed "
        "gives the same numbers whatever the shell's OPENBLAS_NUM_THREADS and the number of "
        "workers; give it before the command)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the ``steerfeel`` command; return the exit status.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 on a user error (one line on stderr), 130 on Ctrl-C.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        return error(exc)
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        with warnings.catch_warnings(record=True) as caught, blas_limits(args.blas_threads):
            from steerfeel.errors import SteerfeelWarning

            warnings.simplefilter("always", SteerfeelWarning)  # other warnings keep their filters
            try:
                return args.func(args)
            finally:
                for w in caught:
                    text = " ".join(str(w.message).split())
                    print(f"steerfeel: warning: {text}", file=sys.stderr)
    except SteerfeelError as exc:
        return error(exc)
    except KeyboardInterrupt:
        print("steerfeel: interrupted", file=sys.stderr)
        return 130
