"""The default driver calibrated to the paper's trial-2 levels; its prediction for trial 3 (the finding).

Calibrates the target-path std ``W_r`` of trials 2-5 and one driver parameter
(``q_e``, declared before the run; README.md) so that the stationary RMS path
error and handwheel angle of trial 2 equal the means Niu & Cole (2024,
section 3.4) measured (0.401 m, 0.457 rad), then predicts trial 3 (trail
0.03 m) with the same driver and compares the change with the measured
-7.7 % and -10.3 %.  Exploratory: the same with c_a, k_r, t_s, tau_vi or W
carrying the calibration instead of q_e.  Writes ``summary.md`` and
``calibration.json`` to ``--out``, and, where the declared calibration
reaches the levels, ``niu_cole_2024_calibrated.toml`` (the paper's
experiment with the calibrated W_r, a named experiment to simulate or fit
in).

Run::

    python experiments/paper_levels/run.py --out experiments/paper_levels/results
"""

import argparse
import dataclasses
import json
import math
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.optimize  # noqa: E402

import steerfeel as sf  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402
from steerfeel.sweep import rms_metrics  # noqa: E402

MEASURED = {2: {"e": 0.401, "theta_sw": 0.457}, 3: {"e": 0.370, "theta_sw": 0.410}}
"""Group means of Niu & Cole (2024) section 3.4: RMS path error [m] and handwheel angle [rad]."""
DECLARED = "q_e"
"""The driver parameter that carries the calibration (declared in README.md before the run)."""
EXPLORATORY = ("c_a", "k_r", "t_s", "tau_vi", "W")
"""The alternatives tried afterwards, each reported and labelled exploratory."""
REACHED = 0.005
"""Relative tolerance on each trial-2 target for the calibration to count as reached."""
SIZE_TOL = 3.0
"""Two-sided tolerance on the size of the predicted change [percentage points]."""
POST_HOC_WIDEN = 1000.0
"""Where the declared calibration is not reached in its bounds: the factor on the upper bound of the
post-hoc repeat (labelled so; not part of the declared plan)."""
R_STD_BOUNDS = (1.0, 100.0)
"""Search bounds of W_r [m per sample]."""
OUTPUTS = ("e", "theta_sw", "T_a", "a_y")


def with_r_std(exp, r_std):
    """The experiment with the target-path std of every trial that excites r replaced by ``r_std`` x its ratio.

    Trials 4 and 5 keep their ratio to trial 3 (x0.5, x1.5).
    """
    base = exp.trial(2).disturbances
    ref = next(d.std for d in base if d.input == "r")
    trials = {}
    for n, t in exp.trials.items():
        dist = tuple(dataclasses.replace(d, std=d.std / ref * r_std) if d.input == "r" else d for d in t.disturbances)
        trials[n] = t.replace(disturbances=dist)
    return dataclasses.replace(exp, name=f"{exp.name}_calibrated", trials=trials)


def levels(params, exp, n):
    """Stationary RMS of the OUTPUTS in trial ``n`` (raises UnstableClosedLoop)."""
    return rms_metrics(params, exp.trial(n), method="stationary", outputs=OUTPUTS)


def vaf_ceiling(params, exp, n):
    """Stationary share of theta_sw's variance that the noise-free response explains in trial ``n`` [%].

    The VAF a perfect model could reach on such a record (the expectation of eq. 4 of Niu & Cole 2024 over
    a long record); beside the paper's Box-Jenkins VAF of 90 %, a plausibility check of a calibration.
    """
    model = sf.DriverModel(params, exp.trial(n))
    det = model.stationary_covariance(outputs=("theta_sw",), component="disturbance").var("theta_sw")
    tot = model.stationary_covariance(outputs=("theta_sw",), component="total").var("theta_sw")
    return 100.0 * det / tot


def calibrate(exp, name, *, widen=1.0):
    """(W_r, value of ``name``) meeting the trial-2 targets by least squares on log ratios; a dict of the outcome.

    ``name`` is searched in its default bounds, the upper one multiplied by ``widen``.
    """
    lo, hi = sf.default_bounds()[name]
    hi = lo + (hi - lo) * widen
    base = sf.DriverParams()
    target = MEASURED[2]

    def unpack(x):
        return float(np.exp(x[0])), float(lo + (hi - lo) / (1.0 + np.exp(-x[1])))

    def resid(x):
        r_std, value = unpack(x)
        try:
            m = levels(base.replace(**{name: value}), with_r_std(exp, r_std), 2)
        except (sf.SteerfeelError, ArithmeticError):
            return np.array([10.0, 10.0])
        return np.array([math.log(m["e"] / target["e"]), math.log(m["theta_sw"] / target["theta_sw"])])

    r0 = next(d.std for d in exp.trial(2).disturbances if d.input == "r")
    v0 = getattr(base, name)
    frac = min(max((v0 - lo) / (hi - lo), 1e-6), 1 - 1e-6)
    best = None
    # from the defaults and from two other starts in the driver parameter's range (the map need not be monotone)
    for f in (frac, 0.1 * frac + 0.9 * 0.05, 0.5 * (frac + 1.0)):
        x0 = np.array([math.log(r0), math.log(f / (1.0 - f))])
        sol = scipy.optimize.least_squares(resid, x0, xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)
        if best is None or sol.cost < best.cost:
            best = sol
    r_std, value = unpack(best.x)
    params = base.replace(**{name: value})
    cal = with_r_std(exp, r_std)
    out = {"parameter": name, "W_r": r_std, "value": value, "default": v0, "bounds": [lo, hi]}
    try:
        t2, t3 = levels(params, cal, 2), levels(params, cal, 3)
    except (sf.SteerfeelError, ArithmeticError) as exc:
        return {**out, "reached": False, "error": str(exc).splitlines()[0]}
    miss = {k: t2[k] / target[k] - 1.0 for k in ("e", "theta_sw")}
    out["vaf_ceiling"] = vaf_ceiling(params, cal, 2)
    out.update(
        trial2=t2,
        trial3=t3,
        miss=miss,
        reached=all(abs(v) <= REACHED for v in miss.values()),
        change={k: 100.0 * (t3[k] / t2[k] - 1.0) for k in OUTPUTS},
    )
    return out


def beyond_bound(exp, name, *, factors=(0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)):
    """Along ``name`` up to 100x its upper bound: W_r matched to the trial-2 path error, the handwheel angle then.

    Each row: the parameter value, the W_r that gives RMS e = 0.401 m in trial 2 (Brent in log W_r), and
    the RMS theta_sw there; shows whether the search bound is what keeps the handwheel target out of reach.
    """
    hi = sf.default_bounds()[name][1]
    rows = []
    for f in factors:
        params = sf.DriverParams().replace(**{name: f * hi})

        def gap(log_r, params=params):
            return math.log(levels(params, with_r_std(exp, math.exp(log_r)), 2)["e"] / MEASURED[2]["e"])

        try:
            log_r = scipy.optimize.brentq(gap, math.log(R_STD_BOUNDS[0]), math.log(R_STD_BOUNDS[1]), xtol=1e-10)
            m = levels(params, with_r_std(exp, math.exp(log_r)), 2)
            rows.append({"value": f * hi, "W_r": math.exp(log_r), "theta_sw": m["theta_sw"]})
        except (ValueError, sf.SteerfeelError, ArithmeticError) as exc:
            rows.append({"value": f * hi, "error": str(exc).splitlines()[0]})
    return rows


def verdict(change, measured):
    sign = "agrees" if (change < 0) == (measured < 0) else "disagrees"
    size = "within" if abs(change - measured) <= SIZE_TOL else "outside"
    return f"sign {sign}; size {size} ±{SIZE_TOL:.0f} points"


def measured_change(k):
    return 100.0 * (MEASURED[3][k] / MEASURED[2][k] - 1.0)


def summary(results, *, command):
    default = sf.DriverParams()
    exp = sf.experiment("niu_cole_2024")
    d2, d3 = levels(default, exp, 2), levels(default, exp, 3)
    lines = [
        "# The default driver calibrated to the paper's trial-2 levels; its prediction for trial 3",
        "",
        f"Command: {command}",
        "",
        "Stationary RMS (exact steady state, driver noises included). Measured: Niu & Cole (2024) section 3.4.",
        "",
        "| driver | W_r [m] | calibrated parameter | trial 2 RMS e [m] | trial 2 RMS theta_sw [rad] "
        "| trial 3 RMS e [m] | trial 3 RMS theta_sw [rad] | change RMS e [%] | change RMS theta_sw [%] "
        "| change RMS T_a [%] | VAF ceiling, trial 2 [%] | label |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        f"| measured (group means) | - | - | {MEASURED[2]['e']:.3f} | {MEASURED[2]['theta_sw']:.3f} "
        f"| {MEASURED[3]['e']:.3f} | {MEASURED[3]['theta_sw']:.3f} | {measured_change('e'):+.1f} "
        f"| {measured_change('theta_sw'):+.1f} | - | 90 (Box-Jenkins) | - |",
        f"| default, uncalibrated | 17 | - | {d2['e']:.3f} | {d2['theta_sw']:.3f} | {d3['e']:.3f} "
        f"| {d3['theta_sw']:.3f} | {100 * (d3['e'] / d2['e'] - 1):+.1f} "
        f"| {100 * (d3['theta_sw'] / d2['theta_sw'] - 1):+.1f} "
        f"| {100 * (d3['T_a'] / d2['T_a'] - 1):+.1f} | {vaf_ceiling(default, exp, 2):.1f} | - |",
    ]
    for r in results:
        label = "declared" if r["parameter"] == DECLARED else "exploratory"
        if "error" in r:
            lines.append(
                f"| calibrated by W_r and {r['parameter']} | - | - | - | - | - | - | - | - | - | - "
                f"| {label}: {r['error']} |"
            )
            continue
        t2, t3, c = r["trial2"], r["trial3"], r["change"]
        reach = "" if r["reached"] else " (targets not reached)"
        lines.append(
            f"| calibrated by W_r and {r['parameter']}{reach} | {r['W_r']:.3g} | {r['parameter']} = {r['value']:.4g} "
            f"(default {r['default']:.4g}) | {t2['e']:.3f} | {t2['theta_sw']:.3f} | {t3['e']:.3f} "
            f"| {t3['theta_sw']:.3f} | {c['e']:+.1f} | {c['theta_sw']:+.1f} | {c['T_a']:+.1f} "
            f"| {r['vaf_ceiling']:.1f} | {label} |"
        )
    declared = next(r for r in results if r["parameter"] == DECLARED)
    lines += ["", "## The finding (declared calibration, W_r and q_e)", ""]
    if "error" in declared or not declared["reached"]:
        lines.append(
            "The trial-2 levels are not reached by W_r and q_e " + declared.get("error", "") + "(closest point in "
            "the table). At that closest point, which is not a calibrated prediction:"
        )
        if "change" in declared:
            c = declared["change"]
            lines += [
                "",
                f"* RMS path error {c['e']:+.1f} % (measured {measured_change('e'):+.1f} %: "
                f"{verdict(c['e'], measured_change('e'))});",
                f"* RMS handwheel angle {c['theta_sw']:+.1f} % (measured {measured_change('theta_sw'):+.1f} %: "
                f"{verdict(c['theta_sw'], measured_change('theta_sw'))}).",
            ]
        rows = declared.get("beyond_bound", [])
        if rows:
            lines += [
                "",
                f"What stands in the way: {DECLARED} beyond its search bound, W_r matched to the trial-2 path error "
                f"({MEASURED[2]['e']} m); the handwheel target is {MEASURED[2]['theta_sw']} rad:",
                "",
                f"| {DECLARED} | W_r [m] | trial 2 RMS theta_sw [rad] |",
                "|---|---|---|",
            ]
            for row in rows:
                if "error" in row:
                    lines.append(f"| {row['value']:.4g} | - | {row['error']} |")
                else:
                    lines.append(f"| {row['value']:.4g} | {row['W_r']:.3g} | {row['theta_sw']:.3f} |")
        ph = declared.get("post_hoc")
        if ph and "change" in ph:
            c = ph["change"]
            lines += [
                "",
                f"**Post hoc** (not in the declared plan): the same calibration with the upper bound of {DECLARED} "
                f"x{POST_HOC_WIDEN:.0f} gives {DECLARED} = {ph['value']:.4g}, W_r {ph['W_r']:.3g} m"
                + ("" if ph["reached"] else " (still not reached)")
                + f"; trial 2 RMS e {ph['trial2']['e']:.3f} m, theta_sw {ph['trial2']['theta_sw']:.3f} rad, "
                f"VAF ceiling {ph['vaf_ceiling']:.1f} %; "
                f"predicted trial 3: RMS e {c['e']:+.1f} % ({verdict(c['e'], measured_change('e'))}), "
                f"RMS theta_sw {c['theta_sw']:+.1f} % ({verdict(c['theta_sw'], measured_change('theta_sw'))}), "
                f"RMS T_a {c['T_a']:+.1f} %.",
            ]
    else:
        c = declared["change"]
        lines += [
            f"* RMS path error, trial 2 -> 3: predicted {c['e']:+.1f} %, measured {measured_change('e'):+.1f} %: "
            f"{verdict(c['e'], measured_change('e'))}.",
            f"* RMS handwheel angle, trial 2 -> 3: predicted {c['theta_sw']:+.1f} %, measured "
            f"{measured_change('theta_sw'):+.1f} %: {verdict(c['theta_sw'], measured_change('theta_sw'))}.",
        ]
    lines += ["", "## Exploratory (the other driver parameters carrying the calibration)", ""]
    for r in results:
        if r["parameter"] == DECLARED:
            continue
        if "error" in r or not r["reached"]:
            lines.append(
                f"* {r['parameter']}: the trial-2 levels are not reached (closest: RMS e {r['trial2']['e']:.3f} m, "
                f"theta_sw {r['trial2']['theta_sw']:.3f} rad) "
                if "trial2" in r
                else f"* {r['parameter']}: not computed: {r.get('error', '')}"
            )
            continue
        c = r["change"]
        lines.append(
            f"* {r['parameter']} = {r['value']:.4g} (default {r['default']:.4g}), W_r {r['W_r']:.3g} m: "
            f"RMS e {c['e']:+.1f} % ({verdict(c['e'], measured_change('e'))}), RMS theta_sw {c['theta_sw']:+.1f} % "
            f"({verdict(c['theta_sw'], measured_change('theta_sw'))})."
        )
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="directory for summary.md, calibration.json and the experiment")
    ap.add_argument(
        "--parameters",
        default=",".join((DECLARED, *EXPLORATORY)),
        help="driver parameters to calibrate with W_r, comma-separated (the first is the declared one)",
    )
    args = ap.parse_args(argv)
    names = [n.strip() for n in args.parameters.split(",") if n.strip()]
    unknown = [n for n in names if n not in sf.IDENTIFIED]
    if unknown or DECLARED not in names:
        why = f"{unknown[0]} is not an identified parameter" if unknown else f"must include {DECLARED}"
        print(f"run.py: --parameters: {why}", file=sys.stderr)
        return 2
    exp = sf.experiment("niu_cole_2024")
    results = [calibrate(exp, n) for n in names]
    declared = next(r for r in results if r["parameter"] == DECLARED)
    if not declared.get("reached"):
        declared["beyond_bound"] = beyond_bound(exp, DECLARED)
        declared["post_hoc"] = calibrate(exp, DECLARED, widen=POST_HOC_WIDEN)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    command = f"python experiments/paper_levels/run.py --out {args.out}"
    if args.parameters != ap.get_default("parameters"):
        command += f" --parameters {args.parameters}"
    text = summary(results, command=command)
    atomic_write_text(out / "summary.md", text)
    atomic_write_text(out / "calibration.json", json.dumps({"measured": MEASURED, "results": results}, indent=1) + "\n")
    # the named experiment is offered only for a calibration that reaches the levels as declared
    toml = out / "niu_cole_2024_calibrated.toml"
    if declared.get("reached"):
        atomic_write_text(toml, with_r_std(exp, declared["W_r"]).to_toml())
    elif toml.exists():
        toml.unlink()  # a previous run's, which this one does not support
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
