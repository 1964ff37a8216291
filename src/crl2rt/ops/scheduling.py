"""OS scheduling for the role processes: real-time priority, CPU pinning and locked memory for
the control loop, background priority for the trainer, fine timers. Used by the entry points and
the demo launcher only (the sans-IO cores never touch the OS).

``realtime(priority)``: Linux ``SCHED_FIFO`` at ``priority`` (1-99) and ``mlockall`` so that no
page fault lands in a control step. A FIFO task runs the moment its datagram arrives instead of
waiting for the CFS scheduler to preempt whatever holds the core; it needs root or
``CAP_SYS_NICE`` (``setcap cap_sys_nice,cap_ipc_lock+ep $(readlink -f $(which python))``).
The kernel's RT throttling (``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) still
leaves the rest of the machine some time, and the roles sleep between ticks unless told to spin.
``rt_layout()`` is the layout that holds the 2 kHz deadlines (``crl2rt demo --rt``).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import resource
from pathlib import Path

from crl2rt.errors import Crl2rtError

MCL_CURRENT, MCL_FUTURE = 1, 2


def realtime(priority: int) -> str:
    """Run this process under SCHED_FIFO at ``priority`` with its memory locked; a clear error
    if the OS refuses. Returns a line saying what was done (memory locking is best effort)."""
    if not 1 <= priority <= 99:
        raise Crl2rtError(f"--rt-priority must be 1-99 (Linux SCHED_FIFO), got {priority}")
    if not hasattr(os, "SCHED_FIFO"):
        raise Crl2rtError("--rt-priority needs Linux SCHED_FIFO, which this OS does not have")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except PermissionError:
        raise Crl2rtError(f"--rt-priority {priority}: SCHED_FIFO refused (needs root or "
                          "CAP_SYS_NICE); run without --rt-priority or grant the capability") from None
    # MCL_FUTURE under a finite RLIMIT_MEMLOCK would make later allocations fail: lock only
    # what is mapped now unless the limit is unlimited (or we are root, which is exempt)
    unlimited = resource.getrlimit(resource.RLIMIT_MEMLOCK)[0] == resource.RLIM_INFINITY
    flags = MCL_CURRENT | (MCL_FUTURE if unlimited or os.geteuid() == 0 else 0)
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    locked = libc.mlockall(flags) == 0
    return (f"SCHED_FIFO priority {priority}, memory "
            + ("locked" if locked else f"not locked ({os.strerror(ctypes.get_errno())})"))


def background(nice: int, idle: bool) -> None:
    """Lower this process's priority: ``nice`` added, and SCHED_IDLE if ``idle``."""
    if nice and hasattr(os, "nice"):
        os.nice(nice)
    if idle and hasattr(os, "SCHED_IDLE"):
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))


PR_SET_TIMERSLACK = 29


def fine_timers() -> bool:
    """Timer slack 1 ns (Linux ``prctl``; the default 50 µs would land every wake-up of a sleeping
    real-time loop up to 50 µs late). No privilege needed; False where the OS has no such call."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        return libc.prctl(PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def cpu_list(text: str) -> set[int]:
    """Parse ``0``, ``0,2`` or ``1-3`` into a set of CPU numbers (an argparse type)."""
    import argparse

    cpus: set[int] = set()
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            cpus.update(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(f"CPU list {text!r}: expected e.g. 1 or 0,2-3") from None
    if not cpus or min(cpus) < 0:
        raise argparse.ArgumentTypeError(f"CPU list {text!r}: expected e.g. 1 or 0,2-3")
    return cpus


def pin(cpus: set[int]) -> None:
    """Pin this process to ``cpus``; a clear error naming the CPUs this machine has."""
    if not hasattr(os, "sched_setaffinity"):
        raise Crl2rtError("--cpus needs Linux sched_setaffinity, which this OS does not have")
    try:
        os.sched_setaffinity(0, cpus)
    except OSError:
        have = sorted(os.sched_getaffinity(0))
        raise Crl2rtError(f"--cpus {sorted(cpus)}: not available; this process may use CPUs "
                          f"{have}") from None


CAP_SYS_NICE = 23


def can_realtime() -> bool:
    """Whether this process may use SCHED_FIFO (Linux: CAP_SYS_NICE in its effective set)."""
    if not hasattr(os, "SCHED_FIFO"):
        return False
    try:
        status = Path("/proc/self/status").read_text()
    except OSError:
        return os.geteuid() == 0
    for line in status.splitlines():
        if line.startswith("CapEff:"):
            return bool(int(line.split()[1], 16) >> CAP_SYS_NICE & 1)
    return os.geteuid() == 0


PLANT_PRIORITY, EDGE_PRIORITY = 50, 60


def rt_layout() -> dict[str, tuple[str, ...]]:
    """Role arguments of the real-time layout on this machine: the control loop (plant and edge)
    pinned together on the last CPU under SCHED_FIFO, the edge above the plant so a SENSOR
    preempts whatever the plant does next, and the cloud on the other CPUs. Measured on the
    2-core VM (docs/protocol.md): each part alone does not hold the deadlines."""
    cpus = sorted(os.sched_getaffinity(0))
    control, rest = cpus[-1], cpus[:-1] or cpus
    pin = ("--cpus", str(control))
    return {"plant": (*pin, "--rt-priority", str(PLANT_PRIORITY)),
            "edge": (*pin, "--rt-priority", str(EDGE_PRIORITY)),
            "cloud": ("--cpus", ",".join(map(str, rest)))}


def describe() -> dict:
    """This process's policy, priority, niceness and CPUs, for the role reports."""
    if not hasattr(os, "sched_getscheduler"):
        return {}
    names = {getattr(os, f"SCHED_{n.upper()}"): n for n in ("other", "fifo", "rr", "batch", "idle")
             if hasattr(os, f"SCHED_{n.upper()}")}
    return {"policy": names.get(os.sched_getscheduler(0), "unknown"),
            "priority": os.sched_getparam(0).sched_priority, "nice": os.nice(0),
            "cpus": sorted(os.sched_getaffinity(0))}


def rss_kb() -> int | None:
    """This process's resident set size in KiB (Linux /proc), or None where unknown."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * os.sysconf("SC_PAGE_SIZE") // 1024
