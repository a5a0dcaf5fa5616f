"""Shared fixtures and helpers of the model tests (plant, driver, trials, delays, Riccati, lifting).

Helpers are exposed as fixtures so that test modules need not import this
file.  Built closed loops are cached per (parameters, trial): a DriverModel
is immutable after construction.
"""

import functools
import os

# one BLAS thread per process (set before numpy loads its BLAS), headless plots
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from scipy.optimize import linear_sum_assignment  # noqa: E402

import steerfeel as sf  # noqa: E402

# The test files that take longest on 2 cores (the CI log's durations, slowest first): with
# --dist loadfile --no-loadscope-reorder (pyproject.toml) xdist hands files to its workers in
# collection order, so these start first and the short files fill in around them, instead of
# the longest one starting last (xdist's default order is by number of tests per file).
LONGEST_FIRST = (
    "identification/test_recovery.py",
    "identification/test_fit.py",
    "project/test_experiments_smoke.py",
    "identification/test_lanechange_findings.py",
    "cli/test_cli.py",
    "identification/test_experiment_fit.py",
    "identification/test_profile.py",
    "cli/test_hardening.py",
    "identification/test_renovation_fixture.py",
    "identification/test_snr.py",
    "identification/test_logs_fit.py",
)


def pytest_collection_modifyitems(config, items):
    """Run the files of :data:`LONGEST_FIRST` first, in that order; the rest keep their order."""
    tests_dir = os.path.dirname(os.path.abspath(__file__))
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}

    def key(item):
        rel = os.path.relpath(str(item.path), tests_dir).replace(os.sep, "/")
        return rank.get(rel, len(rank))

    items.sort(key=key)


SHORT_WINDOWS = {"discard": [0.0, 20.0], "identification": [20.0, 100.0], "validation": [100.0, 120.0]}
"""The windows [s] of the tests' 120 s records: 20 s discarded, 80 s to identify on, 20 s to validate on."""


def _with_short_windows(rec):
    rec.metadata["windows"] = {k: list(v) for k, v in SHORT_WINDOWS.items()}
    return rec


@pytest.fixture(scope="session")
def short_windows():
    """``short_windows(record)`` -> the record with :data:`SHORT_WINDOWS` as its windows."""
    return _with_short_windows


@pytest.fixture(scope="session")
def default_short_records():
    """120 s records of trials 1-3 of the default driver (seed 21, driver "x"), :data:`SHORT_WINDOWS`.

    The record set of the polish and profile-interval fits (read only: shared by the session).
    """
    truth = sf.DriverParams()
    return {
        n: _with_short_windows(sf.simulate(truth, sf.trial(n, duration=120.0), seed=21, driver="x")) for n in (1, 2, 3)
    }


@functools.lru_cache(maxsize=64)
def _cached_model(params, trial):
    return sf.DriverModel(params, trial)


@pytest.fixture(scope="session")
def model():
    """``model(params=None, trial=1)`` -> cached ``sf.DriverModel``."""

    def get(params=None, trial=1):
        params = sf.DriverParams() if params is None else params
        trial = sf.trial(trial) if isinstance(trial, int) else trial
        return _cached_model(params, trial)

    return get


def _rel_err(a, b):
    """Norm-wise relative difference ||a - b|| / ||b||."""
    a = np.asarray(a)
    b = np.asarray(b)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.fixture(scope="session")
def rel_err():
    return _rel_err


def _match_eigenvalues(a, b):
    """Optimal one-to-one matching of two equally long eigenvalue lists.

    Returns the largest matched distance (Hungarian assignment on |a_i - b_j|,
    scipy.optimize.linear_sum_assignment), which is the multiset distance;
    sorting complex numbers would pair conjugates or near-equal moduli badly.
    """
    a = np.asarray(a, complex)
    b = np.asarray(b, complex)
    assert a.shape == b.shape, f"multiset sizes differ: {a.size} vs {b.size}"
    if a.size == 0:
        return 0.0
    cost = np.abs(a[:, None] - b[None, :])
    i, j = linear_sum_assignment(cost)
    return float(cost[i, j].max())


@pytest.fixture(scope="session")
def match_eigenvalues():
    return _match_eigenvalues
