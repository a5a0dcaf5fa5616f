"""Parallel map engines: serial, a local Dask cluster, or a remote Dask scheduler.

Every objective evaluation of the optimisers goes through an
:class:`Engine`.  Results come back in input order whatever the number of
workers, so a seeded optimisation gives the same numbers on 1 or N workers.

- :class:`SerialEngine`: a plain loop in this process.
- :class:`DaskEngine`: a ``dask.distributed`` cluster, either a
  ``LocalCluster`` of single-threaded worker processes started (and closed)
  by the engine, with one BLAS thread per worker, or a ``Client`` of an
  existing scheduler.

Use :func:`make_engine` and a ``with`` block, so that a cluster is always
closed::

    with make_engine(workers=2) as engine:
        values = engine.map(fn, items)

Functions and items sent to a Dask engine must be picklable (module-level
functions or instances of module-level classes).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import logging
import math
import os
import re

import numpy as np

from steerfeel import ParameterError, SteerfeelError
from steerfeel.threads import BLAS_VARS

__all__ = [
    "Engine",
    "SerialEngine",
    "DaskEngine",
    "make_engine",
    "SCHEDULER_ADDRESS",
    "CONNECT_TIMEOUT",
    "tls_security",
]

SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls|ucx|ws|wss)://[A-Za-z0-9._\-\[\]:]+:[0-9]{1,5}$")
"""re.Pattern: a Dask scheduler address steerfeel connects to (``tcp://host:8786``, ``tls://host:8786``)."""

CONNECT_TIMEOUT = 10.0
"""float: seconds to wait for a Dask scheduler before giving up with one line [s]."""

_BLAS_VARS = BLAS_VARS
# No dashboard; the scheduler's small HTTP server (health and metrics routes, which
# distributed always starts) on a free loopback port rather than on 8787, so that
# several engines never compete for, or warn about, the dashboard's port.
_QUIET_SCHEDULER = {"dashboard": False, "dashboard_address": "127.0.0.1:0"}


def _check_count(value, what):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ParameterError(f"{what}: expected a positive whole number, got {value!r}")
    return int(value)


def _n_cpus():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _check_blas_threads(value):
    return None if value is None else _check_count(value, "blas_threads")


class Engine:
    """Base class of the parallel map engines.

    Subclasses implement :meth:`map`, :meth:`map_unordered`, :meth:`submit`,
    :attr:`n_workers` and :meth:`close`.  An engine is a context manager
    whose exit calls :meth:`close`.
    """

    def map(self, fn, items, *, chunksize: int | None = None) -> list:
        """``[fn(item) for item in items]``, possibly in parallel, in input order.

        Parameters
        ----------
        fn : callable
            One-argument function (picklable for process engines).
        items : iterable
            Arguments.
        chunksize : int, optional
            Items per task (process engines); default: a few tasks per worker.

        Returns
        -------
        list
            Results in the order of ``items``.  The first exception raised by
            ``fn`` propagates.
        """
        raise NotImplementedError

    def map_unordered(self, fn, items):
        """Yield ``(index, fn(items[index]))`` as the results complete.

        For coarse tasks (e.g. one driver each) whose results are to be
        saved as soon as they exist.  Every index is yielded once; an
        exception raised by ``fn`` propagates when its result is reached.
        """
        raise NotImplementedError

    def submit(self, fn, /, *args, **kwargs):
        """Start ``fn(*args, **kwargs)``; return a future with ``result()``, ``done()``, ``exception()``."""
        raise NotImplementedError

    @property
    def n_workers(self) -> int:
        """Number of tasks that run at once."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers (idempotent)."""

    @contextlib.contextmanager
    def events(self, callback):
        """A picklable ``send(event)`` that delivers ``event`` to ``callback`` in this process.

        For progress reports of tasks that run on workers (a driver's fit
        on a Dask worker): inside the ``with`` block, ``send(event)`` called
        in a task calls ``callback(event)`` here, at once in a serial engine,
        through the scheduler's event stream for Dask (``callback`` then runs
        in the client's thread, so it must be thread-safe; events are small
        dicts of str, numbers and lists).  Outside a task, ``send`` is a
        direct call.
        """
        yield callback

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close()
        return False


class SerialEngine(Engine):
    """Evaluate everything in this process, one item after another.

    Parameters
    ----------
    blas_threads : int or None, optional
        BLAS/OpenMP threads while this engine computes (default 1, as on the
        workers of a :class:`DaskEngine`, so that a serial run and a run on N
        workers compute with the same single-threaded BLAS and agree to the
        last bit).  Applied with threadpoolctl, if installed, only during
        :meth:`map`, :meth:`map_unordered` and :meth:`submit`; None leaves
        the thread pools alone.
    """

    def __init__(self, *, blas_threads: int | None = 1):
        self.blas_threads = _check_blas_threads(blas_threads)
        self._controller = None

    def _limits(self):
        if self.blas_threads is None:
            return contextlib.nullcontext()
        if self._controller is None:
            try:
                from threadpoolctl import ThreadpoolController
            except ImportError:
                self.blas_threads = None
                return contextlib.nullcontext()
            self._controller = ThreadpoolController()  # made once: limiting is then ~10 us
        return self._controller.limit(limits=self.blas_threads)

    def map(self, fn, items, *, chunksize: int | None = None) -> list:
        with self._limits():
            return [fn(item) for item in items]

    def map_unordered(self, fn, items):
        for i, item in enumerate(items):
            with self._limits():
                result = fn(item)
            yield i, result

    def submit(self, fn, /, *args, **kwargs):
        future = concurrent.futures.Future()
        try:
            with self._limits():
                result = fn(*args, **kwargs)
        except Exception as exc:  # delivered through future.result(), like a pool would
            future.set_exception(exc)
        else:
            future.set_result(result)
        return future

    @property
    def n_workers(self) -> int:
        return 1

    def __repr__(self):
        return f"SerialEngine(blas_threads={self.blas_threads!r})"


class _TopicSender:
    """``send(event)`` of :meth:`DaskEngine.events`: on a worker, an event on the scheduler's topic.

    In the client process (no worker), the callback is called directly; it
    is not pickled with the sender.
    """

    def __init__(self, topic, callback):
        self.topic = topic
        self._callback = callback

    def __getstate__(self):
        return {"topic": self.topic, "_callback": None}

    def __call__(self, event):
        from distributed import get_worker

        try:
            worker = get_worker()
        except ValueError:  # not in a task: this is the client
            if self._callback is not None:
                self._callback(event)
            return
        try:
            worker.log_event(self.topic, _plain(event))
        except Exception:  # a progress report must never stop the work it reports on
            pass


def _plain(value):
    """``value`` with numpy scalars as Python numbers and tuples as lists (what the event stream carries)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _apply(fn, item):
    """``fn(item)`` (runs on a worker; both arguments may arrive as scattered data)."""
    return fn(item)


def _run_chunk(fn, chunk):
    """Apply ``fn`` to each item of a chunk (runs on a worker)."""
    return [fn(item) for item in chunk]


def _limit_blas_threads(n):
    """Limit the BLAS/OpenMP thread pools of this (worker) process to ``n``.

    Environment variables only act before numpy loads its BLAS, so they are
    set both before the worker process is spawned (see
    :class:`DaskEngine`) and, where threadpoolctl is installed, enforced here
    at run time.
    """
    for var in _BLAS_VARS:
        os.environ[var] = str(n)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return False
    threadpool_limits(limits=n)
    return True


class DaskEngine(Engine):
    """A Dask distributed cluster as a parallel map.

    Parameters
    ----------
    n_workers : int, optional
        Start a ``LocalCluster`` of this many single-threaded worker
        processes (default: the CPUs this process may use) on this machine.  The
        engine closes it in :meth:`close`.
    scheduler : str, optional
        Address of a running scheduler (``'tcp://host:8786'``,
        ``'tls://host:8786'``, :data:`SCHEDULER_ADDRESS`) to connect to
        instead, within :data:`CONNECT_TIMEOUT` seconds; its workers get the
        same BLAS limit by a worker plugin (start them with ``--nthreads
        1``), and :meth:`close` only closes this engine's client.  A client
        runs what its scheduler sends back (it unpickles results): connect
        only to a scheduler you trust, over TLS on a shared network
        (docs/reliability.md).
    security : distributed.security.Security, optional
        TLS settings for a ``tls://`` scheduler (:func:`tls_security`).
    blas_threads : int, optional
        BLAS/OpenMP threads per local worker (default 1, so that N workers
        use N cores and compute like a :class:`SerialEngine`).
    tasks_per_worker : int, optional
        :meth:`map` splits its items into about this many chunks per worker
        (default 4), to amortise the per-task overhead of Dask (about 1 ms)
        while keeping the load balanced.

    Notes
    -----
    Local workers get ``OPENBLAS_NUM_THREADS``, ``OMP_NUM_THREADS`` and
    ``MKL_NUM_THREADS`` = ``blas_threads`` through
    ``distributed.nanny.pre-spawn-environ`` (set before the worker process
    starts, hence before it loads numpy) and through the nanny's ``env``;
    where threadpoolctl is installed, a worker plugin also calls
    ``threadpool_limits(blas_threads)`` in every worker, including restarted
    ones.  Distributed's logging is set to WARNING and no dashboard is
    started.  Tasks are submitted with ``pure=False``: nothing is reused
    from an earlier call.
    """

    def __init__(
        self,
        n_workers: int | None = None,
        *,
        scheduler: str | None = None,
        blas_threads: int = 1,
        tasks_per_worker: int = 4,
        security=None,
    ):
        if n_workers is not None and scheduler is not None:
            raise ParameterError("give either n_workers (a local cluster) or scheduler (an address), not both")
        blas_threads = _check_count(blas_threads, "blas_threads")
        self._tasks_per_worker = _check_count(tasks_per_worker, "tasks_per_worker")
        if scheduler is not None and (not isinstance(scheduler, str) or not SCHEDULER_ADDRESS.match(scheduler)):
            raise ParameterError(
                f"--scheduler: expected an address such as tcp://host:8786 or tls://host:8786, "
                f"got {str(scheduler)[:80]!r}"
            )
        if scheduler is not None and scheduler.startswith("tls://") and security is None:
            raise ParameterError(
                f"--scheduler {scheduler}: a tls:// scheduler needs the TLS files (--tls-ca-file, "
                f"--tls-cert, --tls-key)"
            )
        if scheduler is None:
            n_workers = _check_count(_n_cpus() if n_workers is None else n_workers, "n_workers")

        import dask
        from distributed import Client, LocalCluster

        self._cluster = None
        self._client = None
        self._restore_log_level = None
        self.scheduler = scheduler
        self.blas_threads = blas_threads
        try:
            if scheduler is None:
                env = {var: str(blas_threads) for var in _BLAS_VARS}
                with dask.config.set({"distributed.nanny.pre-spawn-environ": env, "distributed.worker.daemon": True}):
                    saved = {var: os.environ.get(var) for var in _BLAS_VARS}
                    # pre-spawn-environ yields to this process's own variables: override them
                    # while the workers spawn, then restore them
                    os.environ.update(env)
                    try:
                        self._cluster = LocalCluster(
                            n_workers=n_workers,
                            threads_per_worker=1,
                            processes=True,
                            dashboard_address=None,
                            silence_logs=logging.WARNING,
                            env=env,
                            scheduler_kwargs=_QUIET_SCHEDULER,
                        )
                    finally:
                        for var, value in saved.items():
                            if value is None:
                                os.environ.pop(var, None)
                            else:
                                os.environ[var] = value
                self._client = Client(self._cluster, set_as_default=False)
                self._client.register_plugin(_blas_limit_plugin(blas_threads), name="steerfeel-blas-limit")
                self._client.wait_for_workers(n_workers)
            else:
                logger = logging.getLogger("distributed")
                if logger.getEffectiveLevel() < logging.WARNING:
                    self._restore_log_level = logger.level
                    logger.setLevel(logging.WARNING)
                try:
                    self._client = Client(
                        scheduler, set_as_default=False, timeout=f"{CONNECT_TIMEOUT}s", security=security
                    )
                except (OSError, TimeoutError, ValueError) as exc:
                    reason = " ".join(str(exc).split())[:160] or type(exc).__name__
                    raise SteerfeelError(
                        f"--scheduler {scheduler}: cannot connect within {CONNECT_TIMEOUT:g} s ({reason})"
                    ) from None
                self._client.register_plugin(_blas_limit_plugin(blas_threads), name="steerfeel-blas-limit")
        except Exception:
            self.close()
            raise

    @property
    def client(self):
        """The ``distributed.Client`` (None after :meth:`close`)."""
        return self._client

    @property
    def cluster(self):
        """The ``LocalCluster`` started by this engine, or None for a remote scheduler."""
        return self._cluster

    @property
    def n_workers(self) -> int:
        self._check_open()
        return max(1, sum(self._client.nthreads().values()))

    def _check_open(self):
        if self._client is None:
            raise ParameterError("this DaskEngine is closed")

    def map(self, fn, items, *, chunksize: int | None = None) -> list:
        self._check_open()
        items = list(items)
        if not items:
            return []
        if chunksize is None:
            chunksize = max(1, math.ceil(len(items) / (self._tasks_per_worker * self.n_workers)))
        chunksize = _check_count(chunksize, "chunksize")
        chunks = [items[i : i + chunksize] for i in range(0, len(items), chunksize)]
        # ship fn (which may hold data, e.g. measured trials) once to each worker that
        # needs it, not once per chunk
        [fn_ref] = self._client.scatter([fn], hash=False)
        futures = self._client.map(_run_chunk, [fn_ref] * len(chunks), chunks, pure=False)
        try:
            results = self._client.gather(futures)
        finally:
            for f in futures:
                f.release()
            fn_ref.release()
        return [r for chunk in results for r in chunk]

    def map_unordered(self, fn, items):
        from distributed import as_completed

        self._check_open()
        items = list(items)
        if not items:
            return
        # the items (e.g. a cohort's records, several MB per driver) and fn travel as scattered
        # data, not inside the task graph
        [fn_ref] = self._client.scatter([fn], hash=False)
        refs = self._client.scatter(items, hash=False)
        futures = self._client.map(_apply, [fn_ref] * len(refs), refs, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for future in as_completed(futures, loop=self._client.loop):
                yield index[future.key], future.result()
        finally:
            for f in futures:
                if not f.done():
                    f.cancel()
                f.release()
            for ref in refs:
                ref.release()
            fn_ref.release()

    def submit(self, fn, /, *args, **kwargs):
        self._check_open()
        return self._client.submit(fn, *args, pure=False, **kwargs)

    @contextlib.contextmanager
    def events(self, callback):
        import uuid

        self._check_open()
        topic = f"steerfeel-events-{uuid.uuid4().hex}"
        client = self._client
        client.subscribe_topic(topic, lambda event: callback(event[1]))
        try:
            yield _TopicSender(topic, callback)
        finally:
            with contextlib.suppress(Exception):
                client.unsubscribe_topic(topic)

    def close(self) -> None:
        client, cluster = self._client, self._cluster
        self._client = None
        self._cluster = None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        if self._restore_log_level is not None:
            logging.getLogger("distributed").setLevel(self._restore_log_level)
            self._restore_log_level = None

    def __repr__(self):
        if self._client is None:
            return "DaskEngine(closed)"
        if self.scheduler is not None:
            return f"DaskEngine(scheduler={self.scheduler!r})"
        return f"DaskEngine(n_workers={len(self._client.nthreads())})"


def _blas_limit_plugin(n):
    """A worker plugin limiting BLAS threads in every worker, present and future.

    The class is made here so that importing this module does not import
    distributed; being local, it travels to the workers by value
    (cloudpickle).
    """
    from distributed.diagnostics.plugin import WorkerPlugin

    class BlasLimit(WorkerPlugin):
        def __init__(self, n):
            self.n = n

        def setup(self, worker):
            _limit_blas_threads(self.n)

    return BlasLimit(n)


def tls_security(*, ca_file, cert, key):
    """``distributed.security.Security`` for a TLS scheduler: the CA that signed it, this client's certificate
    and key (PEM files), encryption required.

    Raises
    ------
    ParameterError
        A file that does not exist.
    """
    for opt, path in (("--tls-ca-file", ca_file), ("--tls-cert", cert), ("--tls-key", key)):
        if not path or not os.path.isfile(path):
            raise ParameterError(f"{opt} {path}: file not found (a tls:// scheduler needs all three)")
    from distributed.security import Security

    return Security(
        tls_ca_file=str(ca_file), tls_client_cert=str(cert), tls_client_key=str(key), require_encryption=True
    )


def make_engine(*, workers: int = 1, scheduler: str | None = None, blas_threads: int = 1, security=None) -> Engine:
    """The engine for ``--workers N`` / ``--scheduler ADDRESS``.

    Parameters
    ----------
    workers : int, optional
        Worker processes on this machine (default 1).  ``1`` without a
        scheduler gives a :class:`SerialEngine`; more gives a
        :class:`DaskEngine` with a local cluster of that many workers.
    scheduler : str, optional
        Address of a Dask scheduler: a :class:`DaskEngine` connected to it
        (``workers`` must then be left at 1).
    blas_threads : int, optional
        BLAS threads of every worker and of the serial engine (default 1).
    security : distributed.security.Security, optional
        TLS settings of a ``tls://`` scheduler (:func:`tls_security`).

    Returns
    -------
    Engine
        Use it in a ``with`` block so that a cluster is closed.
    """
    workers = _check_count(workers, "workers")
    if scheduler is not None:
        if workers != 1:
            raise ParameterError("give either workers (processes on this machine) or scheduler, not both")
        return DaskEngine(scheduler=scheduler, blas_threads=blas_threads, security=security)
    if workers == 1:
        return SerialEngine(blas_threads=blas_threads)
    return DaskEngine(n_workers=workers, blas_threads=blas_threads)
