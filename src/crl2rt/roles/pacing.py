"""The pacings a plant and an edge agree on (the handshake compares them).

sync: the plant waits for each ACTION, and the edge holds the ACTION of a reading that closed a
TRANSITIONS batch until the cloud has answered that batch: every role's input sequence is fixed
by the seed. lockstep: the plant waits for each ACTION. realtime: a 2000 Hz clock, zero-order
hold on a late ACTION (real hardware).
"""

PACINGS = ("sync", "lockstep", "realtime")


def check_pacing(pacing: str) -> str:
    if pacing not in PACINGS:
        raise ValueError(f"pacing must be one of {', '.join(PACINGS)}, got {pacing!r}")
    return pacing
