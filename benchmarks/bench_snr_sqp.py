"""Benchmark: SQP refinement of the SNR re-identification, stencils started cold or from their centre.

The SQP stage of the SNR re-identification (Niu & Cole 2024, section 5) on
trials 2 and 3 of the default driver (300 s, Box-Jenkins prewhitened), free
SNR_e, SNR_psi, c_a, I_arm, q_e, t_s, tau_vi (SNR_W fixed, as the paper
does), from a start 20 % off the truth.  Two routes in one process, one BLAS
thread, run in turns:

* straightforward: every objective evaluation solves each trial's SNR fixed
  point from the objective's starting stds (the objective wrapped so that it
  offers no ``near``);
* steerfeel: ``refine_sqp`` evaluates each finite-difference stencil with
  ``SNRPredictionError.near`` at its centre, so the stencil's fixed points
  start from the centre's solution.

Reports wall time, evaluations, and the difference of the results.

Run:  python benchmarks/bench_snr_sqp.py [--max-iter N]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
from common import prewhitened_targets  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification.engine.optimize import refine_sqp  # noqa: E402
from identification.engine.problem import Problem  # noqa: E402
from identification.fit.snr import implied_snr, snr_fixed_point, snr_problem  # noqa: E402

FREE = ("SNR_e", "SNR_psi", "c_a", "I_arm", "q_e", "t_s", "tau_vi")


class Cold:
    """The objective without ``near``: every fixed point from the objective's own starts."""

    def __init__(self, objective):
        self.objective = objective

    def __call__(self, values):
        return self.objective(values)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-iter", type=int, default=15, help="SLSQP iterations (default 15)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    truth = sf.DriverParams()
    targets = list(prewhitened_targets(truth, (2, 3), seed=args.seed).values())
    snr = implied_snr(truth, targets[1])
    start_snr = {"SNR_W": snr["SNR_W"]}
    starts = [snr_fixed_point(truth, tg, {k: snr[k] for k in ("SNR_W", "SNR_e", "SNR_psi")}).stds for tg in targets]
    steerfeel = snr_problem(FREE, targets=targets, base=truth, snr=start_snr, starts=starts)
    plain = Problem(
        steerfeel.names,
        steerfeel.lower,
        steerfeel.upper,
        transforms=steerfeel.transforms,
        objective=Cold(steerfeel.objective),
    )
    x0 = {n: (snr[n] if n in snr else getattr(truth, n)) * 1.2 for n in FREE}
    z0 = steerfeel.to_search(x0)
    out = {}
    for label, problem in (("straightforward", plain), ("steerfeel", steerfeel)):
        t0 = time.perf_counter()
        res = refine_sqp(problem, [z0], max_iter=args.max_iter)[0]
        out[label] = (time.perf_counter() - t0, res)
    (t_plain, r_plain), (t_sf, r_sf) = out["straightforward"], out["steerfeel"]
    x_plain, x_sf = steerfeel.from_search(r_plain.x), steerfeel.from_search(r_sf.x)
    rel = max(abs(x_sf[n] / x_plain[n] - 1.0) for n in FREE)
    print(f"SQP of the SNR stage, trials 2-3 (300 s), {len(FREE)} free, {args.max_iter} iterations at most")
    print("| route | wall [s] | evaluations | iterations | cost |")
    print("|---|---|---|---|---|")
    for label, (t, r) in out.items():
        print(f"| {label} | {t:.1f} | {r.n_evaluations} | {r.nit} | {r.fun:.10g} |")
    print(f"speed-up {t_plain / t_sf:.2f}x; largest relative difference of the results {rel:.1e}")
    print("results: " + ", ".join(f"{n} {x_sf[n]:.6g}" for n in FREE))
    assert np.isfinite(r_sf.fun)


if __name__ == "__main__":
    main()
