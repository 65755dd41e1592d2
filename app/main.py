"""``vpp-app``: start the live demonstrator and print its URL.

Usage: vpp-app [--host 127.0.0.1] [--port 8080] [--robot paper|ur5] [--shared] [--workers N]

With more than one worker (the default: one per core) the tabs are spread
over worker processes behind the one port (app.front); ``--shared`` and
``--workers 1`` run everything in this process.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Sequence
from types import FrameType

from app.front import WORKER_READY, Front
from app.lessons_link import LessonLauncher
from app.server import RATE_HZ, App
from vpp.errors import VppError
from vpp.robot import robot_names


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="vpp-app", description="Live browser demonstrator: a viser page driving a real-time simulation of the arm."
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; 0.0.0.0 for every interface)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; the next free one if it is taken)")
    p.add_argument("--robot", choices=robot_names(), default="paper", help="robot of new sessions (default paper)")
    p.add_argument("--shared", action="store_true", help="all tabs see and drive one simulation (a teacher projecting one demo)")
    p.add_argument("--rate", type=float, default=RATE_HZ, help=f"scene and plot updates per second (default {RATE_HZ:g})")
    p.add_argument("--workers", type=int, default=0, help="processes serving the tabs (default: one per core, 1 with --shared)")
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)  # internal: one worker of app.front
    p.add_argument("--lessons-host", default=None, help=argparse.SUPPRESS)  # internal: the front's host, for lesson pages
    p.add_argument("--lessons-dir", default=None, help=argparse.SUPPRESS)  # internal: registry shared by the workers
    return p


def default_workers() -> int:
    return max(1, min(os.cpu_count() or 1, MAX_WORKERS))


MAX_WORKERS = 8


def run_worker(args: argparse.Namespace) -> int:
    """A worker of app.front: an App on 127.0.0.1, its port on stdout, until stdin closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the front's to handle
    lessons = LessonLauncher(args.lessons_host or "127.0.0.1", args.lessons_dir)
    app = App(host="127.0.0.1", port=0, robot=args.robot, rate_hz=args.rate, lessons=lessons).start()
    assert app.server is not None
    print(f"{WORKER_READY}{app.server.get_port()}", flush=True)
    sys.stdin.read()
    app.stop()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not 1.0 <= args.rate <= 120.0:
        sys.stderr.write(f"vpp-app: error: --rate must be between 1 and 120, got {args.rate}\n")
        return 2
    if args.worker:
        return run_worker(args)
    workers = 1 if args.shared else (args.workers or default_workers())
    if not 1 <= workers <= 64:
        sys.stderr.write(f"vpp-app: error: --workers must be between 1 and 64, got {workers}\n")
        return 2
    try:
        if workers == 1:
            app: App | Front = App(host=args.host, port=args.port, robot=args.robot, shared=args.shared, rate_hz=args.rate).start()
        else:
            app = Front(args.host, args.port, workers, robot=args.robot, rate_hz=args.rate).start()
    except (VppError, OSError) as exc:
        sys.stderr.write(f"vpp-app: error: {exc}\n")
        return 2
    mode = "one shared session" if args.shared else f"a session per tab, {workers} worker process{'es' if workers > 1 else ''}"
    print(f"vpp-app: open {app.url}  ({mode}, robot {args.robot}; Ctrl-C to stop)", flush=True)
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
    print("vpp-app: stopped", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
