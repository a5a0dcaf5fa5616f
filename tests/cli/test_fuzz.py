"""Fuzzing every reader and the command line (issue 12): only one-line steerfeel errors, never a traceback.

Seven kinds of generated bad input (tests/cli/fuzz_inputs.py): steerfeel record
CSVs and MATLAB files (random bytes, truncations, random JSON metadata,
wrong column sets and types, extreme numbers such as 1e308, NaN, 1_000),
both manifest forms (paths out of the directory, wrong types), fit configs
(wrong types and ranges), experiment files (mutated values, unknown keys,
deep nesting) and command lines on such files.  Hypothesis draws 500 seeds
per kind (3,500 cases, derandomised: the same cases in every run); each must
be read, or refused with one :class:`steerfeel.SteerfeelError` line (the
command line: exit 0 or 2, never a traceback).  docs/reliability.md gives
the counts of a larger run.
"""

import tempfile
from pathlib import Path

import pytest
from fuzz_inputs import KINDS, check_case
from hypothesis import given, settings
from hypothesis import strategies as st


@pytest.mark.parametrize("kind", KINDS)
@settings(max_examples=500, derandomize=True, deadline=None, database=None)
@given(seed=st.integers(min_value=0, max_value=2**31))
def test_generated_bad_input_is_read_or_refused_in_one_line(kind, seed):
    with tempfile.TemporaryDirectory() as tmp:
        outcome, message = check_case(kind, seed, Path(tmp))
    assert outcome in ("ok", "refused"), message
