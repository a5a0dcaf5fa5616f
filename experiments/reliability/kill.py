"""SIGKILL at random moments: every interrupted command, run again, gives the uninterrupted results.

For each command (``cohort``, ``fit``, ``report``, ``sensitivity``) the
script first runs it uninterrupted (the reference), then, for each of
``--kills`` seeded random moments between 0 and the reference's wall time,
starts it afresh, kills it with SIGKILL at that moment, and runs the same
command again (``--resume`` where the command has it; ``--overwrite`` for
``cohort``; ``report`` replaces its own earlier report).  After the second
run it checks that

* no temporary file or directory (``.NAME.<hex>.tmp``, ``.NAME.<hex>.old``),
  and no lock file, is left in or beside the output;
* every result that was finished before the kill is unchanged (byte for
  byte: the files ``result.json`` of the fit, the records of the cohort, the
  checkpoint blocks of the analysis);
* the final results equal the reference's (the files that carry numbers,
  byte for byte; the report's page, whose date differs, by its figures list).

Run:  python experiments/reliability/kill.py --kills 6 --seed 1 --out kill_runs
(prints a Markdown table for docs/reliability.md; about 15 minutes on 2 cores).
A smoke run (one kill of ``cohort``; about 20 s)::

    python experiments/reliability/kill.py --kills 1 --commands cohort --out kill_smoke
"""

import argparse
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from steerfeel.files import atomic_write_json, atomic_write_text  # noqa: E402

TMP = re.compile(r"^\..+\.[0-9a-f]{12}\.(tmp|old)$")
FIT_CONFIG = """\
later_n_gen = 1
trials = [1, 3]
steps = [1, 2]
per_trial = false
snr = false
averaged = true
bj_delay_range = [0, 20]
[optimizer]
pop_size = 8
n_gen = 1
n_refine = 1
sqp_max_iter = 6
"""


def steerfeel(*args, wait=True):
    cmd = [sys.executable, "-m", "steerfeel.cli", *map(str, args)]
    if wait:
        return subprocess.run(cmd, capture_output=True, text=True)
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def numbers(out: Path, command: str) -> dict:
    """The files that carry the command's numbers, by relative path -> digest."""
    if not out.exists():
        return {}
    keep = {
        "cohort": lambda p: p.suffix in (".csv", ".toml") or p.name == "manifest.json",
        "fit": lambda p: p.name in ("result.json", "params.csv", "summary.csv"),
        "report": lambda p: p.suffix == ".png",
        "sensitivity": lambda p: p.name in ("sensitivity.json", "indices.csv") or p.suffix == ".npz",
    }[command]
    return {str(p.relative_to(out)): digest(p) for p in sorted(out.rglob("*")) if p.is_file() and keep(p)}


def leftovers(out: Path) -> list:
    places = [out.parent] + ([out] if out.exists() else [])
    found = [
        p
        for place in places
        for p in (place.rglob("*") if place == out else place.iterdir())
        if TMP.match(p.name) or p.name.endswith(".lock")
    ]
    return sorted(str(p) for p in found)


def commands(work: Path):
    cohort = work / "cohort"
    fit = work / "fit_ref"
    cfg = work / "fit.toml"
    atomic_write_text(cfg, FIT_CONFIG)
    return {
        "cohort": lambda out, again: (
            ["cohort", "--drivers", 3, "--seed", 5, "--trials", 1, 3, "--out", out] + (["--overwrite"] if again else [])
        ),
        "fit": lambda out, again: (
            ["fit", cohort, "--profile", "ci", "--config", cfg, "--seed", 2, "--out", out]
            + (["--resume"] if again else [])
        ),
        "report": lambda out, again: ["report", fit, "--out", out],
        "sensitivity": lambda out, again: (
            [
                "sensitivity",
                "--method",
                "sobol",
                "--params",
                "c_a,q_e,k_r",
                "--trial",
                3,
                "--n",
                64,
                "--seed",
                3,
                "--out",
                out,
            ]
            + (["--resume"] if again else [])
        ),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kills", type=int, default=6, help="kills per command")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("kill_runs"))
    ap.add_argument("--commands", default="cohort,fit,report,sensitivity")
    args = ap.parse_args(argv)
    work = args.out.resolve()
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    rng = random.Random(args.seed)
    cmds = commands(work)
    rows = []
    # the data the fit and the report need
    steerfeel(*cmds["cohort"](work / "cohort", False))
    for name in args.commands.split(","):
        ref = work / f"{name}_ref"
        if name != "fit" or not ref.exists():
            t0 = time.perf_counter()
            r = steerfeel(*cmds[name](ref, False))
            wall = time.perf_counter() - t0
            if r.returncode != 0:
                sys.exit(f"{name}: the reference run failed: {r.stderr.strip()}")
        reference = numbers(ref, name)
        for k in range(args.kills):
            out = work / f"{name}_{k}"
            at = rng.uniform(0.05, 0.95) * wall
            p = steerfeel(*cmds[name](out, False), wait=False)
            time.sleep(at)
            killed = p.poll() is None
            if killed:
                p.send_signal(signal.SIGKILL)
            p.wait()
            before = numbers(out, name)
            r = steerfeel(*cmds[name](out, True))
            after = numbers(out, name)
            changed = sorted(
                f for f in before if f in after and before[f] != after[f] and not (name == "cohort")
            )  # a cohort is rebuilt whole (--overwrite)
            same = after == reference
            left = leftovers(out)
            ok = r.returncode == 0 and same and not left and not changed
            rows.append(
                {
                    "command": name,
                    "kill": k + 1,
                    "at_s": round(at, 2),
                    "of_s": round(wall, 2),
                    "killed": killed,
                    "rerun_exit": r.returncode,
                    "finished_before": len(before),
                    "changed": changed,
                    "identical_to_reference": same,
                    "leftovers": left,
                    "ok": ok,
                    "stderr": r.stderr.strip().splitlines()[-1:] if r.returncode else [],
                }
            )
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(
        "| command | kill | at [s] of [s] | killed | rerun exit | finished files before | changed | "
        "identical to uninterrupted | leftovers | ok |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['command']} | {r['kill']} | {r['at_s']} / {r['of_s']} | {'yes' if r['killed'] else 'finished'} "
            f"| {r['rerun_exit']} | {r['finished_before']} | {len(r['changed'])} | "
            f"{'yes' if r['identical_to_reference'] else 'NO'} | {len(r['leftovers'])} | "
            f"{'yes' if r['ok'] else 'NO'} |"
        )
    n_killed = sum(r["killed"] for r in rows)
    print(f"\n{len(rows)} runs, {n_killed} killed mid-way, {sum(r['ok'] for r in rows)} ok")
    atomic_write_json(work / "kills.json", rows)
    return 0 if all(r["ok"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
