"""``steerfeel simulate``: one driver in one trial, written as a record."""

from __future__ import annotations

from steerfeel.cli.common import (
    EXIT_OK,
    add_command,
    check_extension,
    experiment_option,
    explicit_experiment,
    get_trial,
    out,
    param_options,
    params_from_args,
    seed_type,
)
from steerfeel.errors import ParameterError, SteerfeelError
from steerfeel.files import check_output_file

__all__ = ["EPILOG", "add_parser", "run"]

EPILOG = """\
The disturbance histories depend on --seed only (every driver sees the same
ones, as in the experiment); the driver's noise on --seed, the trial and
--driver.  Noise standard deviations are per sample at the experiment's dt
(0.01 s in niu_cole_2024).  The record's header carries the experiment, so
'steerfeel fit' uses it without being told; a parameter file's fixed
parameters must be the experiment's apparatus (or be left out).

Examples:
  steerfeel simulate --trial 3 --seed 1 --out trial3.csv
  steerfeel simulate --trial 1 --set cocontracted --seed 1 --driver D07 --out d07_t1.mat
  steerfeel simulate --trial 2 --set-param k_r=10 --set-param q_e=300 --seed 5 --no-noise --out t2.csv
  steerfeel simulate --trial 3 --params mydriver.toml --seed 1 --out t3.csv
  steerfeel simulate --experiment mystudy.toml --trial 1 --seed 1 --out mine_t1.csv
"""


def add_parser(subparsers):
    """Register ``simulate``."""
    p = add_command(subparsers, "simulate", "simulate one driver in one trial and write the record", EPILOG)
    p.add_argument(
        "--trial",
        type=int,
        required=True,
        metavar="N",
        help="trial of the experiment (niu_cole_2024: 1, 2, 3; 4, 5 are trial-3 variants)",
    )
    experiment_option(p)
    param_options(p)
    p.add_argument("--seed", type=seed_type, required=True, metavar="S", help="random seed (disturbances and noise)")
    p.add_argument("--driver", default="default", metavar="ID", help="driver id for the header and noise seed")
    p.add_argument("--no-noise", action="store_true", help="noise-free (deterministic) response")
    p.add_argument("--out", required=True, metavar="FILE", help="output file, .csv or .mat")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=run)
    return p


def _rms_after_discard(data, names):
    import numpy as np

    windows = data.metadata.get("windows") or {}
    start = windows["discard"][1] if "discard" in windows else data.time[0]
    mask = data.time >= start - 1e-9
    return {n: float(np.sqrt(np.mean(data[n][mask] ** 2))) for n in names if n in data}, float(start)


def run(args) -> int:
    """Simulate, write the record, print what was written and its RMS values."""
    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS, check_params_apparatus
    from steerfeel.io import write_trial_data
    from steerfeel.manifest import check_driver_id
    from steerfeel.simulation import simulate

    check_extension(args.out, (".csv", ".mat"))
    check_output_file(args.out, overwrite=args.overwrite, inputs=[args.params] if args.params else ())
    try:
        check_driver_id(args.driver, "--driver")
    except SteerfeelError as exc:
        raise ParameterError(str(exc)) from None
    explicit = explicit_experiment(args)
    exp = explicit or EXPERIMENTS[DEFAULT_EXPERIMENT]
    t = get_trial(args.trial, exp)
    params = params_from_args(args, explicit)
    note = ""
    if explicit is None:
        try:
            check_params_apparatus(params, exp)
        except ParameterError:  # another car without an experiment: the record states its apparatus
            exp = None
            note = (
                f"note: the parameters' apparatus is not that of {DEFAULT_EXPERIMENT}; the record states it "
                f"in its header, and fitting it needs an experiment with this apparatus (docs/experiment.md)"
            )
    data = simulate(params, t, seed=args.seed, noise=not args.no_noise, driver=args.driver, experiment=exp)
    write_trial_data(data, args.out)
    rms, start = _rms_after_discard(data, ("e", "theta_sw", "a_y"))
    where = f"experiment {exp.name}, " if exp is not None else ""
    out(
        f"wrote {args.out}: {where}trial {t.number}, driver {args.driver}, seed {args.seed}, "
        f"{'noise-free' if args.no_noise else 'with driver noise'}, {data.n_samples} samples at dt = {t.dt:g} s"
    )
    if note:
        out(note)
    out(f"RMS from {start:g} s: e {rms['e']:.4g} m, theta_sw {rms['theta_sw']:.4g} rad, a_y {rms['a_y']:.4g} m/s^2")
    return EXIT_OK
