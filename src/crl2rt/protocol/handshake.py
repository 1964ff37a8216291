"""The handshake: each side announces protocol version, role and config hash; both must agree.

A role sends HELLO {protocol, role, config_hash, name, session} to each peer until it receives
the peer's HELLO or HELLO_ACK; on receiving a HELLO it answers HELLO_ACK with its own fields.
``session`` is a random 63-bit nonce drawn once per process: a HELLO numbered 1 with a nonce
the receiver has not seen is a restarted peer, one with a seen nonce a replay.
``check`` raises ``HandshakeError`` naming what differs, which both sides print before
exiting: a version or config mismatch is never silently ignored.
"""

from __future__ import annotations

import secrets

from crl2rt.errors import HandshakeError
from crl2rt.protocol import wire

ROLES = ("plant", "edge", "cloud")


def hello(role: str, config_hash: str, name: str = "", session: int | None = None,
          pacing: str | None = None) -> dict:
    """``pacing``: the plant's and the edge's (they must agree); the cloud has none."""
    if session is None:
        session = secrets.randbits(63)
    fields = {"protocol": wire.VERSION, "role": role, "config_hash": config_hash, "name": name,
              "session": session}
    if pacing is not None:
        fields["pacing"] = pacing
    return fields


MAX_SESSION = 2**63 - 1  # nonces are 63 random bits


def session_of(fields: dict) -> int | None:
    """The HELLO's session nonce, or None if it has none: an int in 0..MAX_SESSION."""
    s = fields.get("session")
    return s if type(s) is int and 0 <= s <= MAX_SESSION else None


def check(fields: dict, expected_role: str, config_hash: str, pacing: str | None = None) -> None:
    """Validate a peer's HELLO/HELLO_ACK fields (the pacing where both ends have one)."""
    version = fields.get("protocol")
    if version != wire.VERSION:
        raise HandshakeError(f"peer speaks protocol version {version!r}, this end {wire.VERSION}")
    role = fields.get("role")
    if role != expected_role:
        raise HandshakeError(f"peer is role {role!r}, expected {expected_role!r}")
    theirs = fields.get("config_hash")
    if theirs != config_hash:
        raise HandshakeError(f"peer {role} runs config {theirs!r}, this end {config_hash!r}: "
                             "start every role with the same --config, --condition, --controller "
                             "and --set")
    theirs = fields.get("pacing")
    if pacing is not None and theirs is not None and theirs != pacing:
        raise HandshakeError(f"peer {role} paces {theirs!r}, this end {pacing!r}: give the plant "
                             "and the edge the same --pacing")
