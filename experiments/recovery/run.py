"""Parameter recovery of the identification procedure on synthetic drivers.

Draws drivers from the cohort population (``steerfeel.cohort.draw_population``,
stable by construction, not the defaults), simulates the three trials with
noise, runs ``identification.identify`` on each driver and tabulates, per
parameter: the truth, the estimate, the reported standard error, the
Cramér-Rao bound, the error in standard errors, and whether the parameter was
flagged unseen; then the coverage of the +-1.96 se intervals over all drivers
and the validation VAF of the estimate against that of the true parameters on
the same data.  Output: a markdown report on stdout (commit it to
docs/validation.md with the command line that made it).

Run::

    python experiments/recovery/run.py --drivers 20 --profile paper --workers 2 --seed 3 --no-per-trial \
        --out recovery_runs

``--out`` keeps one JSON file per finished driver, so an interrupted run resumes.
``--config FILE.toml`` overrides settings of the profile (as ``steerfeel fit
--config``), e.g. for a smoke run of one driver in well under a minute::

    python experiments/recovery/run.py --drivers 1 --profile ci --no-per-trial --config tiny_fit.toml --out smoke
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification import identify, load_config, make_engine, profile  # noqa: E402
from identification.fit.procedure import validation_table  # noqa: E402
from steerfeel.cohort import draw_population  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402

WELL_DETERMINED = {"c_a": 0.25, "I_arm": 0.25, "q_e": 0.25, "tau_vi": 0.25}
"""Relative tolerance of the well-determined parameters (the identification issue's recovery test)."""
T_S_TOL = 0.1
"""Absolute tolerance on t_s [s]."""


def fit_driver(driver, truth, *, cfg, seed, engine, commit=""):
    """Simulate one driver's three trials, identify it, return its rows (JSON-able)."""
    recs = {n: sf.simulate(truth, sf.trial(n), seed=seed, driver=driver) for n in (1, 2, 3)}
    t0 = time.perf_counter()
    res = identify(recs, config=cfg, seed=seed, engine=engine, driver=driver)
    dt = time.perf_counter() - t0
    true_vaf = validation_table(truth, recs)
    vaf_rows = [
        [
            driver,
            n,
            res.vaf[n]["vaf_validation"],
            true_vaf[n]["vaf_validation"],
            res.vaf[n].get("bj_vaf_identification"),
            res.vaf[n]["vaf_identification"],
        ]
        for n in (1, 2, 3)
    ]
    rows = []
    for name in sf.IDENTIFIED:
        t, e = getattr(truth, name), getattr(res.params, name)
        se, crb = res.se.get(name, math.nan), res.crb.get(name, math.nan)
        z = (e - t) / se if se and np.isfinite(se) else math.nan
        rows.append([driver, name, t, e, se, crb, z, name in res.flags.get("unseen", ()), dt])
    profiles = {name: {k: v for k, v in iv.items() if k != "points"} for name, iv in res.profile_intervals.items()}
    return {
        "rows": rows,
        "vaf_rows": vaf_rows,
        "seconds": dt,
        "profile_intervals": profiles,
        "polish": res.polish,
        "flags": {k: res.flags[k] for k in ("unseen", "at_bound", "polish") if k in res.flags},
        "commit": commit,
    }


def _commit():
    """The git commit of this checkout, ``+dirty`` where its code has uncommitted changes ("" outside git)."""
    import subprocess

    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True)
        dirty = subprocess.run(  # the code of the fit and of this script, not the run's own output files
            [
                "git",
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                "steerfeel",
                "identification",
                "experiments",
            ],
            cwd=here.parents[1],
            capture_output=True,
            text=True,
        )
    except OSError:
        return ""
    if head.returncode != 0:
        return ""
    return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def _recovered(row):
    """The issue's criterion: within 3 se (or 3 CRB where larger), and the tolerance where one applies."""
    _, name, t, e, se, crb, _, _, _ = row
    width = np.nanmax([se, crb])
    ok = bool(np.isfinite(width) and abs(e - t) <= 3 * width)
    if name in WELL_DETERMINED:
        ok = ok and abs(e - t) <= WELL_DETERMINED[name] * abs(t)
    if name == "t_s":
        ok = ok and abs(e - t) <= T_S_TOL
    return ok


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drivers", type=int, default=5)
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-per-trial", action="store_true", help="skip the per-trial sets (faster)")
    ap.add_argument(
        "--out", default=None, help="directory for one JSON file per finished driver; a rerun skips those (resume)"
    )
    ap.add_argument("--config", default=None, help="FILE.toml of fit settings overriding the profile")
    args = ap.parse_args(argv)
    cfg = profile(args.profile).replace(snr=False)
    if args.config is not None:
        cfg = load_config(args.config, base=cfg)
    if args.no_per_trial:
        cfg = cfg.replace(per_trial=False)
    pop = draw_population(args.drivers, seed=args.seed)
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    done = {}
    commit = _commit()  # once: the code that fits every driver of this invocation
    t_start = time.perf_counter()
    with make_engine(workers=args.workers) as engine:
        for driver, truth in zip(pop.drivers, pop.params):
            path = out / f"{driver}.json" if out is not None else None
            if path is not None and path.exists():
                done[driver] = json.loads(path.read_text())
                continue
            done[driver] = fit_driver(driver, truth, cfg=cfg, seed=args.seed, engine=engine, commit=commit)
            print(f"{driver}: {done[driver]['seconds']:.0f} s", file=sys.stderr, flush=True)
            if path is not None:
                atomic_write_text(path, json.dumps(done[driver], allow_nan=True))
    wall = time.perf_counter() - t_start
    rows = [r for d in pop.drivers for r in done[d]["rows"]]
    vaf_rows = [r for d in pop.drivers for r in done[d]["vaf_rows"]]
    fit_seconds = sum(done[d]["seconds"] for d in pop.drivers)
    print(
        f"Command: python experiments/recovery/run.py --drivers {args.drivers} --profile {args.profile} "
        f"--workers {args.workers} --seed {args.seed}{' --no-per-trial' if args.no_per_trial else ''}"
        + (f" --config {Path(args.config).name}" if args.config is not None else "")
        + "\n"
    )
    print(
        f"{args.drivers} drivers, identification time {fit_seconds:.0f} s "
        f"({fit_seconds / args.drivers:.0f} s per driver; this invocation {wall:.0f} s)\n"
    )
    print("| driver | parameter | truth | estimate | se | CRB | (est - truth)/se | unseen | recovered |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        d, n, t, e, se, crb, z, un, _ = r
        print(
            f"| {d} | {n} | {t:.4g} | {e:.4g} | {se:.3g} | {crb:.3g} | {z:+.2f} | {'yes' if un else ''} "
            f"| {'yes' if _recovered(r) else 'NO'} |"
        )
    print("\n| parameter | coverage of +-1.96 se | median abs error [%] | drivers unseen | recovered |")
    print("|---|---|---|---|---|")
    for name in sf.IDENTIFIED:
        sel = [r for r in rows if r[1] == name]
        zs = [abs(r[6]) for r in sel if np.isfinite(r[6]) and not r[7]]
        cov = np.mean([z <= 1.96 for z in zs]) if zs else math.nan
        err = np.median([abs(r[3] - r[2]) / abs(r[2]) * 100 if r[2] != 0 else math.nan for r in sel])
        print(
            f"| {name} | {cov:.2f} ({len(zs)}) | {err:.1f} | {sum(r[7] for r in sel)} "
            f"| {sum(_recovered(r) for r in sel)} of {len(sel)} |"
        )
    allz = [abs(r[6]) for r in rows if np.isfinite(r[6]) and not r[7]]
    print(
        f"\noverall coverage (parameters not flagged unseen): {np.mean([z <= 1.96 for z in allz]):.3f} "
        f"over {len(allz)} estimates"
    )
    print(
        "\n| driver | trial | validation VAF, estimate [%] | validation VAF, truth [%] "
        "| BJ VAF (ident.) | VAF (ident.) |"
    )
    print("|---|---|---|---|---|---|")
    for d, n, ve, vt, bj, vi in vaf_rows:
        print(f"| {d} | {n} | {ve:.2f} | {vt:.2f} | {bj:.2f} | {vi:.2f} |")
    worst = max(vt - ve for _, _, ve, vt, _, _ in vaf_rows)
    print(f"\nlargest shortfall of the estimate's validation VAF below the truth's: {worst:.2f} points")


if __name__ == "__main__":
    main()
