"""The benchmark scripts import and offer a ``main``: a broken benchmark would otherwise go unnoticed.

They are not run here (speed is measured in benchmarks, not in tests; docs/performance.md); each is
imported as a module, with the benchmarks folder on the path as when it runs as a script.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
SCRIPTS = sorted(p.name for p in BENCHMARKS.glob("bench_*.py"))


def test_there_are_benchmarks():
    assert "bench_trial_eval.py" in SCRIPTS and "bench_octave.py" in SCRIPTS


@pytest.mark.parametrize("name", SCRIPTS)
def test_benchmark_imports_and_has_a_main(name, monkeypatch):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(f"benchmark_{name[:-3]}", BENCHMARKS / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert callable(getattr(module, "main", None)), f"{name} has no main()"
    assert module.__doc__ and "Run" in module.__doc__, f"{name}: its docstring says how to run it"
    sys.modules.pop("common", None)
