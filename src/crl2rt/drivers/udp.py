"""The UDP driver: one role core in its own process, over ``protocol/udp.py``, on a real clock.

``serve`` is the loop of ``crl2rt-plant``, ``crl2rt-edge`` and ``crl2rt-cloud`` alike: it reads
the waiting datagrams into the core (at most ``MAX_RECV_BATCH`` a pass, so that a cloud that
handles rows slower than they come still trains and reports), fires the core's timer when it
falls due, runs the cloud's owed updates in slices of ``slice_s`` between polls (so the trainer
never starves the link), sends what the core queued, and sleeps on the socket until the next datagram or timer
(the last ``spin_s`` before a timer spun, not slept; ``busy`` never sleeps). For the edge it
also times each reading's path, from the bytes in hand to its datagrams sent. It ends when the
core has finished (done, the peer's BYE, or a failure) or ``stop()`` says so; ``drain`` then
counts what is still queued. The clock is read here and nowhere in the cores.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

STATUS_EVERY_S = 1.0
MAX_SLEEP_S = 0.01
MAX_RECV_BATCH = 64  # datagrams read per pass before the timers, the trainer and the status


def _send(core, endpoint) -> None:
    for data, address in core.links.take_datagrams():
        endpoint.send(data, address)


def serve(core, endpoint, clock: Callable[[], float], stop: Callable[[], bool], *,
          on_status: Callable[[dict], None] | None = None, slice_s: float = 0.005,
          spin_s: float = 0.0, busy: bool = False, hygiene=None) -> None:
    """Drive ``core`` until it finishes or ``stop()``; ``hygiene``: a context for the loop."""
    clock_ns = time.perf_counter_ns
    timed = getattr(core, "record_path", None)  # the edge: time each reading's path
    plant = core.links.links["plant"].address if timed and "plant" in core.links.links else None
    trains = hasattr(core, "train")
    last_status = -float("inf")
    core.handle_timer(clock())
    _send(core, endpoint)
    with hygiene if hygiene is not None else contextlib.nullcontext():
        while not core.finished:
            if stop():
                core.stop(clock())
                _send(core, endpoint)
                break
            for _ in range(MAX_RECV_BATCH):
                if (got := endpoint.recv()) is None:
                    break
                data, address = got
                t0 = clock_ns()
                core.receive_datagram(data, address, clock())
                t1 = clock_ns()
                _send(core, endpoint)
                if address == plant:
                    timed(t0, t1, clock_ns())
            timer = core.get_timer()
            if timer is not None and clock() >= timer:
                core.handle_timer(clock())
                _send(core, endpoint)
                timer = core.get_timer()
            if trains and core.training_due:
                end = clock() + slice_s
                while core.training_due and clock() < end:
                    core.train(1, clock())
                    if core.links.outbox:  # weights or an answer: out now, not after the slice
                        _send(core, endpoint)
            now = clock()
            if on_status is not None and now - last_status >= STATUS_EVERY_S:
                last_status = now
                on_status(core.status(now))
            if busy or (trains and core.training_due):
                continue
            wait = MAX_SLEEP_S if timer is None else min(MAX_SLEEP_S, timer - now)
            if wait > spin_s:
                endpoint.wait(wait - spin_s)


def drain(core, endpoint, settle_s: float = 0.05) -> int:
    """At shutdown: let the peers' last datagrams land, then count them (not acted on)."""
    time.sleep(settle_s)
    n = 0
    while (got := endpoint.recv()) is not None:
        core.links.drain(*got)
        n += 1
    return n
