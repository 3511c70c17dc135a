"""A small pool of threads that runs one function over ``range(n)``, for C code that drops
the GIL (``mujoco.mj_step``).

``concurrent.futures`` costs a future and a queue round trip per item; this pool costs one
wake-up per worker per :meth:`StepPool.run`. The calling thread works too, so ``T`` threads
means the caller plus ``T - 1`` workers, and ``T = 1`` starts no thread at all. Items are
handed out one at a time from a shared counter, and :meth:`StepPool.run` waits only for the
items a worker has taken, never for a worker to wake up: when another process holds the
other cores (the learner of the actor-learner trainer), a worker that wakes late finds
nothing left and the caller has already stepped every car itself. A late worker that wakes
during a later run simply helps with that one.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable


class StepPool:
    """Runs ``fn(thread, item)`` for every ``item`` in ``range(n)`` on ``num_threads`` threads.

    Args:
        fn: Called as ``fn(thread, item)``; ``thread`` is ``0`` for the calling thread and
            ``1 .. num_threads - 1`` for the workers, so ``fn`` can keep per-thread scratch
            (a thread never runs two items at once). Items must be independent of each
            other: which thread runs which item, and in what order, varies from run to run.
            Between two runs no item runs, so the caller may change what ``fn`` reads.
        num_threads: Threads in all, the caller included (>= 1).
    """

    def __init__(self, fn: Callable[[int, int], None], num_threads: int):
        if num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads}")
        self._fn = fn
        self.num_threads = int(num_threads)
        self._lock = threading.Lock()
        self._all_done = threading.Condition(self._lock)
        self._next = 0  # the next item to hand out
        self._count = 0  # items of this run (lowered to _next to stop handing out)
        self._finished = 0  # items taken that have returned or raised
        self._error: BaseException | None = None
        self._go: list[queue.SimpleQueue] = [queue.SimpleQueue() for _ in range(num_threads - 1)]
        self._threads = [
            threading.Thread(
                target=self._work, args=(w + 1, go), name=f"mjdrive-vector-{w + 1}", daemon=True
            )
            for w, go in enumerate(self._go)
        ]
        for t in self._threads:
            t.start()
        self.closed = False

    def run(self, n: int) -> None:
        """Runs ``fn`` over ``range(n)`` and returns when every item is done.

        Raises:
            RuntimeError: the pool is closed.
            BaseException: the first exception an item raised (after every item taken has
                returned).
        """
        if self.closed:
            raise RuntimeError("the thread pool is closed")
        self._wait_taken()  # a previous run interrupted (e.g. KeyboardInterrupt) mid-wait
        with self._lock:
            self._next, self._count, self._finished, self._error = 0, int(n), 0, None
        for go in self._go:
            go.put(True)
        try:
            self._drain(0)
        finally:  # also on KeyboardInterrupt: no item may run once run() has returned
            self._wait_taken()
        error, self._error = self._error, None
        if error is not None:
            raise error

    def close(self, wait: bool = True) -> None:
        """Stops the worker threads (idempotent).

        Args:
            wait: Wait until they have stopped (``False`` from ``__del__``, which may run at
                interpreter exit, when daemon threads no longer run).
        """
        if self.closed:
            return
        self.closed = True
        try:
            if wait:
                self._wait_taken()
        finally:
            for go in self._go:
                go.put(False)
            if wait:
                for t in self._threads:
                    t.join(timeout=10.0)

    def _wait_taken(self) -> None:
        """Until every item handed out so far has returned (none is handed out after)."""
        with self._all_done:
            self._count = min(self._count, self._next)
            while self._finished < self._next:
                self._all_done.wait()

    def _drain(self, thread: int) -> None:
        fn, lock = self._fn, self._lock
        while True:
            with lock:
                item = self._next
                if item >= self._count:
                    return
                self._next = item + 1
            try:
                fn(thread, item)
            except BaseException as e:  # noqa: BLE001 - re-raised by run(), in the caller
                with lock:
                    self._count = self._next  # stop handing out; the others finish quickly
                    if self._error is None:
                        self._error = e
            finally:
                with lock:
                    self._finished += 1
                    if self._finished == self._next:
                        self._all_done.notify_all()

    def _work(self, thread: int, go: queue.SimpleQueue) -> None:
        while go.get():
            self._drain(thread)
