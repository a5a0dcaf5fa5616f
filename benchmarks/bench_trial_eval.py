"""Benchmark: one trial evaluation, steerfeel's route against the straightforward one.

One trial evaluation = build the closed loop for a parameter vector and
predict theta_sw over a 300 s record (30,000 samples at dt = 0.01 s).

* fast route: ``DriverModel(params, trial)`` (LQR at plant size and Kalman
  filter by doubling, poles by block decomposition) + ``predict`` (lifted
  simulation);
* straightforward route: ``DriverModel(params, trial, solver="scipy")``
  (``scipy.linalg.solve_discrete_are`` at full augmented size for both
  Riccati equations) + ``scipy.signal.dlsim`` of the closed loop.

Both run side by side in this process with one BLAS thread; the script
checks that both give the same theta_sw to 1e-8 relative and prints medians
and the ratio.  Run:  python benchmarks/bench_trial_eval.py [--repeat N]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.signal  # noqa: E402

import steerfeel as sf  # noqa: E402


def fast(params, trial, r, T_d):
    model = sf.DriverModel(params, trial)
    return model.predict(r, T_d)["theta_sw"]


def straightforward(params, trial, r, T_d):
    model = sf.DriverModel(params, trial, solver="scipy")
    A, B, C, D = model.matrices()
    row = sf.CLOSED_LOOP_OUTPUTS.index("theta_sw")
    _, y, _ = scipy.signal.dlsim(
        (A, B[:, :2], C[row : row + 1], D[row : row + 1, :2], trial.dt), np.column_stack([r, T_d])
    )
    return y[:, 0]


def timed(fn, *args, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(f"{i['internal_api']} {i.get('num_threads')} thr" for i in threadpool_info())
    except ImportError:
        blas = "threadpoolctl not installed; OPENBLAS_NUM_THREADS=" + os.environ["OPENBLAS_NUM_THREADS"]
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"{platform.machine()}, {os.cpu_count()} cpus; BLAS: {blas}"
    )
    rng = np.random.default_rng(0)
    cases = []
    for n in (1, 2, 3):
        cases.append((f"trial {n}, defaults", sf.DriverParams(), sf.trial(n)))
    # a parameter vector with long delays (largest augmented model in the box)
    cases.append(
        ("trial 3, tau_vi=0.45, tau_theta_a=0.14", sf.DriverParams(tau_vi=0.45, tau_theta_a=0.14), sf.trial(3))
    )
    print(f"{'case':42s} {'states':>6s} {'fast [ms]':>10s} {'scipy [ms]':>11s} {'ratio':>6s} {'max rel diff':>12s}")
    for label, params, trial in cases:
        dist = trial.disturbance_signals(int(rng.integers(1 << 30)))
        r, T_d = dist["r"], dist["T_d"]
        fast(params, trial, r, T_d)
        straightforward(params, trial, r, T_d)  # warm-up
        tf_, yf = timed(fast, params, trial, r, T_d, repeat=args.repeat)
        ts_, ys = timed(straightforward, params, trial, r, T_d, repeat=max(3, args.repeat // 3))
        rel = float(np.max(np.abs(yf - ys)) / np.max(np.abs(ys)))
        nstates = sf.DriverModel(params, trial).matrices()[0].shape[0]
        print(f"{label:42s} {nstates:6d} {tf_ * 1e3:10.2f} {ts_ * 1e3:11.2f} {ts_ / tf_:6.1f} {rel:12.2e}")
        assert rel < 1e-8, f"{label}: routes disagree ({rel:.2e})"


if __name__ == "__main__":
    main()
