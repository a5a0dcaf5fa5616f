"""Benchmark: the SNR objective at GA-like points, against the plain objective and a rebuild per trial.

The SNR re-identification's GA (Niu & Cole 2024, section 5) evaluates the
SNR objective at points spread over its box.  On trials 2 and 3 of the
default driver (300 s, Box-Jenkins prewhitened), free SNR_e, SNR_psi, c_a,
I_arm, q_e, t_s, tau_vi (SNR_W fixed, as the paper does), ``--points``
points drawn uniformly in the search box (seeded), one process, one BLAS
thread, the routes timed in turns (``--repeat`` rounds) at each point:

* plain: the weighted prediction error at the point's parameters and the
  objective's starting stds (what the SNR objective is measured against);
* rebuild: each trial's fixed point (``snr_fixed_point``), then a fresh
  build and prediction for the cost at the solution's stds
  (``PredictionError``), as the objective did before;
* steerfeel: ``SNRPredictionError``, the cost from the fixed point's last
  loop (no rebuild);
* screening: ``SNRPredictionError.screening()``, the GA's ranking
  objective (fixed points to 1e-6 on log std instead of 1e-9).

and, for the fixed point's iterations, one closed loop at new stds built
afresh (``DriverModel(params.replace(**stds), trial)``, as every iteration
did before) against ``DriverModel.renoised`` (the Kalman filter and the
closed loop only; bit for bit the same model, tests/model/test_driver.py).
Reports medians, the ratios, the closed loops built per fixed point, and
the largest relative difference of the costs from the rebuild route.

Run:  python benchmarks/bench_snr_objective.py [--points N] [--seed S]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import statistics  # noqa: E402

import numpy as np  # noqa: E402
from common import in_turns, prewhitened_targets  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification.fit.objective import PredictionError  # noqa: E402
from identification.fit.snr import STD_NAMES, implied_snr, snr_fixed_point, snr_problem  # noqa: E402

FREE = ("SNR_e", "SNR_psi", "c_a", "I_arm", "q_e", "t_s", "tau_vi")


def rebuild(objective, values):
    """The SNR objective with a fresh build per trial for the cost at the fixed point's stds."""
    snr, phys = objective.split(values)
    base = objective.base.replace(**phys) if phys else objective.base
    total, models = 0.0, 0
    for tg in objective.targets:
        sol = snr_fixed_point(base, tg, snr, tol=objective.tol, max_iter=objective.max_iter)
        if not sol.converged:
            return None, models
        models += sol.n_models
        total += PredictionError([tg], base=sol.params(base))({})
    return total, models


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=20, help="GA-like points (default 20)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=3, help="rounds of the routes in turns per point (default 3)")
    args = ap.parse_args(argv)
    truth = sf.DriverParams()
    targets = list(prewhitened_targets(truth, (2, 3), seed=args.seed).values())
    snr = implied_snr(truth, targets[1])
    problem = snr_problem(FREE, targets=targets, base=truth, snr={"SNR_W": snr["SNR_W"]})
    objective = problem.objective
    screening = problem.screening_objective()
    plain = PredictionError(targets, base=truth)
    zl, zu = problem.search_bounds
    rng = np.random.default_rng(args.seed)
    times = {k: [] for k in ("plain", "rebuild", "steerfeel", "screening", "fresh build", "renoised")}
    models = {k: [] for k in ("rebuild", "steerfeel", "screening")}
    diff, skipped = 0.0, 0
    for _ in range(args.points):
        values = problem.from_search(zl + (zu - zl) * rng.random(len(zl)))
        phys = {k: v for k, v in values.items() if k not in snr}
        try:
            ref, n_ref = rebuild(objective, values)
            if ref is None:
                skipped += 1
                continue
            got = objective(values)
            p = objective.trial_params(values)[1]
        except sf.SteerfeelError:  # an unstable loop: the GA's penalty, not a timing
            skipped += 1
            continue
        like = sf.DriverModel(p, targets[1].trial)
        stds = {k: 1.1 * getattr(p, k) for k in STD_NAMES}
        calls = {
            "plain": functools.partial(plain, phys),
            "rebuild": functools.partial(rebuild, objective, values),
            "steerfeel": functools.partial(objective, values),
            "screening": functools.partial(screening, values),
            "fresh build": functools.partial(sf.DriverModel, p.replace(**stds), targets[1].trial),
            "renoised": functools.partial(like.renoised, **stds),
        }
        for name, t in zip(calls, in_turns(list(calls.values()), args.repeat, warm_up=False)):
            times[name].append(t)
        models["rebuild"].append(n_ref)
        models["steerfeel"].append(sum(s.n_models for s in objective.solutions(values)))
        models["screening"].append(sum(s.n_models for s in screening.solutions(values)))
        diff = max(diff, abs(got / ref - 1.0))
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    n = len(times["plain"])
    print(f"{n} GA-like points scored ({skipped} without a fixed point or stable loop skipped), trials 2-3, 300 s")
    print("| route | median ms | ratio to plain | closed loops per fixed point |")
    print("|---|---|---|---|")
    print(f"| plain objective | {med['plain']:.1f} | 1.0 | - |")
    for k in ("rebuild", "steerfeel", "screening"):
        per_fp = statistics.mean(models[k]) / len(targets)
        print(f"| {k} | {med[k]:.1f} | {med[k] / med['plain']:.1f} | {per_fp:.2f} |")
    print(
        f"rebuild / steerfeel: {med['rebuild'] / med['steerfeel']:.2f}x; "
        f"rebuild / screening: {med['rebuild'] / med['screening']:.2f}x"
    )
    print(f"largest relative difference of the cost from the rebuild route: {diff:.1e}")
    print(
        f"one closed loop at new stds, trial 3: fresh build {med['fresh build']:.1f} ms, "
        f"renoised {med['renoised']:.1f} ms ({med['fresh build'] / med['renoised']:.2f}x)"
    )


if __name__ == "__main__":
    main()
