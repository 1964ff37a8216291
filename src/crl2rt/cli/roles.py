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

from crl2rt.cli.args import add_set_option, overrides, positive
from crl2rt.errors import Crl2rtError
from crl2rt.ops import scheduling
from crl2rt.paper import CONDITIONS, CONTROLLERS

log = logging.getLogger("crl2rt")
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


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
    p.add_argument("--seed", type=int, default=None,
                   help="seed (default: seed from the config; the same on every role)")
    add_set_option(p, "override a config value (the same on every role)")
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
    p.add_argument("--json", action="store_true", help="print the final report as JSON on stdout")
    p.add_argument("--log-level", default="WARNING", type=str.upper, choices=LOG_LEVELS,
                   help="logging level (default WARNING)")
    return p


def role_config(args: argparse.Namespace):
    """The run's config from a role's arguments; its hash is what the handshake compares."""
    from crl2rt.config import load_config

    cfg = load_config(args.config, condition=args.condition, overrides=overrides(args.set))
    if args.seed is not None:
        cfg = cfg.replace(seed=args.seed)
    return cfg.for_controller(args.controller) if args.controller else cfg


PACING_HELP = ("sync: the plant waits for each ACTION and the edge holds the ACTION that closes "
               "a TRANSITIONS batch until the cloud has trained on it (deterministic, trainer-"
               "paced); lockstep: the plant waits for each ACTION; realtime: a 2000 Hz wall "
               "clock (real hardware). The plant and the edge must agree (default lockstep)")


def _pacing_args(p: argparse.ArgumentParser) -> None:
    from crl2rt.roles.pacing import PACINGS

    p.add_argument("--pacing", choices=PACINGS, default="lockstep", help=PACING_HELP)
    p.add_argument("--peer-timeout-s", type=positive(float), default=10.0,
                   help="lockstep and sync: end with an error (exit 1) when the peer has been "
                   "silent this long (default 10)")
    p.add_argument("--rt-priority", type=int, default=None, metavar="N",
                   help="run the loop under Linux SCHED_FIFO at priority N (1-99) with memory "
                   "locked: deadlines held on a busy host (needs root or CAP_SYS_NICE)")


def _key(args: argparse.Namespace) -> bytes | None:
    key, source = None, None
    if args.key_file:
        try:
            key, source = args.key_file.read_bytes().strip(), f"--key-file {args.key_file}"
        except OSError as exc:
            raise Crl2rtError(f"--key-file {args.key_file}: {exc.strerror}") from None
    elif os.environ.get("CRL2RT_KEY"):
        key, source = os.environ["CRL2RT_KEY"].encode(), "CRL2RT_KEY"
    if key is not None and len(key) < 16:
        raise Crl2rtError(f"the HMAC key from {source} is {len(key)} bytes; it must be at least 16 "
                          "(e.g. head -c 32 /dev/urandom | base64 > crl2rt.key)")
    if key is None and not args.bind[0].startswith("127.") and not args.insecure:
        raise Crl2rtError(f"binding {args.bind[0]} without a key would accept unauthenticated "
                          "datagrams from the network: give --key-file (or CRL2RT_KEY), "
                          "bind 127.0.0.1, or pass --insecure")
    return key


def _run(role: str, args: argparse.Namespace, make, finish=None, hygiene=None,
         on_tick=None) -> int:
    """Set up (errors: exit 2), serve the core until done or SIGINT/SIGTERM, report."""
    logging.basicConfig(level=args.log_level,
                        format=f"%(asctime)s crl2rt-{role} %(levelname)s %(message)s")
    stopping = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stopping.append(True))
    try:
        from crl2rt.protocol.faults import FaultSpec
        from crl2rt.protocol.udp import UdpEndpoint
        from crl2rt.roles.links import Links

        cfg = role_config(args)
        peers = {name: getattr(args, name) for name in ("plant", "edge", "cloud")
                 if hasattr(args, name) and getattr(args, name) is not None}
        faults = FaultSpec.parse(args.faults) if args.faults else None
        links = Links(role, cfg.hash(), peers, _key(args), faults, args.fault_seed,
                      getattr(args, "pacing", None))
        try:
            endpoint = UdpEndpoint(args.bind)
        except OSError as exc:
            raise Crl2rtError(f"cannot bind {args.bind[0]}:{args.bind[1]}: {exc.strerror}") from None
        if args.cpus is not None:
            scheduling.pin(args.cpus)
        core = make(cfg, links)
        if getattr(args, "rt_priority", None):
            log.info("crl2rt-%s: %s", role, scheduling.realtime(args.rt_priority))
    except (Crl2rtError, OSError) as exc:
        print(f"crl2rt-{role}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C while setting up (importing torch, compiling kernels)
        return 130
    from crl2rt.drivers import udp

    seq = [0]

    def status(s: dict) -> None:
        if on_tick is not None:
            on_tick(core)
        if args.status:
            seq[0] += 1
            print(json.dumps({**s, "status_seq": seq[0], "rss_kb": scheduling.rss_kb()}), flush=True)

    code = 0
    try:
        udp.serve(core, endpoint, time.monotonic, lambda: bool(stopping), on_status=status,
                  spin_s=getattr(args, "spin_us", 0.0) * 1e-6, busy=getattr(args, "spin", False),
                  hygiene=hygiene(cfg) if hygiene else None)
    except Crl2rtError as exc:  # a handshake mismatch
        print(f"crl2rt-{role}: error: {exc}", file=sys.stderr)
        code = 2
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):  # stopping now: a late signal must not kill
            signal.signal(sig, signal.SIG_IGN)        # the report, the log or the checkpoint
        udp.drain(core, endpoint)
        report = {**core.report(time.monotonic()), "oversize": endpoint.oversize,
                  "send_errors": endpoint.send_errors, "scheduling": scheduling.describe()}
        endpoint.close()
        if args.report:
            args.report.parent.mkdir(parents=True, exist_ok=True)
            args.report.write_text(json.dumps(report, indent=2) + "\n")
        if finish:
            finish(core)
        if args.json:
            print(json.dumps(report), flush=True)
        links_text = ", ".join(f"{r}: sent {c['sent']} recv {c['received']} rej {c['rejected']}"
                               for r, c in report["links"].items())
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        print(f"{stamp} crl2rt-{role}: stopped; {links_text}", file=sys.stderr)
    if code == 0 and getattr(core, "failure", None):
        print(f"crl2rt-{role}: error: {core.failure}", file=sys.stderr)
        code = 1
    return code


def plant_main(argv: list[str] | None = None) -> int:
    p = _parser("plant", ["edge"], 9100)
    _pacing_args(p)
    p.add_argument("--steps", type=positive(int), default=None, help="stop after this many steps")
    p.add_argument("--resend-ms", type=positive(float), default=None,
                   help="lockstep and sync: re-send the SENSOR after this long without an ACTION "
                   "(default 2 in lockstep, 50 in sync, where the edge may wait for the cloud)")
    p.add_argument("--spin-us", type=float, default=0.0,
                   help="realtime: busy-wait this many µs before each tick instead of sleeping")
    args = p.parse_args(argv)
    scheduling.fine_timers()

    def make(cfg, links):
        from crl2rt.roles.plant import PlantCore

        resend_s = args.resend_ms * 1e-3 if args.resend_ms else None
        return PlantCore(cfg, links, args.pacing, args.steps, resend_s=resend_s,
                         peer_timeout_s=args.peer_timeout_s)
    return _run("plant", args, make)


def edge_main(argv: list[str] | None = None) -> int:
    p = _parser("edge", ["plant", "cloud"], 9101)
    _pacing_args(p)
    p.add_argument("--classical-only", action="store_true", help="never run the actor")
    p.add_argument("--no-cloud", action="store_true", help="run without a cloud (classical only)")
    p.add_argument("--log", type=Path, default=None,
                   help="write per-row step, cost, source, weight version and action (.npz)")
    p.add_argument("--cloud-timeout-ms", type=positive(float), default=None,
                   help="cloud silent this long: classical only until heard again (default 40; "
                   "1000 in sync, where the edge waits for the cloud's answers)")
    p.add_argument("--weights-max-age-s", type=float, default=10.0,
                   help="installed weights older than this with none newer in: classical only "
                   "until fresh ones arrive (default 10; 0 = off; not in sync)")
    p.add_argument("--spin", action="store_true",
                   help="busy-poll the socket instead of sleeping: lowest latency, one core fully used")
    args = p.parse_args(argv)
    scheduling.fine_timers()
    if args.no_cloud:
        args.cloud = None
        args.classical_only = True

    def make(cfg, links):
        from crl2rt.roles.edge import EdgeCore

        timeout = args.cloud_timeout_ms * 1e-3 if args.cloud_timeout_ms else None
        return EdgeCore(cfg, links, args.pacing, classical_only=args.classical_only,
                        cloud_timeout_s=timeout, weights_max_age_s=args.weights_max_age_s,
                        peer_timeout_s=args.peer_timeout_s, clock_ns=time.perf_counter_ns)

    def finish(core):
        if args.log:
            args.log.parent.mkdir(parents=True, exist_ok=True)
            core.log.save(args.log)

    def hygiene(cfg):
        from crl2rt.edge.hygiene import realtime_loop

        return realtime_loop(cfg.edge.gc_freeze)
    return _run("edge", args, make, finish, hygiene)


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
    saved = {"at": time.monotonic(), "count": 0}

    def make(cfg, links):
        from crl2rt.extras import require_torch

        require_torch("crl2rt-cloud")
        from crl2rt.cloud.learner import Learner
        from crl2rt.roles.cloud import CloudCore

        learner = Learner(cfg, args.device)
        if args.resume:
            from crl2rt.cloud import checkpoint

            checkpoint.load(learner, args.resume)
        return CloudCore(cfg, links, learner, chunk_size=args.chunk_size)

    def periodic(core):
        if (args.checkpoint and args.checkpoint_every_s > 0
                and time.monotonic() - saved["at"] >= args.checkpoint_every_s):
            from crl2rt.cloud import checkpoint

            checkpoint.save(core.learner, args.checkpoint)
            saved["at"], saved["count"] = time.monotonic(), saved["count"] + 1

    def finish(core):
        if args.checkpoint:
            from crl2rt.cloud import checkpoint

            checkpoint.save(core.learner, args.checkpoint)
    return _run("cloud", args, make, finish, on_tick=periodic)


if __name__ == "__main__":
    sys.exit({"plant": plant_main, "edge": edge_main, "cloud": cloud_main}[sys.argv.pop(1)]())
