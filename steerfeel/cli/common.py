"""What the command modules of :mod:`steerfeel.cli` share: the parser, option helpers, output.

The parser classes (one-line errors), the ``--quiet`` option, the integer option
types and their limits, the experiment and parameter options, the
``--scheduler`` / TLS options, and the printing of results (stdout) and
errors (stderr, exit status 2).  Nothing here imports the
``identification`` package or matplotlib at import time, so that
``steerfeel --help`` stays fast.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

from steerfeel.errors import ParameterError

__all__ = [
    "EXIT_OK",
    "EXIT_USAGE",
    "MAX_DRIVERS",
    "MAX_SWEEP_VALUES",
    "MAX_SEEDS",
    "MAX_WORKERS",
    "MAX_SENSITIVITY_N",
    "UsageError",
    "Parser",
    "Formatter",
    "out",
    "quiet_option",
    "error",
    "int_type",
    "seed_type",
    "count_type",
    "drivers_type",
    "seeds_type",
    "workers_type",
    "add_command",
    "add_subcommands",
    "print_command_help",
    "parameter_set_names",
    "experiment_option",
    "param_options",
    "fit_trials_option",
    "sampling_option",
    "workers_options",
    "scheduler_options",
    "security",
    "engine_settings",
    "experiment_from_args",
    "explicit_experiment",
    "get_trial",
    "numeric_trials",
    "params_from_args",
    "parse_window",
    "check_extension",
]

EXIT_OK = 0
"""int: exit status of a command that succeeded."""
EXIT_USAGE = 2
"""int: exit status of a user error (one line on stderr)."""

MAX_DRIVERS = 1000
"""int: most drivers a cohort or the demo draws (--drivers)."""
MAX_SWEEP_VALUES = 10_000
"""int: most values a sweep takes (--range N, --values)."""
MAX_SEEDS = 1000
"""int: most seeds a sweep averages (--seeds)."""
MAX_WORKERS = 256
"""int: most local worker processes (--workers)."""
MAX_SENSITIVITY_N = 2**20
"""int: most Sobol' base samples or Morris trajectories (--n)."""


class UsageError(Exception):
    """Raised by the parser instead of printing usage and exiting."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line (``steerfeel: error: ...``)."""

    def error(self, message):
        raise UsageError(f"{message} (see '{self.prog} --help')")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Help formatter of every command: descriptions and epilogs as written, options aligned at column 32."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=32)


# ----------------------------------------------------------------------------
# output
# ----------------------------------------------------------------------------


def out(text=""):
    """Print one result line on stdout."""
    print(text, file=sys.stdout)


def error(message) -> int:
    """Report a user error as one line ``steerfeel: error: <message>`` on stderr; return :data:`EXIT_USAGE`."""
    text = " ".join(str(message).split())  # one line, whatever the message holds
    print(f"steerfeel: error: {text}", file=sys.stderr)
    return EXIT_USAGE


# ----------------------------------------------------------------------------
# option types and options
# ----------------------------------------------------------------------------


def int_type(minimum, what, maximum=None):
    """argparse type: an integer >= ``minimum`` (and <= ``maximum``).

    Parameters
    ----------
    minimum : int
        Smallest accepted value.
    what : str
        The kind of integer, for the message ("positive", "non-negative").
    maximum : int, optional
        Largest accepted value.
    """

    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"expected a {what} integer, got {text!r}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"at most {maximum}, got {text!r}")
        return value

    return parse


seed_type = int_type(0, "non-negative", 2**63 - 1)
count_type = int_type(1, "positive")
drivers_type = int_type(1, "positive", MAX_DRIVERS)
seeds_type = int_type(1, "positive", MAX_SEEDS)
workers_type = int_type(1, "positive", MAX_WORKERS)


def add_command(subparsers, name, help_, epilog, *, description=None):
    """Add the subparser of one command: its description is ``description``, by default ``help_`` as a sentence."""
    return subparsers.add_parser(
        name,
        help=help_,
        description=help_[0].upper() + help_[1:] + "." if description is None else description,
        epilog=epilog,
        formatter_class=Formatter,
        allow_abbrev=False,
    )


def add_subcommands(p, *, dest):
    """Give the command parser ``p`` subcommands (returned: add them with :func:`add_command`).

    Given no subcommand, the command prints its help on stderr (:func:`print_command_help`).
    """
    p.set_defaults(func=print_command_help, command_parser=p)
    return p.add_subparsers(dest=dest, metavar="SUBCOMMAND", parser_class=Parser)


def print_command_help(args) -> int:
    """A command with subcommands given none: its help on stderr, exit status :data:`EXIT_USAGE`."""
    args.command_parser.print_help(sys.stderr)
    return EXIT_USAGE


def parameter_set_names() -> str:
    """The named parameter sets, comma separated, for the help texts."""
    from steerfeel.parameters import PARAMETER_SETS

    return ", ".join(PARAMETER_SETS)


def experiment_option(p, what="the apparatus and trials"):
    """Add ``--experiment NAME|FILE.toml``."""
    p.add_argument(
        "--experiment",
        metavar="NAME|FILE.toml",
        help=f"the experiment: {what} (default niu_cole_2024; docs/experiment.md)",
    )


def param_options(
    p, *, file_option="--params", file_help="parameter file (TOML, as written by 'params --out')", what="parameter"
):
    """Add ``--params FILE.toml`` (or ``file_option``) | ``--set NAME`` and ``--set-param NAME=VALUE``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The command's parser.
    file_option : str
        Name of the parameter file option.
    file_help : str
        Help text of the parameter file option.
    what : str
        What the parameters are, in the help texts of ``--set`` and ``--set-param``.
    """
    g = p.add_mutually_exclusive_group()
    g.add_argument(file_option, metavar="FILE.toml", help=file_help)
    g.add_argument("--set", metavar="NAME", help=f"named {what} set ({parameter_set_names()})")
    p.add_argument(
        "--set-param",
        metavar="NAME=VALUE",
        action="append",
        default=[],
        help=f"change one {what} (SI units; repeatable)",
    )


def fit_trials_option(p, *, option="--trial"):
    """Add ``--trial N ...`` (or ``option``): trials, by default the experiment's fit trials (None)."""
    p.add_argument(
        option,
        type=int,
        nargs="+",
        default=None,
        metavar="N",
        help="trials (default the experiment's fit trials: 1 2 3 in niu_cole_2024)",
    )


def sampling_option(p, *, help_):
    """Add ``--sampling auto|mean|resample`` (default None: by the records' jitter) with help text ``help_``."""
    p.add_argument("--sampling", choices=("auto", "mean", "resample"), default=None, help=help_)


def quiet_option(p):
    """Add ``--quiet``: no progress lines on stderr (results and errors are still printed)."""
    p.add_argument("--quiet", action="store_true", help="no progress display on stderr")


def workers_options(p, *, scheduler=True):
    """Add ``--workers N`` and, with ``scheduler``, the options of :func:`scheduler_options`."""
    p.add_argument("--workers", type=workers_type, default=1, metavar="N", help="local worker processes (default 1)")
    if scheduler:
        scheduler_options(p)


def scheduler_options(p):
    """Add ``--scheduler`` and the TLS files of a ``tls://`` scheduler."""
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="Dask distributed scheduler, tcp://host:port or tls://host:port, instead of local workers. "
        "A client runs what its scheduler sends back: use only a scheduler you trust, over TLS on a "
        "shared network (docs/reliability.md)",
    )
    p.add_argument("--tls-ca-file", metavar="PEM", help="with a tls:// scheduler: the CA that signed its certificate")
    p.add_argument("--tls-cert", metavar="PEM", help="with a tls:// scheduler: this client's certificate")
    p.add_argument("--tls-key", metavar="PEM", help="with a tls:// scheduler: this client's private key")


def security(args):
    """TLS settings from --tls-ca-file/--tls-cert/--tls-key (None without them)."""
    files = (getattr(args, "tls_ca_file", None), getattr(args, "tls_cert", None), getattr(args, "tls_key", None))
    if not any(files):
        return None
    if not getattr(args, "scheduler", None):
        raise ParameterError("--tls-ca-file/--tls-cert/--tls-key: only with --scheduler tls://...")
    from identification.engine.parallel import tls_security

    return tls_security(ca_file=files[0], cert=files[1], key=files[2])


def engine_settings(args):
    """The engine's ``workers``, ``scheduler``, ``blas_threads`` and ``security`` from the options (a dict).

    Raises
    ------
    ParameterError
        --workers above 1 with --scheduler, or TLS files without --scheduler.
    """
    if args.scheduler and args.workers != 1:
        raise ParameterError("--workers and --scheduler exclude each other (the cluster has its own workers)")
    return {
        "workers": args.workers,
        "scheduler": args.scheduler,
        "blas_threads": args.blas_threads,
        "security": security(args),
    }


# ----------------------------------------------------------------------------
# experiments, trials and parameters from the options
# ----------------------------------------------------------------------------


def experiment_from_args(args):
    """The experiment of ``--experiment`` (default ``niu_cole_2024``)."""
    from steerfeel.design import DEFAULT_EXPERIMENT, experiment

    name = getattr(args, "experiment", None) or DEFAULT_EXPERIMENT
    try:
        return experiment(name)
    except ParameterError as exc:
        text = str(exc)
        raise ParameterError(text if text.startswith("--experiment") else f"--experiment: {text}") from None


def explicit_experiment(args):
    """The experiment of --experiment when it is given, else None."""
    return experiment_from_args(args) if getattr(args, "experiment", None) else None


def get_trial(n, exp):
    """Trial ``n`` of the experiment (an unknown one: a ``--trial`` error)."""
    try:
        return exp.trial(n)
    except ParameterError as exc:
        raise ParameterError(f"--trial: {exc}") from None


def numeric_trials(numbers, exp):
    """Trials of the experiment for a forward study: their stds must be numbers, not "record"."""
    trials = [get_trial(n, exp) for n in numbers]
    for t in trials:
        try:
            t.check_numeric_stds()
        except ParameterError as exc:
            raise ParameterError(f"--trial: {exc}") from None
    return trials


def params_from_args(args, exp=None):
    """DriverParams from --params / --set and --set-param.

    With an explicit experiment (``exp``): the identified values come from the
    file, the named set or the defaults, the fixed ones are the
    experiment's, and a file or --set-param that states a different fixed
    value is refused.  Without one: the parameters as given (a file's fixed
    values kept), as before experiments existed.
    """
    from steerfeel.design import check_params_apparatus
    from steerfeel.parameters import PARAMETER_SETS, DriverParams, load_params

    base = DriverParams() if exp is None else exp.params()
    source = "parameters"
    if getattr(args, "params", None):
        params = load_params(args.params, base=base)
        source = str(args.params)
    elif getattr(args, "set", None):
        if args.set not in PARAMETER_SETS:
            raise ParameterError(f"--set: unknown parameter set {args.set!r} (known: {', '.join(PARAMETER_SETS)})")
        params = base.replace(**PARAMETER_SETS[args.set].identified())
    else:
        params = base
    if exp is not None:
        check_params_apparatus(params, exp, source=source)
    changes = {}
    for item in getattr(args, "set_param", None) or ():
        name, sep, value = item.partition("=")
        name, value = name.strip(), value.strip()
        if not sep or not name:
            raise ParameterError(f"--set-param: expected NAME=VALUE, got {item!r}")
        try:
            number = float(value)
        except ValueError:
            raise ParameterError(f"--set-param {item}: value {value!r} is not a number") from None
        changes[name] = number
    if changes:
        try:
            params = params.replace(**changes)
        except ParameterError as exc:
            raise ParameterError(f"--set-param: {exc}") from None
        if exp is not None:
            check_params_apparatus(params, exp, source="--set-param")
    return params


def parse_window(text):
    """``None``, a window name, or ``(start, end)`` [s] from ``START:END``."""
    if text is None:
        return None
    if ":" not in text:
        if not text.strip():
            raise ParameterError("--window: empty window name")
        return text.strip()
    start, _, end = text.partition(":")
    try:
        lo, hi = float(start), float(end)
    except ValueError:
        raise ParameterError(f"--window: expected identification, validation or START:END in s, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--window: need START < END, got {text!r}")
    return (lo, hi)


def check_extension(path, allowed, option="--out"):
    """Refuse a file whose extension is not one of ``allowed`` (lower case, with the dot)."""
    ext = os.path.splitext(str(path))[1].lower()
    if ext not in allowed:
        raise ParameterError(
            f"{option} {path}: unknown file type {ext or '(no extension)'!r} (expected {', '.join(allowed)})"
        )
