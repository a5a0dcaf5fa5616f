"""Calibration of the trials' disturbance stds with the default driver.

Reproduces the table of docs/model.md section 10: for each trial, the VAF
ceiling (eq. 4 of Niu & Cole 2024: the noise-free response of the default
driver against its noisy response, 60-240 s) and the RMS of path error,
handwheel angle, lateral acceleration, disturbances and activation torque
(60-300 s), averaged over seeds 0..N-1; then the trial 2 vs trial 3
comparison against the measured group means (section 3.4 of the paper).

Run:  python experiments/trial_calibration/run.py [--seeds 5]
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from steerfeel.simulation import simulate  # noqa: E402

MEASURED = {2: (0.401, 0.457), 3: (0.370, 0.410)}  # RMS e [m], RMS theta_sw [rad], paper section 3.4


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def calibrate(n, seeds, params):
    t = sf.trial(n)
    model = sf.DriverModel(params, t)
    k0, k1 = (int(round(v / t.dt)) for v in t.windows["identification"])
    rows = []
    for seed in range(seeds):
        noisy = simulate(params, t, seed=seed, noise=True, model=model)
        clean = simulate(params, t, seed=seed, noise=False, model=model)
        ex, sim = noisy.theta_sw[k0:k1], clean.theta_sw[k0:k1]
        vaf = 100.0 * (1.0 - np.sum((sim - ex) ** 2) / np.sum(ex**2))
        tail = slice(k0, None)
        rows.append([vaf] + [rms(getattr(noisy, s)[tail]) for s in ("e", "theta_sw", "a_y", "T_d", "r", "T_a")])
    return np.mean(rows, axis=0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="number of seeds (0..N-1), default 5")
    args = ap.parse_args(argv)
    p = sf.DriverParams()
    print(
        f"W_T = {sf.trial(1).std('T_d')} N m, W_r = {sf.trial(2).std('r')} m per sample; "
        f"default driver, seeds 0..{args.seeds - 1}\n"
    )
    print(
        "| trial | VAF ceiling [%] | RMS e [m] | RMS theta_sw [rad] | RMS a_y [m/s²] | RMS T_d [N m] "
        "| RMS r [m] | RMS T_a [N m] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    res = {}
    for n in (1, 2, 3, 4, 5):
        res[n] = calibrate(n, args.seeds, p)
        v = res[n]
        print(f"| {n} | {v[0]:.1f} | {v[1]:.3f} | {v[2]:.3f} | {v[3]:.2f} | {v[4]:.2f} | {v[5]:.2f} | {v[6]:.2f} |")
    print()
    for n in (2, 3):
        e_m, th_m = MEASURED[n]
        print(
            f"trial {n}: RMS e {res[n][1]:.3f} m (measured mean {e_m}, ratio {res[n][1] / e_m:.2f}); "
            f"RMS theta_sw {res[n][2]:.3f} rad (measured mean {th_m}, ratio {res[n][2] / th_m:.2f})"
        )
    de = 100 * (res[3][1] / res[2][1] - 1)
    dth = 100 * (res[3][2] / res[2][2] - 1)
    print(
        f"trial 3 vs 2 (same driver): RMS e {de:+.1f} %, RMS theta_sw {dth:+.1f} % "
        f"(measured: {100 * (0.370 / 0.401 - 1):+.1f} %, {100 * (0.410 / 0.457 - 1):+.1f} %)"
    )


if __name__ == "__main__":
    main()
