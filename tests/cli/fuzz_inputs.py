"""Generated bad input for every reader of steerfeel (issue 12): the fuzz cases of tests/cli/test_fuzz.py.

Each generator draws one case from a ``random.Random`` (seeded by the
caller, so a case is reproduced by its seed): random bytes, truncations,
random JSON, wrong types, extreme numbers, spliced into otherwise valid
files.  :func:`check_case` feeds it to its reader and classifies the outcome:

* ``"ok"``: read;
* ``"refused"``: the toolkit's own error (:class:`steerfeel.SteerfeelError`)
  with a one-line message;
* anything else (another exception, a message of several lines) is a
  failure, returned with its description.

``python tests/cli/fuzz_inputs.py N SEED`` runs N cases and prints the counts
(docs/reliability.md quotes them).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import random
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import scipy.io

import steerfeel as sf

NUMBERS = [
    "0",
    "1",
    "-1",
    "1e308",
    "-1e308",
    "1e-308",
    "nan",
    "inf",
    "-inf",
    "1_000",
    "0x10",
    "1,5",
    " 2 ",
    "",
    "1e999",
    "3.14",
    "abc",
    "1e12",
    "-0",
    "٣",
    "1.5e+03",
    "NaN",
    "TRUE",
    "null",
]
JSON_ATOMS = [None, True, False, 0, -1, 1.9, 1e308, float("nan"), "", "x", "../../etc", "/abs", "one", [], {}]
KEYS = [
    "trial",
    "driver",
    "dt",
    "seed",
    "units",
    "noise",
    "windows",
    "duration",
    "experiment",
    "d",
    "file",
    "apparatus",
    "disturbances",
    "sampling",
    "source",
    "x y",
    "",
    "1",
]


def _json_value(rng, depth=0):
    r = rng.random()
    if depth > 3 or r < 0.5:
        return rng.choice(JSON_ATOMS)
    if r < 0.75:
        return [_json_value(rng, depth + 1) for _ in range(rng.randint(0, 3))]
    return {rng.choice(KEYS): _json_value(rng, depth + 1) for _ in range(rng.randint(0, 3))}


def _dumps(value):
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return "{"


def _mangle(rng, text: str) -> str:
    """Truncate, splice random bytes or characters, duplicate or drop lines."""
    r = rng.random()
    if r < 0.2 and text:
        return text[: rng.randint(0, len(text))]
    if r < 0.35:
        k = rng.randint(0, len(text))
        return text[:k] + "".join(chr(rng.randint(0, 0x2FFF)) for _ in range(rng.randint(1, 8))) + text[k:]
    lines = text.split("\n")
    if r < 0.5 and lines:
        del lines[rng.randrange(len(lines))]
    elif r < 0.6 and lines:
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif r < 0.7:
        lines.insert(rng.randint(0, len(lines)), "[" * rng.choice([1, 70, 5000]) + "]" * rng.choice([0, 70]))
    return "\n".join(lines)


def csv_case(rng) -> bytes:
    """A steerfeel record CSV with some of its parts broken."""
    n = rng.choice([0, 1, 2, 3, 12])
    cols = ["time", "r", "T_d", "theta_sw"]
    if rng.random() < 0.3:
        rng.shuffle(cols)
    if rng.random() < 0.2:
        cols = cols[: rng.randint(0, 3)] + [rng.choice(["x", "time", "", "1.5", "r;T_d"])]
    meta = []
    for _ in range(rng.randint(0, 4)):
        meta.append(
            f"# {rng.choice(KEYS)}: {_dumps(_json_value(rng))}"
            if rng.random() < 0.8
            else rng.choice(["#", "# bad line", "# trial: one", "#: 1"])
        )
    rows = []
    for k in range(n):
        cells = [f"{0.01 * k:.17g}"] + [
            rng.choice(NUMBERS) if rng.random() < 0.15 else f"{rng.gauss(0, 1):.6g}" for _ in range(len(cols) - 1)
        ]
        if rng.random() < 0.1:
            cells = cells[: rng.randint(0, len(cells))]
        rows.append(",".join(cells))
    sep = rng.choice([",", ",", ",", ";", "\t"])
    text = "\n".join(meta + [sep.join(cols)] + rows) + rng.choice(["\n", "", "\n\n", "\r\n"])
    if rng.random() < 0.3:
        text = _mangle(rng, text)
    data = text.encode("utf-8", errors="surrogatepass") if rng.random() < 0.95 else os.urandom(rng.randint(0, 64))
    return data


def mat_case(rng) -> bytes:
    """A MATLAB file: random bytes, or variables of random kinds and sizes and random metadata."""
    if rng.random() < 0.25:
        return os.urandom(rng.randint(0, 300))
    n = rng.choice([0, 1, 2, 5, 20])
    variables = {}
    for name in ["time", "r", "T_d", "theta_sw"] + (["extra"] if rng.random() < 0.3 else []):
        if rng.random() < 0.1:
            continue
        kind = rng.random()
        if kind < 0.7:
            x = np.arange(n) * 0.1 if name == "time" else np.asarray([rng.gauss(0, 1) for _ in range(n)])
            if rng.random() < 0.1 and n:
                x[rng.randrange(n)] = rng.choice([np.nan, np.inf, 1e308, -1e300])
            variables[name] = x.reshape(-1, 1)
        elif kind < 0.8:
            variables[name] = np.ones((2, max(n, 2)))
        elif kind < 0.9:
            variables[name] = "text"
        else:
            variables[name] = np.arange(max(n - 1, 0)).reshape(-1, 1)
    if rng.random() < 0.7:
        variables["metadata"] = _dumps(_json_value(rng)) if rng.random() < 0.8 else "[" * 3000
    buf = io.BytesIO()
    scipy.io.savemat(buf, variables, format="5")
    data = buf.getvalue()
    if rng.random() < 0.2:
        data = data[: rng.randint(0, len(data))]
    return data


def manifest_json_case(rng) -> str:
    entries = []
    for _ in range(rng.randint(0, 4)):
        ent = {
            "file": rng.choice(["a.csv", "../a.csv", "/etc/passwd", 42, None, "", "missing.csv", "sub/../a.csv"]),
            "driver": rng.choice(["d1", "../x", "", 3, None, "a/b", "ok"]),
            "trial": rng.choice([1, 2, "one", None, 1.9, float("nan"), -1, True, 10**30]),
        }
        if rng.random() < 0.2:
            del ent[rng.choice(list(ent))]
        entries.append(ent)
    doc = {"files": entries} if rng.random() < 0.8 else _json_value(rng)
    text = _dumps(doc)
    return _mangle(rng, text) if rng.random() < 0.3 else text


def manifest_csv_case(rng) -> str:
    header = rng.choice(["file,driver,trial", "file,driver,trial,extra", "file;driver;trial", "", "file,trial"])
    rows = [
        ",".join(
            [
                rng.choice(["a.csv", "../a.csv", "/etc/passwd", "", "missing.csv", '"a.csv"']),
                rng.choice(["d1", "../x", "", "a/b", "ok"]),
                rng.choice(["1", "2", "one", "1.9", "", "-1", "99999999999999999999"]),
            ]
        )
        for _ in range(rng.randint(0, 4))
    ]
    text = "\n".join([header] + rows) + "\n"
    return _mangle(rng, text) if rng.random() < 0.3 else text


CONFIG_KEYS = [
    "later_n_gen",
    "steps",
    "per_trial",
    "trials",
    "bj_orders",
    "bj_delay_range",
    "bj_focus",
    "cutoff",
    "bounds",
    "averaged",
    "averaged_W",
    "sensitivity_step",
    "snr",
    "profile_intervals",
    "optimizer",
    "colour",
]


def config_case(rng) -> dict:
    values = [
        0,
        1,
        -1,
        2.5,
        1e300,
        "2",
        "false",
        True,
        False,
        [],
        [30, 0],
        [1, 2],
        [1, 2, 3, 4],
        {"1": 5.0},
        {"abc": 5.0},
        {"1": -5.0},
        {"1": "x"},
        {"k_r": [0.0, 12.0]},
        {"k_r": [12.0, 0.0]},
        {"k_r": "a"},
        {"pop_size": 2.5},
        {"pop_size": 10},
        {"nope": 1},
        "simulation",
        "x",
        ["tau_theta_a"],
        ["W"],
        None,
        float("nan"),
    ]
    return {rng.choice(CONFIG_KEYS): rng.choice(values) for _ in range(rng.randint(1, 4))}


_PAPER_TOML = sf.EXPERIMENTS["niu_cole_2024"].to_toml()


def experiment_case(rng) -> str:
    lines = _PAPER_TOML.split("\n")
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(lines))
        if "=" in lines[i] and not lines[i].startswith("#"):
            key = lines[i].split("=", 1)[0]
            value = rng.choice(
                [
                    "-1.0",
                    "0.0",
                    "1e308",
                    '"x"',
                    "[]",
                    "[1.0]",
                    "[1.0, -2.0]",
                    "true",
                    "nan",
                    "inf",
                    '"record"',
                    "{ a = 1 }",
                    "[0.0, 1e999]",
                ]
            )
            lines[i] = f"{key}= {value}"
        else:
            lines.insert(
                i,
                rng.choice(
                    [
                        "colour = 1",
                        "[logs]",
                        "[trials.x]",
                        "[[trials.1.disturbances]]",
                        "[bounds]\nq_e = [5.0, 1.0]",
                        "[fit]\ntrials = [9]",
                    ]
                ),
            )
    text = "\n".join(lines)
    return _mangle(rng, text) if rng.random() < 0.2 else text


def _one_line(exc) -> bool:
    return "\n" not in str(exc) and bool(str(exc).strip())


def check_case(kind: str, seed: int, tmp: Path):
    """Run one case: ``(outcome, message)`` with outcome ``ok``, ``refused`` or ``FAILED``."""
    rng = random.Random(f"{kind}:{seed}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if kind == "csv":
                path = tmp / f"c{seed}.csv"
                path.write_bytes(csv_case(rng))
                sf.read_trial_data(path)
            elif kind == "mat":
                path = tmp / f"m{seed}.mat"
                path.write_bytes(mat_case(rng))
                sf.read_trial_data(path)
            elif kind in ("manifest.json", "manifest.csv"):
                d = tmp / f"{kind}{seed}"
                d.mkdir()
                (d / "a.csv").write_text("time,r,T_d,theta_sw\n0,0,0,0\n0.1,0,0,0\n")
                (d / kind).write_text(
                    manifest_json_case(rng) if kind == "manifest.json" else manifest_csv_case(rng),
                    encoding="utf-8",
                    errors="surrogatepass",
                )
                sf.read_manifest(d)
            elif kind == "config":
                from identification.fit.config import FitConfig

                FitConfig.from_dict(config_case(rng))
            elif kind == "experiment":
                sf.Experiment.from_text(experiment_case(rng))
            elif kind == "cli":
                return check_cli(rng, seed, tmp)
            else:
                raise ValueError(kind)
    except sf.SteerfeelError as exc:
        return ("refused", str(exc)) if _one_line(exc) else ("FAILED", f"multi-line message: {exc!r}")
    except Exception as exc:  # noqa: BLE001 - what the fuzz test exists to find
        return "FAILED", f"{type(exc).__name__}: {exc}"
    return "ok", ""


def check_cli(rng, seed, tmp: Path):
    """One command line on a fuzzed file: exit 0 or 2 with at most one error line, never a traceback."""
    from steerfeel.cli import main

    kind = rng.choice(["plot", "check", "params", "fit-config"])
    work = tmp / f"cli{seed}"
    work.mkdir()
    if kind == "plot":
        path = work / "r.csv"
        path.write_bytes(csv_case(rng))
        argv = ["plot", str(path), "--out", str(work / "f.png")]
    elif kind == "check":
        path = work / "e.toml"
        path.write_text(experiment_case(rng), encoding="utf-8", errors="surrogatepass")
        argv = ["experiment", "check", str(path)]
    elif kind == "params":
        path = work / "p.toml"
        values = ["1e308", "-1", "0", "1e-300", '"x"', "5"]
        names = list(sf.DriverParams().as_dict())
        path.write_text(
            "[params]\n"
            + "\n".join(f"{rng.choice(names)} = {rng.choice(values)}" for _ in range(rng.randint(1, 3)))
            + "\n"
        )
        argv = ["params", "--params", str(path)]
    else:
        path = work / "fit.toml"
        cfg = config_case(rng)
        path.write_text(
            "\n".join(
                f"{k} = {json.dumps(v) if not isinstance(v, dict) else '{}'}"
                for k, v in cfg.items()
                if not (isinstance(v, float) and not math.isfinite(v))
            )
            + "\n"
        )
        argv = ["fit", str(work / "none"), "--config", str(path), "--out", str(work / "out")]
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except SystemExit as exc:  # noqa: BLE001
        return "FAILED", f"SystemExit {exc.code} from {argv}"
    except Exception as exc:  # noqa: BLE001
        return "FAILED", f"{type(exc).__name__}: {exc} from {argv}"
    errors = [line for line in err.getvalue().splitlines() if line.startswith("steerfeel: error:")]
    # one line per problem: 'experiment check' lists them all, every other command stops at the first
    several = kind == "check"
    if (
        code not in (0, 2)
        or "Traceback" in err.getvalue()
        or (len(errors) > 1 and not several)
        or (code == 2 and not errors)
    ):
        return "FAILED", f"exit {code}, stderr {err.getvalue()!r} from {argv}"
    return ("ok", "") if code == 0 else ("refused", errors[0])


KINDS = ("csv", "mat", "manifest.json", "manifest.csv", "config", "experiment", "cli")


def run(n_per_kind: int, seed: int = 0):
    """``{kind: {"ok": n, "refused": n, "FAILED": [...]}, ...}`` and the set of distinct refusal messages."""
    import re

    out, messages = {}, set()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for kind in KINDS:
            counts = {"ok": 0, "refused": 0, "FAILED": []}
            for i in range(n_per_kind):
                outcome, msg = check_case(kind, seed * 1_000_003 + i, tmp)
                if outcome == "FAILED":
                    counts["FAILED"].append(f"case {kind}:{seed * 1_000_003 + i}: {msg}")
                else:
                    counts[outcome] += 1
                    if msg:  # the message's shape: file names and numbers stripped
                        messages.add(re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "N", re.sub(r"/\S+", "FILE", msg)))
            out[kind] = counts
    return out, messages


if __name__ == "__main__":  # pragma: no cover
    n, seed = int(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 0
    res, msgs = run(n, seed)
    total = sum(c["ok"] + c["refused"] + len(c["FAILED"]) for c in res.values())
    for kind, c in res.items():
        print(f"{kind}: {c['ok']} read, {c['refused']} refused in one line, {len(c['FAILED'])} failures")
        for f in c["FAILED"][:5]:
            print("   ", f)
    print(f"{total} cases, {len(msgs)} distinct refusal messages (file names and numbers stripped)")
