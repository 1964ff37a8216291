"""An in-memory datagram network with the UdpEndpoint interface: no ports, no sleeps."""

from __future__ import annotations

from collections import deque


class MemoryNetwork:
    def __init__(self) -> None:
        self.queues: dict[tuple[str, int], deque] = {}

    def endpoint(self, address: tuple[str, int]) -> MemoryEndpoint:
        self.queues[address] = deque()
        return MemoryEndpoint(self, address)


class MemoryEndpoint:
    def __init__(self, net: MemoryNetwork, address: tuple[str, int]) -> None:
        self.net, self.address = net, address
        self.oversize = self.send_errors = 0

    def send(self, data: bytes, peer) -> bool:
        queue = self.net.queues.get(tuple(peer))
        if queue is None:
            self.send_errors += 1
            return False
        queue.append((bytes(data), self.address))
        return True

    def recv(self):
        queue = self.net.queues[self.address]
        if not queue:
            return None
        data, peer = queue.popleft()
        return memoryview(data), peer

    def wait(self, timeout: float) -> bool:
        return bool(self.net.queues[self.address])

    def close(self) -> None:
        pass
