"""The one process pool of every stage that fans work out over local worker processes.

``parallel_map(fn, tasks, jobs)`` yields ``(index, fn(*tasks[index]))`` for every task as
each finishes (completion order; callers that need the input order put the results back
by index).  ``jobs=1`` runs everything in the calling process, in order.  The pool forks
where the platform can (workers start in milliseconds; the callers hold no pybullet client
when they fan out, and DIRECT clients run no threads) and spawns elsewhere.  Leaving the
loop early (a task raised, or the caller stopped reading) cancels the tasks not yet started.

:class:`PerProcess` holds a resource each process makes for itself (a renderer's world or
worker process): a forked worker never uses its parent's.
"""

from __future__ import annotations

import atexit
import os
from typing import Any, Callable, Generic, Iterable, Iterator, TypeVar

T = TypeVar("T")


def pool_context():
    """The multiprocessing context of the pool: fork where it exists, else spawn."""
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def parallel_map(fn: Callable[..., Any], tasks: Iterable[tuple], jobs: int,
                 initializer: Callable[[], None] | None = None) -> Iterator[tuple[int, Any]]:
    """``(index, fn(*task))`` for each task of ``tasks``, as each finishes (module docstring).

    Args:
        fn: a picklable (module-level) function.
        tasks: argument tuples, one per call.
        jobs: worker processes; 1 (or less): in this process, in order.
        initializer: run once in each worker process before its first task.
    """
    tasks = list(tasks)
    if jobs <= 1:
        for index, args in enumerate(tasks):
            yield index, fn(*args)
        return
    import concurrent.futures as futures

    with futures.ProcessPoolExecutor(max_workers=jobs, mp_context=pool_context(), initializer=initializer) as pool:
        pending = {pool.submit(fn, *args): index for index, args in enumerate(tasks)}
        try:
            for future in futures.as_completed(pending):
                yield pending[future], future.result()
        except BaseException:  # a failed task, or the caller left the loop: start nothing more
            for future in pending:
                future.cancel()
            raise


class PerProcess(Generic[T]):
    """One ``make()`` per process, made on first :meth:`get` (a forked child makes its own)
    and closed (its ``close()``) at interpreter exit; one that ``healthy(item)`` says is
    broken is closed and made anew."""

    def __init__(self, make: Callable[[], T], healthy: Callable[[T], bool] | None = None) -> None:
        self._make, self._healthy = make, healthy
        self._items: dict[int, T] = {}

    def get(self) -> T:
        pid = os.getpid()
        item = self._items.get(pid)
        if item is not None and self._healthy is not None and not self._healthy(item):
            item.close()
            item = None
        if item is None:
            item = self._items[pid] = self._make()
            atexit.register(self.close)
        return item

    def close(self) -> None:
        """Close this process's item, if it made one."""
        item = self._items.pop(os.getpid(), None)
        if item is not None:
            item.close()
