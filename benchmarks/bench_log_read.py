"""Benchmark: reading and decimating a raw simulator log, steerfeel's reader against a straightforward one.

The log: one hour at 1 kHz (3.6 million rows) of time and four channels
(handwheel angle in degrees, target path, column torque, and a channel the
experiment does not map), comma-separated, written once into a temporary
directory (--rows changes its length).

* steerfeel route: ``Experiment.read_log`` (numpy's C reader on the mapped
  columns only, SI conversion, sampling policy, zero-phase Kaiser FIR
  decimation by 10 with ``scipy.signal.resample_poly``, offsets);
* straightforward route: ``csv.reader`` with ``float()`` on every cell into
  Python lists, then ``scipy.signal.decimate(x, 10, ftype="fir",
  zero_phase=True)`` per channel.

Each route runs in a fresh process (so that its peak resident memory,
``ru_maxrss``, is its own) with one BLAS thread; the script checks that both
give the same handwheel angle away from the ends to within the two filters'
difference (1e-3 of its RMS) and prints wall time, peak memory and the ratio.
The straightforward route runs on the first --baseline-rows rows only (its
memory grows with the row count; default 1 million), and the ratio is taken
at that length, both routes on the same rows.

Run:  python benchmarks/bench_log_read.py [--rows 3600000] [--baseline-rows 1000000]
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

EXPERIMENT = """\
name = "one hour at 1 kHz"
dt = 0.01
[logs]
time = "Time"
theta_sw = {{ column = "SWA", unit = "deg" }}
r = "TargetY"
T_d = {{ column = "DistTorque", unit = "N m" }}
offsets = ["theta_sw"]
[trials.1]
duration = {duration}
windows = {{ discard = [0.0, 60.0], identification = [60.0, {ident}], validation = [{ident}, {duration}] }}
[[trials.1.disturbances]]
input = "r"
num = [1.0, 0.0, 0.0]
den = [1.0, 1.48492424049175, 1.1025, 0.0742462120245875, 0.0025]
std = 17.0
"""

_CHILD = r"""
import json, os, resource, sys, time
os.environ["OPENBLAS_NUM_THREADS"] = "1"
route, log, exp_path, out = sys.argv[1:5]
import numpy as np
t0 = time.perf_counter()
if route == "steerfeel":
    import steerfeel as sf
    exp = sf.experiment(exp_path)
    t0 = time.perf_counter()
    rec = exp.read_log(log, driver="bench", trial=1)
    theta = rec.theta_sw
else:
    import csv, math
    import scipy.signal
    t0 = time.perf_counter()
    with open(log, newline="") as fh:
        rows = csv.reader(fh)
        header = next(rows)
        cols = {name: [] for name in header}
        for row in rows:
            for name, cell in zip(header, row):
                cols[name].append(float(cell))
    swa = np.radians(np.array(cols["SWA"]))
    theta = scipy.signal.decimate(swa, 10, ftype="fir", zero_phase=True)
    for name in ("TargetY", "DistTorque"):
        scipy.signal.decimate(np.array(cols[name]), 10, ftype="fir", zero_phase=True)
    theta = theta - np.mean(theta[:6000])
seconds = time.perf_counter() - t0
np.save(out, theta)
print(json.dumps({"seconds": seconds, "maxrss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def write_log(path, rows):
    rng = np.random.default_rng(0)
    with open(path, "w") as fh:
        fh.write("Time,SWA,TargetY,DistTorque,Speed\n")
        chunk = 200_000
        for k0 in range(0, rows, chunk):
            k = np.arange(k0, min(rows, k0 + chunk))
            t = k * 1e-3
            cols = np.column_stack(
                [
                    t,
                    20 * np.sin(0.7 * t) + 0.3 * rng.standard_normal(k.size),
                    np.sin(0.05 * t),
                    2 * rng.standard_normal(k.size),
                    np.full(k.size, 16.7),
                ]
            )
            np.savetxt(fh, cols, delimiter=",", fmt=["%.3f", "%.6g", "%.6g", "%.6g", "%.4g"])


def run(route, log, exp_path, out):
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, route, str(log), str(exp_path), str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=3_600_000)
    ap.add_argument("--baseline-rows", type=int, default=1_000_000)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        results = {}
        for rows in sorted({args.rows, args.baseline_rows}):
            log = tmp / f"log_{rows}.csv"
            write_log(log, rows)
            duration = rows / 1000.0
            exp_path = tmp / f"exp_{rows}.toml"
            exp_path.write_text(EXPERIMENT.format(duration=duration, ident=round(0.8 * duration, 3)))
            size = log.stat().st_size / 2**20
            routes = ("steerfeel", "straightforward") if rows == args.baseline_rows else ("steerfeel",)
            for route in routes:
                results[(route, rows)] = run(route, log, exp_path, tmp / f"{route}_{rows}.npy")
                print(
                    f"{rows:>9} rows ({size:6.0f} MiB) {route:>15}: {results[(route, rows)]['seconds']:7.2f} s, "
                    f"peak memory {results[(route, rows)]['maxrss_mb']:7.0f} MiB",
                    flush=True,
                )
            if len(routes) == 2:
                a = np.load(tmp / f"steerfeel_{rows}.npy")
                b = np.load(tmp / f"straightforward_{rows}.npy")
                n = min(a.size, b.size)
                k = slice(1000, n - 1000)
                rel = np.sqrt(np.mean((a[k] - b[k]) ** 2) / np.mean(b[k] ** 2))
                assert rel < 1e-3, f"routes differ: {rel:.3g} relative"
                ratio = results[("straightforward", rows)]["seconds"] / results[("steerfeel", rows)]["seconds"]
                mem = results[("straightforward", rows)]["maxrss_mb"] / results[("steerfeel", rows)]["maxrss_mb"]
                print(f"  same theta_sw to {rel:.2g} relative; steerfeel {ratio:.1f}x faster, {mem:.1f}x less memory")
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, numpy {np.__version__}"
    )


if __name__ == "__main__":
    main()
