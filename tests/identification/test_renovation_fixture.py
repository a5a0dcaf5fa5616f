"""The renovation of issue 13 moved code, not numbers.

``tests/identification/data/renovation_fit_ci_seed3.json`` holds the result of

    steerfeel cohort --drivers 2 --seed 3 --out cohort
    steerfeel fit cohort --profile ci --seed 3 --only driver_01 --out fit

made by steerfeel at commit baf0ffc, before the move (parameters, standard
errors, VAF, per-trial sets, Cramér–Rao bounds, correlations, the four
steps, the Box-Jenkins summaries, flags).  The same commands today must give
every number to 1e-8 relative and every other value exactly.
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
                "--out",
                str(tmp_path / "fit"),
            ]
        )
        == 0
    )
    expected = json.loads(FIXTURE.read_text())["result"]
    result = json.loads((tmp_path / "fit" / "driver_01" / "result.json").read_text())
    got = dict(_leaves({k: result[k] for k in expected}))
    want = dict(_leaves(expected))
    assert sorted(got) == sorted(want)
    for key, value in want.items():
        if isinstance(value, float) and not isinstance(value, bool):
            if math.isnan(value):
                assert math.isnan(got[key]), key
            else:
                assert got[key] == pytest.approx(value, rel=1e-8, abs=1e-300), key
        else:
            assert got[key] == value, key
