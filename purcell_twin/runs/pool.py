"""A pool of worker processes that stops at once and cleanly on Ctrl-C or SIGTERM, with a progress bar."""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys

from tqdm import tqdm

from twin.stop import StopToken


def _worker_init() -> None:
    """Workers leave Ctrl-C to the parent (which ends them), die with SIGTERM, and on Linux are sent
    SIGTERM if the parent dies, so that none is left orphaned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _call(item: tuple) -> tuple:
    key, (fn, *args) = item
    return key, fn(*args)


class WorkerPool:
    """Worker processes kept for many batches of jobs (a fit's rounds of model evaluations); leaving the
    ``with`` block on an exception (Ctrl-C, SIGTERM, a failed job) ends the workers at once."""

    def __init__(self, workers: int):
        self.workers = workers
        context = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        self.pool = context.Pool(workers, initializer=_worker_init)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        if kind is None:
            self.pool.close()
        else:
            self.pool.terminate()
        self.pool.join()

    def run(self, jobs: dict, on_result=None, progress: bool = True, stop: StopToken | None = None) -> dict:
        """Run ``{key: (function, *args)}``; the results by key in the order of ``jobs`` (not the order they
        finish in), each also handed to ``on_result(key, result)`` as it arrives, with a progress bar
        (``progress``; off when stderr is not a terminal)."""
        results: dict = {}
        stop = stop or StopToken()
        done = self.pool.imap_unordered(_call, jobs.items())
        with tqdm(
            total=len(jobs), desc="runs", unit="run", delay=2.0, leave=False, disable=None if progress else True
        ) as bar:
            while len(results) < len(jobs):
                stop.check()
                try:
                    key, result = done.next(timeout=0.2)
                except multiprocessing.TimeoutError:
                    continue
                results[key] = result
                if on_result is not None:
                    on_result(key, result)
                bar.update()
        return {key: results[key] for key in jobs}


def run_pool(jobs: dict, workers: int | None, on_stop=None, on_result=None, stop: StopToken | None = None) -> dict:
    """Run ``{key: (function, *args)}`` on a pool of worker processes; the results by key, each also
    handed to ``on_result(key, result)`` as it arrives. On Ctrl-C, SIGTERM or a failed job the queued jobs
    are dropped and the workers ended at once; then ``on_stop()`` (remove what they had half written, or
    save what is done), and the exception goes on."""
    try:
        with WorkerPool(max(1, min(workers or os.cpu_count() or 1, len(jobs)))) as pool:
            return pool.run(jobs, on_result, stop=stop)
    except BaseException:
        if on_stop is not None:
            on_stop()
        raise
