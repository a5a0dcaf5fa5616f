"""Records the fitting model did not make: a nearly continuous driver simulated at dt/k, fitted at dt.

Every other synthetic record in steerfeel is made by the same discrete
``DriverModel`` that fits it, at the same dt, so a shared approximation (the
zero-order hold of the plant and of the disturbances, the Catmull-Rom
delays at dt) is invisible.  Here each driver's trials are simulated at
``dt / k`` (k = 2, 5: the driver, its delays and the vehicle nearly
continuous), sampled every k-th sample as a 100 Hz logger would, and fitted
at dt with the ordinary procedure; k = 1 (the ordinary records) is the
control.  Noise stds are per sample, so to keep the same noise (the same
spectral density, docs/model.md section 8) every per-sample std is
multiplied by ``sqrt(k)`` at the fine rate: the driver's W, V_e, V_psi,
V_theta_a and the disturbances' W_T, W_r.  The truth is the driver's
parameters at dt.

With ``--rho R`` the records are instead made at dt with the driver's
measurement noises coloured (AR(1) with coefficient R, the same variance;
:func:`coloured_record`), beside the ordinary records as the control.

With ``--mu MU`` the vehicle of the records has saturating tyres instead
(Magic Formula with friction coefficient MU and the model's cornering
stiffnesses, :mod:`steerfeel.nonlinear`; the driver keeps its linear
internal model), with the disturbances multiplied by each of ``--scales``
(1: the paper's lateral accelerations; 2: twice them); the control at each
scale is the same records with linear tyres (:func:`tyre_record`).

Per driver and case: one JSON file in ``--out`` (resumable: finished ones are
skipped); then a Markdown report on stdout: per parameter and k, the mean
and median of ``(estimate - truth) / se`` over drivers (bias in standard
errors) and the median relative error.

Run::

    python experiments/model_mismatch/run.py --drivers 5 --seed 21 --factors 1 2 5 --profile paper \
        --out experiments/model_mismatch/runs/paper_seed21
    python experiments/model_mismatch/run.py --drivers 5 --seed 21 --mu 1.0 --scales 1 2 --profile paper \
        --out experiments/model_mismatch/runs/paper_seed21
"""

import argparse
import dataclasses
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification import identify, load_config, profile  # noqa: E402
from steerfeel.cohort import draw_population  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402
from steerfeel.io import TrialData  # noqa: E402
from steerfeel.nonlinear import nonlinear_response  # noqa: E402
from steerfeel.simulation import driver_noise, noise_seed_sequence  # noqa: E402

TRIALS = (1, 2, 3)
NOISE_STDS = ("W", "V_e", "V_psi", "V_theta_a")
"""Driver parameters that are per-sample noise stds (scaled by sqrt(k) at dt / k)."""


def fine_record(params, trial, k, *, seed, driver):
    """``trial`` simulated at ``dt / k`` with the same noise densities, sampled every ``k``-th sample.

    Returns a record at the trial's own dt whose header is that of an
    ordinary record of ``trial`` (so the fit reads it as one).
    """
    if k == 1:
        return sf.simulate(params, trial, seed=seed, driver=driver)
    ref = sf.simulate(params, trial, seed=seed, driver=driver, noise=False)  # the header of an ordinary record
    scale = math.sqrt(k)
    dist = tuple(dataclasses.replace(d, std=d.std * scale) for d in trial.disturbances)
    t_fine = trial.replace(dt=trial.dt / k, disturbances=dist)
    p_fine = params.replace(**{n: getattr(params, n) * scale for n in NOISE_STDS})
    rec = sf.simulate(p_fine, t_fine, seed=seed, driver=driver)
    signals = {n: np.ascontiguousarray(rec[n][::k]) for n in rec.signals}
    metadata = {**ref.metadata, "noise": True, "source": f"simulated at dt/{k}, every {k}th sample"}
    return TrialData(np.ascontiguousarray(rec.time[::k]), signals, metadata)


def ar1(v, rho):
    """White ``v`` coloured to ``c(k) = rho c(k-1) + sqrt(1 - rho^2) v(k)``, ``c(0) = v(0)``: same variance."""
    v = np.asarray(v, float)
    gain = math.sqrt(1.0 - rho * rho)
    return scipy.signal.lfilter([gain], [1.0, -rho], v, zi=[(1.0 - gain) * v[0]])[0]


def _ordinary_parts(params, trial, *, seed, driver):
    """The ordinary record's parts: the record, its measured inputs, and the driver-noise draws it used.

    ``steerfeel.simulate`` with the same seed and driver, and the noise sequences drawn as it draws them
    (same seed sequence), so a record made from these parts differs from the ordinary one only where it
    is changed on purpose.
    """
    ref = sf.simulate(params, trial, seed=seed, driver=driver)
    rng = np.random.default_rng(noise_seed_sequence(seed, trial.number, driver))
    noise = driver_noise(params, trial.n_samples, rng)
    inputs = {name: np.asarray(ref[name]) for name in ("r", "T_d", "F_y", "M_z") if name in ref.signals}
    return ref, inputs, noise


def _record_like(ref, inputs, outputs, source):
    """A record with ``ref``'s time, signals and header, its inputs and responses replaced, ``source`` noted."""
    signals = {**inputs, **{n: outputs[n] for n in ref.signals if n not in inputs}}
    metadata = {**ref.metadata, "source": source}
    return TrialData(np.asarray(ref.time), {n: signals[n] for n in ref.signals}, metadata)


def coloured_record(params, trial, rho, *, seed, driver):
    """``trial`` with the driver's measurement noises coloured: AR(1) with coefficient ``rho``, same variance.

    The disturbances and the process noise are those of
    :func:`steerfeel.simulate` with the same seed and driver; each white
    measurement-noise sequence ``v`` (per-sample std V) becomes
    ``c(k) = rho c(k-1) + sqrt(1 - rho^2) v(k)``, started stationary, so its
    variance is unchanged and its correlation time is ``-dt / ln(rho)``
    (0.095 s at rho = 0.9).  ``rho = 0`` gives the ordinary record.
    """
    if not 0.0 <= rho < 1.0:
        raise sf.ParameterError(f"--rho: expected 0 <= rho < 1, got {rho!r}")
    if rho == 0.0:
        return sf.simulate(params, trial, seed=seed, driver=driver)
    ref, inputs, noise = _ordinary_parts(params, trial, seed=seed, driver=driver)
    for name in ("v_e", "v_psi", "v_theta_a"):
        noise[name] = ar1(noise[name], rho)
    model = sf.DriverModel(params, trial)
    out = model.response({**inputs, **noise}, outputs=tuple(n for n in ref.signals if n not in inputs))
    return _record_like(ref, inputs, out, f"measurement noise AR(1), rho {rho}")


def tyre_record(params, trial, mu, scale, *, seed, driver):
    """``trial`` with saturating tyres (friction ``mu``; ``math.inf``: linear) and the disturbances x ``scale``.

    The disturbances and the driver's noises are those of
    :func:`steerfeel.simulate` with the same seed and driver; the target
    path and the torque disturbance are multiplied by ``scale`` (the linear
    loop's lateral acceleration by the same factor), and the closed loop is
    :func:`steerfeel.nonlinear.nonlinear_response` (RK4, 4 steps per
    sample; with ``mu = math.inf`` the exact ZOH plant, so ``scale = 1``
    gives the ordinary record to rounding).
    """
    if not (mu > 0 and scale > 0):
        raise sf.ParameterError(f"--mu and --scales must be > 0, got {mu!r}, {scale!r}")
    ref, inputs, noise = _ordinary_parts(params, trial, seed=seed, driver=driver)
    for name in ("r", "T_d"):
        inputs[name] = scale * inputs[name]
    linear = not math.isfinite(mu)
    model = sf.DriverModel(params, trial)
    out = nonlinear_response(model, inputs, noise=noise, mu=mu, substeps=None if linear else 4)
    tyres = "linear tyres" if linear else f"Magic-Formula tyres, mu {mu:g}"
    return _record_like(ref, inputs, out, f"{tyres}, disturbances x {scale:g}")


def fit_one(driver, truth, k, *, cfg, seed, rho=0.0, tyres=None):
    if tyres is not None:
        mu, scale = tyres
        recs = {n: tyre_record(truth, sf.trial(n), mu, scale, seed=seed, driver=driver) for n in TRIALS}
    elif rho > 0.0:
        recs = {n: coloured_record(truth, sf.trial(n), rho, seed=seed, driver=driver) for n in TRIALS}
    else:
        recs = {n: fine_record(truth, sf.trial(n), k, seed=seed, driver=driver) for n in TRIALS}
    t0 = time.perf_counter()
    res = identify(recs, config=cfg, seed=seed, driver=driver)
    rows = []
    for name in sf.IDENTIFIED:
        t, e, se = getattr(truth, name), getattr(res.params, name), res.se.get(name, math.nan)
        z = (e - t) / se if se and math.isfinite(se) else math.nan
        rows.append({"name": name, "truth": t, "estimate": e, "se": se, "z": z, "unseen": name in res.flags["unseen"]})
    one = {"driver": driver, "k": k, "rho": rho, "rows": rows, "seconds": time.perf_counter() - t0}
    if tyres is not None:
        one["mu"], one["scale"] = (None if not math.isfinite(tyres[0]) else tyres[0]), tyres[1]
        one["rms_a_y"] = float(np.mean([np.sqrt(np.mean(np.asarray(recs[n]["a_y"]) ** 2)) for n in TRIALS]))
    return one


def report(done, factors, *, command, rho=0.0):
    """The Markdown table; ``factors`` label the columns (k = 0: the coloured-noise records of ``rho``)."""
    lines = [f"Command: {command}", ""]
    if rho:
        lines += [f"k = 1: ordinary records; k = 0: measurement noise coloured, AR(1) rho = {rho:g}.", ""]
    lines += [
        "Bias of each parameter in standard errors, (estimate - truth) / se over the drivers (estimates "
        "flagged unseen left out): mean (its standard error) and median; median relative error.",
        "",
        "| parameter | "
        + " | ".join(
            f"{k if isinstance(k, str) else f'k = {k}'}: mean z | median z | median error [%]" for k in factors
        )
        + " |",
        "|---|" + "---|---|---|" * len(factors),
    ]
    for name in sf.IDENTIFIED:
        cells = [name]
        for k in factors:
            rows = [r for d in done if d["k"] == k for r in d["rows"] if r["name"] == name and not r["unseen"]]
            z = np.array([r["z"] for r in rows if math.isfinite(r["z"])])
            err = [100 * abs(r["estimate"] - r["truth"]) / abs(r["truth"]) for r in rows if r["truth"] != 0]
            if len(z):
                sem = z.std(ddof=1) / math.sqrt(len(z)) if len(z) > 1 else math.nan
                cells += [f"{z.mean():+.2f} ({sem:.2f}, n={len(z)})", f"{np.median(z):+.2f}", f"{np.median(err):.1f}"]
            else:
                cells += ["-", "-", "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drivers", type=int, default=5)
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--factors", type=int, nargs="+", default=[1, 2, 5], help="k: simulate at dt/k (1: ordinary)")
    ap.add_argument(
        "--rho",
        type=float,
        default=0.0,
        help="instead of dt/k records: measurement noise coloured, AR(1) coefficient rho (0 < rho < 1)",
    )
    ap.add_argument(
        "--mu",
        type=float,
        default=None,
        help="instead of dt/k records: saturating tyres with friction coefficient MU, beside linear tyres",
    )
    ap.add_argument(
        "--scales", type=float, nargs="+", default=[1.0, 2.0], help="with --mu: disturbances x S (default 1 2)"
    )
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--config", default=None, help="FILE.toml of fit settings overriding the profile")
    ap.add_argument("--out", required=True, help="directory for one JSON file per driver and k (resume)")
    args = ap.parse_args(argv)
    if args.drivers < 1 or any(k < 1 for k in args.factors):
        print("run.py: --drivers and every --factors value must be >= 1", file=sys.stderr)
        return 2
    cfg = profile(args.profile).replace(per_trial=False, snr=False)
    if args.config is not None:
        cfg = load_config(args.config, base=cfg)
    pop = draw_population(args.drivers, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if not 0.0 <= args.rho < 1.0:
        print(f"run.py: --rho: expected 0 <= rho < 1, got {args.rho}", file=sys.stderr)
        return 2
    if args.mu is not None and (args.rho or not args.mu > 0 or any(s <= 0 for s in args.scales)):
        print("run.py: --mu needs a value > 0, --scales values > 0, and no --rho", file=sys.stderr)
        return 2
    # with --rho: the ordinary records (k = 1) as the control, then the coloured ones (labelled k = 0 in files);
    # with --mu: per scale, linear tyres (the control) and saturating ones, labelled by strings
    if args.mu is not None:
        cases = [
            (f"{t} x{s:g}", 0.0, (m, s))
            for s in args.scales
            for t, m in (("linear", math.inf), (f"mu {args.mu:g}", args.mu))
        ]
    elif args.rho == 0.0:
        cases = [(k, 0.0, None) for k in args.factors]
    else:
        cases = [(1, 0.0, None), (0, args.rho, None)]
    done = []
    for k, rho, tyres in cases:
        for driver, truth in zip(pop.drivers, pop.params):
            if tyres is not None:
                mu_tag = "inf" if not math.isfinite(tyres[0]) else f"{tyres[0]:g}"
                path = out / f"{driver}_mu{mu_tag}_x{tyres[1]:g}.json"
            else:
                path = out / (f"{driver}_k{k}.json" if rho == 0.0 else f"{driver}_rho{rho:g}.json")
            if path.exists():
                done.append(json.loads(path.read_text()))
                continue
            one = fit_one(driver, truth, k, cfg=cfg, seed=args.seed, rho=rho, tyres=tyres)
            atomic_write_text(path, json.dumps(one, allow_nan=True))
            label = k if isinstance(k, str) else ("k=" + str(k) if rho == 0.0 else "rho=" + str(rho))
            print(
                f"{driver} {label}: {one['seconds']:.0f} s",
                file=sys.stderr,
                flush=True,
            )
            done.append(one)
    command = f"python experiments/model_mismatch/run.py --drivers {args.drivers} --seed {args.seed}"
    if args.mu is not None:
        command += f" --mu {args.mu:g} --scales " + " ".join(f"{s:g}" for s in args.scales)
    else:
        command += f" --rho {args.rho:g}" if args.rho else " --factors " + " ".join(map(str, args.factors))
    command += f" --profile {args.profile}" + (f" --config {Path(args.config).name}" if args.config else "")
    command += f" --out {args.out}"
    print(report(done, [k for k, _, _ in cases], command=command, rho=args.rho))
    if args.mu is not None:
        for k, _, _ in cases:
            ay = [d["rms_a_y"] for d in done if d["k"] == k]
            print(f"{k}: mean RMS a_y of the records {np.mean(ay):.2f} m/s^2 over {len(ay)} drivers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
