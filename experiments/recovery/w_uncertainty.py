"""Re-score W's standard error of a finished recovery study with the propagated covariance.

W's se changed (identification.fit.noise.propagate_W_uncertainty: the other
estimates' covariance passed through the implicit W(theta)); the estimates
did not, since no se feeds back into a fit.  This script therefore re-scores a
study run by ``run.py`` without refitting: for each driver it regenerates the
same records from the seed, refits the Box-Jenkins noise models, recomputes
the sandwich covariance of the other ten parameters at the study's final
estimates (as ``identify`` does) and the new se of W.  It also evaluates the
criterion at the estimate, at the estimate with the true (tau_theta_a,
V_theta_a) pair, and at the truth, to tell a local optimum of the fit from a
genuine estimation error.

    python experiments/recovery/w_uncertainty.py --runs experiments/recovery/runs/paper_seed3 --drivers 20 --seed 3
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification import load_config, profile  # noqa: E402
from identification.fit.checkpoint import RestoredNoiseModel  # noqa: E402
from identification.fit.noise import propagate_W_uncertainty  # noqa: E402
from identification.fit.objective import PredictionError, TrialTarget, identification_window  # noqa: E402
from identification.fit.procedure import box_jenkins_summary, fit_box_jenkins, local_problem  # noqa: E402
from identification.fit.uncertainty import assess_uncertainty  # noqa: E402
from steerfeel.cohort import draw_population  # noqa: E402
from steerfeel.files import atomic_write_text  # noqa: E402


def build_targets(driver, truth, *, seed, cfg):
    """The study's three records of one driver, regenerated from the seed, with their Box-Jenkins noise models."""
    recs = {n: sf.simulate(truth, sf.trial(n), seed=seed, driver=driver) for n in (1, 2, 3)}
    targets = []
    for n, rec in recs.items():
        identification_window(rec)
        bj, name = fit_box_jenkins(rec, cfg)
        targets.append(
            TrialTarget.from_record(
                rec, noise_model=RestoredNoiseModel(box_jenkins_summary(rec, bj, name)), f_c=cfg.cutoff.get(n)
            )
        )
    return targets


def rescore(driver, truth, est, *, seed, cfg):
    targets = build_targets(driver, truth, seed=seed, cfg=cfg)
    free = [n for n in sf.IDENTIFIED if n != "W"]
    objective, problem = local_problem(targets, est, free, cfg)
    bounds = sf.default_bounds(**cfg.bounds)
    unc = assess_uncertainty(objective, problem, {n: getattr(est, n) for n in free}, step=cfg.sensitivity_step)
    sd = np.array([unc.se[n] for n in free])
    cov = np.nan_to_num(np.asarray(unc.correlation, float)) * np.outer(sd, sd)
    w = propagate_W_uncertainty(targets, est, names=free, cov=cov, bounds=bounds)
    at = {n: getattr(est, n) for n in free}
    i, j = free.index("tau_theta_a"), free.index("V_theta_a")
    return {
        "W_true": truth.W,
        "W": est.W,
        **{k: v for k, v in w.items() if k != "dW_dtheta"},
        "z": (est.W - truth.W) / w["se"],
        "cost_estimate": objective(at),
        "cost_true_pair": objective({**at, "tau_theta_a": truth.tau_theta_a, "V_theta_a": truth.V_theta_a}),
        "cost_truth": PredictionError(targets, base=truth)({n: getattr(truth, n) for n in free}),
        "corr_tau_theta_a_V_theta_a": float(unc.correlation[i, j]),
    }


def study_arguments(description):
    """The options of a script that re-scores a finished run.py study."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--runs", required=True, help="directory of run.py's per-driver JSON files")
    ap.add_argument("--drivers", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--profile", default="paper")
    ap.add_argument("--config", default=None, help="the study's FILE.toml of fit settings overriding the profile")
    return ap


def study_config(args):
    """The fit settings of the study: ``--profile``, with ``--config`` over it (as run.py)."""
    cfg = profile(args.profile)
    return cfg if args.config is None else load_config(args.config, base=cfg)


def main(argv=None):
    args = study_arguments(__doc__.splitlines()[0]).parse_args(argv)
    cfg = study_config(args)
    runs = Path(args.runs)
    pop = draw_population(args.drivers, seed=args.seed)
    out_path = runs / "w_uncertainty.json"
    done = json.loads(out_path.read_text()) if out_path.exists() else {}
    for driver, truth in zip(pop.drivers, pop.params):
        if driver in done:
            continue
        rows = json.loads((runs / f"{driver}.json").read_text())["rows"]
        est = truth.replace(**{r[1]: r[3] for r in rows})
        done[driver] = rescore(driver, truth, est, seed=args.seed, cfg=cfg)
        done[driver]["se_old"] = next(r[4] for r in rows if r[1] == "W")
        atomic_write_text(out_path, json.dumps(done, indent=1))
        print(f"{driver}: z {done[driver]['z']:+.2f}", file=sys.stderr, flush=True)
    print(
        "| driver | W truth | W | se before | se now (sampling, propagated) | z before | z now | W root at final set |"
        " cost: estimate / true pair / truth |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    z_old, z_new = [], []
    for d in pop.drivers:
        r = done[d]
        zo = (r["W"] - r["W_true"]) / r["se_old"]
        z_old.append(zo)
        z_new.append(r["z"])
        print(
            f"| {d} | {r['W_true']:.3f} | {r['W']:.3f} | {r['se_old']:.3f} | {r['se']:.3f} ({r['se_sampling']:.3f}, "
            f"{r['se_parameters']:.3f}) | {zo:+.2f} | {r['z']:+.2f} | {r['W_resolved']:.3f} | "
            f"{r['cost_estimate']:.6f} / {r['cost_true_pair']:.6f} / {r['cost_truth']:.6f} |"
        )
    z_old, z_new = np.array(z_old), np.array(z_new)
    print(
        f"\nW coverage of +-1.96 se: before {np.mean(np.abs(z_old) <= 1.96):.2f}, now "
        f"{np.mean(np.abs(z_new) <= 1.96):.2f} ({len(z_new)} drivers); mean z now {z_new.mean():+.2f}"
    )
    lower = sum(done[d]["cost_estimate"] <= min(done[d]["cost_true_pair"], done[d]["cost_truth"]) for d in pop.drivers)
    print(f"estimate's criterion at or below both the true pair's and the truth's: {lower} of {len(pop.drivers)}")


if __name__ == "__main__":
    main()
