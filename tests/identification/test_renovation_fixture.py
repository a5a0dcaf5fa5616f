"""The renovation of issue 13 moved code, not numbers.

``tests/identification/data/renovation_fit_ci_seed3.json`` holds the result of

    steerfeel cohort --drivers 2 --seed 3 --out cohort
    steerfeel fit cohort --profile ci --seed 3 --only driver_01 --out fit

made by steerfeel at commit baf0ffc, before the move (parameters, standard
errors, VAF, per-trial sets, Cramér–Rao bounds, correlations, the four
steps, the Box-Jenkins summaries, flags).  The same commands today must give
every number to 1e-8 relative and every other value exactly, with the one
procedure change made since switched off: the final polish of issue 15
(``polish_max_nfev = 0``, which ends the fit at step 4 as it did then).

A ci-profile fit is far from converged, so its path through the GA and SQP
turns on the last bits of the BLAS kernels, which differ between CPUs: the
same code at a636242 gives c_a 2.1252 on the machines that recorded the
fixture and ran CI, and 2.1350 on an AMD EPYC with OpenBLAS's Haswell
kernel.  The file therefore holds one result per kind of machine seen
(``result``, then ``variants``, each with ``made_on``), all made by the same
code; today's result must equal one of them in full.
"""

import json
import math
from pathlib import Path

import pytest

from steerfeel.cli import main

FIXTURE = Path(__file__).resolve().parent / "data" / "renovation_fit_ci_seed3.json"


def _leaves(obj, prefix=""):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, f"{prefix}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, obj


@pytest.mark.slow
def test_fit_ci_seed3_gives_the_numbers_made_before_the_renovation(tmp_path):
    assert main(["cohort", "--drivers", "2", "--seed", "3", "--out", str(tmp_path / "cohort")]) == 0
    (tmp_path / "unpolished.toml").write_text("polish_max_nfev = 0\n")
    assert (
        main(
            [
                "fit",
                str(tmp_path / "cohort"),
                "--profile",
                "ci",
                "--seed",
                "3",
                "--only",
                "driver_01",
                "--config",
                str(tmp_path / "unpolished.toml"),
                "--out",
                str(tmp_path / "fit"),
            ]
        )
        == 0
    )
    fixture = json.loads(FIXTURE.read_text())
    variants = [("the recording machine", fixture["result"])]
    variants += [(v["made_on"], v["result"]) for v in fixture.get("variants", [])]
    result = json.loads((tmp_path / "fit" / "driver_01" / "result.json").read_text())
    mismatches = {name: _first_mismatch(result, expected) for name, expected in variants}
    assert any(m is None for m in mismatches.values()), "no recorded variant matches: " + "; ".join(
        f"{name}: {m}" for name, m in mismatches.items()
    )


def _first_mismatch(result, expected):
    """None if ``result`` holds ``expected`` (numbers to 1e-8 relative, the rest exactly), else the first difference."""
    got = dict(_leaves({k: result[k] for k in expected}))
    want = dict(_leaves(expected))
    if sorted(got) != sorted(want):
        return f"different fields: {sorted(set(got) ^ set(want))[:3]}"
    for key, value in want.items():
        if isinstance(value, float) and not isinstance(value, bool):
            if math.isnan(value):
                if not math.isnan(got[key]):
                    return f"{key}: {got[key]!r} instead of nan"
            elif got[key] != pytest.approx(value, rel=1e-8, abs=1e-300):
                return f"{key}: {got[key]!r} instead of {value!r}"
        elif got[key] != value:
            return f"{key}: {got[key]!r} instead of {value!r}"
    return None
