"""The GMMConv layers' own CPU threads: a small pool that runs a layer's node ranges side by side.

Why not torch's intra-op threads: a layer's neighbour sums are numba kernels, which torch cannot run on
its OpenMP threads, and numba's parallel layer would bring a second OpenMP runtime into the process. After
each parallel region torch's OpenMP workers spin for a while, on the very core a kernel on another thread
then needs. So with ``n > 1`` layer threads (:func:`set_layer_threads`) torch keeps one intra-op thread
and every layer splits its nodes into ``n`` contiguous ranges, each range's kernels *and* its matmuls
(single-threaded MKL) running on one thread from start to end: coarse-grained work, no spinning, and the
block a kernel has just written is still in that core's cache when its matmul reads it.

The ranges are fixed by the node count and ``n``, and their partial sums are added in range order, so a
given thread count always gives the same result (different counts differ by float rounding).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

import torch

T = TypeVar("T")

_threads = 1
_pool: ThreadPoolExecutor | None = None
_local = threading.local()


def layer_threads() -> int:
    """Threads each GMMConv layer runs on (1: the calling thread only)."""
    return _threads


def set_layer_threads(n: int) -> None:
    """Run the GMMConv layers on ``n`` threads; for ``n > 1`` torch's intra-op threads are set to 1 (the
    layers' threads take their place, module docstring)."""
    global _threads, _pool
    n = max(int(n), 1)
    if n > 1:
        torch.set_num_threads(1)
    if _pool is not None and n != _threads:
        _pool.shutdown(wait=True)
        _pool = None
    _threads = n


@contextmanager
def using_layer_threads(n: int) -> Iterator[None]:
    """:func:`set_layer_threads` for a ``with`` block; the layer and torch thread counts restored after."""
    before, before_torch = _threads, torch.get_num_threads()
    set_layer_threads(n)
    try:
        yield
    finally:
        set_layer_threads(before)
        torch.set_num_threads(before_torch)


def ranges(n: int, parts: int) -> list[tuple[int, int]]:
    """``min(parts, n)`` contiguous ranges covering ``0 .. n - 1`` whose sizes differ by at most one
    (one empty range when ``n == 0``)."""
    parts = max(min(parts, n), 1)
    bounds = [n * p // parts for p in range(parts + 1)]
    return list(zip(bounds[:-1], bounds[1:], strict=True))


def _worker_init() -> None:
    torch.set_num_threads(1)


def run_ranges(fn: Callable[[int, int, int], T], n: int) -> list[T]:
    """``fn(part, lo, hi)`` for each of :func:`ranges` ``(n, layer_threads())``, the first on the calling
    thread and the others on the pool (in the caller's inference mode, without autograd), in order."""
    global _pool
    parts = ranges(n, _threads)
    if len(parts) == 1:
        return [fn(0, *parts[0])]
    if _pool is None:
        _pool = ThreadPoolExecutor(_threads - 1, thread_name_prefix="rlpomcp-gmm", initializer=_worker_init)
    inference = torch.is_inference_mode_enabled()

    def task(part: int, lo: int, hi: int) -> T:
        with torch.inference_mode(inference), torch.no_grad():
            return fn(part, lo, hi)

    futures = [_pool.submit(task, p, lo, hi) for p, (lo, hi) in enumerate(parts[1:], 1)]
    try:
        first = fn(0, *parts[0])
    finally:
        done = [f.exception() for f in futures]  # every range finished before any buffer is reused
    for error in done:
        if error is not None:
            raise error
    return [first, *(f.result() for f in futures)]


def scratch(name: str, shape: tuple[int, ...], dtype: torch.dtype) -> torch.Tensor:
    """A per-thread reusable buffer of at least ``shape`` (uninitialised): a layer's block buffers are
    allocated once per thread, not once per block and call."""
    cache = getattr(_local, "buffers", None)
    if cache is None:
        cache = _local.buffers = {}
    size = 1
    for s in shape:
        size *= int(s)
    buf = cache.get((name, dtype))
    if buf is None or buf.numel() < size:
        with torch.inference_mode(False):  # a normal tensor: usable in and out of inference mode
            buf = cache[(name, dtype)] = torch.empty(size, dtype=dtype)
    return buf[:size].view(shape)
