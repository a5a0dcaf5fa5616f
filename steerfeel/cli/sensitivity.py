"""``steerfeel sensitivity``: global (Sobol', Morris) and local sensitivity, identifiability."""

from __future__ import annotations

import argparse
import math

from steerfeel.cli.common import (
    EXIT_OK,
    MAX_SENSITIVITY_N,
    add_command,
    engine_settings,
    experiment_from_args,
    experiment_option,
    explicit_experiment,
    int_type,
    numeric_trials,
    out,
    param_options,
    params_from_args,
    quiet_option,
    seed_type,
    workers_options,
)
from steerfeel.errors import ParameterError

__all__ = ["EPILOG", "add_parser", "run", "parse_ranges"]

EPILOG = """\
Methods (--method):
  sobol            Sobol' S1 and ST with bootstrap intervals (Saltelli sampling, N = --n base samples,
                   a power of 2; N (D + 2) model evaluations, twice that with --second-order)
  morris           Morris screening: mu*, sigma (--n trajectories of D + 1 evaluations)
  local            normalised derivatives at the base parameters (d/d log x; d/dx * bound width for
                   k_r, t_s), central differences at two step sizes with a Richardson check
  identifiability  eigenvectors of the normalised Fisher information of the cost against --data

Outputs per trial (--outputs): rms_e [m], rms_theta_sw [rad], rms_T_a [N m] (exact stationary RMS:
trial disturbance plus driver noise), margin (1 - spectral radius), cost (against --data),
driver_mag (|theta_sw/e| of the driver alone at --omega rad/s).  Parameters are sampled
log-uniformly where the identification searches them in log coordinates, uniformly otherwise
(k_r, t_s); --range NAME=LO:HI[:log|:linear] overrides a range.  Unstable closed loops are
counted; --unstable drop (default) leaves out every Saltelli block / trajectory with an unstable
sample, clip replaces its RMS by the largest stable value.  Evaluated blocks are checkpointed in
DIR/checkpoint: after an interruption the same command with --resume continues and gives the
same indices.  DIR receives sensitivity.json, a CSV and the figure(s).

Examples:
  steerfeel sensitivity --method sobol --params c_a,k_r,q_e,W --trial 2 3 --n 256 --workers 2 --out s1
  steerfeel sensitivity --method sobol --params c_a,k_r,q_e,W --trial 2 3 --n 256 --out s1 --resume
  steerfeel sensitivity --method morris --n 30 --trial 1 --out m1
  steerfeel sensitivity --method sobol --params k_r,c_a --range k_r=0:60 --unstable clip --out kr
  steerfeel sensitivity --method local --set cocontracted --trial 1 3 --out local
  steerfeel sensitivity --method sobol --params q_e,t_s --outputs driver_mag --omega 1 5 --out mag
  steerfeel sensitivity --method identifiability --data d01_t1.csv d01_t3.csv --prewhiten --out ident
"""


def add_parser(subparsers):
    """Register ``sensitivity``."""
    p = add_command(subparsers, "sensitivity", "global (Sobol', Morris) and local sensitivity, identifiability", EPILOG)
    p.add_argument(
        "--method", required=True, choices=("sobol", "morris", "local", "identifiability"), help="analysis (see below)"
    )
    p.add_argument("--params", metavar="A,B,...", help="parameters to vary (default the eleven identified)")
    p.add_argument(
        "--range",
        action="append",
        default=[],
        metavar="NAME=LO:HI[:log]",
        help="range of one parameter [SI] (default its bounds; repeatable)",
    )
    p.add_argument("--trial", type=int, nargs="+", default=[3], metavar="N", help="trials (default 3)")
    experiment_option(p, "the apparatus and trials; --data records are checked against it")
    p.add_argument(
        "--outputs",
        nargs="+",
        metavar="Q",
        help="rms_e rms_theta_sw rms_T_a margin cost driver_mag (default the first four, and cost with --data)",
    )
    p.add_argument("--omega", type=float, nargs="+", metavar="W", help="frequencies of driver_mag [rad/s]")
    p.add_argument("--data", nargs="+", metavar="FILE", help="trial records: the cost output, identifiability")
    p.add_argument(
        "--prewhiten",
        action="store_true",
        help="Box-Jenkins noise models for --data (quick profile); default: no prewhitening",
    )
    param_options(
        p,
        file_option="--base",
        file_help="base parameter file (values of everything not varied)",
        what="base parameter",
    )
    p.add_argument(
        "--n",
        type=int_type(1, "positive", MAX_SENSITIVITY_N),
        default=None,
        metavar="N",
        help=f"Sobol' base samples (power of 2, default 256) or Morris trajectories (default 20); at most "
        f"{MAX_SENSITIVITY_N}",
    )
    p.add_argument("--second-order", action="store_true", help="sobol: also second-order indices")
    p.add_argument(
        "--unstable", choices=("drop", "clip"), default="drop", help="treatment of unstable samples (default drop)"
    )
    p.add_argument("--seed", type=seed_type, default=0, metavar="S", help="the one seed (default 0)")
    workers_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--resume", action="store_true", help="continue an interrupted analysis in DIR")
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of an earlier analysis in DIR")
    quiet_option(p)
    p.set_defaults(func=run)
    return p


def parse_ranges(items):
    """``{name: (lo, hi)}`` and ``{name: scale}`` from --range NAME=LO:HI[:log|:linear]."""
    ranges, scales = {}, {}
    for item in items or ():
        name, sep, spec = item.partition("=")
        name = name.strip()
        parts = spec.split(":")
        try:
            if not sep or not name or len(parts) not in (2, 3):
                raise ValueError
            lo, hi = float(parts[0]), float(parts[1])
            if len(parts) == 3 and parts[2].strip() not in ("log", "linear"):
                raise ValueError
        except ValueError:
            raise ParameterError(f"--range: expected NAME=LO:HI or NAME=LO:HI:log|linear, got {item!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"--range {item}: need finite LO < HI")
        if name in ranges:
            raise ParameterError(f"--range: '{name}' is given twice")
        ranges[name] = (lo, hi)
        if len(parts) == 3:
            scales[name] = parts[2].strip()
    return ranges, scales


def run(args) -> int:
    """Check the options, run the analysis into --out, print its table and the files written."""
    from identification.studies.sensitivity import DEFAULT_OUTPUTS
    from identification.studies.sensitivity_run import run_sensitivity, sensitivity_targets
    from steerfeel.design import resolve_experiment
    from steerfeel.io import read_trial_data
    from steerfeel.parameters import parameter_info

    names = None
    if args.params:
        names = tuple(n.strip() for n in args.params.split(",") if n.strip())
        for n in names:
            try:
                parameter_info(n)
            except ParameterError as exc:
                raise ParameterError(f"--params: {exc}") from None
    ranges, scales = parse_ranges(args.range)
    for n in ranges:
        try:
            parameter_info(n)
        except ParameterError as exc:
            raise ParameterError(f"--range: {exc}") from None
    records = [read_trial_data(p) for p in args.data or ()]
    for path, rec in zip(args.data or (), records):
        if rec.metadata.get("trial") is None:
            raise ParameterError(f"--data {path}: the record has no trial number in its header")
    explicit = explicit_experiment(args)
    # the experiment: --experiment, else the one the --data records carry, else niu_cole_2024
    exp = resolve_experiment(records, experiment=explicit) if records else experiment_from_args(args)
    base = params_from_args(
        argparse.Namespace(params=args.base, set=args.set, set_param=args.set_param),
        explicit or (exp if records else None),
    )
    trials = numeric_trials(args.trial, exp)
    targets = sensitivity_targets(records, prewhiten=args.prewhiten, experiment=exp)
    if args.method == "identifiability" and not targets:
        raise ParameterError("--method identifiability needs a data set (--data FILE ...)")
    outputs = tuple(args.outputs) if args.outputs else DEFAULT_OUTPUTS + (("cost",) if targets else ())
    engine = engine_settings(args)
    from steerfeel.cli.progress import CountProgress

    bar = CountProgress(quiet=args.quiet, finished=True)
    try:
        done = run_sensitivity(
            args.method,
            out_dir=args.out,
            trials=trials,
            base=base,
            outputs=outputs,
            targets=targets,
            names=names,
            ranges=ranges,
            scales=scales,
            omega=args.omega,
            n=args.n,
            second_order=args.second_order,
            seed=args.seed,
            unstable=args.unstable,
            resume=args.resume,
            overwrite=args.overwrite,
            inputs=args.data or (),
            progress=lambda n_done, total: bar(n_done, total, "model evaluations"),
            **engine,
        )
    finally:
        bar.done()
    out(done.report)
    out(f"wrote {', '.join(str(path) for path in done.files)}")
    return EXIT_OK
