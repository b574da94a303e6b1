"""Where the chunks of a long run are computed: in process, local processes, or Dask.

Every executor runs ``function(spec, points)`` for a list of ``(index, points)`` tasks
and yields ``(index, result)`` as tasks finish, in completion order.  The caller (the
sweep driver) writes each finished chunk to disk at once, so an interrupted run loses at
most the chunks in flight.

* :class:`SerialExecutor` -- in this process (one worker).
* :class:`ProcessExecutor` -- ``concurrent.futures.ProcessPoolExecutor`` with the
  ``spawn`` start method (safe with threads in the parent, e.g. tqdm's monitor), at most
  ``2 * workers`` chunks in flight.
* :class:`DaskExecutor` -- an existing ``distributed`` scheduler (its address)
  or a :class:`distributed.LocalCluster` on the loopback interface (``"local"``);
  the spec is scattered once to every worker, and results come back to the client,
  so the workers need no shared file system.

Specs and results cross process boundaries by pickling in memory (that is how both
``concurrent.futures`` and Dask move Python objects); nothing is ever read from a file
with pickle.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable, Iterable, Iterator

from periodic.errors import InvalidArgumentError

__all__ = ["SerialExecutor", "ProcessExecutor", "DaskExecutor", "make_executor", "default_workers"]

Task = tuple[int, object]


def default_workers() -> int:
    """The number of local worker processes by default: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class SerialExecutor:
    """Run the tasks one after the other in this process."""

    description = "in process"

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def map_unordered(self, function: Callable, spec, tasks: Iterable[Task]) -> Iterator[tuple[int, object]]:
        for index, points in tasks:
            yield index, function(spec, points)


class ProcessExecutor:
    """Run the tasks on ``workers`` local processes (spawned, not forked)."""

    def __init__(self, workers: int):
        if workers < 1:
            raise InvalidArgumentError("workers", f"must be at least 1, got {workers}")
        self.workers = int(workers)
        self.description = f"{self.workers} local processes"
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self):
        self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"))
        return self

    def __exit__(self, exc_type, *exc):
        self._pool.shutdown(wait=exc_type is None, cancel_futures=True)
        return False

    def map_unordered(self, function: Callable, spec, tasks: Iterable[Task]) -> Iterator[tuple[int, object]]:
        pending: dict = {}
        queue = iter(tasks)
        limit = 2 * self.workers
        while True:
            for index, points in queue:
                pending[self._pool.submit(function, spec, points)] = index
                if len(pending) >= limit:
                    break
            if not pending:
                return
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield pending.pop(fut), fut.result()


class DaskExecutor:
    """Run the tasks on a Dask cluster: an address, or ``"local"`` for a LocalCluster.

    Parameters
    ----------
    address : str
        ``tcp://host:port`` of a running scheduler, or ``"local"``.
    workers : int
        Worker processes of the LocalCluster (ignored for an existing cluster).
    """

    def __init__(self, address: str, workers: int):
        if not address:
            raise InvalidArgumentError("address", "needs a scheduler address or 'local'")
        self.address = address
        self.workers = int(workers)
        self.description = (
            f"Dask LocalCluster ({self.workers} worker processes)" if address == "local" else f"Dask cluster at {address}"
        )
        self._cluster = None
        self._client = None

    def __enter__(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - a declared dependency
            raise InvalidArgumentError("address", "needs the 'distributed' package (pip install 'dask[distributed]')") from None
        try:
            if self.address == "local":
                self._cluster = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                )
                self._client = Client(self._cluster)
            else:
                self._client = Client(self.address, timeout="10s")
        except OSError as exc:
            self.__exit__(None)
            raise InvalidArgumentError("address", f"cannot connect to {self.address!r} ({exc})") from None
        return self

    def __exit__(self, *exc):
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        return False

    def map_unordered(self, function: Callable, spec, tasks: Iterable[Task]) -> Iterator[tuple[int, object]]:
        from distributed import as_completed

        spec_future = self._client.scatter(spec, broadcast=True)
        futures = {}
        for index, points in tasks:
            futures[self._client.submit(function, spec_future, points, pure=False)] = index
        if not futures:
            return
        try:
            for fut, result in as_completed(futures, with_results=True):
                yield futures[fut], result
        finally:
            self._client.cancel(list(futures))


def make_executor(workers: int | None = None, dask: str | None = None):
    """The executor for ``workers`` local processes or a Dask cluster (see the module docstring).

    Parameters
    ----------
    workers : int, optional
        Local worker processes (default: the CPUs available; 1 = in this process), or the
        workers of a Dask LocalCluster.
    dask : str, optional
        ``"local"`` (a LocalCluster on the loopback interface) or a scheduler address.

    Raises
    ------
    InvalidArgumentError
        Naming ``workers`` (fewer than one) or ``address`` (no Dask, or no connection).
    """
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise InvalidArgumentError("workers", f"must be at least 1, got {workers}")
    if dask is not None:
        return DaskExecutor(dask, n)
    return SerialExecutor() if n == 1 else ProcessExecutor(n)
