"""Tests of identification.engine.parallel: serial and Dask parallel maps.

One 2-worker LocalCluster serves the whole module (module-scoped fixture);
the context-manager test starts its own to watch it close.
"""

import os
import time
import warnings

import numpy as np
import pytest

from identification.engine.parallel import DaskEngine, Engine, SerialEngine, make_engine
from steerfeel.errors import ParameterError


# -- task functions (module level, so that workers can unpickle them) -----
def _square(x):
    return x * x


def _slow_square(x):
    """Earlier items sleep longer, so they finish last when run in parallel."""
    time.sleep(0.002 * (20 - x))
    return x * x


def _fail_on_three(x):
    if x == 3:
        raise KeyError("three")
    return x


class _Reporter:
    """A task that sends two events through ``send`` and returns its item."""

    def __init__(self, send):
        self.send = send

    def __call__(self, x):
        self.send({"item": x, "event": "start"})
        self.send({"item": x, "event": "done", "value": np.float64(x) / 2, "parts": ("a", np.int64(x))})
        return x


def _add(a, b, *, c=0):
    return a + b + c


def _blas_report(_):
    """BLAS thread counts and environment seen inside the worker process."""
    env = {var: os.environ.get(var) for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    try:
        import numpy  # noqa: F401  (make sure its BLAS is loaded)
        from threadpoolctl import threadpool_info
    except ImportError:
        return os.getpid(), env, None
    return os.getpid(), env, [pool["num_threads"] for pool in threadpool_info()]


@pytest.fixture(scope="module")
def dask_engine():
    engine = DaskEngine(n_workers=2)
    yield engine
    engine.close()


# -- factory and validation ------------------------------------------------
def test_make_engine_serial_by_default():
    engine = make_engine()
    assert isinstance(engine, SerialEngine)
    assert isinstance(engine, Engine)
    assert engine.n_workers == 1
    assert isinstance(make_engine(workers=1), SerialEngine)


@pytest.mark.parametrize("workers", [0, -2, 1.5, True, "2"])
def test_make_engine_rejects_bad_worker_count(workers):
    with pytest.raises(ParameterError, match="workers"):
        make_engine(workers=workers)


def test_workers_and_scheduler_exclude_each_other():
    with pytest.raises(ParameterError, match="not both"):
        make_engine(workers=2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ParameterError, match="not both"):
        DaskEngine(2, scheduler="tcp://127.0.0.1:8786")
    with pytest.raises(ParameterError, match="scheduler"):
        DaskEngine(scheduler="  ")


# -- serial engine ---------------------------------------------------------
def test_serial_map_submit_and_unordered():
    engine = SerialEngine()
    assert engine.map(_square, range(6)) == [0, 1, 4, 9, 16, 25]
    assert engine.map(_square, []) == []
    assert list(engine.map_unordered(_square, [3, 1, 2])) == [(0, 9), (1, 1), (2, 4)]
    assert engine.submit(_add, 1, 2, c=3).result() == 6
    failed = engine.submit(_fail_on_three, 3)
    assert failed.done() and isinstance(failed.exception(), KeyError)
    with pytest.raises(KeyError):
        engine.map(_fail_on_three, range(5))
    with engine as same:
        assert same is engine


def test_serial_engine_limits_blas_threads_while_it_computes():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    engine = SerialEngine()
    _, _, inside = engine.map(_blas_report, [0])[0]
    assert inside and all(n == 1 for n in inside)
    assert engine.submit(_blas_report, 0).result()[2] == inside
    with threadpoolctl.threadpool_limits(limits=2):
        before = [p["num_threads"] for p in threadpoolctl.threadpool_info()]
        engine.map(_square, [1])
        assert [p["num_threads"] for p in threadpoolctl.threadpool_info()] == before  # restored
    assert SerialEngine(blas_threads=None).blas_threads is None
    with pytest.raises(ParameterError, match="blas_threads"):
        SerialEngine(blas_threads=0)


# -- Dask engine -----------------------------------------------------------
def test_dask_map_preserves_input_order(dask_engine):
    assert dask_engine.n_workers == 2
    items = list(range(20))
    expected = [x * x for x in items]
    assert dask_engine.map(_slow_square, items, chunksize=1) == expected
    assert dask_engine.map(_slow_square, items) == expected  # default chunking
    assert dask_engine.map(_square, items, chunksize=7) == expected
    assert dask_engine.map(_square, []) == []


def test_dask_map_propagates_exceptions(dask_engine):
    with pytest.raises(KeyError):
        dask_engine.map(_fail_on_three, range(8))
    assert dask_engine.map(_square, [2]) == [4]  # still usable afterwards


def test_dask_map_unordered_and_submit(dask_engine):
    results = dict(dask_engine.map_unordered(_slow_square, range(10)))
    assert results == {i: i * i for i in range(10)}
    assert dask_engine.submit(_add, 1, 2, c=3).result() == 6


def _total(x):
    return float(np.sum(x[1]))


def test_dask_map_unordered_ships_data_outside_the_task_graph(dask_engine):
    # a cohort's records are several MB per driver: scattered, not embedded in the graph
    # (distributed warns "Sending large graph" above 10 MB)
    items = [(i, np.full(750_000, float(i))) for i in range(4)]  # 4 x 6 MB
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = dict(dask_engine.map_unordered(_total, items))
    assert results == {i: 750_000.0 * i for i in range(4)}
    assert not [w for w in caught if "large graph" in str(w.message)], [str(w.message) for w in caught]


def test_dask_workers_use_one_blas_thread(dask_engine):
    reports = dask_engine.map(_blas_report, range(8), chunksize=1)
    assert len({pid for pid, _, _ in reports}) >= 1
    for pid, env, threads in reports:
        assert pid != os.getpid()
        assert env == {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
        if threads is not None:  # threadpoolctl installed: the BLAS pools themselves
            assert threads and all(n == 1 for n in threads), threads


def test_engine_on_an_existing_scheduler_leaves_the_cluster_running(dask_engine):
    address = dask_engine.cluster.scheduler_address
    with make_engine(scheduler=address) as remote:
        assert isinstance(remote, DaskEngine) and remote.cluster is None
        assert remote.n_workers == 2
        assert remote.map(_square, range(6)) == [0, 1, 4, 9, 16, 25]
    assert remote.client is None
    assert dask_engine.map(_square, [3]) == [9]  # closing the client left the workers alone


def test_context_manager_closes_cluster_and_restores_environment(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    with make_engine(workers=2) as engine:
        assert isinstance(engine, DaskEngine)
        cluster, client = engine.cluster, engine.client
        assert os.environ["OPENBLAS_NUM_THREADS"] == "3"  # this process keeps its own setting
        _, env, threads = engine.map(_blas_report, [0])[0]
        assert env["OPENBLAS_NUM_THREADS"] == "1"
        if threads is not None:
            assert all(n == 1 for n in threads)
        assert engine.map(_square, range(5)) == [0, 1, 4, 9, 16]
    assert str(cluster.status) == "Status.closed"
    assert client.status == "closed"
    assert engine.client is None and engine.cluster is None
    with pytest.raises(ParameterError, match="closed"):
        engine.map(_square, [1])
    engine.close()  # idempotent


def test_events_reach_the_client_from_serial_and_dask_tasks(dask_engine):
    # a task on a worker reports through engine.events; the callback runs in this process
    for engine in (SerialEngine(), dask_engine):
        seen = []
        with engine.events(seen.append) as send:
            results = dict(engine.map_unordered(_Reporter(send), list(range(4))))
            deadline = time.monotonic() + 10.0
            while len(seen) < 8 and time.monotonic() < deadline:  # Dask: events travel through the scheduler
                time.sleep(0.05)
        assert results == {i: i for i in range(4)}
        assert sorted((ev["item"], ev["event"]) for ev in seen) == sorted(
            (i, e) for i in range(4) for e in ("start", "done")
        ), engine
        assert {ev["item"]: ev["value"] for ev in seen if ev["event"] == "done"} == {i: i / 2 for i in range(4)}
        assert {tuple(ev["parts"]) for ev in seen if ev["event"] == "done"} == {("a", i) for i in range(4)}  # numpy too
        send({"item": "client", "event": "direct"})  # outside a task: a direct call
        assert seen[-1] == {"item": "client", "event": "direct"}
