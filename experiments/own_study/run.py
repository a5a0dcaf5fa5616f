"""Fit your own study, end to end: raw simulator logs of a study that is not the paper's, fitted back.

The walk-through of docs/experiment.md ("Fit your own study") as a script.
The study is experiments/own_study/own_study.toml: a compact car at 90 km/h
with steering ratio 14, an 8 Hz second-order torque disturbance, another
target-path band, 240 s trials, logs at 500 Hz.  The script

1. draws drivers around the default driver in that apparatus
   (``steerfeel.cohort.make_cohort``, the experiment's trials) and simulates
   their three trials at the analysis period (0.01 s);
2. writes each record as the simulator would log it: 500 Hz (band-limited
   interpolation), ';'-separated with a units row, time in ms, the handwheel
   angle in degrees positive to the right with a sensor offset of 1.5
   degrees, the target path in cm, other column names; and a
   ``manifest.csv`` (file,driver,trial) with the simulator's participant ids;
3. runs the dry run ``steerfeel experiment check own_study.toml --data LOGS``;
4. fits the logs with ``steerfeel fit LOGS --experiment own_study.toml``;
5. writes the table ``steerfeel table`` makes and the recovery against the
   truth (every identified parameter: truth, estimate, standard error, the
   error in standard errors, whether it is flagged unseen) to
   ``OUT/recovery.md``;
6. shows that the same logs fitted in the paper's experiment are refused:
   fitting raw logs needs the experiment that reads them, and the records
   simulated in this apparatus carry it.

Run (about 20 minutes on 2 cores with the defaults below):

    python experiments/own_study/run.py --drivers 4 --seed 7 --profile quick --workers 2 --out experiments/own_study/run

The logs (60 MB) and the fit's checkpoints are not committed (.gitignore):
the same seed writes the same logs again.  ``--resume`` continues an
interrupted fit.  A smoke run (one driver, the ``ci`` profile and a fit
config overriding it, e.g. fewer steps and trials; about a minute)::

    python experiments/own_study/run.py --drivers 1 --profile ci --workers 1 --config tiny_fit.toml \
        --out own_smoke
"""

import argparse
import contextlib
import io
import math
import os
import shutil
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from steerfeel.cli import main as steerfeel  # noqa: E402
from steerfeel.cohort import make_cohort  # noqa: E402
from steerfeel.files import atomic_open, atomic_write_text  # noqa: E402
from steerfeel.logs import decimate  # noqa: E402

HERE = Path(__file__).resolve().parent
STUDY = HERE / "own_study.toml"
LOG_RATE = 5  # the logs are written at 5 x 100 Hz
OFFSET_DEG = 1.5  # handwheel-angle sensor zero error [deg]


def write_raw_log(path, rec):
    """One record as the simulator logs it (see the module docstring)."""
    x = decimate(np.column_stack([rec.theta_sw, rec.r, rec.T_d]), LOG_RATE, 1)
    t_ms = np.arange(x.shape[0]) * 1e3 * rec.dt / LOG_RATE
    swa = -np.degrees(x[:, 0]) + OFFSET_DEG  # their sensor: positive to the right
    with atomic_open(path) as fh:
        fh.write("t;SteeringWheelAngle;TargetLateral;DisturbanceTorque;VehicleSpeed\n")
        fh.write("ms;deg;cm;Nm;km/h\n")
        np.savetxt(
            fh,
            np.column_stack([t_ms, swa, 100.0 * x[:, 1], x[:, 2], np.full(t_ms.size, 90.0)]),
            delimiter=";",
            fmt=["%.1f", "%.6f", "%.4f", "%.5f", "%.1f"],
        )


def run(argv):
    """steerfeel's command line in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = steerfeel([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drivers", type=int, default=4)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=HERE / "run")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted fit in OUT/fit")
    ap.add_argument(
        "--config",
        type=Path,
        default=None,
        help="FILE.toml of fit settings overriding the profile (steerfeel fit --config)",
    )
    args = ap.parse_args(argv)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    exp = sf.experiment(STUDY)
    logs = out / "logs"
    cohort = out / "cohort"

    # 1-2. the study's data, as the simulator would have logged it
    if not (args.resume and (logs / "manifest.csv").is_file()):
        for d in (logs, cohort):
            if d.exists():
                shutil.rmtree(d)
        made = make_cohort(cohort, n_drivers=args.drivers, seed=args.seed, experiment=exp)
        logs.mkdir()
        rows = ["file,driver,trial"]
        for entry in made.entries:
            pid = "P" + entry["driver"].split("_")[-1]  # the simulator's participant ids
            name = f"{pid}_run{entry['trial']}.csv"
            write_raw_log(logs / name, sf.read_trial_data(cohort / entry["file"]))
            rows.append(f"{name},{pid},{entry['trial']}")
        atomic_write_text(logs / "manifest.csv", "\n".join(rows) + "\n")
    truth = {"P" + p.stem.split("_")[-1]: sf.load_params(p) for p in sorted(cohort.glob("driver_*.toml"))}

    # 3. the dry run
    code, text, err = run(["experiment", "check", STUDY, "--data", logs])
    atomic_write_text(out / "check.txt", f"$ steerfeel experiment check own_study.toml --data logs\n{text}{err}")
    print(text + err, end="")
    if code != 0:
        sys.exit(f"the dry run found problems (exit {code})")

    # 4. the fit
    fit_dir = out / "fit"
    argv_fit = [
        "fit",
        logs,
        "--experiment",
        STUDY,
        "--profile",
        args.profile,
        "--workers",
        args.workers,
        "--seed",
        args.seed,
        "--out",
        fit_dir,
    ] + (["--resume"] if args.resume and fit_dir.exists() else [])
    if args.config is not None:
        argv_fit += ["--config", args.config]
    if fit_dir.exists() and not args.resume:
        shutil.rmtree(fit_dir)
    code, text, err = run(argv_fit)
    atomic_write_text(out / "fit.txt", text)
    if code != 0:
        sys.exit(f"steerfeel fit failed (exit {code}): {err.strip().splitlines()[-1] if err.strip() else ''}")
    _, table, _ = run(["table", fit_dir, "--kind", "parameters", "--format", "markdown"])

    # 5. recovery against the truth
    from identification.report.tables import load_results

    results = load_results(fit_dir)
    lines = [
        "# Own study: recovery from raw logs",
        "",
        f"Made by `python experiments/own_study/run.py --drivers {args.drivers} --seed {args.seed} "
        f"--profile {args.profile} --workers {args.workers}"
        + (f" --config {args.config.name}" if args.config is not None else "")
        + f"` (steerfeel {sf.__version__}).",
        "",
        f"Experiment `{exp.name}` ({exp.short_hash}): U = {exp.apparatus['U']:g} m/s, G = "
        f"{exp.apparatus['G']:g}, m = {exp.apparatus['m']:g} kg; logs at {100 * LOG_RATE} Hz in degrees "
        f"(positive right, {OFFSET_DEG:g} deg sensor offset), cm, ms; fitted at dt = {exp.dt:g} s.",
        "",
        "Sanity check, not a finding: the data were made by the model that fits them (same plant, same "
        "driver model, same dt before the logs were interpolated to 500 Hz); what it tests is the path "
        "from raw logs in another apparatus to parameters: units, sign, offset, decimation, the "
        "experiment's car, trials and filters.",
        "",
        "| driver | parameter | unit | truth | estimate | se | (est - truth)/se | status |",
        "|---|---|---|---|---|---|---|---|",
    ]
    z_all, within = [], 0
    for d in sorted(truth):
        res = results.get(d)
        if res is None:
            lines.append(f"| {d} | (not fitted) | | | | | | |")
            continue
        for name in sf.IDENTIFIED:
            t, e, se = getattr(truth[d], name), getattr(res.params, name), res.se.get(name, math.nan)
            z = (e - t) / se if se and math.isfinite(se) else math.nan
            status = (
                "unseen"
                if name in res.flags.get("unseen", ())
                else "at bound"
                if name in res.flags.get("at_bound", ())
                else "identified"
            )
            if status == "identified" and math.isfinite(z):
                z_all.append(z)
                within += abs(z) <= 1.96
            lines.append(
                f"| {d} | {name} | {sf.parameter_info(name)['unit']} | {t:.4g} | {e:.4g} | {se:.3g} | "
                f"{z:+.2f} | {status} |"
            )
    lines += [
        "",
        f"Coverage of the 95 % intervals over the {len(z_all)} identified estimates: {within} "
        f"({100 * within / max(len(z_all), 1):.0f} %); median |error|/se "
        f"{float(np.median(np.abs(z_all))) if z_all else math.nan:.2f}.",
        "",
        "## Parameter table (`steerfeel table`)",
        "",
        table.strip(),
        "",
    ]

    # 6. the wrong experiment is refused: the raw logs cannot be read without theirs, and the records
    #    simulated in this apparatus carry it in their headers
    lines += ["## Fitted in the wrong experiment", "", "```"]
    for data in (logs, cohort):
        code, _, err = run(["fit", data, "--experiment", "niu_cole_2024", "--profile", "ci", "--out", out / "wrong"])
        lines += [
            f"$ steerfeel fit {data.name} --experiment niu_cole_2024 --profile ci --out wrong",
            err.strip().replace(str(out) + os.sep, ""),
            f"(exit {code})",
        ]
    lines += ["```", ""]
    atomic_write_text(out / "recovery.md", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
