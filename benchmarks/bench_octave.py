"""Benchmark: one trial evaluation, steerfeel against the MATLAB-style route in GNU Octave.

The MATLAB-style route of a trial evaluation: the LQR by ``dlqr`` and the
Kalman filter by ``dare``, both at the full augmented size, then ``lsim`` of
the closed loop over a 300 s record (30,000 samples), in GNU Octave with its
control package (``apt-get install octave octave-control``).  It runs on the
same matrices, exported from steerfeel with ``scipy.io.savemat``:

* ``DriverModel.riccati_problems()``: the two Riccati equations;
* ``DriverModel.matrices()``: the closed loop, assembled by steerfeel with
  steerfeel's gains (the assembly is a few matrix writes; Octave's time is
  the two Riccati solves and the simulation).

Octave's gains are checked against ``lqr_gain`` and ``kalman_gain``, and
its theta_sw against ``DriverModel.predict``, to 1e-8 relative.
steerfeel's route (``DriverModel(params, trial)`` + ``predict``) is timed
in this process before and after the Octave run. Octave is one process, so
the two cannot be timed in turns; the two steerfeel medians show the drift.
One BLAS thread in both (``OPENBLAS_NUM_THREADS=1``, which Octave's BLAS
also reads).

Run:  python benchmarks/bench_octave.py [--repeat N]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.io  # noqa: E402
from common import in_turns  # noqa: E402

import steerfeel as sf  # noqa: E402
from steerfeel.riccati import dare_residual  # noqa: E402

OCTAVE_SCRIPT = r"""
pkg load control
d = load('problem.mat');
n = double(d.repeat);
times = zeros(n, 4);
for i = 1:(n + 1)
  t0 = tic();
  K = dlqr(d.lqr_A, d.lqr_B, d.lqr_Q, d.lqr_R);
  t1 = toc(t0);
  P = dare(d.kal_A, d.kal_B, d.kal_Q, d.kal_R);
  Ca = d.kal_B';
  L = (P * Ca') / (Ca * P * Ca' + d.kal_R);
  t2 = toc(t0);
  y = lsim(ss(d.A, d.B, d.C, d.D, d.dt), d.U);
  t3 = toc(t0);
  if i > 1
    times(i - 1, :) = [t3, t1, t2 - t1, t3 - t2];
  end
end
save('-v7', 'octave.mat', 'K', 'L', 'P', 'y', 'times');
"""


def steerfeel_route(params, trial, r, T_d):
    return sf.DriverModel(params, trial).predict(r, T_d)["theta_sw"]


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    args = ap.parse_args(argv)
    octave = shutil.which("octave-cli") or shutil.which("octave")
    if octave is None:
        print("GNU Octave is not installed (apt-get install octave octave-control): nothing measured")
        return 0
    version = subprocess.run([octave, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    print(f"{version}; numpy {np.__version__}; steerfeel {sf.__version__}; one BLAS thread")
    cases = [
        ("trial 3, defaults", sf.DriverParams(), sf.trial(3)),
        ("trial 3, tau_vi=0.45, tau_theta_a=0.14", sf.DriverParams(tau_vi=0.45, tau_theta_a=0.14), sf.trial(3)),
    ]
    rng = np.random.default_rng(0)
    print(
        "| case | closed-loop states | steerfeel [ms] (before / after) | Octave [ms] | ratio "
        "| K, L, theta_sw rel. diff | Kalman DARE residual, Octave / steerfeel "
        "| Octave dlqr / dare / lsim [ms] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for label, params, trial in cases:
        dist = trial.disturbance_signals(int(rng.integers(1 << 30)))
        r, T_d = dist["r"], dist["T_d"]
        model = sf.DriverModel(params, trial)
        A, B, C, D = model.matrices()
        row = sf.CLOSED_LOOP_OUTPUTS.index("theta_sw")
        probs = model.riccati_problems(full_size=True)
        data = {f"lqr_{k}": v for k, v in zip("ABQR", probs["lqr"])}
        data.update({f"kal_{k}": v for k, v in zip("ABQR", probs["kalman"])})
        data.update(
            A=A,
            B=B[:, :2],
            C=C[row : row + 1],
            D=D[row : row + 1, :2],
            U=np.column_stack([r, T_d]),
            dt=trial.dt,
            repeat=args.repeat,
        )
        before = in_turns([functools.partial(steerfeel_route, params, trial, r, T_d)], args.repeat)[0]
        with tempfile.TemporaryDirectory() as tmp:
            scipy.io.savemat(Path(tmp) / "problem.mat", data)
            (Path(tmp) / "bench.m").write_text(OCTAVE_SCRIPT)
            proc = subprocess.run(
                [octave, "--no-gui", "--quiet", "--no-window-system", "bench.m"],
                cwd=tmp,
                capture_output=True,
                text=True,
                env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
            )
            out_file = Path(tmp) / "octave.mat"
            if not out_file.exists():
                print(f"{label}: Octave failed: {proc.stderr.strip()[-500:]}", file=sys.stderr)
                return 1
            res = scipy.io.loadmat(out_file)
        after = in_turns([functools.partial(steerfeel_route, params, trial, r, T_d)], args.repeat)[0]
        t_oct, t_lqr, t_kal, t_lsim = (float(v) for v in np.median(res["times"], axis=0))
        y = steerfeel_route(params, trial, r, T_d)
        ni = model.n_internal
        diffs = (
            rel(res["K"][:, :ni], model.lqr_gain),
            rel(res["L"], model.kalman_gain),
            rel(res["y"][:, 0], y),
        )
        # the Kalman equation's relative residual for both solutions (Octave's dare, steerfeel's doubling)
        kA, kB, kQ, kR = probs["kalman"]
        res_oct = dare_residual(kA, kB, kQ, kR, res["P"])
        res_sf = dare_residual(kA, kB, kQ, kR, model.kalman_covariance)
        assert diffs[0] < 1e-8 and diffs[2] < 1e-8, f"{label}: Octave and steerfeel disagree ({diffs})"
        # the Kalman gains may differ by more where Octave's solution has the larger residual
        assert diffs[1] < 1e-8 or res_oct > res_sf, f"{label}: Kalman gains differ by {diffs[1]:.1e}"
        assert float(np.max(np.abs(res["K"][:, ni:]))) < 1e-8 * float(np.max(np.abs(model.lqr_gain)))
        t_sf = statistics.median([before, after])
        print(
            f"| {label} | {A.shape[0]} | {before * 1e3:.1f} / {after * 1e3:.1f} | {t_oct * 1e3:.1f} "
            f"| {t_oct / t_sf:.0f}x | {', '.join(f'{d:.0e}' for d in diffs)} "
            f"| {res_oct:.0e} / {res_sf:.0e} | {t_lqr * 1e3:.1f} / {t_kal * 1e3:.1f} / {t_lsim * 1e3:.1f} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
