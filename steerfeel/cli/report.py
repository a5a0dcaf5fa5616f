"""``steerfeel report``: the HTML report of a fit."""

from __future__ import annotations

from steerfeel.cli.common import EXIT_OK, add_command, out, workers_type

__all__ = ["EPILOG", "add_parser", "run"]

EPILOG = """\
Writes DIR/index.html, one page without external resources (figures embedded)
with the fit's settings, notes, the flags of every driver (unseen, at a bound,
unstable, failed), the paper tables and the figures of Niu & Cole (2024):
VAF (Figure 6), parameter sets (7), noise against RMS muscle torque (8), SNR
parameter sets (9), validation VAF (10), time histories (11), frequency
responses and sensitivity results where available.  Every figure is also in
DIR/figures/ as PNG and PDF; a figure that fails is listed in the page and in
DIR/figures/error.txt, the others are written.  The records of the fit are
found through RESULTS/fit.json; without them the time histories and Figure 8
are left out with a note.  DIR is built aside and moved into place.

Examples:
  steerfeel report fit13 --out report13
  steerfeel report fit13 --out report13 --sensitivity sens13 --workers 2
"""


def add_parser(subparsers):
    """Register ``report``."""
    p = add_command(
        subparsers, "report", "the report of a fit: one self-contained HTML page with every table and figure", EPILOG
    )
    p.add_argument("results", metavar="RESULTS", help="results directory of 'steerfeel fit'")
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="report directory (new, empty, or an earlier report, which is replaced)",
    )
    p.add_argument(
        "--sensitivity", metavar="DIR", help="sensitivity results to include (default RESULTS/sensitivity when present)"
    )
    p.add_argument(
        "--workers",
        type=workers_type,
        default=1,
        metavar="N",
        help="local worker processes for the frequency-response bands (default 1)",
    )
    p.set_defaults(func=run)
    return p


def print_report_location(page):
    """Print the report page and its ``file://`` address."""
    out(f"Report: {page}")
    out(f"  open it in a browser: {page.absolute().as_uri()}")


def run(args) -> int:
    """Write the report, print where to open it."""
    from identification.report.html import write_report

    page = write_report(args.results, args.out, sensitivity_dir=args.sensitivity, workers=args.workers)
    print_report_location(page)
    return EXIT_OK
