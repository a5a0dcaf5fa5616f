"""``steerfeel table``: the paper tables of a fit (parameters, drivers, VAF, SNR)."""

from __future__ import annotations

import sys

from steerfeel.cli.common import EXIT_OK, add_command, out
from steerfeel.files import check_output_file

__all__ = ["EPILOG", "HEADINGS", "add_parser", "run"]

EPILOG = """\
Tables of a fit directory (written by 'steerfeel fit'), as in Niu & Cole (2024):
  parameters  Table 3 layout: unit, n, mean and std over the individual drivers
              (unseen estimates left out, n shown), the averaged driver, literature
  drivers     every driver's set, value +- standard error, marks u unseen, b at bound
  vaf         VAF per driver and trial: Box-Jenkins, single set, per-trial sets,
              validation
  snr         the SNR parameters of section 5 per driver (a note when there are none)
  all         all of them (default), one after the other
Numbers are rounded from their standard errors (LaTeX, Markdown); CSV is unrounded.
LaTeX needs \\usepackage{booktabs,siunitx}; literature cells are \\cite{KEY}.
--literature FILE: your own literature file (columns parameter, unit, low, high,
value, source, citation; SI units) instead of the shipped one (docs/tables.md).

Examples:
  steerfeel table fit13
  steerfeel table fit13 --kind parameters --format latex --out table3.tex
  steerfeel table fit13 --kind parameters --sets snr --format latex
  steerfeel table fit13 --kind vaf --format csv --out vaf.csv
  steerfeel table fit13 --kind parameters --literature mylit.csv
"""

HEADINGS = {"parameters": "Parameters", "drivers": "Parameter sets per driver", "vaf": "VAF", "snr": "SNR parameters"}
"""dict: heading of each kind of table when several are printed one after the other."""


def add_parser(subparsers):
    """Register ``table``."""
    p = add_command(subparsers, "table", "paper tables of a fit: parameters (Table 3), drivers, VAF, SNR", EPILOG)
    p.add_argument("results", metavar="RESULTS", help="results directory of 'steerfeel fit'")
    p.add_argument(
        "--format", default="markdown", choices=("latex", "markdown", "csv"), help="output format (default markdown)"
    )
    p.add_argument(
        "--kind",
        default="all",
        choices=("parameters", "drivers", "vaf", "snr", "all"),
        help="which table (default all)",
    )
    p.add_argument(
        "--sets",
        default="single",
        choices=("single", "snr"),
        help="parameter sets of the parameters and drivers tables: the single sets (default) or "
        "the SNR re-identification (section 5, the paper's Table 3)",
    )
    p.add_argument("--literature", metavar="FILE", help="literature file (CSV) instead of the shipped one")
    p.add_argument("--out", metavar="FILE", help="write to FILE instead of stdout")
    p.add_argument(
        "--overwrite", action="store_true", help="replace an existing --out file (never one the fit made or read)"
    )
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    """Print the tables, or write them to --out atomically."""
    from identification.report import tables

    results = tables.load_results(args.results)
    literature = tables.load_literature(args.literature) if args.literature else None
    kinds = tables.KINDS if args.kind == "all" else (args.kind,)
    makers = {
        "parameters": lambda: tables.parameter_table(results, fmt=args.format, literature=literature, sets=args.sets),
        "drivers": lambda: tables.driver_table(results, fmt=args.format, sets=args.sets),
        "vaf": lambda: tables.vaf_table(results, fmt=args.format),
        "snr": lambda: tables.snr_table(results, fmt=args.format),
    }
    parts = []
    for kind in kinds:
        text = makers[kind]()
        if len(kinds) > 1:
            heading = HEADINGS[kind]
            prefix = {"latex": f"% {heading}\n", "markdown": f"## {heading}\n\n", "csv": f"# {kind}\n"}
            text = prefix[args.format] + text
        parts.append(text)
    text = tables.experiment_line(results, fmt=args.format) + "\n".join(parts)
    if not args.out:
        sys.stdout.write(text)
        return EXIT_OK
    from steerfeel.files import atomic_write_text

    check_output_file(args.out, overwrite=args.overwrite, inputs=tables.input_files(args.results, args.literature))
    atomic_write_text(args.out, text)
    out(f"wrote {args.out}")
    return EXIT_OK
