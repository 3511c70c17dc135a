"""A small pool of threads that runs one function over ``range(n)``, for C code that drops
the GIL (``mujoco.mj_step``).

``concurrent.futures`` costs a future and a queue round trip per item; this pool costs one
wake-up per worker per :meth:`StepPool.run`. The calling thread works too, so ``T`` threads
means the caller plus ``T - 1`` workers, and ``T = 1`` starts no thread at all. Items are
handed out one at a time from a shared counter: a worker that wakes late, or a core taken by
another process, only means the others take more items.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable


class StepPool:
    """Runs ``fn(thread, item)`` for every ``item`` in ``range(n)`` on ``num_threads`` threads.

    Args:
        fn: Called as ``fn(thread, item)``; ``thread`` is ``0`` for the calling thread and
            ``1 .. num_threads - 1`` for the workers, so ``fn`` can keep per-thread scratch.
            Items must be independent of each other: which thread runs which item, and in
            what order, varies from run to run.
        num_threads: Threads in all, the caller included (>= 1).
    """

    def __init__(self, fn: Callable[[int, int], None], num_threads: int):
        if num_threads < 1:
            raise ValueError(f"num_threads must be >= 1, got {num_threads}")
        self._fn = fn
        self.num_threads = int(num_threads)
        self._lock = threading.Lock()
        self._next = 0
        self._count = 0
        self._pending = 0  # workers that have not reported back from the last run
        self._go: list[queue.SimpleQueue] = [queue.SimpleQueue() for _ in range(num_threads - 1)]
        self._done: queue.SimpleQueue = queue.SimpleQueue()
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
            BaseException: the first exception an item raised (after all threads stopped).
        """
        if self.closed:
            raise RuntimeError("the thread pool is closed")
        self._wait_pending()  # a previous run interrupted (e.g. KeyboardInterrupt) mid-wait
        self._next, self._count = 0, int(n)
        for go in self._go:
            go.put(True)
        self._pending = len(self._go)
        error = None
        try:
            self._drain(0)
        except BaseException as e:  # noqa: BLE001 - re-raised below, after the workers stop
            with self._lock:
                self._count = 0
            error = e
        worker_error = self._wait_pending()
        if error is None:
            error = worker_error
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
                self._wait_pending()
        finally:
            for go in self._go:
                go.put(False)
            if wait:
                for t in self._threads:
                    t.join(timeout=10.0)

    def _wait_pending(self) -> BaseException | None:
        error = None
        while self._pending:
            result = self._done.get()
            self._pending -= 1
            if result is not None and error is None:
                error = result
        return error

    def _drain(self, thread: int) -> None:
        fn, lock = self._fn, self._lock
        while True:
            with lock:
                item = self._next
                if item >= self._count:
                    return
                self._next = item + 1
            fn(thread, item)

    def _work(self, thread: int, go: queue.SimpleQueue) -> None:
        while go.get():
            try:
                self._drain(thread)
            except BaseException as e:  # noqa: BLE001 - handed to the caller of run()
                # Stop handing out items, so the other threads finish quickly.
                with self._lock:
                    self._count = 0
                self._done.put(e)
            else:
                self._done.put(None)
