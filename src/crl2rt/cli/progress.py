"""The one progress bar of the commands: tqdm on stderr, redrawn at most every 0.1 s on a
terminal and every 10 s elsewhere (a log file gets a few lines, not a redraw per update)."""

from __future__ import annotations

import sys


def progress_bar(total: int, desc: str, unit: str = "step", disable: bool = False, **kwargs):
    from tqdm import tqdm

    interval = 0.1 if sys.stderr.isatty() else 10.0
    return tqdm(total=total, desc=desc, unit=unit, disable=disable, file=sys.stderr,
                mininterval=interval, maxinterval=max(10.0, interval), **kwargs)
