"""``steerfeel plot``: time histories of trial records."""

from __future__ import annotations

from steerfeel.cli.common import (
    EXIT_OK,
    add_command,
    check_extension,
    experiment_from_args,
    experiment_option,
    out,
    parse_window,
    sampling_option,
)
from steerfeel.files import check_output_file

__all__ = ["EPILOG", "add_parser", "run"]

EPILOG = """\
Time histories like Figure 11 of Niu & Cole (2024): one subplot per signal,
the records overlaid and labelled with driver and trial from their headers.
The figure format follows the extension of --out (.png, .pdf, .svg).

Examples:
  steerfeel plot cohort/driver_01_trial_3.csv --out t3.png
  steerfeel plot cohort/driver_0*_trial_3.csv --signals theta_sw e --window validation --out t3.pdf
  steerfeel plot measured.csv --window 100:160 --sampling resample --out measured.svg
"""


def add_parser(subparsers):
    """Register ``plot``."""
    p = add_command(subparsers, "plot", "plot time histories of trial records", EPILOG)
    p.add_argument("files", nargs="+", metavar="FILE", help="trial records (.csv or .mat)")
    p.add_argument("--out", required=True, metavar="FIGURE", help="figure file (.png, .pdf, .svg)")
    p.add_argument(
        "--signals",
        nargs="+",
        metavar="NAME",
        help="signals to plot (default theta_sw r T_d e, leaving out absent or all-zero ones)",
    )
    p.add_argument("--window", metavar="W", help="identification, validation or START:END in s (default: all)")
    sampling_option(p, help_="force the time base: mean time step or resampling (default: by jitter)")
    experiment_option(
        p, "the records are checked against it and take its windows where they state none (default: each record's own)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=run)
    return p


def _read_records(paths, sampling, experiment=None):
    """Records of the files; with ``experiment``, checked against it and given its header (windows included);
    without, a record that states no windows gets those of its own experiment's trial."""
    from steerfeel.design import DEFAULT_EXPERIMENT, EXPERIMENTS, read_record, record_experiment

    records = []
    for p in paths:
        rec = read_record(p, sampling=sampling, experiment=experiment)
        if experiment is None and not rec.metadata.get("windows"):
            own = record_experiment(rec) or EXPERIMENTS[DEFAULT_EXPERIMENT]
            n = rec.metadata.get("trial")
            if n in own.trials:
                rec.metadata["windows"] = {w: list(v) for w, v in own.trial(n).windows.items()}
        records.append(rec)
    return records


def run(args) -> int:
    """Plot the records into the figure file and print what it shows."""
    from steerfeel.plots.time_history import FIGURE_FORMATS, plot_time_histories, resolve_signals, save_figure

    check_extension(args.out, tuple(FIGURE_FORMATS))
    check_output_file(args.out, overwrite=args.overwrite, inputs=args.files)
    window = parse_window(args.window)
    exp = experiment_from_args(args) if args.experiment else None
    records = _read_records(args.files, args.sampling, exp)
    fig = plot_time_histories(records, signals=args.signals, window=window)
    save_figure(fig, args.out)
    names = resolve_signals(records, args.signals)
    out(f"wrote {args.out}: {len(records)} record(s), signals {', '.join(names)}")
    return EXIT_OK
