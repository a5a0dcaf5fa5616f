"""Benchmark: the 13-driver cohort plus the averaged driver, serial against a local Dask cluster.

``steerfeel cohort`` 's default design (13 drivers, trials 1-3, 300 s each,
the same disturbance histories), fitted by ``identification.fit_cohort`` with
one profile at ``--workers 1`` (the straightforward in-process loop) and at
``--workers 2`` (a local Dask cluster; each GA generation and SQP gradient is
one batch spread over the workers).  Reports wall time per configuration,
the speed-up, the time per driver, and checks that both runs give the same
parameters.  One BLAS thread per process.  Also reports the peak resident
memory of this process and of the largest worker process (the issue's
limit: no worker above 1 GiB).  ``--keep DIR --resume`` continues an
interrupted run (its wall time then covers only the rest).

Run:  python benchmarks/bench_cohort.py --profile ci      (about 25 min on 2 cores)
      python benchmarks/bench_cohort.py --profile paper   (hours: the paper profile is ~4.4 min per driver on 2 workers)
"""

import os
import resource
import sys

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402


def _peak_mib(who):
    """Peak resident memory [MiB] of this process or of its largest finished child (``getrusage``)."""
    kib = resource.getrusage(who).ru_maxrss
    return kib / 1024 if sys.platform != "darwin" else kib / 1024**2


def main(argv=None):
    from identification.fit.config import profile
    from identification.fit.runner import fit_cohort
    from steerfeel.cohort import make_cohort

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="ci")
    ap.add_argument("--drivers", type=int, default=13)
    ap.add_argument("--workers", default="1,2", help="worker counts to compare")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", metavar="DIR", help="keep the cohort and results here")
    ap.add_argument("--resume", action="store_true", help="with --keep: continue an interrupted run")
    args = ap.parse_args(argv)
    if args.resume and not args.keep:
        ap.error("--resume needs --keep DIR")
    cfg = profile(args.profile).replace(snr=False) if args.profile != "paper" else profile("paper")
    base = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench_cohort_"))
    cohort_dir = base / "cohort"
    if not cohort_dir.exists():
        make_cohort(cohort_dir, n_drivers=args.drivers, seed=args.seed)
    rows, params = [], {}
    for w in (int(v) for v in args.workers.split(",")):
        out = base / f"fit_w{w}"
        t0 = time.perf_counter()
        fit_cohort(cohort_dir, out, config=cfg, seed=args.seed, workers=w, resume=args.resume and out.exists())
        wall = time.perf_counter() - t0
        rows.append((w, wall))
        params[w] = {
            d.name: json.loads((d / "result.json").read_text())["params"]
            for d in sorted(out.iterdir())
            if (d / "result.json").exists()
        }
        print(
            f"workers {w}: {wall:.0f} s ({wall / (args.drivers + 1):.1f} s per driver incl. the averaged); "
            f"peak resident memory: this process {_peak_mib(resource.RUSAGE_SELF):.0f} MiB, "
            f"largest worker process so far {_peak_mib(resource.RUSAGE_CHILDREN):.0f} MiB",
            flush=True,
        )
    ref = rows[0][1]
    print(f"\n{args.drivers} drivers + averaged, profile {args.profile}\n")
    print("| workers | wall time [s] | per driver [s] | speed-up |")
    print("|---|---|---|---|")
    for w, wall in rows:
        print(f"| {w} | {wall:.0f} | {wall / (args.drivers + 1):.1f} | {ref / wall:.2f} |")
    ws = list(params)
    same = all(params[w] == params[ws[0]] for w in ws[1:])
    print(f"\nidentical parameters on {', '.join(map(str, ws))} workers: {same}")


if __name__ == "__main__":
    main()
