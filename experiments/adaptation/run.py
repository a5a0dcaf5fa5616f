"""Which trial-3 adaptation of the driver, if any, gives the paper's torque-feedback benefit?

Niu & Cole [1] (section 3.4) measured over 13 drivers that torque feedback
through the trail (trial 3 against trial 2) lowered the group-mean RMS path
error from 0.401 to 0.370 m (-7.7 %) and the RMS handwheel angle from 0.457
to 0.410 rad (-10.3 %).  steerfeel's driver with the *same* parameters in
both trials gets a larger path error in trial 3 (experiments/torque_feedback).
A driver may adapt to the feedback, though, as the paper's drivers adapted
between trials 1 and 2 (q_e ten times larger, larger c_a and k_r in trial 1,
[1] section 4.1).  This experiment applies each candidate adaptation of the
list in README.md (written down before the first run; all reported, all
exploratory) to the trial-3 parameters only, and compares the stationary
RMS (``steerfeel.sweep.rms_metrics(method="stationary")``, driver noises
included) of trial 3 with the unadapted driver's trial 2:

* for the default driver (``DriverParams()``);
* for a 13-driver population (``draw_population(13, seed=SEED)``, the
  synthetic cohort of ``steerfeel cohort --drivers 13 --seed SEED``): the
  change of the cohort-mean RMS, as the paper reports it, and the number of
  drivers whose own path error falls.

A candidate *gives the paper's benefit* when the cohort-mean RMS e changes
by -7.7 % within +-2.0 points and the cohort-mean RMS theta_sw falls.

Outputs in --out: ``adaptations.csv`` (one row per base driver, candidate
and signal) and ``summary.md`` (also printed).

Run (about a minute on a shared 2-core machine)::

    python experiments/adaptation/run.py --out experiments/adaptation/results

References
----------
[1] T. Niu and D. J. Cole, "Experimental identification of a linear
    parametric driver steering control model with torque feedback",
    Vehicle System Dynamics, 2024 (published online 29 Apr 2024).
"""

import argparse
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import steerfeel as sf  # noqa: E402
from identification.fit.objective import TrialTarget  # noqa: E402
from identification.fit.snr import implied_snr, snr_fixed_point  # noqa: E402
from steerfeel.cohort import draw_population  # noqa: E402
from steerfeel.files import atomic_write_text, write_csv  # noqa: E402
from steerfeel.sweep import rms_metrics  # noqa: E402

MEASURED = {"e": (0.401, 0.370), "theta_sw": (0.457, 0.410)}
"""Group-mean RMS in trials 2 and 3 measured by [1] section 3.4: path error [m], handwheel angle [rad]."""

TARGET_E_PCT = 100.0 * (0.370 / 0.401 - 1.0)
"""float: the paper's change of the group-mean RMS path error, trial 2 -> 3 [%] (-7.7)."""

TOLERANCE_PTS = 2.0
"""float: two-sided tolerance on the RMS e change [percentage points] (README.md, written before the run)."""

SIGNALS = ("e", "theta_sw")


def _scaled(p, **factors):
    return p.replace(**{k: getattr(p, k) * f for k, f in factors.items()})


def constant_snr(p, seed):
    """``p`` with all four noise stds re-solved in trial 3 so that its trial-2 SNRs hold there ([1] eq. 5).

    The SNRs are those ``p``'s own stds imply in trial 2 over its identification window
    (``identification.fit.snr.implied_snr``), on noise-free records of the trials' disturbances.
    """
    targets = {n: TrialTarget.from_record(sf.simulate(p, sf.trial(n), seed=seed, noise=False)) for n in (2, 3)}
    snr = implied_snr(p, targets[2])
    sol = snr_fixed_point(p, targets[3], snr, tol=1e-9)
    if not sol.converged:
        raise sf.UnstableClosedLoop(sol.message)
    return sol.params(p)


CANDIDATES = (
    ("A0", "none: the same parameters in both trials (the reference)", lambda p, seed: p),
    ("A1", "constant SNRs: the four noise stds follow the signals, trial-2 SNRs kept in trial 3", constant_snr),
    ("A2", "path weight up: q_e x 2", lambda p, seed: _scaled(p, q_e=2.0)),
    ("A3", "path weight down: q_e x 0.5", lambda p, seed: _scaled(p, q_e=0.5)),
    ("A4", "co-contraction: c_a x 1.5 and k_r x 1.5", lambda p, seed: _scaled(p, c_a=1.5, k_r=1.5)),
    ("A5", "proprioception trusted more: V_theta_a x 0.5", lambda p, seed: _scaled(p, V_theta_a=0.5)),
    ("A6", "less process noise: W x 0.5", lambda p, seed: _scaled(p, W=0.5)),
    ("A7", "aim point further ahead: t_s + 0.2 s", lambda p, seed: p.replace(t_s=p.t_s + 0.2)),
    ("A8", "A1 and A2: constant SNRs with q_e x 2", lambda p, seed: constant_snr(_scaled(p, q_e=2.0), seed=seed)),
)
"""tuple of (label, description, adapt(params, seed) -> trial-3 params): the list of README.md."""


def pct(a, b):
    """Change from a to b [%]."""
    return 100.0 * (b / a - 1.0)


def evaluate(base_params, adapt, *, seed):
    """Per driver: RMS e and theta_sw in trial 2 (unadapted) and trial 3 (adapted); None where a loop fails."""
    rows = []
    for p in base_params:
        try:
            p3 = adapt(p, seed)
            r2 = rms_metrics(p, sf.trial(2), method="stationary", outputs=SIGNALS)
            r3 = rms_metrics(p3, sf.trial(3), method="stationary", outputs=SIGNALS)
        except sf.SteerfeelError as exc:
            rows.append({"failed": str(exc).splitlines()[0]})
            continue
        rows.append({s: (r2[s], r3[s]) for s in SIGNALS})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", required=True, help="output directory (created)")
    ap.add_argument("--drivers", type=int, default=13, help="population size (default 13, as the paper's)")
    ap.add_argument("--seed", type=int, default=1, help="population and record seed (default 1)")
    args = ap.parse_args(argv)
    if args.drivers < 1 or args.seed < 0:
        ap.error("--drivers must be >= 1 and --seed >= 0")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bases = {
        "default": [sf.DriverParams()],
        f"population_{args.drivers}": list(draw_population(args.drivers, seed=args.seed).params),
    }
    csv_rows = []
    md = [
        "# Candidate trial-3 adaptations and the torque-feedback benefit (all exploratory)",
        "",
        f"Produced by `python experiments/adaptation/run.py --out {args.out}"
        + (f" --drivers {args.drivers}" if args.drivers != 13 else "")
        + (f" --seed {args.seed}" if args.seed != 1 else "")
        + f"` (steerfeel {sf.__version__}). Stationary RMS, driver noises included; trial 2 with the "
        "driver's own parameters, trial 3 with the adapted ones.",
        "",
        f"Measured by Niu & Cole (2024, §3.4), trial 2 -> 3: RMS e {TARGET_E_PCT:+.1f} %, RMS theta_sw "
        f"{pct(*MEASURED['theta_sw']):+.1f} %. A candidate gives the paper's benefit when the (cohort-mean) "
        f"RMS e changes by {TARGET_E_PCT:+.1f} % within ±{TOLERANCE_PTS:g} points and RMS theta_sw falls "
        "(criterion of README.md, written before the run).",
        "",
        "| base | candidate | adaptation | RMS e change [%] | RMS theta_sw change [%] "
        "| drivers with less path error | gives the benefit |",
        "|---|---|---|---|---|---|---|",
    ]
    verdicts = {}
    for base_name, params in bases.items():
        for label, text, adapt in CANDIDATES:
            rows = evaluate(params, adapt, seed=args.seed)
            ok = [r for r in rows if "failed" not in r]
            failed = len(rows) - len(ok)
            change = {}
            for s in SIGNALS:
                if ok:
                    m2 = float(np.mean([r[s][0] for r in ok]))
                    m3 = float(np.mean([r[s][1] for r in ok]))
                    change[s] = pct(m2, m3)
                else:
                    m2 = m3 = change[s] = math.nan
                csv_rows.append([base_name, label, s, len(ok), failed, m2, m3, change[s]])
            fewer = sum(1 for r in ok if r["e"][1] < r["e"][0])
            gives = (
                bool(ok)
                and abs(change["e"] - TARGET_E_PCT) <= TOLERANCE_PTS
                and change["theta_sw"] < 0.0
                and failed == 0
            )
            verdicts[(base_name, label)] = gives
            note = f" ({failed} failed)" if failed else ""
            md.append(
                f"| {base_name} | {label} | {text} | {change['e']:+.1f} | {change['theta_sw']:+.1f} "
                f"| {fewer} of {len(ok)}{note} | {'yes' if gives else 'no'} |"
            )
    write_csv(
        out / "adaptations.csv",
        ("base", "candidate", "signal", "n_drivers", "n_failed", "rms_trial_2", "rms_trial_3", "change_pct"),
        csv_rows,
    )
    hits = [f"{label} ({base})" for (base, label), v in verdicts.items() if v]
    md += [
        "",
        "## Result",
        "",
        (
            "Candidates that give the paper's benefit: " + ", ".join(hits) + "."
            if hits
            else "No candidate of the list gives the paper's benefit on either base."
        ),
        "",
        "All rows are exploratory: the list was written before the run, but which candidate (if any) "
        "drives the measured benefit is not identified by this forward computation; a per-trial fit of "
        "measured trials 2 and 3 would be needed for that.",
        "",
    ]
    text = "\n".join(md)
    atomic_write_text(out / "summary.md", text)
    print(text)


if __name__ == "__main__":
    main()
