"""The process pool of the verbs that run work in parallel on one machine (``study demos
workers=N``, ``study main``'s participants).

Its workers are started by a fork server (``multiprocessing``'s ``forkserver``), not forked from
the calling process: a process that has rendered (a GL driver's threads), trained (torch's) or
holds other threads can leave a lock held in a forked child, which then hangs. Each worker
leaves at once without a traceback on Ctrl-C, which reaches every process of the terminal's
foreground group, so the one line comes from the main process.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
from concurrent.futures import ProcessPoolExecutor


def _leave_quietly_on_sigint() -> None:
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        return            # a background job: Ctrl-C is not ours
    signal.signal(signal.SIGINT, lambda signum, frame: os._exit(128 + signum))


def process_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes started by a fork server.

    Parameters
    ----------
    workers : int
        The number of worker processes, at least 1.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    return ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("forkserver"),
                               initializer=_leave_quietly_on_sigint)
