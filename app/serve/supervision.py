"""The front's watch over what it started: workers restarted when they die, every upstream probed.

:class:`Workers`: the front's worker processes (app.serve.workers), started side by side; the supervisor
thread (:meth:`Workers.supervise`) replaces one that died (from that thread, so that the new one too dies with
the front) and has the lesson pool stop its idle pages.

:class:`Probes`: each PROBE_EVERY_S the front's loop sends every worker and lesson page a tiny GET
(PROBE_TIMEOUT_S); one that does not answer gets no new tabs, and one silent for ``silent_restart_s`` is killed
(and started again: a worker by the supervisor, a lesson page on its next request). What the probes saw is
kept per :data:`Target`, a worker (by pid) or a lesson page (by number): a key of its own type for each.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

from app.serve.limits import EXHAUSTED
from app.serve.pool import LessonPool
from app.serve.workers import Worker, launch_worker, ready

SUPERVISE_S = 0.2
"""How often the supervisor looks at the workers [s]."""
PROBE_EVERY_S, PROBE_TIMEOUT_S = 1.0, 2.0
SILENT_RESTART_S = 10.0
"""A worker or lesson page that answers no probe for this long is killed and started again [s] (looked at every
WATCH_S, whether or not a probe is still waiting for its answer)."""
WATCH_S = 0.25
"""How often the probes' loop looks at each target [s]."""

log = logging.getLogger("vpp-app")


@dataclass(frozen=True)
class WorkerTarget:
    """A worker process, by its pid (a restarted worker is a new target)."""

    pid: int

    def __str__(self) -> str:
        return f"worker pid {self.pid}"


@dataclass(frozen=True)
class LessonTarget:
    """Lesson n's page."""

    number: int

    def __str__(self) -> str:
        return f"lesson page {self.number}"


Target = WorkerTarget | LessonTarget


@dataclass
class Probed:
    """What the probes saw of one target."""

    answered: float = field(default_factory=time.monotonic)
    answering: bool = True
    asked: float = -1e9  # monotonic time of the last probe sent
    waiting: bool = False  # a probe is waiting for its answer
    ever: bool = False  # it has answered a probe or a request at least once


def budget_args(cpu_per_client: float | None, cpu_burst: float | None) -> list[str]:
    """The worker options that set the CPU budget of each address (None: the worker's default; a rate of 0: no
    budget), as app.main's ``--cpu-per-client`` and ``--cpu-burst``."""
    args: list[str] = []
    if cpu_per_client is not None:
        args += ["--cpu-per-client", repr(float(cpu_per_client))]
    if cpu_burst is not None:
        args += ["--cpu-burst", repr(float(cpu_burst))]
    return args


class Workers:
    """The front's worker processes (``workers``, in the order they were started) and their restarts; ``args``:
    more options each worker is started with (:func:`budget_args`)."""

    def __init__(self, robot: str, rate: float, shared: bool, teacher_key: str | None, args: Sequence[str] = ()) -> None:
        self.robot, self.rate, self.shared, self.teacher_key, self.args = robot, rate, shared, teacher_key, list(args)
        self.workers: list[Worker] = []
        self.restarts: list[tuple[float, float]] = []  # (seconds from death seen to new worker listening, monotonic time)
        self._beats = tempfile.mkdtemp(prefix="vpp-heartbeats-")  # each worker's heartbeat file (its tick lag)
        self._count = itertools.count()

    def _launch(self) -> tuple[subprocess.Popen[str], str]:
        beat = os.path.join(self._beats, f"worker-{next(self._count)}")
        return launch_worker(self.robot, self.rate, self.shared, self.teacher_key if self.shared else None, beat, self.args), beat

    def _ready(self, launched: tuple[subprocess.Popen[str], str]) -> Worker:
        worker = ready(launched[0])
        worker.heartbeat = launched[1]
        return worker

    def start(self, n: int) -> None:
        """``n`` workers, started side by side (each takes seconds to start); returns once each listens."""
        launched = [self._launch() for _ in range(n)]
        try:
            for one in launched:
                self.workers.append(self._ready(one))
        except BaseException:
            for proc, _ in launched:
                proc.kill()
            raise

    def alive(self) -> list[Worker]:
        return [w for w in list(self.workers) if w.alive]

    def supervise(self, stopping: threading.Event, pool: LessonPool, forget: Callable[[Target], None]) -> None:
        """The supervisor thread: until ``stopping``, replace a dead worker by a new one (this thread starts it, so it
        too dies with the front; ``forget`` drops what the probes saw of the old one); stop idle lesson pages."""
        while not stopping.wait(SUPERVISE_S):
            pool.reap()  # a lesson page that died is started again on its next request
            pool.stop_idle()
            for i, w in enumerate(list(self.workers)):
                if w.alive or stopping.is_set():
                    continue
                seen = time.monotonic()
                log.warning("worker %d (pid %d) exited with %s; starting a new one", i, w.proc.pid, w.proc.returncode)
                try:
                    new = self._ready(self._launch())
                except OSError as exc:
                    log.error("restarting worker %d failed: %s", i, exc)
                    continue
                if stopping.is_set():
                    new.proc.kill()
                    new.proc.wait()
                    return
                self.workers[i] = new
                forget(WorkerTarget(w.proc.pid))
                self.restarts.append((time.monotonic() - seen, time.monotonic()))

    def stop(self) -> None:
        """Close each worker's stdin (its signal to stop); kill one that has not exited within 10 s."""
        for w in self.workers:
            if w.proc.stdin is not None:
                try:
                    w.proc.stdin.close()
                except OSError:
                    pass
        for w in self.workers:
            try:
                w.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                w.proc.kill()
                w.proc.wait()
        shutil.rmtree(self._beats, ignore_errors=True)


async def probe(port: int) -> bool | None:
    """True iff something on 127.0.0.1:port answers a tiny HTTP request within PROBE_TIMEOUT_S (None: this process
    could not open a socket to ask)."""
    opened: list[asyncio.StreamWriter] = []

    async def ask() -> bool:
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        opened.append(writer)
        writer.write(b"GET /vpp-probe HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
        return (await reader.read(5)) == b"HTTP/"

    try:
        return await asyncio.wait_for(ask(), PROBE_TIMEOUT_S)
    except OSError as exc:
        return None if exc.errno in EXHAUSTED else False  # out of files here: the probe says nothing of the worker
    except asyncio.TimeoutError:
        return False
    finally:
        for writer in opened:
            writer.close()


Probe = tuple[Target, int, Callable[[], object]]
"""(target, its port, what kills it)."""


class Probes:
    """What the probes saw of each target (``probed``)."""

    def __init__(self, silent_restart_s: float = SILENT_RESTART_S) -> None:
        self.silent_restart_s = float(silent_restart_s)
        self.probed: dict[Target, Probed] = {}

    def answering(self, target: Target) -> bool:
        """False iff the last probes of ``target`` went unanswered (True for one not probed yet)."""
        seen = self.probed.get(target)
        return seen is None or seen.answering

    def forget(self, target: Target) -> None:
        self.probed.pop(target, None)

    def ever_answered(self, target: Target) -> bool:
        """True once ``target`` has answered a probe or a request (a worker just started has not)."""
        seen = self.probed.get(target)
        return seen is not None and seen.ever

    def heard(self, target: Target) -> None:
        """``target`` answered a request (a tab's handshake): it answers."""
        seen = self.probed.setdefault(target, Probed())
        seen.answered, seen.answering, seen.ever = time.monotonic(), True, True

    def missed(self, target: Target, why: str) -> None:
        """``target`` failed to answer a tab's handshake in time: no new tabs go to it until a probe is answered."""
        seen = self.probed.setdefault(target, Probed())
        if seen.answering:
            log.warning("%s does not answer (%s): no new tabs go to it", target, why)
        seen.answering = False

    async def probe_one(self, target: Target, port: int, kill: Callable[[], object]) -> None:
        seen = self.probed.setdefault(target, Probed())
        seen.waiting, seen.asked = True, time.monotonic()
        try:
            ok = await probe(port)
        finally:
            seen.waiting = False
        now = time.monotonic()
        if ok is None:
            return
        if ok:
            if not seen.answering:
                log.warning("%s answers again", target)
            seen.answered, seen.answering, seen.ever = now, True, True
            return
        self.missed(target, "probe timed out")

    async def watch(self, target: Target, port: int, kill: Callable[[], object], tasks: set[asyncio.Task[None]]) -> None:
        """Probe ``target`` if its last probe is over and PROBE_EVERY_S old; kill it once silent for silent_restart_s."""
        seen = self.probed.setdefault(target, Probed())
        now = time.monotonic()
        if now - seen.answered > self.silent_restart_s:
            log.error("%s silent for %.1f s: killed, to be started again", target, now - seen.answered)
            seen.answered = now
            seen.answering = False
            await asyncio.get_running_loop().run_in_executor(None, kill)
            return
        if not seen.waiting and now - seen.asked >= PROBE_EVERY_S:
            task = asyncio.get_running_loop().create_task(self.probe_one(target, port, kill))
            tasks.add(task)
            task.add_done_callback(tasks.discard)

    async def forever(self, targets: Callable[[], Iterable[Probe]]) -> None:
        """Probe every target ``targets()`` gives, each PROBE_EVERY_S, and look at each every WATCH_S (a task of the
        front's loop): a target that hangs is killed silent_restart_s after its last answer, not a probe later."""
        tasks: set[asyncio.Task[None]] = set()
        try:
            while True:
                await asyncio.gather(*(self.watch(*t, tasks) for t in targets()), return_exceptions=True)
                await asyncio.sleep(WATCH_S)
        finally:  # stopped (cancelled): end the probes in flight here, not when the closed loop drops them
            for task in list(tasks):
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)


def targets(workers: Workers, pool: LessonPool) -> list[Probe]:
    """Every live worker and running lesson page, with its port and what kills it."""
    found: list[Probe] = [(WorkerTarget(w.proc.pid), w.port, w.proc.kill) for w in workers.alive()]
    found += [(LessonTarget(n), port, _stopper(pool, n)) for n, port in pool.ports().items()]
    return found


def _stopper(pool: LessonPool, n: int) -> Callable[[], object]:
    return lambda: pool.stop_one(n)
