"""``steerfeel sweep``: RMS metrics against one parameter, per trial (CSV, figure, table)."""

from __future__ import annotations

import math
from pathlib import Path

from steerfeel.cli.common import (
    EXIT_OK,
    MAX_SWEEP_VALUES,
    add_command,
    experiment_from_args,
    experiment_option,
    explicit_experiment,
    fit_trials_option,
    numeric_trials,
    out,
    param_options,
    params_from_args,
    quiet_option,
    seed_type,
    seeds_type,
    workers_options,
)
from steerfeel.errors import ParameterError

__all__ = ["EPILOG", "add_parser", "run", "sweep_values"]

EPILOG = """\
Varies one parameter in the default driver (or --params/--set/--set-param) and
reports, per value and trial, the RMS path error e [m], handwheel angle
theta_sw [rad], muscle activation torque T_a [N m] and lateral acceleration
a_y [m/s^2].  PARAM is any DriverParams field or the trail d (replacing each
trial's own).  --method simulation (default) computes them as 'steerfeel
cohort' does: seeded records with driver noise, RMS after the first 60 s, mean
over --seeds; --method stationary gives their exact steady-state values.
Unstable closed loops are reported as such (status column, NaN metrics).
DIR receives sweep.csv and sweep.png (each written atomically).

Examples:
  steerfeel sweep d --range 0:0.06:13 --trial 2 3 --seeds 5 --out trail
  steerfeel sweep k_r --values 0,5,10,20,100,500 --trial 1 --method stationary
  steerfeel sweep q_e --range 1:1000:13 --log --set-param k_r=8 --out qe
  steerfeel sweep U --range 10:30:9 --trial 3
  steerfeel sweep t_s --range=-1:2:7 --trial 2      (write --range=LO:HI when LO < 0)
"""


def add_parser(subparsers):
    """Register ``sweep``."""
    p = add_command(subparsers, "sweep", "RMS metrics against one parameter, per trial (CSV, figure, table)", EPILOG)
    p.add_argument("param", metavar="PARAM", help="a DriverParams field (k_r, q_e, U, G, k_t ...) or the trail d")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--range", metavar="LO:HI[:N]", help="N evenly spaced values from LO to HI (default N = 11)")
    g.add_argument("--values", metavar="V1,V2,...", help="explicit values (SI units)")
    p.add_argument("--log", action="store_true", help="with --range: geometric spacing (LO > 0)")
    fit_trials_option(p)
    experiment_option(p)
    param_options(p)
    p.add_argument(
        "--method",
        choices=("simulation", "stationary"),
        default="simulation",
        help="simulation: seeded records, RMS after the first 60 s (default); stationary: exact steady-state RMS",
    )
    p.add_argument("--seed", type=seed_type, default=0, metavar="S", help="first simulation seed (default 0)")
    p.add_argument(
        "--seeds", type=seeds_type, default=1, metavar="N", help="number of seeds S..S+N-1 averaged (default 1)"
    )
    workers_options(p, scheduler=False)
    p.add_argument("--out", default=None, metavar="DIR", help="output directory (default ./sweep_PARAM)")
    p.add_argument("--overwrite", action="store_true", help="replace sweep.csv and sweep.png of an earlier sweep")
    quiet_option(p)
    p.set_defaults(func=run)
    return p


def sweep_values(args):
    """The swept values from --range LO:HI[:N] (linear or --log) or --values V1,V2,..."""
    import numpy as np

    if args.values is not None:
        if args.log:
            raise ParameterError("--log: only with --range")
        try:
            values = [float(v) for v in args.values.split(",")]
        except ValueError:
            raise ParameterError(f"--values: expected numbers separated by commas, got {args.values!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise ParameterError(f"--values: expected finite numbers, got {args.values!r}")
        if len(values) > MAX_SWEEP_VALUES:
            raise ParameterError(f"--values: at most {MAX_SWEEP_VALUES} values, got {len(values)}")
        return values
    parts = args.range.split(":")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2]) if len(parts) == 3 else 11
    except ValueError:
        raise ParameterError(f"--range: expected LO:HI or LO:HI:N (N an integer), got {args.range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--range: need finite LO < HI, got {args.range!r}")
    if n < 2:
        raise ParameterError(f"--range: need N >= 2 values, got {args.range!r}")
    if n > MAX_SWEEP_VALUES:
        raise ParameterError(f"--range: at most {MAX_SWEEP_VALUES} values, got {n}")
    if args.log:
        if lo <= 0:
            raise ParameterError(f"--range with --log: need LO > 0, got {args.range!r}")
        return [float(v) for v in np.geomspace(lo, hi, n)]
    return [float(v) for v in np.linspace(lo, hi, n)]


def run(args) -> int:
    """Sweep the parameter, write sweep.csv and sweep.png, print the table."""
    from steerfeel.plots.sweep_output import check_sweep_output, write_sweep_output
    from steerfeel.sweep import sweep, sweep_parameter_info

    sweep_parameter_info(args.param)  # unknown PARAM: one line, before any work
    values = sweep_values(args)
    exp = experiment_from_args(args)
    trials = numeric_trials(args.trial or exp.fit_trials, exp)
    params = params_from_args(args, explicit_experiment(args))
    directory = Path(args.out if args.out is not None else f"sweep_{args.param}")
    check_sweep_output(directory, overwrite=args.overwrite)
    from identification.engine.parallel import make_engine
    from steerfeel.cli.progress import CountProgress, counted_map

    # serial or local workers, both with single-threaded BLAS: the same numbers to the last bit
    bar = CountProgress(quiet=args.quiet, finished=True)
    with make_engine(workers=args.workers, blas_threads=args.blas_threads) as engine:
        try:
            result = sweep(
                args.param,
                values,
                map=counted_map(engine.map, bar, chunk=4 * engine.n_workers, what="model evaluations"),
                params=params,
                trials=trials,
                method=args.method,
                seed=args.seed,
                n_seeds=args.seeds,
            )
        finally:
            bar.done()
    csv_path, figure_path = write_sweep_output(result, directory)
    out(result.table())
    out(
        f"wrote {csv_path} and {figure_path}: {len(values)} value(s) x {len(trials)} "
        f"trial(s), {result.n_unstable} not stable"
    )
    return EXIT_OK
