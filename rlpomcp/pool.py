"""Worker processes for episode-parallel work (evaluation, control episodes, the oracle).

Each worker is a spawned process limited to one BLAS / torch thread (the pool already uses every core) that
exits once its parent is gone, so a killed run leaves no idle worker blocked on the pool's queue.

Layer 1 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package above ``errors``.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing import get_context
from typing import Any, TypeVar

T = TypeVar("T")


def _exit_with_parent(parent: int, every_s: float = 1.0) -> None:
    """Exit this worker once its parent is gone."""
    while os.getppid() == parent:
        time.sleep(every_s)
    os._exit(0)


def init_worker() -> None:
    """One thread per worker; the worker exits with its parent."""
    from threadpoolctl import threadpool_limits

    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    threadpool_limits(1)
    try:
        import torch
    except ImportError:  # torch is a dependency; a broken install shows up when a learned method loads
        return
    torch.set_num_threads(1)


def imap_unordered(fn: Callable[..., T], tasks: Iterable[tuple[Any, ...]], workers: int) -> Iterator[T]:
    """``fn(*task)`` for every task, yielded as they finish: in this process for ``workers <= 1``, else in
    a pool of spawned :func:`init_worker` processes with at most ``2 * workers`` tasks in flight."""
    tasks = list(tasks)
    if workers <= 1 or len(tasks) <= 1:
        for task in tasks:
            yield fn(*task)
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=init_worker)
    try:
        queue = iter(tasks)
        pending: set[Future] = set()
        for task in queue:
            pending.add(pool.submit(fn, *task))
            if len(pending) >= 2 * workers:
                break
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
                nxt = next(queue, None)
                if nxt is not None:
                    pending.add(pool.submit(fn, *nxt))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
