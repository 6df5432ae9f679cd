"""Where per-bag work runs: in this process, in local worker processes, or on Dask.

One call, :func:`map_bags`, runs ``fn(item)`` for every item and returns the results in the
items' order, whatever order they finish in; ``on_result(index, result)`` is called in this
process as each one finishes (the commands advance their :class:`~commands.progress.Progress`
there, so progress counts bags finished on every worker). ``fn`` must be a module-level
function and the items and results picklable; ``fn`` should turn the failures of one bag
into a result (``segment_batch.run_job`` does), because an exception raised by ``fn`` stops
the whole map (after cancelling the rest).

==========  ==============================================================================
``local``   ``workers`` 1: one bag after the other in this process; more: that many spawned
            worker processes (``concurrent.futures.ProcessPoolExecutor``; they ignore
            Ctrl-C, the parent stops them)
``dask``    Dask distributed (the ``distributed`` extra): a ``LocalCluster`` of ``workers``
            single-threaded processes bound to 127.0.0.1, no dashboard, started for the
            call and closed after it; or, with ``scheduler`` (``tcp://HOST:PORT``), the
            workers of a cluster already running, which must see the bags, the label file
            folders and the cache folder at the same paths
==========  ==============================================================================

Ctrl-C or SIGTERM (KeyboardInterrupt, see ``contact_viewer.stopping``) cancels what has not
finished, stops the workers (a local pool is terminated, a cluster this call started is
closed, its workers killed first; an external one keeps running, its futures cancelled) and
is raised again. Label files, dataset files and cache entries are
written atomically (temporary name, rename), so each holds its old or its new content.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, TypeVar

from contact_viewer import stopping
from contact_viewer.errors import ConfigError

if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing.process import BaseProcess

T = TypeVar("T")
R = TypeVar("R")

ExecutorKind = Literal["local", "dask"]
#: Every executor, as ``--executor`` names them.
EXECUTORS: tuple[ExecutorKind, ...] = ("local", "dask")


@dataclass(frozen=True)
class ExecutorSettings:
    """Where per-bag work runs (``--executor``, ``--workers``, ``--scheduler``).

    Attributes:
        kind: ``local`` or ``dask``.
        workers: worker processes (``local``: 1 = in this process; ``dask``: the local
            cluster's workers; ignored with ``scheduler``); 0 = one per CPU.
        scheduler: address of a running Dask scheduler, ``tcp://HOST:PORT`` (``dask`` only);
            None starts a local cluster on 127.0.0.1.
    """

    kind: ExecutorKind = "local"
    workers: int = 1
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in EXECUTORS:
            raise ConfigError(f"--executor {self.kind!r} is unknown; known: "
                              f"{', '.join(EXECUTORS)}")
        if self.workers < 0:
            raise ConfigError(f"--workers {self.workers} must be >= 0 (0 = one per CPU)")
        if self.scheduler is not None:
            if self.kind != "dask":
                raise ConfigError(f"--scheduler {self.scheduler} needs --executor dask")
            if not self.scheduler.startswith(("tcp://", "tls://")) or \
                    ":" not in self.scheduler.split("://", 1)[1]:
                raise ConfigError(f"--scheduler {self.scheduler!r} must be an address like "
                                  "tcp://HOST:PORT")

    @property
    def n_workers(self) -> int:
        """Workers used (``workers``, 0 resolved to the CPU count)."""
        return self.workers or (os.cpu_count() or 1)

    def describe(self) -> str:
        """A short phrase for messages (``dask, 2 local workers``)."""
        if self.kind == "local":
            return "this process" if self.n_workers == 1 else \
                f"{self.n_workers} local processes"
        return f"dask scheduler {self.scheduler}" if self.scheduler else \
            f"dask, {self.n_workers} local workers"


def map_bags(fn: Callable[[T], R], items: Sequence[T], settings: ExecutorSettings | None = None,
             on_result: Callable[[int, R], None] | None = None,
             on_error: Callable[[T, Exception], R] | None = None) -> list[R]:
    """``[fn(item) for item in items]``, run where ``settings`` says; results in order.

    Args:
        fn: a module-level function of one item (picklable; it runs in other processes).
        items: the work, one item per bag (picklable).
        settings: where it runs (default: in this process).
        on_result: called in this process with (index into ``items``, result) as each
            item finishes, in the order they finish.
        on_error: turns an exception of one item (``fn`` raised, or its worker died) into
            its result, so the others go on; None: the exception stops the map.

    Raises:
        ConfigError: ``dask`` without the ``distributed`` package, or a scheduler that
            cannot be reached.
        KeyboardInterrupt: Ctrl-C; what had not finished is cancelled, the workers stopped.
        Exception: whatever ``fn`` raised (the rest is cancelled first).
    """
    settings = settings or ExecutorSettings()
    results: list[Any] = [None] * len(items)

    def done(i: int, outcome: Callable[[], R]) -> None:
        try:
            result = outcome()
        except Exception as err:
            if on_error is None:
                raise
            result = on_error(items[i], err)
        results[i] = result
        if on_result is not None:
            on_result(i, result)

    if not items:
        return []
    if settings.kind == "dask":
        _map_dask(fn, items, settings, done)
    elif settings.n_workers <= 1 or len(items) <= 1:
        for i, item in enumerate(items):
            done(i, functools.partial(fn, item))
    else:
        _map_pool(fn, items, min(settings.n_workers, len(items)), done)
    return results


# -- local processes --------------------------------------------------------------------------

def ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (it stops the workers)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _map_pool(fn: Callable[[T], R], items: Sequence[T], n_workers: int,
              done: Callable[[int, Callable[[], R]], None]) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait

    executor = ProcessPoolExecutor(max_workers=n_workers,
                                   mp_context=multiprocessing.get_context("spawn"),
                                   initializer=ignore_sigint)
    with stopping.on_deadline(functools.partial(_kill_pool, executor)):
        try:
            with stopping.deferred():  # submit starts the workers: none left unknown
                pending: dict[Future[R], int] = {executor.submit(fn, item): i
                                                 for i, item in enumerate(items)}
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    done(pending.pop(fut), fut.result)
        except BaseException:
            _stop_pool(executor)
            raise
        executor.shutdown(wait=True)


def _processes(executor: ProcessPoolExecutor) -> list[BaseProcess]:
    return list((getattr(executor, "_processes", None) or {}).values())


def _kill_pool(executor: ProcessPoolExecutor) -> None:
    """The stop watchdog's last step: SIGKILL the pool's workers, without waiting."""
    for proc in _processes(executor):
        with contextlib.suppress(Exception):
            proc.kill()


def _stop_pool(executor: ProcessPoolExecutor) -> None:
    """Cancel what has not started and terminate the workers now."""
    processes = _processes(executor)
    executor.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)


# -- Dask -------------------------------------------------------------------------------------

def start_local_cluster(n_workers: int) -> Any:
    """A Dask ``LocalCluster`` of ``n_workers`` single-threaded worker processes, every port
    (scheduler, workers, nannies) bound to 127.0.0.1, no dashboard.

    Raises:
        ConfigError: the ``distributed`` package is not installed.
    """
    import warnings

    distributed = _import_distributed()
    with warnings.catch_warnings():
        # No dashboard; the scheduler's small HTTP server (health, metrics) takes another
        # loopback port when 8787 is taken, with a warning that means nothing here.
        warnings.filterwarnings("ignore", message="Port .* is already in use")
        return distributed.LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=40)  # logging.ERROR


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError as err:
        raise ConfigError("--executor dask needs Dask distributed: pip install "
                          "'contact-viewer[distributed]'") from err
    return distributed


def _map_dask(fn: Callable[[T], R], items: Sequence[T], settings: ExecutorSettings,
              done: Callable[[int, Callable[[], R]], None]) -> None:
    distributed = _import_distributed()
    cluster = None
    try:
        if settings.scheduler is None:
            cluster = start_local_cluster(min(settings.n_workers, len(items)))
            client = distributed.Client(cluster)
        else:
            try:
                client = distributed.Client(settings.scheduler, timeout=10)
            except OSError as err:
                raise ConfigError(f"--scheduler {settings.scheduler}: no Dask scheduler "
                                  f"answers there ({err})") from err
        try:
            # pure=False: each item is run once even when two are equal.
            futures = client.map(fn, list(items), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            try:
                for fut in distributed.as_completed(futures):
                    done(index[fut.key], fut.result)
            except BaseException:
                client.cancel(futures, force=True)
                raise
        finally:
            client.close()
    finally:
        if cluster is not None:
            _close_cluster(cluster)


def quiet_cluster_logs(level: int) -> None:
    """Keep Dask's records below ``level`` (a ``logging`` level) off the terminal from now on.

    ``LocalCluster(silence_logs=...)`` lowers its handlers only until the cluster closes, so
    what the close itself logs went out at Dask's default, INFO: after a stop signal killed
    the workers, the scheduler's "Batched Comm Closed" record with its traceback (seen once
    in a clean-clone CI run under ``test_ctrl_c_on_the_command_line...``)."""
    import logging

    for name in ("distributed", "tornado"):  # never lowered (Dask's config has tornado's)
        logger = logging.getLogger(name)
        logger.setLevel(max(level, logger.getEffectiveLevel()))


def _close_cluster(cluster: Any) -> None:
    """Close a cluster this call started. After a stop signal its worker processes are
    killed first: a graceful close waits for the bags they are on (seconds), and an
    unfinished one holds up the interpreter's exit; what the broken connections then log is
    not shown (:func:`quiet_cluster_logs`)."""
    import logging

    if stopping.received() is not None:
        import signal

        quiet_cluster_logs(logging.CRITICAL + 1)

        for nanny in list(getattr(cluster, "workers", {}).values()):
            # Nanny -> WorkerProcess -> the process; absent in another distributed, where
            # the stop watchdog ends it all instead.
            pid = getattr(getattr(getattr(nanny, "process", None), "process", None), "pid", None)
            if isinstance(pid, int):
                with contextlib.suppress(OSError):
                    os.kill(pid, signal.SIGKILL)
        with contextlib.suppress(Exception):
            cluster.close(timeout=2.0)
        return
    quiet_cluster_logs(logging.ERROR)  # what start_local_cluster asked for, through the close
    cluster.close()
