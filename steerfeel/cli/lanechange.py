"""``steerfeel lanechange fit|study``: the lane-change driver models (McRuer, Donges)."""

from __future__ import annotations

import json
import math
import sys

from steerfeel.cli.common import (
    EXIT_OK,
    add_command,
    add_subcommands,
    print_command_help,
    quiet_option,
    sampling_option,
    security,
    seed_type,
    workers_options,
)
from steerfeel.errors import ParameterError

__all__ = ["EPILOG", "STUDY_EPILOG", "add_parser", "run", "run_fit", "run_study"]

EPILOG = """\
examples:
  steerfeel lanechange fit drive.csv --model donges --method indirect
  steerfeel lanechange fit drive.mat --model mcruer --method direct --json

The log needs columns time [s], lane [m] (desired lateral position), wind [rad]
(disturbance at the plant input), error [m] (lane minus vehicle position) and
theta_sw [rad]. The sample period is the mean time step (the jitter is
reported). The plant is the papers' K_S = 73, d_S = 40 double integrator.
There is no --experiment here: an experiment describes the neuromuscular
model's apparatus and trials (car, steering system, disturbance filters), and
the lane-change models drive a different, fixed plant with no such parameters. The
model is fitted on the record after the first lane changes, and its ME is
cross-validated on two folds (closed loop; open loop too for --method direct).
"""

STUDY_EPILOG = """\
examples:
  steerfeel lanechange study --paper 001 --family multiloop --out study001 --workers 2
  steerfeel lanechange study --paper 000 --family single --drivers 4 --scenarios 1,3,4 --out s000
  steerfeel lanechange study --paper 001 --family multiloop --out study001 --workers 2 --resume

Each (driver, scenario, model, method) is written to DIR/tasks/ as soon as it is
done; --resume skips those. DIR/summary.md and summary.tex hold the mean ME per
scenario (closed-loop unstable models counted, never averaged in), and
DIR/figures/ the ME bars, parameter plots and validation time histories.
"""


def add_parser(subparsers):
    """Register ``lanechange`` with its subcommands ``fit`` and ``study``."""
    p = add_command(subparsers, "lanechange", "lane-change driver models (McRuer, Donges): fit a log", EPILOG)
    lsub = add_subcommands(p, dest="lanechange_command")
    q = add_command(
        lsub,
        "fit",
        "identify a McRuer or Donges model from a lane-change log",
        EPILOG,
        description="Identify a McRuer or Donges driver model from a lane-change log "
        "(columns time, lane, wind, error, theta_sw; .csv or .mat).",
    )
    q.add_argument("file", metavar="FILE", help="lane-change log (.csv or .mat)")
    q.add_argument("--model", required=True, choices=("donges", "mcruer", "mcruer1"), help="driver model")
    q.add_argument(
        "--method",
        required=True,
        choices=("indirect", "direct"),
        help="indirect (closed loop with the known plant) or direct (open loop)",
    )
    q.add_argument("--delays", default="0,100", metavar="LO,HI", help="driver delays scanned [samples] (default 0,100)")
    q.add_argument(
        "--delay-step",
        type=int,
        default=5,
        metavar="K",
        help="coarse step of the indirect delay scan (1: exhaustive; default 5)",
    )
    q.add_argument("--removed", type=int, default=2, metavar="N", help="lane changes removed at the start (default 2)")
    sampling_option(q, help_="force the time base (default: the mean time step, jitter reported)")
    q.add_argument("--json", action="store_true", help="one JSON object on stdout instead of a table")
    q.set_defaults(func=run_fit)
    q = add_command(
        lsub,
        "study",
        "re-run paper 000's or 001's comparison on a synthetic cohort",
        STUDY_EPILOG,
        description="Re-run paper 000's (Donges vs McRuer, indirect) or 001's (direct vs "
        "indirect McRuer) comparison on a virtual cohort: every driver and "
        "scenario, 2-fold cross-validation, tables and figures.",
    )
    q.add_argument("--paper", required=True, choices=("000", "001"), help="which comparison")
    q.add_argument("--family", required=True, choices=("single", "multiloop"), help="virtual-driver family")
    q.add_argument(
        "--drivers",
        type=int,
        default=None,
        metavar="N",
        help="cohort size (default the paper's: 12 for 000, 23 for 001)",
    )
    q.add_argument("--scenarios", default="1,2,3,4", metavar="LIST", help="wind scenarios (default 1,2,3,4)")
    q.add_argument("--duration", type=float, default=200.0, metavar="S", help="record length [s] (default 200)")
    q.add_argument("--out", required=True, metavar="DIR", help="study directory (tasks, tables, figures)")
    workers_options(q)
    q.add_argument("--resume", action="store_true", help="continue an interrupted study in DIR")
    q.add_argument("--seed", type=seed_type, default=0, metavar="S", help="the one seed (default 0)")
    quiet_option(q)
    q.set_defaults(func=run_study)
    return p


run = print_command_help
"""``lanechange`` without a subcommand: its help on stderr, exit status 2."""


def run_study(args) -> int:
    """Run (or resume) the study, write its tables and figures, print the summary."""
    from identification.engine.parallel import make_engine
    from identification.lanechange.study import DESIGNS, StudySpec, summary_markdown, write_report
    from identification.lanechange.study import run_study as run_lanechange_study

    try:
        scenarios = tuple(int(v) for v in args.scenarios.split(","))
    except ValueError:
        raise ParameterError(f"--scenarios: expected e.g. 1,2,3,4; got {args.scenarios!r}") from None
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ParameterError(f"--duration: expected a positive number of seconds, got {args.duration}")
    n = DESIGNS[args.paper]["n_drivers"] if args.drivers is None else args.drivers
    spec = StudySpec(
        paper=args.paper, family=args.family, n_drivers=n, scenarios=scenarios, seed=args.seed, duration=args.duration
    )

    from steerfeel.cli.progress import CountProgress

    bar = CountProgress(quiet=args.quiet, finished=True)

    def progress(done, total, name, seconds):
        bar(done, total, f"{name} ({seconds:.1f} s)")

    with make_engine(
        workers=args.workers, scheduler=args.scheduler, blas_threads=args.blas_threads, security=security(args)
    ) as engine:
        try:
            summary = run_lanechange_study(spec, args.out, engine=engine, resume=args.resume, progress=progress)
        finally:
            bar.done()
    write_report(args.out)
    print(summary_markdown(summary), end="")
    print(f"tables and figures: {args.out}/summary.md, summary.tex, figures/", file=sys.stderr)
    return EXIT_OK


def _parse_delays(text):
    try:
        lo, hi = (int(v) for v in text.split(","))
    except ValueError:
        raise ParameterError(f"--delays: expected LO,HI in samples, e.g. 0,100; got {text!r}") from None
    if not 0 <= lo <= hi:
        raise ParameterError(f"--delays: expected 0 <= LO <= HI, got {text!r}")
    return lo, hi


def run_fit(args) -> int:
    """Fit the model to the log, cross-validate it, print a table (or one JSON object with --json)."""
    from identification.lanechange.fit import LaneChangeConfig, cross_validate, fit_lanechange, prepare
    from steerfeel.files import to_jsonable
    from steerfeel.io import read_lanechange_data

    if args.delay_step < 1:
        raise ParameterError(f"--delay-step: expected an integer >= 1, got {args.delay_step}")
    if args.removed < 0:
        raise ParameterError(f"--removed: expected an integer >= 0, got {args.removed}")
    cfg = LaneChangeConfig(delays=_parse_delays(args.delays), delay_step=args.delay_step, n_removed=args.removed)
    record = read_lanechange_data(args.file, sampling=args.sampling)
    data = prepare(record, n_removed=args.removed)
    fit = fit_lanechange(data, model=args.model, method=args.method, config=cfg)
    cv = cross_validate(data, model=args.model, method=args.method, config=cfg)
    summary = {
        "file": str(args.file),
        "model": fit.model,
        "method": fit.method,
        "params": fit.params,
        "delay_steps": fit.delay_steps,
        "at_delay_bound": fit.at_delay_bound,
        "Ts": fit.Ts,
        "sampling_jitter": data.jitter,
        "continuous": fit.continuous,
        "stable": fit.stable,
        "spectral_radius": fit.spectral_radius,
        "me": cv.me["closed"],
        "me_open_loop": cv.me["open"] if fit.method == "direct" else None,
        "me_train": fit.me_train,
        "n_unstable_folds": cv.n_unstable,
    }
    if args.json:
        print(json.dumps(to_jsonable(summary, nonfinite="null"), allow_nan=False))
        return EXIT_OK

    def fmt(v):
        return "unstable" if v is None else f"{100.0 * v:.2f} %"

    print(
        f"{args.file}: {fit.model} model, {fit.method} identification "
        f"(Ts = {fit.Ts * 1e3:.3f} ms, jitter {100 * data.jitter:.2g} %)"
    )
    for k, v in fit.params.items():
        print(f"  {k:8s} {v: .6g}")
    bound = " -- at the end of the scanned range: widen --delays" if fit.at_delay_bound else ""
    print(f"  delay    {fit.delay_steps} samples ({fit.delay_steps * fit.Ts:.3f} s){bound}")
    c = fit.continuous
    if c.get("exists"):
        print(
            "  continuous equivalent: "
            + ", ".join(f"{k} = {v:.4g}" for k, v in c.items() if k != "exists" and v is not None)
        )
    else:
        print(f"  continuous equivalent: none ({c.get('reason')})")
    print(
        f"  closed loop with the plant: {'stable' if fit.stable else 'UNSTABLE'} "
        f"(spectral radius {fit.spectral_radius:.6f})"
    )
    m = cv.me["closed"]
    print(f"  2-fold ME, closed loop: error {fmt(m['error'])}, theta_sw {fmt(m['theta_sw'])}, mean {fmt(m['mean'])}")
    if fit.method == "direct":
        print(f"  2-fold ME, open loop:   theta_sw {fmt(cv.me['open']['theta_sw'])}")
    return EXIT_OK
