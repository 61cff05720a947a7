"""Passes over many rows: cache-sized chunks, on every core.

A pass over millions of points (a fit's scatter matrix and final distances) or over the
hundred thousand cells of a dense grid (:mod:`meshmap.placement.dense`) is memory-bound:
numpy temporaries of a whole million-row chunk miss the caches, and one thread leaves the
other cores idle. Chunks of :data:`CHUNK` rows keep the temporaries in cache, and a thread
pool works on several at once (numpy releases the GIL inside its loops). Results come back
in chunk order, so sums over them are the same whatever the threads' timing: the results
are deterministic.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")

#: Rows per chunk: a (CHUNK, 3) float64 array is 1.5 MB, a (CHUNK, 10) one 5 MB.
CHUNK = 1 << 16
#: At most this many threads (the passes are memory-bound beyond a few cores).
MAX_WORKERS = 8


def workers() -> int:
    """Threads a pass uses: the cores this process may run on, at most :data:`MAX_WORKERS`."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(MAX_WORKERS, cores))


def over_chunks(n: int, work: Callable[[int, int], T], *, chunk: int = CHUNK,
                progress: Callable[[int, int], None] | None = None) -> Iterator[T]:
    """``work(start, stop)`` for consecutive chunks of ``range(n)``, results in order.

    Parameters
    ----------
    n : int
        Rows in all.
    work : callable
        ``work(start, stop) -> result`` for the rows ``start:stop``; it may run in another
        thread, so it must only write to its own rows of any shared output.
    chunk : int
        Rows per chunk.
    progress : callable, optional
        ``progress(done, n)`` after each chunk, from the calling thread.

    Yields
    ------
    The results, chunk by chunk in row order.
    """
    starts = range(0, n, chunk)
    threads = min(workers(), len(starts))

    def one(start: int) -> T:
        return work(start, min(start + chunk, n))

    if threads <= 1:
        results: Iterator[T] = map(one, starts)
        for start, result in zip(starts, results):
            if progress is not None:
                progress(min(start + chunk, n), n)
            yield result
        return
    with ThreadPoolExecutor(threads) as pool:
        for start, result in zip(starts, pool.map(one, starts)):
            if progress is not None:
                progress(min(start + chunk, n), n)
            yield result
