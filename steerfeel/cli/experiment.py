"""``steerfeel experiment show|check``: an experiment as TOML, or checked (with its data)."""

from __future__ import annotations

import sys
from pathlib import Path

from steerfeel.cli.common import (
    EXIT_OK,
    EXIT_USAGE,
    add_command,
    add_subcommands,
    out,
    print_command_help,
    sampling_option,
)
from steerfeel.errors import ParameterError

__all__ = ["EPILOG", "add_parser", "run", "run_show", "run_check", "experiment_report"]

EPILOG = """\
An experiment is the study as data: the apparatus (car, speed, steering system,
muscle constants), the trials (trail, dt, duration, windows, disturbance filters
and stds), the fit's trials and cut-offs, optional search bounds, and how raw
simulator logs are read.  Every key is documented in docs/experiment.md, with
the walk-through "Fit your own study".  Commands take it with --experiment
NAME|FILE.toml (default niu_cole_2024, the paper's).

Examples:
  steerfeel experiment show > mystudy.toml          the paper's experiment: the template to edit
  steerfeel experiment check mystudy.toml           what it implies, and every problem
  steerfeel experiment check mystudy.toml --data logs/   the dry run before a fit: read every log
  steerfeel experiment show | steerfeel experiment check -
"""


def add_parser(subparsers):
    """Register ``experiment`` with its subcommands ``show`` and ``check``."""
    p = add_command(subparsers, "experiment", "show an experiment as TOML, or check one (and its data)", EPILOG)
    esub = add_subcommands(p, dest="experiment_command")
    q = add_command(
        esub,
        "show",
        "print an experiment as TOML (the paper's by default: the template to edit)",
        EPILOG,
        description="Print an experiment as TOML: a named one (default niu_cole_2024) or a "
        "file, normalised, every apparatus field with its unit.",
    )
    q.add_argument("name", nargs="?", metavar="NAME|FILE.toml", help="experiment (default niu_cole_2024)")
    q.set_defaults(func=run_show)
    q = add_command(
        esub,
        "check",
        "validate an experiment file, print what it implies; --data: read every log",
        EPILOG,
        description="Validate an experiment file and print what it implies: the car's "
        "steady-state yaw-rate gain and understeer gradient, the passive steering "
        "system's modes, each disturbance's design RMS and bandwidth, and whether "
        "the default driver is stable in each trial.  Exit 0 when usable, 2 with "
        "one line per problem otherwise.",
    )
    q.add_argument("file", metavar="FILE.toml", help="experiment file, or - for standard input")
    q.add_argument(
        "--data",
        metavar="DIR",
        help="a cohort directory (manifest.csv of raw logs, or manifest.json): read every file through "
        "the experiment and report its sampling, offsets, RMS against the design RMS, and problems",
    )
    sampling_option(q, help_="force the time base of the logs (default: by jitter)")
    q.set_defaults(func=run_check)
    return p


run = print_command_help
"""``experiment`` without a subcommand: its help on stderr, exit status 2."""


def run_show(args) -> int:
    """Print the experiment as TOML."""
    from steerfeel.design import DEFAULT_EXPERIMENT, experiment

    try:
        exp = experiment(args.name or DEFAULT_EXPERIMENT)
    except ParameterError as exc:
        raise ParameterError(f"experiment show: {exc}") from None
    sys.stdout.write(exp.to_toml())
    return EXIT_OK


def _load_experiment_file(name):
    """(experiment or None, problems) of FILE or '-' (stdin)."""
    from steerfeel.design import Experiment, ExperimentError

    try:
        if name == "-":
            exp = Experiment.from_text(sys.stdin.read(), source="<stdin>")
        else:
            exp = Experiment.from_toml(Path(name))
    except ExperimentError as exc:
        return None, exc.problems
    return exp, []


def experiment_report(exp) -> list:
    """Lines of what an experiment implies: car, passive steering modes, each trial's disturbances, raw logs."""
    imp = exp.implications()
    lines = [
        f"experiment {exp.name} ({exp.short_hash}): {len(exp.trials)} trial(s) at dt = {exp.dt:g} s; fit "
        f"trials {', '.join(map(str, exp.fit_trials))}; SNR trials "
        f"{', '.join(map(str, exp.snr_trials)) or 'none (the SNR stage is skipped)'}",
        f"  car: U = {exp.apparatus['U']:g} m/s, steady-state yaw-rate gain {imp['yaw_rate_gain']:.4g} 1/s per "
        f"road-wheel angle ({imp['yaw_rate_gain_handwheel']:.4g} 1/s per handwheel angle, G = "
        f"{exp.apparatus['G']:g}), understeer gradient {imp['understeer_gradient']:.4g} rad/(m/s^2)"
        + (
            f", characteristic speed {imp['characteristic_speed']:.4g} m/s"
            if "characteristic_speed" in imp
            else f", critical speed {imp['critical_speed']:.4g} m/s"
            if "critical_speed" in imp
            else ""
        ),
    ]
    modes = ", ".join(f"{f:.3g} Hz (damping ratio {z:.2f})" for f, z in imp["steering_modes"])
    lines.append(f"  passive steering system (hands off, vehicle held straight): modes at {modes}")
    for n, t in imp["trials"].items():
        dists = []
        for d in t["disturbances"]:
            lo, hi = d["band"]
            rms = "estimated from each record" if d["design_rms"] is None else f"design RMS {d['design_rms']:.4g}"
            dists.append(f"{d['input']} ({rms}, -3 dB band {lo:.3g}-{hi:.3g} Hz)")
        role = ", ".join(r for r, on in (("fit", t["fit"]), ("SNR", t["snr"])) if on) or "not fitted"
        stab = (
            f"default driver stable (spectral radius {t['spectral_radius']:.6f})"
            if t["stable"]
            else f"WARNING: default driver unstable: {t['reason']}"
        )
        lines.append(
            f"  trial {n} [{role}; f_c {t['cutoff']:g} Hz]: {'; '.join(dists)}; {stab}"
            + (f" ({t['note']})" if t.get("note") else "")
        )
    if exp.logs is not None:
        ch = ", ".join(
            f"{k} <- {c.column!r} [{c.unit}]"
            + (" x -1" if c.sign < 0 else "")
            + (f" x {c.scale:g}" if c.scale != 1 else "")
            for k, c in exp.logs.channels.items()
        )
        lines.append(f"  raw logs: {ch}; offsets removed: {', '.join(exp.logs.offsets) or 'none'}")
    return lines


def run_check(args) -> int:
    """Check the experiment (and with --data every log): exit 0 when usable, 2 with one line per problem."""
    exp, problems = _load_experiment_file(args.file)
    if exp is None:
        for p in problems:
            print(f"steerfeel: error: {' '.join(p.split())}", file=sys.stderr)
        return EXIT_USAGE
    for line in experiment_report(exp):
        out(line)
    if not args.data:
        out("usable: yes")
        return EXIT_OK
    from steerfeel.design import check_data

    rows = check_data(exp, args.data, sampling=args.sampling)
    bad = [r for r in rows if r["problem"]]
    out(f"data {args.data}: {len(rows) - len(bad)} of {len(rows)} file(s) usable")
    for r in rows:
        if r["problem"]:
            continue
        bits = []
        log = r["log"]
        if log:
            up, down = log["ratio"]
            how = "kept" if (up, down) == (1, 1) else f"decimated by {down}" if up == 1 else f"resampled {up}/{down}"
            bits.append(
                f"log every {log['log_dt']:.6g} s (jitter {100 * log['jitter']:.2g} %"
                + (", resampled" if log["action"] == "resample" else "")
                + f"), {how}"
            )
            if log["offsets"]:
                bits.append("offsets removed " + ", ".join(f"{k} {v:.4g}" for k, v in log["offsets"].items()))
            if log["absent"]:
                bits.append(f"absent (zero): {', '.join(log['absent'])}")
        rms = []
        for name, v in r["rms"].items():
            design = r["design_rms"].get(name)
            rms.append(f"{name} {v:.4g}" + (f" (design {design:.4g}, x{v / design:.2f})" if design else ""))
        bits.append("RMS over the identification window: " + ", ".join(rms))
        if r["record_stds"]:
            bits.append("std = 'record' -> " + ", ".join(f"{k} {v:.4g}" for k, v in r["record_stds"].items()))
        out(f"  {r['driver']} trial {r['trial']} ({Path(r['file']).name}): " + "; ".join(bits))
    for r in bad:
        print(f"steerfeel: error: {r['problem']}", file=sys.stderr)
    if bad:
        return EXIT_USAGE
    out("usable: yes")
    return EXIT_OK
