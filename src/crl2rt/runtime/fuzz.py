"""``crl2rt fuzz``: hostile datagrams at a live role, which must survive and count every one.

Starts one role as a subprocess and plays its peer from the peer's address (so datagrams pass
the address check and reach the decoders): a real handshake first, then ``count`` datagrams,
each a seeded mutation of a valid one (bit flips, truncation, extension, random bytes, a valid
header over a garbage payload, forged lengths and types), interleaved with valid SENSORs
(edge) or ACTIONs (plant) to check the role still answers. Then BYE. The role must exit 0 and
its report must account for what arrived.
"""

from __future__ import annotations

import json
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.config import load_config
from crl2rt.protocol import handshake, messages, wire
from crl2rt.protocol.link import Sender
from crl2rt.runtime.demo import free_ports

PEER_OF = {"edge": "plant", "plant": "edge", "cloud": "edge"}


def _valid(role: str, tx: Sender, k: int, now: float) -> bytes:
    if role == "edge":
        return tx.frame(wire.MsgType.SENSOR, messages.encode_sensor(k, k * 5e-4, (0.0,) * 4), now)
    if role == "plant":
        return tx.frame(wire.MsgType.ACTION, messages.encode_action(k, 0, 0, 0, (0.0,) * 4), now)
    rows = np.zeros(4, dtype=messages.row_dtype(80))
    rows["step"] = np.arange(4) + 4 * k
    return tx.frame(wire.MsgType.TRANSITIONS, messages.encode_transitions(rows), now)


def mutate(data: bytes, rng: np.random.Generator, tx: Sender) -> bytes:
    kind = int(rng.integers(0, 7))
    buf = bytearray(data)
    if kind == 0:  # bit flips
        for _ in range(int(rng.integers(1, 8))):
            i = int(rng.integers(0, 8 * len(buf)))
            buf[i // 8] ^= 1 << (i % 8)
    elif kind == 1:  # truncation
        buf = buf[: int(rng.integers(0, len(buf)))]
    elif kind == 2:  # extension, up to oversize
        buf += rng.bytes(int(rng.integers(1, 1600)))
    elif kind == 3:  # random bytes
        buf = bytearray(rng.bytes(int(rng.integers(0, 1600))))
    elif kind == 4:  # a valid frame around a garbage payload, random type
        t = int(rng.choice([int(m) for m in wire.MsgType]))
        buf = bytearray(tx.frame(t, rng.bytes(int(rng.integers(0, 400))), 0.0))
    elif kind == 5:  # forged length field
        struct.pack_into("<I", buf, 24, int(rng.integers(0, 2**32)))
    else:  # valid frame, NaN/inf/huge values in the payload (CRC recomputed)
        payload = bytes(buf[wire.HEADER_SIZE:])
        arr = bytearray(payload)
        for _ in range(4):
            if len(arr) >= 8:
                j = int(rng.integers(0, len(arr) - 7))
                arr[j : j + 8] = struct.pack("<d", float(rng.choice([np.nan, np.inf, -1e300, 7.0])))
        buf = bytearray(tx.frame(data[5], bytes(arr), 0.0))
    return bytes(buf)


def run(role: str = "edge", count: int = 100_000, seed: int = 0,
        pause_s: float = 0.006) -> dict[str, Any]:
    cfg = load_config(condition="load1-60hz")
    peer = PEER_OF[role]
    p_role, p_peer = free_ports(2)
    with tempfile.TemporaryDirectory() as tmp:
        report_path = Path(tmp) / "report.json"
        argv = [sys.executable, "-m", "crl2rt.cli.roles", role, "--bind", f"127.0.0.1:{p_role}",
                f"--{peer}", f"127.0.0.1:{p_peer}", "--report", str(report_path)]
        if role == "edge":
            argv += ["--no-cloud"]
        if role == "plant":
            argv += ["--resend-ms", "1000"]
        proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", p_peer))
        sock.settimeout(0.2)
        target = ("127.0.0.1", p_role)
        tx = Sender()
        hello = messages.encode_cold(handshake.hello(peer, cfg.hash()))
        deadline = time.monotonic() + 120
        ready = False
        while not ready and time.monotonic() < deadline:  # handshake (the role may still import)
            sock.sendto(tx.frame(wire.MsgType.HELLO, hello, time.monotonic()), target)
            try:
                data, _ = sock.recvfrom(2048)
                ready = wire.decode(data)[0].msg_type in (wire.MsgType.HELLO, wire.MsgType.HELLO_ACK)
            except (TimeoutError, OSError):
                continue
        if not ready:
            proc.kill()
            raise RuntimeError(f"crl2rt-{role} did not handshake: {proc.stderr.read()}")
        rng = np.random.default_rng(seed)
        sock.setblocking(False)
        answers = 0
        t0 = time.monotonic()
        for i in range(count):
            good = _valid(role, tx, i, time.monotonic())
            sock.sendto(good if i % 50 == 0 else mutate(good, rng, tx), target)
            if i % 64 == 0:
                time.sleep(pause_s)  # let the role drain its socket buffer (else the kernel drops)
                try:
                    while True:
                        sock.recvfrom(2048)
                        answers += 1
                except (BlockingIOError, OSError):
                    pass
        elapsed = time.monotonic() - t0
        time.sleep(0.2)
        sock.sendto(tx.frame(wire.MsgType.BYE, messages.encode_cold({"reason": "fuzz"}), 0.0), target)
        try:
            code = proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.send_signal(2)
            code = proc.wait(30)
        err = proc.stderr.read()
        report = json.loads(report_path.read_text()) if report_path.exists() else {}
        sock.close()
    link = report.get("links", {}).get(peer, {})
    return {"role": role, "sent": count + 1, "seconds": elapsed, "exit_code": code,
            "answers": answers, "received": link.get("received"), "rejected": link.get("rejected"),
            "rejected_by_reason": link.get("rejected_by_reason"), "lost": link.get("lost"),
            "oversize": report.get("oversize"), "unknown_peer": report.get("unknown_peer"),
            "edge_counters": report.get("edge", {}).get("counters"),
            "accounted": (link.get("received", 0) + link.get("rejected", 0)
                          + report.get("oversize", 0)),
            "stderr_tail": err.strip().splitlines()[-3:]}
