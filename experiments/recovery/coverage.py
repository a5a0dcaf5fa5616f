"""Score the coverage of the reported intervals of finished recovery runs (the pre-registered criterion).

Reads the per-driver JSON files that ``run.py --out RUNS`` writes (one or more
runs, e.g. two fresh seeds) and scores, per identified parameter, whether the
interval the fit reports holds the truth:

* ``tau_theta_a`` and ``V_theta_a``: their 95 % profile-likelihood interval
  where the run computed one (config ``profile_intervals``), otherwise the
  linearised one;
* every other parameter (W with its propagated standard error): the
  linearised interval ``estimate -+ 1.96 se``.

Estimates flagged unseen are not scored (they are reported as not
identified); an estimate not flagged unseen without a finite interval counts
as a miss.  Per parameter and overall: the coverage, its exact binomial
(Clopper-Pearson) 95 % interval, and a driver-clustered interval: the Wilson
score interval with the effective sample size ``n / deff``, where the design
effect ``deff = max(1, var_boot / var_binomial)`` comes from a bootstrap
that resamples whole drivers (the clusters: the misses of one driver are not
independent), ``--bootstrap`` resamples seeded by ``--seed``.

The pre-registered criterion (docs/validation.md, "Pre-registered coverage
study"): every parameter with at least ``--min-estimates`` (20) scored
estimates has 0.95 inside its clustered interval at level ``1 - 0.05 / m``,
``m`` the number of such parameters (Bonferroni); fewer estimates: reported,
not scored.  Output: a Markdown report on stdout, ``--json FILE`` the numbers.

Run::

    python experiments/recovery/coverage.py --runs experiments/recovery/runs/paper_seed11 \
        experiments/recovery/runs/paper_seed12 --drivers 20
"""

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
import scipy.stats

IDENTIFIED = ("c_a", "I_arm", "k_r", "V_e", "V_psi", "V_theta_a", "q_e", "t_s", "tau_vi", "tau_theta_a", "W")
"""The identified parameters, in steerfeel.IDENTIFIED order (kept here so scoring needs no fit)."""
PROFILED = ("tau_theta_a", "V_theta_a")
"""Parameters scored by their profile-likelihood interval where the run has one."""
Z95 = scipy.stats.norm.ppf(0.975)


def clopper_pearson(k, n, level=0.95):
    """Exact binomial interval of a proportion ``k / n``."""
    if n == 0:
        return (math.nan, math.nan)
    a = 1.0 - level
    lo = 0.0 if k == 0 else scipy.stats.beta.ppf(a / 2, k, n - k + 1)
    hi = 1.0 if k == n else scipy.stats.beta.ppf(1 - a / 2, k + 1, n - k)
    return (float(lo), float(hi))


def wilson(p, n_eff, level=0.95):
    """Wilson score interval of a proportion ``p`` with effective sample size ``n_eff``."""
    if not n_eff > 0:
        return (math.nan, math.nan)
    z = scipy.stats.norm.ppf(0.5 + level / 2)
    z2 = z * z
    centre = (p + z2 / (2 * n_eff)) / (1 + z2 / n_eff)
    half = z / (1 + z2 / n_eff) * math.sqrt(p * (1 - p) / n_eff + z2 / (4 * n_eff * n_eff))
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def clustered(hits, clusters, *, level, n_boot, rng):
    """Coverage, design effect and the clustered Wilson interval of 0/1 ``hits`` grouped by ``clusters``."""
    hits = np.asarray(hits, float)
    n = len(hits)
    if n == 0:
        return {"deff": math.nan, "interval": (math.nan, math.nan), "bootstrap": (math.nan, math.nan)}
    p = float(hits.mean())
    names = sorted(set(clusters))
    idx = {c: [i for i, ci in enumerate(clusters) if ci == c] for c in names}
    sums = np.array([hits[idx[c]].sum() for c in names])
    sizes = np.array([len(idx[c]) for c in names], float)
    draws = rng.integers(0, len(names), size=(n_boot, len(names)))
    boot = sums[draws].sum(axis=1) / sizes[draws].sum(axis=1)
    v_binom = p * (1 - p) / n
    deff = max(1.0, float(boot.var()) / v_binom) if v_binom > 0 else 1.0
    a = 1.0 - level
    return {
        "deff": deff,
        "interval": wilson(p, n / deff, level),
        "bootstrap": (float(np.quantile(boot, a / 2)), float(np.quantile(boot, 1 - a / 2))),
    }


def scored_estimates(run_dirs, *, drivers):
    """One dict per (run, driver, parameter): truth, estimate, scored interval, covered, unseen."""
    out, missing = [], []
    for run in run_dirs:
        run = Path(run)
        for i in range(1, drivers + 1):
            driver = f"driver_{i:02d}"
            path = run / f"{driver}.json"
            if not path.exists():
                missing.append(f"{run.name}/{driver}")
                continue
            data = json.loads(path.read_text())
            profiles = data.get("profile_intervals", {})
            for row in data["rows"]:
                _, name, truth, est, se, _, _, unseen, _ = row
                iv = profiles.get(name)
                if name in PROFILED and iv is not None and "error" not in iv:
                    kind, lo, hi = "profile", iv["lower"], iv["upper"]
                else:
                    kind = "linearised"
                    ok = se is not None and math.isfinite(se)
                    lo, hi = (est - Z95 * se, est + Z95 * se) if ok else (math.nan, math.nan)
                covered = bool(math.isfinite(lo) and math.isfinite(hi) and lo <= truth <= hi)
                out.append(
                    {
                        "cluster": f"{run.name}/{driver}",
                        "name": name,
                        "truth": truth,
                        "estimate": est,
                        "interval": kind,
                        "lower": lo,
                        "upper": hi,
                        "covered": covered,
                        "unseen": bool(unseen),
                    }
                )
    return out, missing


def score(estimates, *, min_estimates=20, n_boot=10000, seed=0):
    """Per-parameter and overall coverage with both intervals, and the pre-registered verdict."""
    rng = np.random.default_rng(seed)
    seen = [e for e in estimates if not e["unseen"]]
    per = {}
    for name in IDENTIFIED:
        sel = [e for e in seen if e["name"] == name]
        per[name] = {
            "n": len(sel),
            "covered": sum(e["covered"] for e in sel),
            "unseen": sum(1 for e in estimates if e["name"] == name and e["unseen"]),
            "interval": sorted({e["interval"] for e in sel}) or ["-"],
        }
    scored = [n for n in IDENTIFIED if per[n]["n"] >= min_estimates]
    m = max(len(scored), 1)
    level = 1.0 - 0.05 / m
    for name in IDENTIFIED:
        sel = [e for e in seen if e["name"] == name]
        st = per[name]
        st["coverage"] = st["covered"] / st["n"] if st["n"] else math.nan
        st["binomial_95"] = clopper_pearson(st["covered"], st["n"])
        c = clustered([e["covered"] for e in sel], [e["cluster"] for e in sel], level=level, n_boot=n_boot, rng=rng)
        st["deff"], st["clustered"], st["bootstrap"] = c["deff"], c["interval"], c["bootstrap"]
        st["scored"] = name in scored
        lo, hi = st["clustered"]
        st["pass"] = bool(lo <= 0.95 <= hi) if st["scored"] else None
    hits = [e["covered"] for e in seen]
    c = clustered(hits, [e["cluster"] for e in seen], level=0.95, n_boot=n_boot, rng=rng)
    overall = {
        "n": len(hits),
        "covered": int(sum(hits)),
        "coverage": float(np.mean(hits)) if hits else math.nan,
        "binomial_95": clopper_pearson(int(sum(hits)), len(hits)),
        "deff": c["deff"],
        "clustered_95": c["interval"],
        "bootstrap_95": c["bootstrap"],
    }
    verdict = bool(scored) and all(per[n]["pass"] for n in scored)
    return {"per_parameter": per, "overall": overall, "level": level, "scored": scored, "pass": verdict}


def report(result, estimates, missing, *, command):
    lines = [f"Command: {command}", ""]
    if missing:
        lines += [
            f"Missing (not finished): {len(missing)} driver files "
            f"({', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''})",
            "",
        ]
    lvl = result["level"]
    lines += [
        f"| parameter | interval scored | coverage (covered / scored) | unseen | binomial 95 % | "
        f"clustered {100 * lvl:.2f} % (deff) | scored | pass |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, st in result["per_parameter"].items():
        b, c = st["binomial_95"], st["clustered"]
        lines.append(
            f"| {name} | {', '.join(st['interval'])} | {st['coverage']:.3f} ({st['covered']} / {st['n']}) "
            f"| {st['unseen']} "
            f"| {b[0]:.3f}–{b[1]:.3f} | {c[0]:.3f}–{c[1]:.3f} ({st['deff']:.2f}) | {'yes' if st['scored'] else 'no'} "
            f"| {'-' if st['pass'] is None else ('yes' if st['pass'] else 'NO')} |"
        )
    o = result["overall"]
    lines += [
        "",
        f"Overall (estimates not flagged unseen): {o['coverage']:.3f} ({o['covered']} of {o['n']}); "
        f"binomial 95 % {o['binomial_95'][0]:.3f}–{o['binomial_95'][1]:.3f}; driver-clustered 95 % "
        f"{o['clustered_95'][0]:.3f}–{o['clustered_95'][1]:.3f} (design effect {o['deff']:.2f}; cluster "
        f"bootstrap percentile {o['bootstrap_95'][0]:.3f}–{o['bootstrap_95'][1]:.3f}).",
        "",
        f"Pre-registered criterion ({len(result['scored'])} parameters scored, Bonferroni level {lvl:.4f}): "
        + ("**PASS**" if result["pass"] else "**FAIL**")
        + ".",
    ]
    misses = {}
    for e in estimates:
        if not e["unseen"] and not e["covered"]:
            misses.setdefault(e["cluster"], []).append(e["name"])
    if misses:
        lines += ["", "| driver | misses |", "|---|---|"]
        for k in sorted(misses, key=lambda k: (-len(misses[k]), k)):
            lines.append(f"| {k} | {', '.join(misses[k])} |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", required=True, help="run directories of run.py --out")
    ap.add_argument("--drivers", type=int, required=True, help="drivers per run (driver_01 ...)")
    ap.add_argument("--min-estimates", type=int, default=20)
    ap.add_argument("--bootstrap", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0, help="seed of the cluster bootstrap")
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args(argv)
    for run in args.runs:
        if not Path(run).is_dir():
            print(f"coverage.py: --runs {run}: not a directory", file=sys.stderr)
            return 2
    estimates, missing = scored_estimates(args.runs, drivers=args.drivers)
    result = score(estimates, min_estimates=args.min_estimates, n_boot=args.bootstrap, seed=args.seed)
    command = "python experiments/recovery/coverage.py --runs " + " ".join(args.runs) + f" --drivers {args.drivers}"
    print(report(result, estimates, missing, command=command))
    if args.json:
        Path(args.json).write_text(json.dumps({**result, "missing": missing}, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
