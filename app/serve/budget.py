"""What each address may cost a worker: a CPU-time budget, charged wherever the work runs (threads included).

Every callback a tab's message runs is timed in CPU seconds (app.serve.guard); so is every thread such a
callback starts (a replay being built, a lesson being opened), read from the thread's own CPU clock while it
runs (:class:`ThreadCharges`). The time is charged to the tab's address (:class:`Budgets`): a bucket that
refills at CPU_RATE CPU-seconds per second up to CPU_BURST. While an address is in debt, the guard stops
reading its tabs' messages (they wait, with a notice), so what it asks for next waits until its debt is paid;
its neighbours keep their real time. The address is the one the front saw (it sends it in CLIENT_HEADER to the
worker on loopback); without a front, the websocket's peer.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

CPU_RATE = 0.25
"""CPU seconds per second of wall clock an address may cause on one worker, sustained (a quarter of a core)."""
CPU_BURST = 2.0
"""CPU seconds an address may spend at once before it waits (a robot change, a few replays)."""
MAX_WAIT_S = 10.0
"""Longest wait asked of an address at once [s] (a larger debt is forgotten: one huge charge does not lock it out)."""
POLL_S = 0.05
"""How often the CPU clocks of the threads being charged are read [s]."""
KEPT = 4096
"""Addresses remembered per worker (an address in good standing is forgotten first)."""


class Budgets:
    """A CPU-time bucket per address: ``charge(addr, seconds)``, ``wait(addr)`` -> seconds to wait before its next request."""

    def __init__(self, rate: float = CPU_RATE, burst: float = CPU_BURST) -> None:
        self.rate, self.burst = float(rate), float(burst)
        self._tokens: dict[str, tuple[float, float]] = {}  # addr -> (tokens, monotonic time of the last fill)
        self._lock = threading.Lock()
        self.charged: dict[str, float] = {}  # addr -> CPU seconds charged in total (a figure for tests and benchmarks)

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


class ThreadCharges:
    """Threads whose CPU time is charged to somebody: ``track(thread, charge)`` reads the thread's CPU clock every
    POLL_S while it runs and passes each increment to ``charge(seconds)`` (the CPU of its last POLL_S may be lost)."""

    def __init__(self) -> None:
        self._tracked: dict[int, tuple[threading.Thread, int, float, Callable[[float], None]]] = {}
        self._lock = threading.Lock()
        self._poller: threading.Thread | None = None

    def track(self, thread: threading.Thread, charge: Callable[[float], None]) -> None:
        ident = thread.ident
        if ident is None or not thread.is_alive():
            return
        try:
            clock = time.pthread_getcpuclockid(ident)
            used = time.clock_gettime(clock)
        except (OSError, AttributeError):  # gone already, or no per-thread clocks here
            return
        with self._lock:
            self._tracked[ident] = (thread, clock, used, charge)
            if self._poller is None or not self._poller.is_alive():
                self._poller = threading.Thread(target=self._poll, name="vpp-charges", daemon=True)
                self._poller.start()

    def tracking(self) -> int:
        with self._lock:
            return len(self._tracked)

    def _poll(self) -> None:
        while True:
            time.sleep(POLL_S)
            with self._lock:
                tracked = list(self._tracked.items())
            for ident, (thread, clock, used, charge) in tracked:
                try:
                    now = time.clock_gettime(clock) if thread.is_alive() else None
                except OSError:
                    now = None
                with self._lock:
                    if now is None:
                        self._tracked.pop(ident, None)
                    else:
                        self._tracked[ident] = (thread, clock, now, charge)
                if now is not None and now > used:
                    try:
                        charge(now - used)
                    except Exception:  # a charge must never stop the poller
                        pass
            with self._lock:
                if not self._tracked:
                    self._poller = None
                    return


THREADS = ThreadCharges()
"""The process's tracker of charged threads."""
