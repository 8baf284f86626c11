"""Compute lazy (Dask) results and write them block by block, in bounded memory.

On the threaded scheduler `dask.array.store` writes each block from the thread
that computed it (the targets lock themselves). On a distributed cluster the
blocks are gathered one at a time on the client, which writes them: the workers
need not share a file system with the output, only with the input.
"""

from __future__ import annotations

import os
import resource
import signal
import sys
import threading
import uuid

import numpy as np


def require_dask(what: str):
    """`dask.array`, or an ImportError that says what to install."""
    try:
        import dask.array as da
    except ImportError:
        raise ImportError(f"{what} needs Dask: pip install 'hfao[dask]'") from None
    return da


def peak_rss_bytes() -> int:
    """This process's peak resident memory (run on each worker by `Client.run`)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return int(peak if sys.platform == "darwin" else peak * 1024)


def available_memory() -> int:
    """Bytes of memory available to a new allocation now (psutil's estimate, else the
    free pages)."""
    try:
        import psutil

        return int(psutil.virtual_memory().available)
    except ImportError:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")


def dask_setup(worker) -> None:
    """Run in each worker of a cluster the CLI starts (its `preload`): ignore
    SIGINT, which a terminal sends the whole process group; the CLI's own process
    stops the cluster."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def blocks(array):
    """(index of the block in `array`, the block) for each block, as slices."""
    starts = [np.concatenate([[0], np.cumsum(c)]) for c in array.chunks]
    for index in np.ndindex(*array.numblocks):
        key = tuple(slice(int(s[i]), int(s[i + 1])) for s, i in zip(starts, index))
        yield key, array.blocks[index]


class _Counted:
    """A store target that hands each block written to `report`."""

    def __init__(self, target, report):
        self.target, self.report = target, report
        self.token = uuid.uuid4().hex

    def __dask_tokenize__(self):
        # dask.array.store tokenizes its targets; by default that pickles them, and
        # an .npy output's memory map then pickles with every cell of the file.
        return self.token

    def __setitem__(self, key, block):
        self.target[key] = block
        self.report(block)


def write_blocks(arrays: dict, targets: dict, *, client=None, threads=None, progress=None):
    """Compute each of `arrays` (name -> dask array) into ``targets[name]`` block by
    block. `progress()` is called once per block written (on the threaded
    scheduler from worker threads). `client`: a distributed Client, else the
    threaded scheduler with `threads` threads. Returns whether any value written
    was a number (not NaN): the outputs are NaN exactly at nodata, so an all-nodata
    input writes none."""
    import dask.array as da

    numbers = []  # appended to once, by the first block that holds a number

    def check(block):
        if not numbers and not bool(np.isnan(block).all()):
            numbers.append(True)

    def report(block):
        check(block)
        if progress is not None:
            progress()

    names = list(arrays)
    if client is None:
        from concurrent.futures import ThreadPoolExecutor

        import dask.system
        import dask.threaded

        # Dask's own pool type where it has one (it carries context variables into
        # the threads); its CPU count honours affinity and cgroup quotas.
        executor = getattr(dask.threaded, "ContextAwareThreadPoolExecutor", ThreadPoolExecutor)
        pool = executor(threads or dask.system.CPU_COUNT)
        try:
            da.store(
                [arrays[n] for n in names],
                [_Counted(targets[n], report) for n in names],
                lock=False,
                scheduler="threads",
                pool=pool,
            )
        finally:
            # After a failure or Ctrl-C the scheduler returns at once while the tasks
            # already running go on and would write into targets being closed: let
            # them end first, and drop those queued.
            pool.shutdown(wait=True, cancel_futures=True)
        return bool(numbers)
    from distributed import as_completed

    where, pieces = [], []
    for name in names:
        for key, block in blocks(arrays[name]):
            where.append((name, key))
            pieces.append(block)
    # One submission: tasks the blocks share (halo reads, the far field) run once.
    futures = client.compute(pieces)
    position = {f.key: k for k, f in enumerate(futures)}
    del pieces
    # Each result is fetched here, one at a time, once its future is done. Letting
    # as_completed fetch them (`with_results=True`, batched on the event loop) while
    # written blocks were released hung about one run in two of the test suite: the
    # last block computed and held in memory, never delivered.
    for future in as_completed(futures):
        name, key = where[position[future.key]]
        block = future.result()
        targets[name][key] = block
        future.release()
        report(block)
    return bool(numbers)
