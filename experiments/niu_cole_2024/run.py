"""Niu & Cole (2024) end to end on a synthetic cohort: cohort -> fit -> tables -> report -> findings.

The pipeline of the paper [1]_ (sections 4 and 5), run by steerfeel's own
public API, as a user would run it on measured data:

1. a synthetic cohort (``steerfeel.cohort.make_cohort``: drivers drawn
   around the default driver, the paper's three trials, the same
   disturbance histories for every driver, each driver its own noise);
2. ``identification.fit_cohort``: per driver and for the averaged driver,
   the Box-Jenkins bound per trial, the four-step identification of the
   single parameter set (W scaled after step 1), the per-trial sets, the SNR
   re-identification from trials 2 and 3, validation on the last minute;
3. the paper's tables (``identification.report.tables.write_tables``: Table 3
   layout, per-driver, VAF, SNR) as LaTeX, Markdown and CSV;
4. the report (``identification.report.html.write_report``: one HTML page
   with Figures 6-11, frequency responses and the tables);
5. ``findings.md``: each of the paper's findings that a synthetic
   reproduction can test, with the numbers, and the ones it cannot.

Every step is resumable (``--resume``; finished drivers are kept), the seed
is the only source of randomness, and the outputs go to ``--out``::

    python experiments/niu_cole_2024/run.py --out niu_cole --drivers 13 --profile paper --workers 2
    python experiments/niu_cole_2024/run.py --out niu_cole_quick --drivers 4 --profile quick --workers 2

The paper profile (100 individuals, 20 generations, per-trial sets and SNR
re-identification) takes of the order of 10 minutes per driver on 2 cores.
``--config FILE.toml`` overrides settings of the profile (as ``steerfeel fit
--config``; applied after the per-trial sets and the SNR re-identification are
switched on, so it can switch them off), for a smoke run of the whole pipeline
in about a minute::

    python experiments/niu_cole_2024/run.py --out niu_cole_smoke --drivers 1 --profile ci --config tiny_fit.toml

References
----------
.. [1] T. Niu and D. J. Cole, "Experimental identification of a linear
   parametric driver steering control model with torque feedback",
   Vehicle System Dynamics, 2024.
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification import (  # noqa: E402
    fit_cohort,
    load_config,
    measurement_noise_vs_signal,
    profile,
    signal_dependent_noise,
)
from identification.fit.data import AVERAGED, load_records  # noqa: E402
from identification.report.html import write_report  # noqa: E402
from identification.report.tables import load_results, write_tables  # noqa: E402
from steerfeel.cohort import make_cohort  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402

TRIALS = (1, 2, 3)
FIG8C_TRIALS = (3, 4, 5)
"""Trial 3 and its variants with a smaller and a larger target path (paper section 4.5, Figure 8c)."""
FIG8C_LEVEL = 1.0 - 0.05 / 3
"""Level of each channel's interval in the Figure 8c null test (Bonferroni over the three channels)."""
FIG8C_MIN_DRIVERS = 5
"""Drivers with at least two seen trials a channel needs to be scored by the null test."""


def _mean(values):
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.mean(v)) if v else math.nan


def _vaf(res, n, key):
    v = res.vaf.get(n, {}).get(key)
    return v if v is not None and math.isfinite(v) else math.nan


def _snr_vaf(res, trials, key):
    """Mean VAF of the SNR set over ``trials`` (``key``: "vaf_identification" or "vaf_validation")."""
    vaf = (res.snr or {}).get("vaf", {}) if "error" not in (res.snr or {}) else {}
    return _mean([(vaf.get(str(n)) or vaf.get(n) or {}).get(key) for n in trials])


def _within(value, tol):
    """The two-sided verdict of a difference that should be within ``tol`` of 0."""
    if not math.isfinite(value):
        return "not computed"
    return "holds" if abs(value) <= tol else "does not hold"


def findings(results, records) -> list:
    """The paper's statements set against a fitted synthetic cohort: list of (statement, kind, paper, here, verdict).

    ``kind`` is "finding" (it could have come out otherwise on these data),
    "sanity check" (it holds by construction on records the fitted model
    itself generated: its verdict tests the code, not the paper),
    "reported" (a level set by the synthetic noise, set beside the paper's
    number for the matching set, not scored) or "cannot be shown".  Every
    scored comparison is two-sided with its tolerance in the verdict.
    """
    drivers = [d for d in results if d != AVERAGED]
    out = []
    bj = [_vaf(results[d], n, "bj_vaf_identification") for d in drivers for n in TRIALS]
    single = [_vaf(results[d], n, "vaf_identification") for d in drivers for n in TRIALS]
    out.append(
        (
            "Box-Jenkins VAF (the upper bound), mean over drivers and trials (section 4.3)",
            "reported",
            "90 %",
            f"{_mean(bj):.1f} %",
            "set by the synthetic drivers' noise",
        )
    )
    gap = [b - s for b, s in zip(bj, single)]
    out.append(
        (
            "the single sets approach the Box-Jenkins bound (section 4.3)",
            "sanity check",
            "close to the bound",
            f"mean shortfall {_mean(gap):+.2f} points, largest {np.nanmax(gap):.2f}",
            _within(_mean(gap), 2.0) + " (|mean shortfall| <= 2 points)",
        )
    )
    per = [
        results[d].per_trial[n]["vaf"].get("vaf_identification")
        for d in drivers
        for n in TRIALS
        if n in results[d].per_trial
    ]
    per_single = [
        _vaf(results[d], n, "vaf_identification") for d in drivers for n in TRIALS if n in results[d].per_trial
    ]
    if per:
        diff = [p - s for p, s in zip(per, per_single)]
        out.append(
            (
                "one set fits all three trials almost as well as per-trial sets (section 4.3)",
                "sanity check",
                "single close to separate sets",
                f"per-trial minus single: mean {_mean(diff):+.2f} points",
                _within(_mean(diff), 2.0) + " (|difference| <= 2 points; one parameter set made every trial)",
            )
        )
    if len(drivers) >= 3:
        # the paper's low-VAF drivers (6, 10, 11, 12) had high noise; on synthetic drivers the VAF ceiling is set by
        # the noise, so the link holds by construction: Spearman correlation of mean VAF with the identified W
        import scipy.stats

        mean_vaf = [_mean([_vaf(results[d], n, "vaf_identification") for n in TRIALS]) for d in drivers]
        w = [results[d].params.W for d in drivers]
        rho = float(scipy.stats.spearmanr(mean_vaf, w).statistic)
        out.append(
            (
                "low VAF goes with high noise (section 4.3: the low-VAF drivers)",
                "sanity check",
                "low-VAF drivers have high noise",
                f"Spearman correlation of the mean VAF with the identified W: {rho:+.2f} ({len(drivers)} drivers)",
                ("holds" if rho < 0 else "does not hold") + " (a negative correlation; the noise sets the VAF ceiling)",
            )
        )
    val = [_vaf(results[d], n, "vaf_validation") for d in drivers for n in TRIALS]
    d_val = [v - s for v, s in zip(val, single)]
    out.append(
        (
            "validation VAF similar to identification VAF: not overfitted (section 5)",
            "sanity check",
            "similar",
            f"validation minus identification: mean {_mean(d_val):+.2f} points",
            _within(_mean(d_val), 5.0) + " (|difference| <= 5 points; the fitted model made the records)",
        )
    )
    if AVERAGED in results:
        av = results[AVERAGED]
        inside, outside = [], []
        for name in sf.IDENTIFIED:
            vals = [getattr(results[d].params, name) for d in drivers]
            a = getattr(av.params, name)
            inside.append(min(vals) <= a <= max(vals))
            if not inside[-1]:
                outside.append(f"{name} {a:.4g} (drivers {min(vals):.4g}-{max(vals):.4g})")
        out.append(
            (
                "the averaged driver's parameters lie within the individual drivers' range (section 4.4)",
                "finding",
                "all",
                f"{sum(inside)} of {len(inside)}" + (f"; outside: {', '.join(outside)}" if outside else ""),
                "holds" if all(inside) else "partly",
            )
        )
        mean_W = _mean([results[d].params.W for d in drivers])
        out.append(
            (
                "the averaged driver's W is below the mean of the individual W (section 4.4)",
                "sanity check",
                "smaller (noise averaged out)",
                f"{av.params.W:.3g} N m vs mean {mean_W:.3g} N m",
                ("holds" if av.params.W < mean_W else "does not hold")
                + " (the synthetic drivers' noises are independent, so averaging removes them)",
            )
        )
        # the paper's VAFs of the averaged driver (driver 14), each beside the matching set here
        av_single = _mean([_vaf(av, n, "vaf_identification") for n in TRIALS])
        av_per = _mean([(av.per_trial.get(n) or {}).get("vaf", {}).get("vaf_identification") for n in TRIALS])
        out.append(
            (
                "the averaged driver, single set: VAF over trials 1-3, identification data (section 4.3)",
                "reported",
                "75 %",
                f"{av_single:.1f} %",
                "set by the synthetic noise",
            )
        )
        out.append(
            (
                "the averaged driver, per-trial sets: VAF over trials 1-3, identification data (section 4.3)",
                "reported",
                "84 %",
                f"{av_per:.1f} %" if math.isfinite(av_per) else "no per-trial sets",
                "set by the synthetic noise",
            )
        )
        av_snr = _snr_vaf(av, (2, 3), "vaf_validation")
        out.append(
            (
                "the averaged driver, SNR set from trials 2 and 3: validation VAF over trials 2 and 3 (section 5)",
                "reported",
                "86.6 %",
                f"{av_snr:.1f} %" if math.isfinite(av_snr) else "no SNR set",
                "set by the synthetic noise",
            )
        )
    try:
        sdn = signal_dependent_noise({d: (results[d].params, records[d]) for d in drivers})
        w = np.array([x.W for x in sdn.drivers])
        t = np.array([x.rms_T_a for x in sdn.drivers])
        r = float(np.corrcoef(w, t)[0, 1]) if len(w) > 2 else math.nan
        out.append(
            (
                "W linear in RMS T_a(exp): signal-dependent process noise (section 4.5, Figure 8b)",
                "cannot be shown",
                "linear trend, mean SNR 0.47",
                f"correlation {r:.2f}, mean SNR {sdn.mean_snr:.2f}",
                "the synthetic population draws W independently, and RMS T_a contains "
                "the response to W itself, so a correlation here is mechanical",
            )
        )
    except (sf.SteerfeelError, ArithmeticError, ValueError) as exc:
        out.append(("W against RMS T_a(exp) (section 4.5)", "cannot be shown", "linear", f"not computed: {exc}", "-"))
    snr_ok = sum(1 for d in drivers if results[d].snr and "error" not in results[d].snr)
    out.append(
        (
            "SNR re-identification from trials 2 and 3 (section 5)",
            "finding",
            "all drivers",
            f"{snr_ok} of {len(drivers)} drivers",
            "holds" if snr_ok == len(drivers) else "partly",
        )
    )
    out.append(
        (
            "q_e an order of magnitude larger, c_a and k_r larger in trial 1 (section 4.4)",
            "cannot be shown",
            "measured drivers",
            "-",
            "each synthetic driver has one parameter set for all trials",
        )
    )
    out.append(
        (
            "torque feedback lowers RMS path error and RMS handwheel angle (section 3.4: 0.401 -> 0.370 m, "
            "0.457 -> 0.410 rad)",
            "finding",
            "-7.7 % and -10.3 %",
            "see experiments/torque_feedback",
            "path error not reproduced by the model with unchanged weights (docs/model.md)",
        )
    )
    return out


def fig8c_null_test(results, records, *, n_boot=10000, seed=0) -> dict:
    """Figure 8c on synthetic drivers: does an identified measurement-noise std grow with its signal's RMS?

    No signal-dependent measurement noise is built into the synthetic
    drivers (each has one V_e, V_psi, V_theta_a in every trial), so none may
    be found.  Per channel: each driver's per-trial stds of trials 3, 4 and
    5 (estimates flagged unseen in their trial left out) against the RMS of
    the signal in that trial (the model's own response,
    :func:`identification.measurement_noise_vs_signal` with
    ``method="model"``); the within-driver slope (both demeaned per driver)
    and its driver-cluster bootstrap interval at :data:`FIG8C_LEVEL`.  The
    null holds for a channel whose interval contains 0; channels with fewer
    than :data:`FIG8C_MIN_DRIVERS` drivers are reported, not scored.

    Parameters
    ----------
    results : dict
        ``driver -> IdentificationResult`` of a fit of trials 3, 4, 5 with
        per-trial sets.
    records : dict
        ``driver -> {trial: TrialData}``.

    Returns
    -------
    dict
        ``channel -> {slope, interval, drivers, points, scored, null_holds,
        elasticity}`` (``elasticity``: slope x mean RMS / mean std [-]).
    """
    channels = {"e": "V_e", "psi": "V_psi", "theta_a": "V_theta_a"}
    per = {c: {} for c in channels}  # channel -> driver -> [(rms, std)]
    for d, res in results.items():
        if d == AVERAGED:
            continue
        for n in FIG8C_TRIALS:
            pt = res.per_trial.get(n)
            if pt is None or d not in records or n not in records[d]:
                continue
            mns = measurement_noise_vs_signal({n: (pt["params"], records[d][n])}, method="model")
            tn = mns.trials[0]
            for c, std_name in channels.items():
                if std_name not in pt["flags"]["unseen"]:
                    per[c].setdefault(d, []).append((tn.rms[c], tn.stds[std_name]))
    rng = np.random.default_rng(seed)
    out = {}
    for c, by_driver in per.items():
        groups = [np.array(v) for v in by_driver.values() if len(v) >= 2]
        entry = {"drivers": len(groups), "points": int(sum(len(g) for g in groups))}
        if not groups:
            out[c] = {**entry, "slope": math.nan, "interval": (math.nan, math.nan), "scored": False}
            continue
        dx = [g[:, 0] - g[:, 0].mean() for g in groups]
        dy = [g[:, 1] - g[:, 1].mean() for g in groups]
        sxy = np.array([float(a @ b) for a, b in zip(dx, dy)])
        sxx = np.array([float(a @ a) for a in dx])
        slope = float(sxy.sum() / sxx.sum()) if sxx.sum() > 0 else math.nan
        draws = rng.integers(0, len(groups), size=(n_boot, len(groups)))
        boot = sxy[draws].sum(axis=1) / np.maximum(sxx[draws].sum(axis=1), 1e-300)
        a = 1.0 - FIG8C_LEVEL
        lo, hi = (float(np.quantile(boot, a / 2)), float(np.quantile(boot, 1 - a / 2)))
        mean_x = float(np.mean(np.concatenate([g[:, 0] for g in groups])))
        mean_y = float(np.mean(np.concatenate([g[:, 1] for g in groups])))
        scored = len(groups) >= FIG8C_MIN_DRIVERS
        out[c] = {
            **entry,
            "slope": slope,
            "interval": (lo, hi),
            "elasticity": slope * mean_x / mean_y if mean_y > 0 else math.nan,
            "scored": scored,
            "null_holds": bool(lo <= 0.0 <= hi) if scored else None,
        }
    return out


def fig8c_rows(test) -> list:
    """Rows of :func:`findings` for the Figure 8c null test."""
    rows = []
    for c, t in test.items():
        if not t["drivers"]:
            rows.append(
                (f"Figure 8c, {c}: measurement noise against RMS signal", "finding", "-", "no seen estimates", "-")
            )
            continue
        lo, hi = t["interval"]
        here = (
            f"within-driver slope {t['slope']:.3g} ({100 * FIG8C_LEVEL:.1f} % interval {lo:.3g} to {hi:.3g}; "
            f"elasticity {t.get('elasticity', math.nan):.2f}; {t['drivers']} drivers, {t['points']} estimates)"
        )
        if t["scored"]:
            verdict = (
                "null holds (no dependence, as built)" if t["null_holds"] else "dependence found where none is built in"
            )
        else:
            verdict = f"reported, not scored (fewer than {FIG8C_MIN_DRIVERS} drivers)"
        rows.append(
            (
                f"Figure 8c null test, {c}: identified measurement-noise std against RMS signal over trials 3-5 "
                "(section 4.5; the synthetic drivers have none)",
                "finding",
                "linear trend (measured drivers)",
                here,
                verdict,
            )
        )
    return rows


def findings_markdown(rows, *, header) -> str:
    lines = [header, "", "| statement of the paper | kind | paper | this run | verdict |", "|---|---|---|---|---|"]
    lines += [f"| {a} | {k} | {b} | {c} | {d} |" for a, k, b, c, d in rows]
    lines += [
        "",
        "Kinds: *finding*, could have come out otherwise on these data; *sanity check*, holds by construction "
        "on records the fitted model itself generated (its verdict tests the code, not the paper); *reported*, "
        "a level set by the synthetic noise beside the paper's number for the matching set, not scored.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--drivers", type=int, default=13)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--config", default=None, help="FILE.toml of fit settings overriding the profile")
    ap.add_argument(
        "--fig8c",
        action="store_true",
        help="also simulate trials 4 and 5 and fit per-trial sets of trials 3-5 (Figure 8c null test)",
    )
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = profile(args.profile).replace(per_trial=True, snr=True)
    if args.config is not None:
        cfg = load_config(args.config, base=cfg)
    cohort_dir = out / "cohort"
    if not (cohort_dir / "manifest.json").exists():
        print(f"cohort: {args.drivers} drivers, seed {args.seed}", file=sys.stderr, flush=True)
        trials = TRIALS + FIG8C_TRIALS[1:] if args.fig8c else TRIALS
        make_cohort(cohort_dir, n_drivers=args.drivers, seed=args.seed, trials=trials, overwrite=True)
    fit_dir = out / "fit"

    def progress(ev):
        if ev.get("event") == "done" and ev.get("stage") in ("step4", "snr"):
            print(f"{ev.get('driver')}: {ev.get('stage')} done", file=sys.stderr, flush=True)

    fit = fit_cohort(
        cohort_dir,
        fit_dir,
        config=cfg.replace(trials=cfg.trials or TRIALS) if args.fig8c else cfg,
        seed=args.seed,
        workers=args.workers,
        scheduler=args.scheduler,
        resume=args.resume or fit_dir.exists(),
        progress=progress,
    )
    if fit.failed:
        print(f"failed: {json.dumps(fit.failed)}", file=sys.stderr)
    results = load_results(fit_dir)
    paths = write_tables(results, out / "tables")
    page = write_report(fit_dir, out / "report")
    records = load_records(cohort_dir, trials=TRIALS)
    rows = findings(results, records)
    if args.fig8c:
        # per-trial sets of trials 3, 4, 5 (a second fit of the same cohort; its single set is not used)
        fig_dir = out / "fit_345"
        cfg345 = cfg.replace(trials=FIG8C_TRIALS, per_trial=True, snr=False, averaged=False)
        fit_cohort(
            cohort_dir,
            fig_dir,
            config=cfg345,
            seed=args.seed,
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume or fig_dir.exists(),
            progress=progress,
        )
        test = fig8c_null_test(load_results(fig_dir), load_records(cohort_dir, trials=FIG8C_TRIALS))
        atomic_write_text(out / "fig8c.json", json.dumps(test, indent=1, default=float) + "\n")
        rows += fig8c_rows(test)
    text = findings_markdown(
        rows,
        header=(
            f"Niu & Cole (2024) on a synthetic cohort: {args.drivers} drivers + the averaged driver, seed {args.seed}, "
            f"profile {args.profile}.\n\nCommand: python experiments/niu_cole_2024/run.py --out {args.out} "
            f"--drivers {args.drivers} --seed {args.seed} --profile {args.profile} --workers {args.workers}"
            + (f" --config {Path(args.config).name}" if args.config is not None else "")
            + (" --fig8c" if args.fig8c else "")
        ),
    )
    atomic_write_text(out / "findings.md", text)
    print(text)
    print(f"tables: {len(paths)} files in {out / 'tables'}; report: {page}")


if __name__ == "__main__":
    main()
