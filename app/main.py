"""``vpp-app``: start the live demonstrator and print its URL.

Usage: vpp-app [--host 127.0.0.1] [--port 8080] [--robot paper|ur5] [--shared [--teacher SECRET]] [--workers N]
               [--token SECRET] [--max-tabs N] [--max-lessons N] [--lesson-idle S] [--trusted-proxy ADDR[,ADDR...]]
               [--tabs-per-client N] [--handshake-rate R] [--handshake-burst N] [--lesson-start-rate R]
               [--lesson-start-burst N] [--cpu-per-client CORES] [--cpu-burst S]

The front (app.serve.front) listens on --port and serves everything there: the
page, the tabs' websockets (spread over worker processes, one per core by
default, one with ``--shared``) and the lesson pages. It restarts a worker
that dies; stopping it (Ctrl-C, SIGTERM) or killing it stops everything it
started. Behind a proxy, and for one address that is a whole class (a NAT), see docs/proxy.md: which
peers may name a client's address (--trusted-proxy), and every limit that counts per address.
"""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType
from typing import NoReturn

from app.serve import guard
from app.serve.admission import HANDSHAKE_BURST, HANDSHAKE_RATE, LESSON_START_BURST, LESSON_START_RATE
from app.serve.budget import CPU_BURST, CPU_RATE, Budgets
from app.serve.clients import network
from app.serve.front import Front
from app.serve.lessons import LessonLinks
from app.serve.pool import LESSON_IDLE_S
from app.serve.processes import watch_lifeline
from app.serve.server import RATE_HZ, App
from app.serve.workers import TEACHER_KEY_ENV, WORKER_READY
from vpp.cli.options import float_arg, int_arg, positive_float
from vpp.errors import VppError
from vpp.robot import robot_names

MAX_WORKERS = 8
TABS_PER_WORKER = 10
"""Default tabs per worker for --max-tabs: the load benchmarks/server.py requires one process to keep in real time."""
TABS_PER_CLIENT = 4
"""Default --tabs-per-client: a student's tab, a lesson or two, a spare."""
MAX_PROCESSES = 64
"""--workers at most."""
RATE_RANGE_HZ = (1.0, 120.0)
"""--rate: scene and plot updates per second accepted."""
MAX_PACE = 1000.0
"""--handshake-rate, --lesson-start-rate: at most this many a second (more is no pacing: say 0)."""
MAX_BURST = 100_000
"""--handshake-burst, --lesson-start-burst at most."""
MAX_CPU_BURST_S = 600.0
"""--cpu-burst at most [CPU s]."""


def trusted_arg(text: str) -> list[str]:
    """argparse type of --trusted-proxy: comma-separated addresses or networks, each checked (app.serve.clients)."""
    entries = [t.strip() for t in text.split(",")]
    for entry in entries:
        try:
            network(entry)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return entries


class Unlimited(Budgets):
    """``--cpu-per-client 0``: what each address costs is still counted (``charged``), it never waits."""

    def wait(self, addr: str) -> float:
        return 0.0


def set_budget(options: guard.Options, cpu_per_client: float | None, cpu_burst: float | None) -> Budgets:
    """A worker's CPU budget per address as its options say (None: the default; a rate of 0: no budget)."""
    rate = CPU_RATE if cpu_per_client is None else cpu_per_client
    burst = CPU_BURST if cpu_burst is None else cpu_burst
    scale = vars(options.budgets).get("scale")  # what the worker gets, where the budgets scale with it: kept
    budgets = Unlimited(1.0, burst) if rate == 0.0 else Budgets(rate, burst)
    if scale is not None:
        vars(budgets)["scale"] = scale
    options.budgets = budgets
    return budgets


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line, without the usage block (as the ``vpp`` CLI's)."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="vpp-app", description="Live browser demonstrator: a viser page driving a real-time simulation of the arm.")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; 0.0.0.0 for every interface)")
    p.add_argument("--port", type=int_arg(0, 65535), default=8080, help="port (default 8080; the next free one if it is taken)")
    p.add_argument("--robot", choices=robot_names(), default="paper", help="robot of new sessions (default paper)")
    p.add_argument(
        "--shared",
        action="store_true",
        help="all tabs see one simulation; the tab opened with the printed teacher address drives it, the others watch",
    )
    p.add_argument(
        "--teacher",
        default=os.environ.get("VPP_TEACHER") or None,
        help="with --shared: the teacher's secret in the teacher address (default: $VPP_TEACHER, else a random one)",
    )
    p.add_argument(
        "--rate",
        type=float_arg(RATE_RANGE_HZ[0], upper=RATE_RANGE_HZ[1]),
        default=RATE_HZ,
        help=f"scene and plot updates per second, 1 to 120 (default {RATE_HZ:g})",
    )
    p.add_argument(
        "--workers",
        type=int_arg(0, MAX_PROCESSES),
        default=0,
        help=f"processes serving the tabs, at most {MAX_PROCESSES} (default: one per core, 1 with --shared)",
    )
    p.add_argument(
        "--token",
        default=os.environ.get("VPP_TOKEN") or None,
        help="only browsers that opened the printed address (which carries it) may connect (default: $VPP_TOKEN, else anyone)",
    )
    p.add_argument(
        "--max-tabs",
        type=int_arg(0),
        default=0,
        help=f"open tabs at most; past it a 'server is full' page (default {TABS_PER_WORKER} per worker)",
    )
    p.add_argument(
        "--tabs-per-client",
        type=int_arg(0),
        default=TABS_PER_CLIENT,
        help=f"open tabs at most from one address, app and lessons (default {TABS_PER_CLIENT}; 0: no limit, e.g. a NAT)",
    )
    p.add_argument(
        "--trusted-proxy",
        type=trusted_arg,
        action="append",
        default=[],
        metavar="ADDR[,ADDR...]",
        help="a proxy whose PROXY header or X-Forwarded-For names each client's address (addresses or networks; "
        "repeatable; default none: the socket's address counts)",
    )
    p.add_argument(
        "--handshake-rate",
        type=float_arg(0, upper=MAX_PACE),
        default=HANDSHAKE_RATE,
        help=f"new tabs (reloads) one address may open per second after its burst (default {HANDSHAKE_RATE:g}; 0: no pacing)",
    )
    p.add_argument(
        "--handshake-burst",
        type=int_arg(1, MAX_BURST),
        default=int(HANDSHAKE_BURST),
        help=f"new tabs one address may open at once (default {HANDSHAKE_BURST:g})",
    )
    p.add_argument(
        "--lesson-start-rate",
        type=float_arg(0, upper=MAX_PACE),
        default=LESSON_START_RATE,
        help=f"lesson pages one address may start per second after its burst (default {LESSON_START_RATE:g}; 0: no limit)",
    )
    p.add_argument(
        "--lesson-start-burst",
        type=int_arg(1, MAX_BURST),
        default=int(LESSON_START_BURST),
        help=f"lesson pages one address may start at once (default {LESSON_START_BURST:g})",
    )
    p.add_argument(
        "--cpu-per-client",
        type=float_arg(0, upper=1.0),
        default=None,
        metavar="CORES",
        help=f"CPU one address's changes may cost each worker, sustained, in cores (default {CPU_RATE:g}; 0: no budget)",
    )
    p.add_argument(
        "--cpu-burst",
        type=float_arg(0, inclusive=False, upper=MAX_CPU_BURST_S),
        default=None,
        metavar="SECONDS",
        help=f"CPU seconds one address may spend on a worker at once before it waits (default {CPU_BURST:g})",
    )
    p.add_argument(
        "--max-lessons",
        type=int_arg(0),
        default=0,
        help="lesson pages running at once (default 0: every lesson; a page with an open tab is never stopped)",
    )
    p.add_argument(
        "--lesson-idle",
        type=positive_float,
        default=LESSON_IDLE_S,
        help=f"seconds without a tab after which a lesson page is stopped (default {LESSON_IDLE_S:g}; started again on demand)",
    )
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)  # internal: one worker of app.serve.front
    return p


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, MAX_WORKERS))


def run_worker(args: argparse.Namespace) -> int:
    """A worker of app.serve.front: an App on 127.0.0.1, its port on stdout, until stdin closes or the front ends."""
    watch_lifeline()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the front's to handle
    key = os.environ.pop(TEACHER_KEY_ENV, None)  # --shared under the front: the key that marks the teacher's tab
    app = App(
        host="127.0.0.1", port=0, robot=args.robot, shared=args.shared, rate_hz=args.rate, lessons=LessonLinks(), teacher_key=key
    ).start()
    assert app.server is not None
    options = guard.options_of(app.server)
    if options is not None:
        set_budget(options, args.cpu_per_client, args.cpu_burst)
    # What is loaded by now (modules, models, the server) lives as long as the process: kept out of the
    # cyclic collector, whose full passes over it stalled the ticker for tens of ms (a dropped frame in every tab).
    gc.freeze()
    print(f"{WORKER_READY}{app.server.get_port()}", flush=True)
    sys.stdin.read()
    app.stop()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)  # each argument checked by its type (vpp.cli.options)
    except SystemExit as exc:  # a bad argument (said in one line), or --help
        return exc.code if isinstance(exc.code, int) else 2
    if args.worker:
        return run_worker(args)
    workers = 1 if args.shared else (args.workers or default_workers())
    max_tabs = args.max_tabs or TABS_PER_WORKER * workers
    try:
        app = Front(
            args.host,
            args.port,
            workers,
            robot=args.robot,
            rate_hz=args.rate,
            shared=args.shared,
            token=args.token,
            max_tabs=max_tabs,
            tabs_per_client=args.tabs_per_client,
            teacher=args.teacher,
            max_lessons=args.max_lessons or None,
            lesson_idle_s=args.lesson_idle,
            handshake_rate=args.handshake_rate or None,
            handshake_burst=args.handshake_burst,
            lesson_start_rate=args.lesson_start_rate or None,
            lesson_start_burst=args.lesson_start_burst,
            cpu_per_client=args.cpu_per_client,
            cpu_burst=args.cpu_burst,
            trusted_proxies=[t for group in args.trusted_proxy for t in group],
        ).start()
    except (VppError, OSError) as exc:
        sys.stderr.write(f"vpp-app: error: {exc}\n")
        return 2
    mode = "one shared session" if args.shared else f"a session per tab, {workers} worker process{'es' if workers > 1 else ''}"
    print(f"vpp-app: open {app.url}  ({mode}, robot {args.robot}, up to {max_tabs} tabs; Ctrl-C to stop)", flush=True)
    if app.trusted:
        print(f"vpp-app: each client's address as the proxies at {app.trusted} give it (PROXY header or X-Forwarded-For)", flush=True)
    if app.teacher_url is not None:
        print(f"vpp-app: teacher {app.teacher_url}  (the tab opened with it drives; keep it for yourself)", flush=True)
    done = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        done.set()

    signal.signal(signal.SIGTERM, on_signal)
    try:
        while not done.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    app.stop()
    try:
        print("vpp-app: stopped", flush=True)
    except BrokenPipeError:  # whoever read our output is gone (a benchmark that ended first)
        pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
