"""Papers 000 and 001 re-run on synthetic cohorts: both comparisons, both virtual-driver families.

For each paper (000: Donges vs McRuer, indirect; 001: McRuer direct vs
indirect) and each virtual-driver family (single-loop, multiloop) this runs
``identification.lanechange.study.run_study`` (the same code as
``steerfeel lanechange study``) into OUT/<paper>_<family>/, writes its tables
and figures, and then OUT/summary.md: the four summary tables and the
papers' findings checked on each cohort.

Run (about an hour on 2 cores for the papers' cohort sizes):

    python experiments/lanechange/run.py --out experiments/lanechange/results --workers 2

Every task is checkpointed; rerun with --resume to continue.  A smoke run (one driver,
one scenario, paper 001, single-loop drivers; about a minute)::

    python experiments/lanechange/run.py --out lc_smoke --papers 001 --families single --drivers 1 \
        --scenarios 1 --duration 60
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from identification import make_engine  # noqa: E402
from identification.lanechange.study import DESIGNS, StudySpec, run_study, summary_markdown, write_report  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402


def _row(summary, scenario, model, method):
    return next(
        (r for r in summary["rows"] if r["scenario"] == scenario and r["model"] == model and r["method"] == method),
        None,
    )


def findings(paper, family, summary):
    """The papers' findings, checked on one cohort: list of (finding, holds, detail)."""
    out = []
    scen = summary["spec"]["scenarios"]
    if paper == "001":
        for s in scen:
            r = _row(summary, s, "mcruer", "direct")
            if r is None:
                continue
            cl = r["closed_mean"]
            holds = r["open_theta_sw"] is not None and (cl is None or r["open_theta_sw"] > cl)
            out.append(
                (
                    f"scenario {s}: open-loop validation overstates the direct models",
                    holds,
                    f"open-loop ME {100 * r['open_theta_sw']:.1f} % vs closed-loop "
                    f"{'unstable' if cl is None else f'{100 * cl:.1f} %'} "
                    f"({r['n_unstable']} of {r['n']} drivers unstable in closed loop)",
                )
            )
    for s in scen:
        for m in DESIGNS[paper]["models"]:
            r = _row(summary, s, m, "indirect")
            if r is not None:
                out.append(
                    (
                        f"scenario {s}: indirect {m} never unstable in closed loop",
                        r["n_unstable"] == 0,
                        f"{r['n_unstable']} of {r['n']} drivers with an unstable fold model",
                    )
                )
    if paper == "000":
        for s in scen:
            d, m = _row(summary, s, "donges", "indirect"), _row(summary, s, "mcruer", "indirect")
            if d is None or m is None or d["closed_mean"] is None or m["closed_mean"] is None:
                continue
            margin = -0.05 if s == 1 else 0.0
            what = "within 5 points of" if s == 1 else "at least"
            out.append(
                (
                    f"scenario {s}: Donges closed-loop ME {what} McRuer's",
                    d["closed_mean"] >= m["closed_mean"] + margin,
                    f"Donges {100 * d['closed_mean']:.1f} %, McRuer {100 * m['closed_mean']:.1f} %",
                )
            )
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--drivers", type=int, default=None, help="cohort size (default the papers': 12 and 23)")
    ap.add_argument("--duration", type=float, default=200.0, help="record length [s] (default 200)")
    ap.add_argument("--scenarios", default="1,2,3,4", help="scenarios, comma-separated (default all four)")
    ap.add_argument("--papers", default="000,001")
    ap.add_argument("--families", default="multiloop,single")
    ap.add_argument("--resume", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [
        "# Lane-change comparisons on synthetic cohorts",
        "",
        f"Command: python experiments/lanechange/run.py --out {args.out} --workers {args.workers} "
        f"--seed {args.seed}"
        + (f" --drivers {args.drivers}" if args.drivers else "")
        + (f" --papers {args.papers}" if args.papers != "000,001" else "")
        + (f" --families {args.families}" if args.families != "multiloop,single" else "")
        + (f" --scenarios {args.scenarios}" if args.scenarios != "1,2,3,4" else "")
        + (f" --duration {args.duration:g}" if args.duration != 200.0 else ""),
        "",
    ]
    scenarios = tuple(int(s) for s in args.scenarios.split(","))
    with make_engine(workers=args.workers) as engine:
        for paper in args.papers.split(","):
            for family in args.families.split(","):
                n = DESIGNS[paper]["n_drivers"] if args.drivers is None else args.drivers
                spec = StudySpec(
                    paper=paper, family=family, n_drivers=n, scenarios=scenarios, seed=args.seed, duration=args.duration
                )
                d = out / f"{paper}_{family}"
                summary = run_study(
                    spec,
                    d,
                    engine=engine,
                    resume=args.resume or d.exists(),
                    progress=lambda done, tot, name, sec: print(
                        f"[{done}/{tot}] {name} {sec:.0f} s", file=sys.stderr, flush=True
                    ),
                )
                write_report(d)
                lines += [
                    f"## Paper {paper}, {family} virtual drivers",
                    "",
                    summary_markdown(summary),
                    f"Task time {summary['seconds']:.0f} s; figures in {d.name}/figures/.",
                    "",
                    "| finding | holds | detail |",
                    "|---|---|---|",
                ]
                lines += [
                    f"| {f} | {'yes' if ok else 'NO'} | {det} |" for f, ok, det in findings(paper, family, summary)
                ]
                lines.append("")
    atomic_write_text(out / "summary.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
