"""The only module that touches sockets: a non-blocking UDP endpoint with a preallocated buffer.

``recv`` reads one datagram into a buffer one byte larger than the largest valid datagram, so
an oversize datagram is detected (and counted) instead of silently truncated; it returns a
memoryview valid until the next ``recv``. ``wait`` blocks up to a timeout for readability.
"""

from __future__ import annotations

import select
import socket

from crl2rt.protocol.wire import MAX_DATAGRAM

Address = tuple[str, int]


def parse_address(text: str) -> Address:
    """'host:port' -> (host, port), with a clear error for anything else."""
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"expected HOST:PORT (e.g. 127.0.0.1:9000), got {text!r}")
    return host, int(port)


class UdpEndpoint:
    def __init__(self, bind: Address) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.address: Address = self.sock.getsockname()
        self._buffer = bytearray(MAX_DATAGRAM + 1)
        self._view = memoryview(self._buffer)
        self.oversize = 0
        self.send_errors = 0

    def send(self, data: bytes, peer: Address) -> bool:
        try:
            self.sock.sendto(data, peer)
            return True
        except (BlockingIOError, ConnectionRefusedError, OSError):
            self.send_errors += 1  # counted; UDP is lossy by contract
            return False

    def recv(self) -> tuple[memoryview, Address] | None:
        """One datagram (a view into the buffer) and its sender, or None if none is waiting."""
        while True:
            try:
                n, peer = self.sock.recvfrom_into(self._buffer)
            except (BlockingIOError, InterruptedError):
                return None
            except ConnectionRefusedError:  # ICMP from an earlier send; not a datagram
                continue
            if n > MAX_DATAGRAM:
                self.oversize += 1
                continue
            return self._view[:n], peer

    def wait(self, timeout: float) -> bool:
        """True when a datagram is waiting (blocks up to ``timeout`` seconds)."""
        readable, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
        return bool(readable)

    def close(self) -> None:
        self.sock.close()
