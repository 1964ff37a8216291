"""``crl2rt-plant``, ``crl2rt-edge``, ``crl2rt-cloud``: one role each, on three hosts or one.

Each: parse, load the config (the same on every host: the handshake compares its hash),
bind, handshake with its peers, run until done or SIGINT/SIGTERM, then print a final
counters line to stderr and (``--report``) write the JSON report. ``--status`` prints a JSON
status line to stdout every second (what ``crl2rt demo`` reads). Logging is configured here.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import time
from pathlib import Path

from crl2rt.cli.args import overrides, positive
from crl2rt.errors import Crl2rtError
from crl2rt.paper import CONDITIONS, CONTROLLERS
from crl2rt.runtime import scheduling

log = logging.getLogger("crl2rt")


def _address(text: str):
    from crl2rt.protocol.udp import parse_address

    try:
        return parse_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _parser(role: str, peers: list[str], default_port: int) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"crl2rt-{role}", description=f"The CRL2RT {role} role.")
    p.add_argument("--condition", choices=CONDITIONS, default="load1-60hz",
                   help="operating condition (default load1-60hz; the same on every role)")
    p.add_argument("--controller", choices=CONTROLLERS, default=None,
                   help="classical controller in the loop (default: edge.controller from the "
                   "config; the same on every role: the cloud's learner follows it)")
    p.add_argument("--config", default=None, help="YAML config (default: the shipped default)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value (the same on every role)")
    p.add_argument("--bind", type=_address, default=("127.0.0.1", default_port),
                   help=f"HOST:PORT to listen on (default 127.0.0.1:{default_port}; another "
                   "address needs a key or --insecure)")
    for peer, port in zip(peers, ({"plant": 9100, "edge": 9101, "cloud": 9102}[q] for q in peers),
                          strict=True):
        p.add_argument(f"--{peer}", type=_address, default=("127.0.0.1", port),
                       help=f"the {peer} role's HOST:PORT (default 127.0.0.1:{port})")
    p.add_argument("--key-file", type=Path, default=None,
                   help="shared secret: datagrams carry an HMAC-SHA256 tag (same key everywhere; "
                   "or set CRL2RT_KEY); never logged")
    p.add_argument("--insecure", action="store_true",
                   help="allow a non-loopback --bind without a key (datagrams unauthenticated)")
    p.add_argument("--faults", default=None, metavar="SPEC",
                   help="inject faults on received datagrams, e.g. loss=0.1,dup=0.05,reorder=0.05,"
                   "corrupt=0.01 (names: loss dup reorder corrupt truncate oversize delay_ms "
                   "jitter_ms reorder_ms)")
    p.add_argument("--fault-seed", type=int, default=0, help="seed of the fault injection")
    p.add_argument("--cpus", type=scheduling.cpu_list, default=None, metavar="LIST",
                   help="pin the process to these CPUs, e.g. 1 or 0,2-3 (Linux; default: any)")
    p.add_argument("--report", type=Path, default=None, help="write the final JSON report here")
    p.add_argument("--status", action="store_true", help="JSON status lines on stdout, 1/s")
    p.add_argument("--log-level", default="WARNING", help="logging level (default WARNING)")
    return p


def role_config(args: argparse.Namespace):
    """The run's config from a role's arguments; its hash is what the handshake compares."""
    from crl2rt.config import load_config

    cfg = load_config(args.config, args.condition, overrides(args.set))
    return cfg.for_controller(args.controller) if args.controller else cfg


def _run(role: str, args: argparse.Namespace, make) -> int:
    logging.basicConfig(level=args.log_level.upper(), format=f"crl2rt-{role} %(levelname)s %(message)s")
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(True))
    try:
        from crl2rt.runtime.peers import Peers

        cfg = role_config(args)
        key = args.key_file.read_bytes().strip() if args.key_file else None
        if key is None and os.environ.get("CRL2RT_KEY"):
            key = os.environ["CRL2RT_KEY"].encode()
        if key is not None and len(key) < 16:
            raise Crl2rtError("the HMAC key must be at least 16 bytes")
        if key is None and not args.bind[0].startswith("127.") and not args.insecure:
            raise Crl2rtError(f"binding {args.bind[0]} without a key would accept unauthenticated "
                              "datagrams from the network: give --key-file (or CRL2RT_KEY), "
                              "bind 127.0.0.1, or pass --insecure")
        peers = {name: getattr(args, name) for name in ("plant", "edge", "cloud")
                 if hasattr(args, name) and getattr(args, name) is not None}
        from crl2rt.protocol.faults import FaultSpec

        faults = FaultSpec.parse(args.faults) if args.faults else None
        net = Peers(role, cfg.hash(), args.bind, peers, key, faults, args.fault_seed)
        if args.cpus is not None:
            scheduling.pin(args.cpus)
        worker = make(cfg, net)
        if getattr(args, "rt_priority", None):
            log.info("crl2rt-%s: %s", role, scheduling.realtime(args.rt_priority))
    except (Crl2rtError, OSError) as exc:
        print(f"crl2rt-{role}: error: {exc}", file=sys.stderr)
        return 2

    seq = [0]

    def status(s: dict) -> None:
        if args.status:
            seq[0] += 1
            print(json.dumps({**s, "status_seq": seq[0], "rss_kb": scheduling.rss_kb()}), flush=True)

    code = 0
    try:
        worker.run(time.monotonic, lambda: bool(stopping), status)
    except Crl2rtError as exc:  # a handshake mismatch, a bad config
        print(f"crl2rt-{role}: error: {exc}", file=sys.stderr)
        code = 2
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # stopping now: a late signal must not kill
            signal.signal(sig, signal.SIG_IGN)        # the report, the log or the checkpoint
        time.sleep(0.05)  # let the peers' last datagrams land, then count them
        net.drain()
        report = {**worker.report(), "scheduling": scheduling.describe()}
        net.close()
        if args.report:
            args.report.parent.mkdir(parents=True, exist_ok=True)
            args.report.write_text(json.dumps(report, indent=2) + "\n")
        finish = getattr(worker, "finish", None)
        if finish:
            finish()
        links = ", ".join(f"{r}: sent {c['sent']} recv {c['received']} rej {c['rejected']}"
                          for r, c in report["links"].items())
        print(f"crl2rt-{role}: stopped; {links}", file=sys.stderr)
    return code


def plant_main(argv: list[str] | None = None) -> int:
    p = _parser("plant", ["edge"], 9100)
    p.add_argument("--pacing", choices=("lockstep", "realtime"), default="lockstep",
                   help="lockstep: one step per ACTION; realtime: 2000 Hz wall clock")
    p.add_argument("--steps", type=positive(int), default=None, help="stop after this many steps")
    p.add_argument("--resend-ms", type=positive(float), default=2.0,
                   help="lockstep: re-send the SENSOR after this long without an ACTION (default 2)")
    p.add_argument("--spin-us", type=float, default=0.0,
                   help="realtime: busy-wait this many µs before each tick instead of sleeping")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="run the loop under Linux SCHED_FIFO at priority N (1-99) with memory "
                   "locked: deadlines held on a busy host (needs root or CAP_SYS_NICE)")
    args = p.parse_args(argv)
    scheduling.fine_timers()

    def make(cfg, net):
        from crl2rt.runtime.plant_role import PlantRole

        return PlantRole(cfg, net, args.pacing, args.steps, resend_s=args.resend_ms * 1e-3,
                         spin_s=args.spin_us * 1e-6)
    return _run("plant", args, make)


def edge_main(argv: list[str] | None = None) -> int:
    p = _parser("edge", ["plant", "cloud"], 9101)
    p.add_argument("--classical-only", action="store_true", help="never run the actor")
    p.add_argument("--no-cloud", action="store_true", help="run without a cloud (classical only)")
    p.add_argument("--log", type=Path, default=None, help="write per-step cost/source/version (.npz)")
    p.add_argument("--cloud-timeout-ms", type=positive(float), default=40.0,
                   help="cloud silent this long: classical only until heard again (default 40)")
    p.add_argument("--weights-max-age-s", type=float, default=10.0,
                   help="installed weights older than this with none newer in: classical only "
                   "until fresh ones arrive (default 10; 0 = off)")
    p.add_argument("--spin", action="store_true",
                   help="busy-poll the socket instead of sleeping: lowest latency, one core fully used")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="run the loop under Linux SCHED_FIFO at priority N (1-99) with memory "
                   "locked: deadlines held on a busy host (needs root or CAP_SYS_NICE)")
    args = p.parse_args(argv)
    scheduling.fine_timers()
    if args.no_cloud:
        args.cloud = None
        args.classical_only = True

    class Worker:
        def __init__(self, cfg, net):
            from crl2rt.runtime.edge_role import EdgeRole

            self.role = EdgeRole(cfg, net, classical_only=args.classical_only,
                                 cloud_timeout_s=args.cloud_timeout_ms * 1e-3, spin=args.spin,
                                 weights_max_age_s=args.weights_max_age_s)
            self.run, self.report = self.role.run, self.role.report

        def finish(self):
            if args.log:
                args.log.parent.mkdir(parents=True, exist_ok=True)
                self.role.save_log(args.log)
    return _run("edge", args, Worker)


def cloud_main(argv: list[str] | None = None) -> int:
    p = _parser("cloud", ["edge"], 9102)
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default=None,
                   help="learner device (default: learner.device from the config)")
    p.add_argument("--chunk-size", type=positive(int), default=1024,
                   help="weight chunk payload bytes (default 1024, under a 1500-byte MTU)")
    p.add_argument("--checkpoint", type=Path, default=None, help="save the learner here at exit")
    p.add_argument("--checkpoint-every-s", type=float, default=0.0,
                   help="also save it this often while running (default 0: only at exit)")
    p.add_argument("--resume", type=Path, default=None, help="resume the learner from a checkpoint")
    p.add_argument("--nice", type=int, default=10,
                   help="niceness added to the trainer (default 10: on a shared host the control "
                   "loop comes first; 0 on a dedicated cloud host)")
    p.add_argument("--sched", choices=("idle", "normal"), default="normal",
                   help="idle: run only when the CPU has nothing else to do (Linux SCHED_IDLE; "
                   "starves on a busy host); default normal")
    args = p.parse_args(argv)
    scheduling.background(args.nice, args.sched == "idle")
    if args.chunk_size > 1380:
        p.error(f"--chunk-size {args.chunk_size} does not fit one datagram; at most 1380")

    class Worker:
        def __init__(self, cfg, net):
            from crl2rt.runtime.cloud_role import CloudRole

            self.role = CloudRole(cfg, net, args.device, args.chunk_size,
                                  checkpoint=args.checkpoint,
                                  checkpoint_every_s=args.checkpoint_every_s)
            if args.resume:
                from crl2rt.cloud import checkpoint

                checkpoint.load(self.role.learner, args.resume)
            self.run, self.report = self.role.run, self.role.report

        def finish(self):
            if args.checkpoint:
                from crl2rt.cloud import checkpoint

                checkpoint.save(self.role.learner, args.checkpoint)
    return _run("cloud", args, Worker)


if __name__ == "__main__":
    sys.exit({"plant": plant_main, "edge": edge_main, "cloud": cloud_main}[sys.argv.pop(1)]())
