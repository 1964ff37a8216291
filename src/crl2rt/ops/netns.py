"""Three hosts for real on one machine: the roles in three Linux network namespaces joined by
veth pairs (iproute2), with ``tc netem`` loss and delay on the links where the kernel has it.

Topology (addresses from 10.77.0.0/16)::

    crl2rt-plant 10.77.1.1 ==veth== 10.77.1.2 crl2rt-edge 10.77.2.2 ==veth== 10.77.2.1 crl2rt-cloud

Every datagram crosses a real interface, so the roles bind non-loopback addresses and run
with an HMAC key. ``Topology`` creates and removes it (root needed); ``impairments`` puts
netem on both ends of each veth, or reports why it cannot (this Firecracker kernel has no
sch_netem: ``Specified qdisc kind is unknown``), in which case ``run_netns_demo`` applies the
same loss and delay with the roles' own fault injection and says so.
"""

from __future__ import annotations

import secrets
import subprocess
import tempfile
from pathlib import Path
from typing import Any

PREFIX = "crl2rt"
LINKS = (("plant", "edge", "10.77.1"), ("cloud", "edge", "10.77.2"))  # first end gets .1
PORTS = {"plant": 9100, "edge": 9101, "cloud": 9102}


class NetnsUnavailable(RuntimeError):
    """The kernel or the user may not create namespaces here (the reason is the message)."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


class Topology:
    def __init__(self, tag: str | None = None) -> None:
        self.tag = tag or secrets.token_hex(2)
        self.ns = {r: f"{PREFIX}-{self.tag}-{r}" for r in ("plant", "edge", "cloud")}
        self.addresses: dict[str, str] = {}
        self.netem: str | None = None  # None: applied; else why not

    def __enter__(self) -> Topology:
        try:
            for ns in self.ns.values():
                _ip("netns", "add", ns)
                _ip("-n", ns, "link", "set", "lo", "up")
            for i, (a, b, net) in enumerate(LINKS):
                va, vb = f"c2r{self.tag}{i}a", f"c2r{self.tag}{i}b"
                _ip("link", "add", va, "netns", self.ns[a], "type", "veth", "peer", "name", vb,
                    "netns", self.ns[b])
                for dev, ns, host in ((va, self.ns[a], 1), (vb, self.ns[b], 2)):
                    _ip("-n", ns, "addr", "add", f"{net}.{host}/24", "dev", dev)
                    _ip("-n", ns, "link", "set", dev, "up")
        except (subprocess.CalledProcessError, FileNotFoundError) as exc:
            self.__exit__(None, None, None)
            why = getattr(exc, "stderr", "") or str(exc)
            raise NetnsUnavailable(f"cannot build the namespaces: {why.strip()}") from None
        # the plant and the cloud know the edge by its address on their link
        self.addresses = {"plant": f"10.77.1.1:{PORTS['plant']}", "cloud": f"10.77.2.1:{PORTS['cloud']}",
                          "edge_for_plant": f"10.77.1.2:{PORTS['edge']}",
                          "edge_for_cloud": f"10.77.2.2:{PORTS['edge']}"}
        return self

    def impair(self, loss: float, delay_ms: float) -> str | None:
        """netem on every veth end; None if applied, else the kernel's reason."""
        for i, (a, b, _net) in enumerate(LINKS):
            for dev, ns in ((f"c2r{self.tag}{i}a", self.ns[a]), (f"c2r{self.tag}{i}b", self.ns[b])):
                r = subprocess.run(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", dev,
                                    "root", "netem", "loss", f"{100 * loss:g}%", "delay",
                                    f"{delay_ms:g}ms"], capture_output=True, text=True)
                if r.returncode != 0:
                    self.netem = (r.stderr or r.stdout).strip() or f"tc exit {r.returncode}"
                    return self.netem
        self.netem = None
        return None

    def prefix(self, role: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns[role]]

    def __exit__(self, *exc) -> None:
        for ns in self.ns.values():  # deleting a namespace removes its veth ends too
            _ip("netns", "del", ns, check=False)


def run_netns_demo(steps: int, run_dir: Path, loss: float = 0.0, delay_ms: float = 0.0,
                   condition: str = "load1-60hz", progress=None) -> dict[str, Any]:
    """The demo across three namespaces; the report says how the impairment was applied."""
    from crl2rt.ops.demo import run_demo

    run_dir.mkdir(parents=True, exist_ok=True)
    with Topology() as topo, tempfile.TemporaryDirectory() as tmp:
        key = Path(tmp) / "key"
        key.write_text(secrets.token_hex(32))
        why = topo.impair(loss, delay_ms) if (loss or delay_ms) else None
        faults = None
        if why is not None:  # no netem here: the same impairment inside the roles
            faults = f"loss={loss:g},delay_ms={delay_ms:g}"
        a = topo.addresses
        hosts = {"plant": (topo.prefix("plant"), a["plant"]),
                 "edge": (topo.prefix("edge"), f"0.0.0.0:{PORTS['edge']}"),
                 "cloud": (topo.prefix("cloud"), a["cloud"])}
        report = run_demo(steps, run_dir, condition, pacing="lockstep", faults=faults,
                          progress=progress, hosts=hosts,
                          common_args=("--key-file", str(key)),
                          plant_args=("--edge", a["edge_for_plant"]),
                          cloud_args=("--edge", a["edge_for_cloud"]),
                          edge_args=("--plant", a["plant"], "--cloud", a["cloud"]))
    report["netns"] = {"namespaces": list(topo.ns.values()), "loss": loss, "delay_ms": delay_ms,
                       "impairment": "netem" if why is None and (loss or delay_ms) else
                       "none" if not (loss or delay_ms) else f"role fault injection (netem: {why})"}
    return report
