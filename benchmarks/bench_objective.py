"""Benchmark: one objective evaluation of the identification over three trials.

The weighted prediction error (eq. 3 of Niu & Cole 2024) at the default model
over trials 1-3 (300 s each), against the single-trial evaluation of the
model issue (build the closed loop + predict theta_sw); the issue expects
about 3x.  Also the SNR objective over trials 2 and 3 (one fixed point per
trial), and, side by side, the part of each fixed-point iteration that the
SNR objective spends in Lyapunov equations: the four unit noise variances by
``DriverModel.unit_noise_covariances`` (81-state plant/error loop, one
shared Schur factorisation, one refinement step) against the straightforward
route, one ``stationary_covariance(component=source, per_unit_variance=True)``
per source on the whole 132-state loop, interleaved, with their agreement.
One process, one BLAS thread.

Run:  python benchmarks/bench_objective.py [--repeat N]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402

import numpy as np  # noqa: E402
from common import in_turns, prewhitened_targets  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification.fit.objective import PredictionError  # noqa: E402
from identification.fit.snr import SNRPredictionError, implied_snr  # noqa: E402


def interleaved(fns, repeat):
    """Medians [ms] of functions timed in turns (:func:`common.in_turns`)."""
    return [t * 1e3 for t in in_turns(fns, repeat)]


def timed(fn, repeat):
    """Median [ms] of ``fn`` after one warm-up call."""
    return in_turns([fn], repeat)[0] * 1e3


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    p = sf.DriverParams()
    recs = {n: sf.simulate(p, sf.trial(n), seed=1, driver="bench") for n in (1, 2, 3)}
    targets = prewhitened_targets(p, (1, 2, 3), seed=1)
    single = timed(lambda: sf.DriverModel(p, sf.trial(3)).predict(recs[3].r, recs[3].T_d), args.repeat)
    three = PredictionError([targets[n] for n in (1, 2, 3)], base=p)
    t3 = timed(lambda: three({"c_a": 2.1}), args.repeat)
    snr = implied_snr(p, targets[3])
    snr_obj = SNRPredictionError([targets[2], targets[3]], base=p, snr={k: v for k, v in snr.items()})
    tsnr = timed(lambda: snr_obj({"c_a": 2.1}), max(3, args.repeat // 3))
    model = sf.DriverModel(p, sf.trial(3))
    channels = ("T_a", "e", "psi", "theta_a")
    sources = ("w", "v_e", "v_psi", "v_theta_a")

    def straightforward():
        return {s: model.stationary_covariance(outputs=channels, component=s, per_unit_variance=True) for s in sources}

    def shared():
        return model.unit_noise_covariances(outputs=channels)

    t_plain, t_shared = interleaved([straightforward, shared], args.repeat)
    ref = {
        s: model.stationary_covariance(outputs=channels, component=s, per_unit_variance=True, method="doubling")
        for s in sources
    }
    err = {
        name: max(float(np.max(np.abs(np.diag(got[s].matrix) / np.diag(ref[s].matrix) - 1.0))) for s in sources)
        for name, got in (("straightforward", straightforward()), ("unit_noise_covariances", shared()))
    }
    print(f"single-trial evaluation (build + predict, trial 3): {single:.1f} ms")
    print(f"weighted prediction error, trials 1-3:              {t3:.1f} ms  ({t3 / single:.2f}x single)")
    print(f"SNR objective, trials 2-3 (fixed point per trial):  {tsnr:.1f} ms  ({tsnr / single:.1f}x single)")
    print(
        f"unit noise variances, trial 3 (interleaved): straightforward {t_plain:.1f} ms, "
        f"unit_noise_covariances {t_shared:.1f} ms ({t_plain / t_shared:.1f}x); largest relative error "
        f"against Smith doubling: {err['straightforward']:.1e} and {err['unit_noise_covariances']:.1e}"
    )


if __name__ == "__main__":
    main()
