"""A spawn-context process pool that Ctrl-C stops at once: the workers ignore SIGINT, the parent
terminates the pool on any exception (KeyboardInterrupt included) and closes it otherwise."""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Iterator
from contextlib import contextmanager


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def interruptible_pool(workers: int, **kwargs) -> Iterator[multiprocessing.pool.Pool]:
    pool = multiprocessing.get_context("spawn").Pool(workers, initializer=_ignore_sigint, **kwargs)
    try:
        yield pool
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
