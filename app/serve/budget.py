"""What each address may cost a worker: a CPU-time budget, charged wherever the work runs (threads included).

Every callback a tab's message runs is timed in CPU seconds (app.serve.guard); work it hands to a thread of its own
(a replay being built, a lesson being opened) takes the callback's payer along and charges its own CPU time
(app.live.costs.charged). The time is charged to the tab's address (:class:`Budgets`): a bucket that
refills at CPU_RATE CPU-seconds per second up to CPU_BURST. While an address is in debt, the guard stops
reading its tabs' messages (they wait, with a notice), so what it asks for next waits until its debt is paid;
its neighbours keep their real time. The address is the one the front saw (it sends it in CLIENT_HEADER to the
worker on loopback); without a front, the websocket's peer.

A worker on a busy machine gets less than a core (the teacher's laptop also projects and runs a browser):
:class:`WorkerShare` measures the share of a core it gets while it wants one (its threads' time on a CPU over that
time plus their time waiting for one, from the kernel's schedstat), and the budgets scale with it: an address's
rate and burst (:class:`Budgets`), and :class:`EditShare`, the part of the worker that everything the tabs' edits
cause shares (decoding, callbacks, GUI echoes, the threads they start), EDIT_SHARE of what the worker gets, less
when the ticker leaves less room (down to EDIT_FLOOR); the ticker's stepping and frames are never charged to it and
never wait for it (app.serve.guard queues the edits).
"""

from __future__ import annotations

import glob
import threading
import time
from collections.abc import Callable

CPU_RATE = 0.25
"""CPU seconds per second of wall clock an address may cause on one worker, sustained (a quarter of a core)."""
CPU_BURST = 2.0
"""CPU seconds an address may spend at once before it waits (a robot change, a few replays)."""
MAX_WAIT_S = 10.0
"""Longest wait asked of an address at once [s] (a larger debt is forgotten: one huge charge does not lock it out)."""
KEPT = 4096
"""Addresses remembered per worker (an address in good standing is forgotten first)."""
EDIT_SHARE = 0.25
"""Share of what the worker gets (WorkerShare: of a core) that everything the tabs' edits cause may take, sustained,
while the ticker leaves that much room (EditShare's ``room``)."""
EDIT_FLOOR = 0.05
"""Share of what the worker gets that the edits keep however busy the ticker is (a class's edits never stop)."""
EDIT_BURST_S = 0.5
"""Seconds of EditShare's rate that may be spent at once (a few edits of every tab after a quiet moment)."""
EDIT_DEBT_S = 1.0
"""Most seconds of EditShare's rate it may owe (one costly edit, a robot rebuilt, holds the class's edits back about
that long at most; what one address costs beyond is its own budget's: Budgets)."""
SHARE_EVERY_S = 0.5
"""How often WorkerShare reads the kernel's figures [s]."""
SHARE_FLOOR = 0.1
"""Lowest share of a core WorkerShare reports (a process that got nothing for half a second still gets its turn)."""


def _schedstat() -> tuple[float, float] | None:
    """(seconds on a CPU, seconds runnable but waiting for one) summed over this process's threads (Linux), or None."""
    run = wait = 0
    found = False
    for path in glob.glob("/proc/self/task/*/schedstat"):
        try:
            with open(path) as f:
                fields = f.read().split()
        except OSError:  # a thread that ended meanwhile
            continue
        run, wait, found = run + int(fields[0]), wait + int(fields[1]), True
    return (run * 1e-9, wait * 1e-9) if found else None


class WorkerShare:
    """The share of a core this process gets while it wants one (0..1], measured: over each SHARE_EVERY_S, its
    threads' time on a CPU over that time plus their time runnable but waiting for a CPU (a thread waiting for the
    interpreter's lock sleeps, it does not count). 1 on a quiet machine; about 0.5 when another busy process shares
    its core. Where the kernel does not say (no /proc), the process's CPU time over the wall clock while it is busy."""

    def __init__(self, every: float = SHARE_EVERY_S, read: Callable[[], tuple[float, float] | None] = _schedstat) -> None:
        self.every, self.read = float(every), read
        self._lock = threading.Lock()
        self._t = time.monotonic()
        self._last = read()
        self._cpu = time.process_time()
        self.value = 1.0

    def __call__(self) -> float:
        now = time.monotonic()
        if now - self._t < self.every:
            return self.value
        with self._lock:
            wall = now - self._t
            if wall < self.every:
                return self.value
            seen, cpu = self.read(), time.process_time()
            sample = None
            if seen is not None and self._last is not None:
                ran, waited = seen[0] - self._last[0], seen[1] - self._last[1]
                if ran + waited > 0.02 * wall:  # busy enough to say
                    sample = ran / (ran + waited)
            elif seen is None and cpu - self._cpu > 0.5 * wall:  # no schedstat: a busy process's CPU over wall
                sample = min(1.0, (cpu - self._cpu) / wall)
            if sample is not None:
                self.value = max(SHARE_FLOOR, min(1.0, 0.5 * self.value + 0.5 * sample))
            self._t, self._last, self._cpu = now, seen, cpu
            return self.value


WORKER_SHARE = WorkerShare()
"""The process's measure of what it gets."""


class Budgets:
    """A CPU-time bucket per address: ``charge(addr, seconds)``, ``wait(addr)`` -> seconds to wait before its next request."""

    def __init__(self, rate: float = CPU_RATE, burst: float = CPU_BURST, scale: Callable[[], float] | None = None) -> None:
        """``scale()``: what the worker gets (WorkerShare); rate and burst are times it (None: as given)."""
        self._rate, self._burst, self.scale = float(rate), float(burst), scale
        self._tokens: dict[str, tuple[float, float]] = {}  # addr -> (tokens, monotonic time of the last fill)
        self._lock = threading.Lock()
        self.charged: dict[str, float] = {}  # addr -> CPU seconds charged in total (a figure for tests and benchmarks)

    @property
    def rate(self) -> float:
        return self._rate * (1.0 if self.scale is None else self.scale())

    @property
    def burst(self) -> float:
        return self._burst * (1.0 if self.scale is None else self.scale())

    def _fill(self, addr: str, now: float) -> float:
        tokens, t = self._tokens.get(addr, (self.burst, now))
        return min(self.burst, tokens + (now - t) * self.rate)

    def charge(self, addr: str, seconds: float) -> None:
        if not seconds > 0.0:
            return
        now = time.monotonic()
        with self._lock:
            tokens = max(self._fill(addr, now) - seconds, -self.rate * MAX_WAIT_S)
            if len(self._tokens) >= KEPT and addr not in self._tokens:
                self._forget(now)
            self._tokens[addr] = (tokens, now)
            self.charged[addr] = self.charged.get(addr, 0.0) + seconds
            if len(self.charged) > KEPT:
                self.charged.clear()

    def _forget(self, now: float) -> None:
        full = [a for a in self._tokens if self._fill(a, now) >= self.burst]
        for a in full or list(self._tokens)[: KEPT // 2]:
            del self._tokens[a]

    def wait(self, addr: str) -> float:
        """Seconds until ``addr`` is out of debt (0 if it is)."""
        with self._lock:
            tokens = self._fill(addr, time.monotonic())
        return 0.0 if tokens >= 0.0 else -tokens / self.rate


class EditShare:
    """The part of a worker everything the tabs' edits cause shares: a bucket of CPU seconds refilled at ``share``
    times what the worker gets (``gets()``, a share of a core), holding at most ``burst_s`` seconds of that rate.
    The simulation comes first: ``room()`` is the share of the worker's wall clock its ticker leaves (app.serve.server:
    its budget less what the sessions' ticks take at real time), and the edits take no more than that, nor less than
    ``floor``. On a worker whose sessions already need all of it (a class of 16 tabs), the class's edits wait longer,
    and its frames keep what they had.
    ``charge(seconds)`` takes from it (it may go into debt), ``wait()`` says how long until it is out of debt."""

    def __init__(
        self,
        share: float = EDIT_SHARE,
        gets: Callable[[], float] = WORKER_SHARE,
        burst_s: float = EDIT_BURST_S,
        room: Callable[[], float] = lambda: 1.0,
        floor: float = EDIT_FLOOR,
    ) -> None:
        self.share, self.gets, self.burst_s, self.room, self.floor = float(share), gets, float(burst_s), room, float(floor)
        self._lock = threading.Lock()
        self._tokens, self._t = self.rate() * self.burst_s, time.monotonic()
        self.charged = 0.0  # CPU seconds charged in total (a figure for tests and benchmarks)

    def rate(self) -> float:
        """CPU seconds per second the edits may take now."""
        return min(self.share, max(self.floor, self.room())) * self.gets()

    def _fill(self, now: float, rate: float) -> float:
        return min(rate * self.burst_s, self._tokens + (now - self._t) * rate)

    def tokens(self) -> float:
        """CPU seconds the edits may spend now (negative: in debt)."""
        now, rate = time.monotonic(), self.rate()
        with self._lock:
            return self._fill(now, rate)

    def charge(self, seconds: float) -> None:
        if not seconds > 0.0:
            return
        now, rate = time.monotonic(), self.rate()
        with self._lock:
            self._tokens = max(self._fill(now, rate) - seconds, -rate * EDIT_DEBT_S)
            self._t = now
            self.charged += seconds

    def wait(self) -> float:
        """Seconds until the edits are out of debt (0 if they are)."""
        rate = self.rate()
        tokens = self.tokens()
        return 0.0 if tokens >= 0.0 else -tokens / rate
