"""The front's worker processes: ``python -m app --worker``, each an App on a port of its own.

A worker prints WORKER_READY and its port once it listens, and stops when its stdin closes (the front
closes it to stop it) or when the front ends, however it ends (its lifeline: app.serve.processes).
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from app.serve.processes import spawn

WORKER_READY = "vpp-app worker port "
"""Line a worker prints once it listens (followed by its port)."""
WORKER_START_S = 120.0
"""How long a worker may take to listen."""
TEACHER_HEADER = "X-Vpp-Teacher"
"""Header the front adds to the websocket of the teacher's tab (``--shared``): the key the worker was started with."""
CLIENT_HEADER = "X-Vpp-Client"
"""Header the front adds to every request it relays to a worker: the address it saw (what a tab costs is charged to
it: app.serve.budget). The front drops one a client sends; a worker believes it only from a loopback peer."""
TEACHER_KEY_ENV = "VPP_TEACHER_KEY"
HEARTBEAT_ENV = "VPP_HEARTBEAT"
"""Environment variable naming the file where a worker's ticker writes the time of its last tick (app.serve.server)."""
"""Environment variable that gives a worker that key (not its command line, which every local user can read)."""


@dataclass
class Worker:
    proc: subprocess.Popen[str]
    port: int
    tabs: int = 0
    pumps: set[asyncio.Task[None]] = field(default_factory=set)
    started: float = field(default_factory=time.monotonic)
    heartbeat: str | None = None  # the file its ticker writes the time of its last tick to

    def tick_lag(self) -> float | None:
        """Seconds since the worker's last tick (its heartbeat file), None if it has written none yet."""
        if self.heartbeat is None:
            return None
        try:
            with open(self.heartbeat, "rb") as f:
                beat = float(f.read(24).decode().strip() or "nan")
        except (OSError, ValueError):
            return None
        return None if beat != beat else max(0.0, time.monotonic() - beat)

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None


def launch_worker(
    robot: str,
    rate: float,
    shared: bool = False,
    teacher_key: str | None = None,
    heartbeat: str | None = None,
    args: Sequence[str] = (),
) -> subprocess.Popen[str]:
    """A worker process, started (:func:`ready` waits until it listens: several start side by side). Its stdin is
    our pipe: it exits when the front closes it or dies. With ``teacher_key`` (``--shared``), only the tab whose
    websocket carries it in TEACHER_HEADER drives."""
    cmd = [sys.executable, "-m", "app", "--worker", "--robot", robot, "--rate", str(rate)] + (["--shared"] if shared else [])
    cmd += list(args)  # more options of the worker (its CPU budget per address: app.serve.supervision.budget_args)
    env = dict(os.environ)
    env.pop(TEACHER_KEY_ENV, None)
    if teacher_key:
        env[TEACHER_KEY_ENV] = teacher_key
    env.pop(HEARTBEAT_ENV, None)
    if heartbeat:
        env[HEARTBEAT_ENV] = heartbeat
    return spawn(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)


def ready(proc: subprocess.Popen[str]) -> Worker:
    """The worker, once it says it listens (killed if it does not within WORKER_START_S)."""
    assert proc.stdout is not None
    timer = threading.Timer(WORKER_START_S, proc.kill)
    timer.start()
    try:
        for line in proc.stdout:
            if line.startswith(WORKER_READY):
                threading.Thread(target=proc.stdout.read, daemon=True).start()  # drain the rest
                return Worker(proc, int(line[len(WORKER_READY) :]))
    finally:
        timer.cancel()
    proc.wait()
    raise OSError(f"vpp-app worker exited with {proc.returncode} before listening")
