"""Does steering torque feedback help?  Trail 0 against trail d, as trial 2 against trial 3 of Niu & Cole [1].

Objectives
----------
Niu & Cole [1] (section 3.4) measured, over 13 drivers, that adding steering
torque feedback through the trail (trial 3 against trial 2) lowered the
group-mean RMS path error from 0.401 to 0.370 m (-7.7 %) and the RMS
handwheel angle from 0.457 to 0.410 rad (-10.3 %).  This experiment asks
what the model says:

1. the default driver in trial 2 (trail 0) and trial 3 (trail d = 0.03 m):
   RMS e, theta_sw, T_a, a_y and their changes, with both RMS definitions of
   :mod:`steerfeel.sweep` (seeded simulation, RMS after the first 60 s, mean
   over seeds, as docs/model.md section 10; and the exact stationary RMS);
2. the trail swept from 0 to 2 d in trial 3, with the aligning stiffness it
   adds at the column;
3. the path weight q_e swept in trials 2 and 3: would re-tuned weights let
   the driver profit from torque feedback (equal path error, effort or
   handwheel angle)?
4. with ``--results FIT_DIR`` (a ``steerfeel fit`` results directory,
   ``FIT_DIR/<driver>/result.json``): every identified driver's single
   parameter set in trials 2 and 3 and, where the fit made them, its
   per-trial sets (trial-2 set in trial 2 against trial-3 set in trial 3),
   the per-driver changes, their mean, the change of the cohort-mean RMS
   (what the paper reports), and a trail sweep per driver.

Outputs in --out: ``default_driver.csv``, ``trail_sweep_default_<method>.csv``
and ``qe_sweep_default_stationary.csv`` (the format of ``steerfeel sweep``),
``trail_sweep_default.png``, ``qe_sweep_default.png``, and with
--results ``cohort.csv``, ``cohort_trail_sweep.csv``; ``summary.md`` with
the tables, the comparison with the paper and the explanation.

Run (about 30 s for the default driver on a shared 2-core machine; add about 5 s per fitted driver)::

    python experiments/torque_feedback/run.py --out experiments/torque_feedback/results
    python experiments/torque_feedback/run.py --results FIT_DIR --data COHORT_DIR --out tf_cohort

References
----------
[1] T. Niu and D. J. Cole, "Experimental identification of a linear
    parametric driver steering control model with torque feedback",
    Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import contextlib  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from steerfeel.files import atomic_write_text, write_csv  # noqa: E402
from steerfeel.plots.sweep import plot_sweep, sweep_csv_text  # noqa: E402
from steerfeel.plots.time_history import save_figure  # noqa: E402
from steerfeel.sweep import METRICS, rms_metrics, sweep  # noqa: E402

MEASURED = {"e": (0.401, 0.370), "theta_sw": (0.457, 0.410)}
"""Group-mean RMS in trials 2 and 3 measured by [1] section 3.4: path error [m], handwheel angle [rad]."""

UNITS = {"e": "m", "theta_sw": "rad", "T_a": "N m", "a_y": "m/s^2"}
METHODS = ("simulation", "stationary")
ROW_HEADER = (
    "driver",
    "set",
    "method",
    "signal",
    "unit",
    "rms_trial_2",
    "rms_trial_3",
    "change_pct",
    "measured_change_pct",
)
"""The columns of ``default_driver.csv`` and ``cohort.csv``: RMS [unit] in trials 2 and 3, their change [%]."""


def pct(a, b):
    """Change from a to b [%]."""
    return 100.0 * (b / a - 1.0)


def measured_pct(name):
    return pct(*MEASURED[name]) if name in MEASURED else math.nan


def aligning_stiffness(p, d):
    """Steady-state aligning stiffness at the column, d m U^2 b / (G^2 L (L + K U^2)) [N m/rad] (docs/model.md §10).

    K = (m / L)(b / C_f - a / C_r) is the understeer gradient [rad s^2/m] of the linear single-track model.
    """
    L = p.a + p.b
    K = p.m / L * (p.b / p.C_f - p.a / p.C_r)
    return d * p.m * p.U**2 * p.b / (p.G**2 * L * (L + K * p.U**2))


def compare(p2, p3, *, method, seeds):
    """RMS metrics of parameter set p2 in trial 2 and p3 in trial 3: dict metric -> (trial 2, trial 3)."""
    r2 = rms_metrics(p2, sf.trial(2), method=method, seeds=seeds)
    r3 = rms_metrics(p3, sf.trial(3), method=method, seeds=seeds)
    return {n: (r2[n], r3[n]) for n in METRICS}


def record_rms(data_dir, driver):
    """RMS after the discard window of a cohort's trial-2 and trial-3 records: dict signal -> (trial 2, trial 3)."""
    from steerfeel.cohort import trial_file_name
    from steerfeel.io import read_trial_data

    out = {}
    recs = [read_trial_data(Path(data_dir) / trial_file_name(driver, n)) for n in (2, 3)]
    for name in ("e", "theta_sw"):
        vals = []
        for rec in recs:
            start = (rec.metadata.get("windows") or {}).get("discard", (0.0, rec.time[0]))[1]
            mask = rec.time >= start - 1e-6 * (rec.dt or 0.0)
            vals.append(float(np.sqrt(np.mean(rec[name][mask] ** 2))))
        out[name] = tuple(vals)
    return out


def load_cohort(results_dir):
    """``driver -> IdentificationResult`` of every ``<driver>/result.json`` in a fit results directory."""
    from identification.fit.procedure import IdentificationResult

    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        raise sf.SteerfeelError(f"--results {results_dir}: not a directory")
    out = {}
    for sub in sorted(results_dir.iterdir()):
        if (sub / "result.json").is_file():
            out[sub.name] = IdentificationResult.load(sub)
    if not out:
        raise sf.SteerfeelError(
            f"--results {results_dir}: no <driver>/result.json found (a 'steerfeel fit' directory?)"
        )
    return out


def sweep_table(res, base):
    """Markdown table of a trail sweep in trial 3: d, aligning stiffness, RMS e, theta_sw, T_a, a_y."""
    t = res.trials[0]
    lines = [
        "| d [m] | aligning stiffness [N m/rad] | RMS e [m] | RMS theta_sw [rad] | RMS T_a [N m] | RMS a_y [m/s²] |",
        "|---|---|---|---|---|---|",
    ]
    for i, d in enumerate(res.values):
        pt = res.point(i, t)
        cells = [f"{pt.rms[n]:.3f}" if pt.stable else "unstable" for n in METRICS]
        lines.append(f"| {d:.4g} | {aligning_stiffness(base, d):.2f} | " + " | ".join(cells) + " |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", required=True, help="output directory (created)")
    ap.add_argument("--results", help="a 'steerfeel fit' results directory (OUT/<driver>/result.json)")
    ap.add_argument(
        "--data",
        help="with --results: the cohort directory the fit used (driver_XX_trial_N.csv), "
        "to compare with the records' own RMS (the synthetic 'measurement')",
    )
    ap.add_argument("--seeds", type=int, default=5, help="simulation seeds 0..N-1 (default 5, as docs/model.md)")
    ap.add_argument("--points", type=int, default=13, help="trail values from 0 to 2 d (default 13)")
    ap.add_argument("--workers", type=int, default=1, help="worker processes for the sweeps (default 1)")
    args = ap.parse_args(argv)
    if args.seeds < 1 or args.points < 2 or args.workers < 1:
        ap.error("--seeds, --workers must be >= 1 and --points >= 2")
    if args.data and not args.results:
        ap.error("--data needs --results")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = tuple(range(args.seeds))
    d3 = sf.trial(3).d
    trails = [float(v) for v in np.linspace(0.0, 2.0 * d3, args.points)]
    base = sf.DriverParams()
    cohort = load_cohort(args.results) if args.results else {}

    if args.workers > 1:
        from identification import make_engine

        engine_cm = make_engine(workers=args.workers)
    else:
        engine_cm = contextlib.nullcontext(None)
    md = [
        "# Does steering torque feedback help? Trail 0 vs trail d (trial 2 vs trial 3)",
        "",
        f"Produced by `python experiments/torque_feedback/run.py --out {args.out}"
        + (f" --results {args.results}" if args.results else "")
        + (f" --data {args.data}" if args.data else "")
        + (f" --seeds {args.seeds}" if args.seeds != 5 else "")
        + (f" --points {args.points}" if args.points != 13 else "")
        + "`"
        + f" (steerfeel {sf.__version__}).",
        "",
        "RMS definitions (`steerfeel.sweep`): **simulation** = `steerfeel.simulate` with driver noise, "
        f"RMS over 60-300 s, mean over seeds {seeds[0]}-{seeds[-1]} (as `steerfeel cohort` and "
        "docs/model.md §10); **stationary** = the exact steady-state RMS of the closed loop driven by "
        "the trial's disturbance filter and the driver noises (discrete Lyapunov equation).",
        "",
        "Measured by Niu & Cole (2024, §3.4), group means of 13 drivers, trial 2 -> 3: RMS e "
        f"0.401 -> 0.370 m ({measured_pct('e'):+.1f} %), RMS theta_sw 0.457 -> 0.410 rad "
        f"({measured_pct('theta_sw'):+.1f} %).",
        "",
    ]

    with engine_cm as engine:
        mapper = None if engine is None else engine.map
        # ---- 1. the default driver, trial 2 vs trial 3 ----------------------------------------
        rows = []
        md += [
            "## 1. Default driver (`DriverParams()`), trial 2 (d = 0) vs trial 3 (d = 0.03 m)",
            "",
            "| method | signal | trial 2 | trial 3 | change [%] | measured change [%] |",
            "|---|---|---|---|---|---|",
        ]
        default_change = {}
        for method in METHODS:
            cmp_ = compare(base, base, method=method, seeds=seeds)
            for n in METRICS:
                a, b = cmp_[n]
                rows.append(["default", "default", method, n, UNITS[n], a, b, pct(a, b), measured_pct(n)])
                meas = f"{measured_pct(n):+.1f}" if n in MEASURED else "-"
                md.append(f"| {method} | RMS {n} [{UNITS[n]}] | {a:.3f} | {b:.3f} | {pct(a, b):+.1f} | {meas} |")
                default_change[(method, n)] = pct(a, b)
        write_csv(out / "default_driver.csv", ROW_HEADER, rows)
        md.append("")

        # ---- 2. the trail from 0 to 2 d, trial 3 ----------------------------------------------
        md += [
            f"## 2. Trail swept from 0 to 2 d = {2 * d3:g} m in trial 3, default driver",
            "",
            "Aligning stiffness at the column: the steady-state `d m U² b / (G² L (L + K U²))` of "
            f"docs/model.md §10 (beside k_sw = {base.k_sw:g} N m/rad).",
            "",
        ]
        sweeps = {}
        for method in METHODS:
            res = sweep("d", trails, params=base, trials=(3,), method=method, seed=0, n_seeds=len(seeds), map=mapper)
            sweeps[method] = res
            atomic_write_text(out / f"trail_sweep_default_{method}.csv", sweep_csv_text(res))
            md += [f"{method}:", ""] + sweep_table(res, base) + [""]
        fig = plot_sweep(
            sweeps["stationary"], title="default driver, trial 3 with the trail from 0 to 2 d (stationary RMS)"
        )
        save_figure(fig, out / "trail_sweep_default.png", dpi=100)

        # ---- 2b. re-tuned weights: q_e swept in trials 2 and 3 (stationary) ------------------------
        qe_values = [float(v) for v in np.geomspace(10.0, 3000.0, 16)]
        qe = sweep(
            "q_e", sorted(set(qe_values) | {base.q_e}), params=base, trials=(2, 3), method="stationary", map=mapper
        )
        atomic_write_text(out / "qe_sweep_default_stationary.csv", sweep_csv_text(qe))
        save_figure(
            plot_sweep(qe, title="default driver, q_e swept in trials 2 and 3 (stationary RMS)"),
            out / "qe_sweep_default.png",
            dpi=100,
        )
        q = np.asarray(qe.values)
        i0 = qe.values.index(base.q_e)
        ref = {n: qe.point(i0, 2).rms[n] for n in METRICS}

        def at_equal(name, target, trial):
            """q_e and the other metrics of ``trial`` where RMS ``name`` equals ``target`` (log-q_e interpolation)."""
            y = qe.metric(name, trial)
            order = np.argsort(y)
            lq = float(np.interp(target, y[order], np.log(q)[order], left=np.nan, right=np.nan))
            return math.exp(lq), {n: float(np.interp(lq, np.log(q), qe.metric(n, trial))) for n in METRICS}

        md += [
            "## 3. Is it only the weights? q_e swept in trials 2 and 3 (default driver, stationary RMS)",
            "",
            "The explanation above says an LQR with *unchanged* weights trades path error for effort. If the "
            "driver re-tuned q_e in trial 3, how would it compare with trial 2 at the default q_e "
            f"= {base.q_e:g}?",
            "",
            "| trial 3 matched to trial 2 on | q_e in trial 3 | RMS e [m] | RMS theta_sw [rad] | RMS T_a [N m] |",
            "|---|---|---|---|---|",
            f"| (trial 2 itself, q_e = {base.q_e:g}) | - | {ref['e']:.3f} | {ref['theta_sw']:.3f} | {ref['T_a']:.3f} |",
        ]
        equal = {}
        for name in ("e", "theta_sw", "T_a"):
            qv, m = at_equal(name, ref[name], 3)
            equal[name] = (qv, m)
            md.append(f"| equal RMS {name} | {qv:.4g} | {m['e']:.3f} | {m['theta_sw']:.3f} | {m['T_a']:.3f} |")
        # the whole trade-off curves: trial 3's RMS e against RMS T_a (and theta_sw) relative to trial 2's
        curve = {}
        for name in ("T_a", "theta_sw"):
            x2, e2 = qe.metric(name, 2), qe.metric("e", 2)
            x3, e3 = qe.metric(name, 3), qe.metric("e", 3)
            o2 = np.argsort(x2)
            inside = (x3 >= x2.min()) & (x3 <= x2.max())
            rel = 100.0 * (e3[inside] / np.interp(x3[inside], x2[o2], e2[o2]) - 1.0)
            curve[name] = (float(rel.min()), float(rel.max()), int(inside.sum()))
        # the measured pair of changes from trial 2 at the default q_e: reachable by some q_e in trial 3?
        th_target = ref["theta_sw"] * MEASURED["theta_sw"][1] / MEASURED["theta_sw"][0]
        q_meas, m_meas = at_equal("theta_sw", th_target, 3)
        md.append(
            f"| RMS theta_sw {measured_pct('theta_sw'):+.1f} % (the measured change) | {q_meas:.4g} | "
            f"{m_meas['e']:.3f} | {m_meas['theta_sw']:.3f} | {m_meas['T_a']:.3f} |"
        )
        md += [
            "",
            "Columns interpolated in log q_e between sweep points (CSV: qe_sweep_default_stationary.csv).",
            "Over the whole sweep (q_e 10-3000), trial 3's RMS e relative to trial 2's at equal RMS T_a: "
            f"{curve['T_a'][0]:+.1f} to {curve['T_a'][1]:+.1f} % ({curve['T_a'][2]} points); at equal RMS "
            f"theta_sw: {curve['theta_sw'][0]:+.1f} to {curve['theta_sw'][1]:+.1f} % ({curve['theta_sw'][2]} points).",
            "",
        ]

        # ---- 4. an identified cohort ----------------------------------------------------------
        cohort_changes = {}
        if cohort:
            crows, srows = [], []
            md += [
                f"## 4. Identified cohort: {args.results}",
                "",
                "Per driver, the RMS of its identified parameters in trial 2 and in trial 3. *single*: the "
                "driver's single parameter set in both trials (only the trail differs); *per-trial*: its "
                "trial-2 set in trial 2 against its trial-3 set in trial 3 (the paper's separate sets)"
                + (
                    "; *records*: the RMS of the fitted records themselves over 60-300 s (with --data; what the "
                    "paper measured)."
                    if args.data
                    else "."
                ),
                "",
            ]
            for method in METHODS:
                md += [
                    f"{method}:",
                    "",
                    "| driver | set | RMS e tr. 2 [m] | tr. 3 [m] | change [%] | RMS theta_sw tr. 2 [rad] | "
                    "tr. 3 [rad] | change [%] |",
                    "|---|---|---|---|---|---|---|---|",
                ]
                for driver, res in cohort.items():
                    if args.data and driver != "averaged" and method == METHODS[0]:
                        rec = record_rms(args.data, driver)
                        cohort_changes.setdefault(("records", "records"), {})[driver] = rec
                        (e2, e3), (t2, t3) = rec["e"], rec["theta_sw"]
                        for n in ("e", "theta_sw"):
                            crows.append(
                                [driver, "records", "records", n, UNITS[n], *rec[n], pct(*rec[n]), measured_pct(n)]
                            )
                        md.append(
                            f"| {driver} | records (the data) | {e2:.3f} | {e3:.3f} | {pct(e2, e3):+.1f} | "
                            f"{t2:.3f} | {t3:.3f} | {pct(t2, t3):+.1f} |"
                        )
                    sets = [("single", res.params, res.params)]
                    if 2 in res.per_trial and 3 in res.per_trial:
                        sets.append(("per-trial", res.per_trial[2]["params"], res.per_trial[3]["params"]))
                    for label, p2, p3 in sets:
                        try:
                            c = compare(p2, p3, method=method, seeds=seeds)
                        except sf.UnstableClosedLoop as exc:
                            md.append(f"| {driver} | {label} | unstable: {exc} | | | | | |")
                            continue
                        for n in METRICS:
                            a, b = c[n]
                            crows.append([driver, label, method, n, UNITS[n], a, b, pct(a, b), measured_pct(n)])
                        cohort_changes.setdefault((method, label), {})[driver] = c
                        (e2, e3), (t2, t3) = c["e"], c["theta_sw"]
                        md.append(
                            f"| {driver} | {label} | {e2:.3f} | {e3:.3f} | {pct(e2, e3):+.1f} | {t2:.3f} | "
                            f"{t3:.3f} | {pct(t2, t3):+.1f} |"
                        )
                md.append("")
            md += [
                "Cohort summary (individual drivers; the averaged driver is listed above but not counted):",
                "",
                "| method | set | drivers | mean change RMS e [%] | mean change RMS theta_sw [%] | "
                "change of the cohort-mean RMS e [%] | change of the cohort-mean RMS theta_sw [%] |",
                "|---|---|---|---|---|---|---|",
            ]
            for (method, label), per in cohort_changes.items():
                drivers = [d for d in per if d != "averaged"]
                if not drivers:
                    continue
                ch = {n: [pct(*per[d][n]) for d in drivers] for n in ("e", "theta_sw")}
                grp = {
                    n: pct(np.mean([per[d][n][0] for d in drivers]), np.mean([per[d][n][1] for d in drivers]))
                    for n in ("e", "theta_sw")
                }
                md.append(
                    f"| {method} | {label} | {len(drivers)} | {np.mean(ch['e']):+.1f} | "
                    f"{np.mean(ch['theta_sw']):+.1f} | {grp['e']:+.1f} | {grp['theta_sw']:+.1f} |"
                )
                for n in ("e", "theta_sw"):
                    crows.append(
                        [
                            "mean of drivers",
                            label,
                            method,
                            n,
                            UNITS[n],
                            math.nan,
                            math.nan,
                            float(np.mean(ch[n])),
                            measured_pct(n),
                        ]
                    )
                    crows.append(
                        [
                            "cohort mean RMS",
                            label,
                            method,
                            n,
                            UNITS[n],
                            float(np.mean([per[d][n][0] for d in drivers])),
                            float(np.mean([per[d][n][1] for d in drivers])),
                            grp[n],
                            measured_pct(n),
                        ]
                    )
            md.append("")
            write_csv(out / "cohort.csv", ROW_HEADER, crows)
            # trail sweep per driver (single set, stationary: exact and fast)
            text_parts = []
            for driver, res in cohort.items():
                sw = sweep("d", trails, params=res.params, trials=(3,), method="stationary", map=mapper)
                lines = sweep_csv_text(sw).splitlines()
                if not text_parts:
                    text_parts.append("driver," + lines[0])
                text_parts += [f"{driver},{ln}" for ln in lines[1:]]
                th = sw.metric("theta_sw", 3)
                e = sw.metric("e", 3)
                srows.append((driver, e[0], e[-1], th[0], th[-1], sw.n_unstable))
            atomic_write_text(out / "cohort_trail_sweep.csv", "\n".join(text_parts) + "\n")
            md += [
                "Trail sweep per driver (single set, trial 3, stationary RMS), from d = 0 to 2 d:",
                "",
                "| driver | RMS e at 0 [m] | at 2 d [m] | RMS theta_sw at 0 [rad] | at 2 d [rad] | unstable points |",
                "|---|---|---|---|---|---|",
            ]
            md += [f"| {d} | {a:.3f} | {b:.3f} | {c:.3f} | {f:.3f} | {u} |" for d, a, b, c, f, u in srows]
            md.append("")

    # ---- findings ----------------------------------------------------------------------------------
    dth, de = default_change[("simulation", "theta_sw")], default_change[("simulation", "e")]
    th_words = (
        "reproduces the direction of the handwheel-angle change"
        + (" (and overstates it)" if dth < measured_pct("theta_sw") else " (and understates it)")
        if dth < 0
        else "does not reproduce the handwheel-angle reduction"
    )
    e_words = (
        "**disagrees on the path error**: the same driver follows the path slightly *worse* with torque "
        "feedback, whereas the paper's drivers followed it better."
        if de > 0
        else "also reduces the path error, as measured."
    )
    st = sweeps["stationary"]

    def trend(name):
        y = st.metric(name, 3)
        dy = np.diff(y[np.isfinite(y)])
        word = "falls monotonically" if np.all(dy < 0) else "rises monotonically" if np.all(dy > 0) else "changes"
        return f"RMS {name} {word} ({y[0]:.3f} -> {y[-1]:.3f} {UNITS[name]})"

    md += [
        "## Findings",
        "",
        f"* **Default driver:** with the trail, RMS theta_sw changes by {dth:+.1f} % (measured "
        f"{measured_pct('theta_sw'):+.1f} %) and RMS e by {de:+.1f} % (measured {measured_pct('e'):+.1f} %), "
        f"simulation over seeds {seeds[0]}-{seeds[-1]} "
        f"(stationary: {default_change[('stationary', 'theta_sw')]:+.1f} % "
        f"and {default_change[('stationary', 'e')]:+.1f} %). The model {th_words} but {e_words}",
        f"* **Trail sweep (stationary):** from d = 0 to 2 d the aligning stiffness at the column rises from 0 to "
        f"{aligning_stiffness(base, 2 * d3):.1f} N m/rad; {trend('theta_sw')}, {trend('e')}, {trend('T_a')}, "
        f"{trend('a_y')}. More trail: less steering, more muscle torque, more path error.",
        "* **Why (docs/model.md §10):** the aligning torque `(d/G) F_yf` adds steering stiffness "
        f"({aligning_stiffness(base, d3):.1f} N m/rad at d = {d3:g} m, beside k_sw = {base.k_sw:g} N m/rad), so the "
        "same muscle torque steers less; an LQR with unchanged weights (q_e, control weight 1) then accepts "
        "slightly more path error for the same effort. In the model, torque feedback can help only through "
        "the state estimate (the efference copy and theta_a carry information about the tyre force), and at "
        "the default noise levels that information is worth less than the lost steering authority.",
        f"* **Re-tuned weights (section 3):** to follow the path as well as in trial 2, the driver in trial 3 "
        f"needs q_e = {equal['e'][0]:.3g} instead of {base.q_e:g}, and then uses "
        f"{pct(ref['T_a'], equal['e'][1]['T_a']):+.0f} % RMS muscle torque and "
        f"{pct(ref['theta_sw'], equal['e'][1]['theta_sw']):+.1f} % RMS handwheel angle; at equal muscle "
        f"torque its path error is {pct(ref['e'], equal['T_a'][1]['e']):+.1f} % larger. At equal handwheel "
        f"angle the path errors differ by only {pct(ref['e'], equal['theta_sw'][1]['e']):+.1f} %: the trail "
        "changes the torque needed to steer, hardly the path response to the handwheel angle. Over "
        f"q_e = 10-3000 trial 3's path error relative to trial 2's is {curve['T_a'][0]:+.1f} to "
        f"{curve['T_a'][1]:+.1f} % at equal muscle torque and {curve['theta_sw'][0]:+.1f} to "
        f"{curve['theta_sw'][1]:+.1f} % at equal handwheel angle. "
        f"With the measured {measured_pct('theta_sw'):+.1f} % in RMS theta_sw "
        f"(q_e = {q_meas:.3g} in trial 3) the path error changes by {pct(ref['e'], m_meas['e']):+.1f} % "
        f"(measured {measured_pct('e'):+.1f} %). So in this model re-tuning q_e does not turn torque feedback "
        "into the measured benefit; that benefit must come from something the forward model with shared "
        "parameters lacks (drivers "
        "changing noise levels, muscle state, or sensing with torque feedback), which per-trial sets "
        "identified from measured data could show.",
    ]
    if cohort_changes:
        for (method, label), per in cohort_changes.items():
            drivers = [d for d in per if d != "averaged"]
            if method not in ("simulation", "records") or not drivers:
                continue
            ch_e = np.mean([pct(*per[d]["e"]) for d in drivers])
            ch_t = np.mean([pct(*per[d]["theta_sw"]) for d in drivers])
            what = "the fitted records" if label == "records" else f"{label} set(s), simulation"
            md.append(
                f"* **Identified cohort, {what}** ({len(drivers)} drivers): mean change "
                f"RMS e {ch_e:+.1f} %, RMS theta_sw {ch_t:+.1f} % (measured {measured_pct('e'):+.1f} %, "
                f"{measured_pct('theta_sw'):+.1f} %)."
            )
        md.append(
            "* A synthetic cohort is simulated with one parameter set per driver in every trial, so "
            "its identified per-trial sets can only recover that; the measured benefit, if it comes from "
            "drivers adapting (q_e, noise levels, muscle state) to torque feedback, shows only in "
            "per-trial sets identified from measured data."
        )
    md.append("")
    atomic_write_text(out / "summary.md", "\n".join(md))
    print("\n".join(md))
    print(f"wrote {out}/summary.md and the CSV files", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
