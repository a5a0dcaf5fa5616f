"""Profile-likelihood intervals of tau_theta_a and V_theta_a in a finished recovery study.

The linearised (sandwich) intervals of the strongly correlated pair
tau_theta_a / V_theta_a undercover (docs/validation.md), although the
estimates are true minima of the criterion: the criterion is far from
quadratic over the interval.  This script computes, at each driver's final
estimate of a study run by ``run.py``, the profile-likelihood interval of
each (identification.fit.uncertainty.profile_interval: the parameter held at
trial values, the nine other non-W parameters re-minimised, the threshold
set so that a quadratic criterion gives the sandwich interval exactly), and
scores the coverage of the true values beside that of the linearised
intervals.  The records are regenerated from the seed and the Box-Jenkins
noise models refitted, as ``identify`` did (see w_uncertainty.py); finished
drivers are kept in ``RUNS/profile_intervals.json`` and skipped on a rerun.

    python experiments/recovery/profile_intervals.py --runs experiments/recovery/runs/paper_seed3 \\
        --drivers 20 --seed 3 --workers 2

``--max-points`` and ``--max-nfev`` bound the search of each interval (the
defaults, 12 and 100, made the committed intervals); a smoke run of a study
made with ``run.py --config FILE.toml`` passes the same ``--config`` and small
bounds, e.g. ``--max-points 1 --max-nfev 4``.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification import make_engine  # noqa: E402
from identification.fit.procedure import local_problem  # noqa: E402
from identification.fit.uncertainty import profile_interval  # noqa: E402
from steerfeel.cohort import draw_population  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from w_uncertainty import build_targets, study_arguments, study_config  # noqa: E402

PAIR = ("tau_theta_a", "V_theta_a")


class _Task:
    """Picklable: one driver's profile intervals."""

    def __init__(self, *, seed, cfg, max_points, max_nfev):
        self.seed, self.cfg = seed, cfg
        self.max_points, self.max_nfev = max_points, max_nfev

    def __call__(self, item):
        driver, truth, est = item
        cfg = self.cfg
        t0 = time.perf_counter()
        targets = build_targets(driver, truth, seed=self.seed, cfg=cfg)
        free = [n for n in sf.IDENTIFIED if n != "W"]
        objective, problem = local_problem(targets, est, free, cfg)
        values = {n: getattr(est, n) for n in free}
        out = {}
        for name in PAIR:
            try:
                out[name] = profile_interval(
                    objective,
                    problem,
                    values,
                    name,
                    step=cfg.sensitivity_step,
                    max_points=self.max_points,
                    max_nfev=self.max_nfev,
                ).to_dict()
            except (ArithmeticError, ValueError) as exc:
                out[name] = {"error": str(exc)}
        out["seconds"] = time.perf_counter() - t0
        return driver, out


def main(argv=None):
    ap = study_arguments(__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--max-points", type=int, default=12, help="profile points per side at most (default 12)")
    ap.add_argument(
        "--max-nfev",
        type=int,
        default=100,
        help="residual evaluations per inner least-squares solve at most (default 100)",
    )
    args = ap.parse_args(argv)
    runs = Path(args.runs)
    pop = draw_population(args.drivers, seed=args.seed)
    out_path = runs / "profile_intervals.json"
    done = json.loads(out_path.read_text()) if out_path.exists() else {}
    rows = {d: json.loads((runs / f"{d}.json").read_text())["rows"] for d in pop.drivers}
    todo = []
    for driver, truth in zip(pop.drivers, pop.params):
        if driver not in done:
            todo.append((driver, truth, truth.replace(**{r[1]: r[3] for r in rows[driver]})))
    task = _Task(seed=args.seed, cfg=study_config(args), max_points=args.max_points, max_nfev=args.max_nfev)
    with make_engine(workers=args.workers) as engine:
        for _, (driver, res) in engine.map_unordered(task, todo):
            done[driver] = res
            atomic_write_text(out_path, json.dumps(done, indent=1, allow_nan=True))
            print(f"{driver}: {res['seconds']:.0f} s", file=sys.stderr, flush=True)
    truth = dict(zip(pop.drivers, pop.params))
    print(
        f"Command: python experiments/recovery/profile_intervals.py --runs {args.runs} --drivers {args.drivers} "
        f"--seed {args.seed} --profile {args.profile} --workers {args.workers}"
        + (f" --config {Path(args.config).name}" if args.config is not None else "")
        + (f" --max-points {args.max_points}" if args.max_points != 12 else "")
        + (f" --max-nfev {args.max_nfev}" if args.max_nfev != 100 else "")
        + "\n"
    )
    print(
        "| driver | parameter | truth | estimate | linearised 95 % interval | profile 95 % interval | unseen |"
        " truth in: linearised / profile |"
    )
    print("|---|---|---|---|---|---|---|---|")
    score = {n: {"lin": [], "prof": [], "lin_seen": [], "prof_seen": []} for n in PAIR}
    seconds = 0.0
    for d in pop.drivers:
        seconds += done[d]["seconds"]
        by_name = {r[1]: r for r in rows[d]}
        for name in PAIR:
            iv = done[d][name]
            _, _, t, e, se, _, _, unseen, _ = by_name[name]
            if "error" in iv:
                print(f"| {d} | {name} | {t:.4g} | {e:.4g} | | not computed: {iv['error']} | | |")
                continue
            lin = abs(e - t) <= 1.96 * se if se and math.isfinite(se) else False
            prof = iv["lower"] <= getattr(truth[d], name) <= iv["upper"]
            score[name]["lin"].append(lin)
            score[name]["prof"].append(prof)
            if not unseen:
                score[name]["lin_seen"].append(lin)
                score[name]["prof_seen"].append(prof)
            lo = f"{iv['lower']:.4g}{' (open)' if iv['lower_open'] else ''}"
            hi = f"{iv['upper']:.4g}{' (open)' if iv['upper_open'] else ''}"
            flag = "" if iv["converged"] else " (not converged)"
            print(
                f"| {d} | {name} | {t:.4g} | {e:.4g} | {e - 1.96 * se:.4g} .. {e + 1.96 * se:.4g} | "
                f"{lo} .. {hi}{flag} | {'yes' if unseen else ''} | {'yes' if lin else 'NO'} / "
                f"{'yes' if prof else 'NO'} |"
            )
    print(f"\n{len(pop.drivers)} drivers, {seconds:.0f} s of task time\n")
    print("| parameter | coverage, linearised (all / not unseen) | coverage, profile (all / not unseen) |")
    print("|---|---|---|")
    for name in PAIR:
        s = score[name]
        fmt = lambda xs: f"{np.mean(xs):.2f} ({len(xs)})" if xs else "-"  # noqa: E731
        print(f"| {name} | {fmt(s['lin'])} / {fmt(s['lin_seen'])} | {fmt(s['prof'])} / {fmt(s['prof_seen'])} |")


if __name__ == "__main__":
    main()
