"""``steerfeel params``: show or write a parameter set."""

from __future__ import annotations

from steerfeel.cli.common import (
    EXIT_OK,
    add_command,
    check_extension,
    experiment_option,
    explicit_experiment,
    out,
    param_options,
    params_from_args,
)
from steerfeel.errors import SteerfeelError
from steerfeel.files import check_output_file

__all__ = ["EPILOG", "add_parser", "run"]

EPILOG = """\
Examples:
  steerfeel params                              table of the default parameters
  steerfeel params --set cocontracted
  steerfeel params --set-param k_r=8 --out mydriver.toml
  steerfeel params --params mydriver.toml
"""


def add_parser(subparsers):
    """Register ``params``."""
    p = add_command(subparsers, "params", "show or write a parameter set", EPILOG)
    experiment_option(p, "its apparatus gives the fixed parameters")
    param_options(p)
    p.add_argument("--out", metavar="FILE.toml", help="write the parameters as TOML instead of printing")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Print the parameter table, or write the parameters as TOML."""
    from steerfeel.parameters import save_params

    if args.out:
        check_extension(args.out, (".toml",))
        check_output_file(args.out, overwrite=args.overwrite, inputs=[args.params] if args.params else ())
    params = params_from_args(args, explicit_experiment(args))
    if args.out:
        try:
            save_params(params, args.out, name=args.set or (args.params and str(args.params)) or None)
        except OSError as exc:
            reason = exc.strerror or type(exc).__name__
            raise SteerfeelError(f"--out {args.out}: cannot write file ({reason})") from None
        out(f"wrote {args.out}")
    else:
        out(params.table())
    return EXIT_OK
