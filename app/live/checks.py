"""The readout's sampled-data figures, checked in a bounded pool, never on the ticker nor under a session's lock.

vpp.sampling.zoh_stability costs ~10 ms for a new (law, gains, funnel, rate): its margins are bisected over the
task's poses (in a child process: app.live.offload, so not in this interpreter). A session's
:class:`StabilityChecks` answers the readout at once (:meth:`StabilityChecks.get`:
the figures if they are known, else None, which the readout shows as "checking…") and asks the process's one
check thread (POOL, one worker: at most one check runs at a time, whoever asks) for what it does not know,
the latest values only: values asked while an earlier ask of the same session waits replace it. The CPU time
of a check is charged to the payer of the edit that asked for it (app.live.costs), so a tab dragging sliders
pays for its checks; the results are remembered per session (KEPT of them) and by vpp.
"""

from __future__ import annotations

import collections
import concurrent.futures
import threading
import time
from typing import NamedTuple

from app.live import costs, offload
from vpp.controllers import VPPGains
from vpp.laws import law
from vpp.performance import Performance
from vpp.robot import fresh_robot
from vpp.sampling import Stability, zoh_stability

KEPT = 64
"""Figures remembered per session (the newest ones)."""

POOL = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="vpp-check")
"""The process's check thread: at most one check at a time over every session."""
DUTY = 0.25
"""The check thread's share of the time at most: after a check of t seconds it rests t (1 - DUTY) / DUTY (at most
REST_MAX_S). Its Python holds the interpreter's lock as the ticker's does, so a flood of new slider values
(every one a new check) would otherwise take the ticker's time from every tab of the process."""
REST_MAX_S = 0.2


class Key(NamedTuple):
    """What a sampled-data figure depends on (gains and funnel None for a law with gains of its own), and the
    implementation's delay [control periods] and velocity filter [Hz] (the Real arm folder's; 0: the ideal loop)."""

    controller: str
    robot_name: str
    gains: VPPGains | None
    performance: Performance | None
    rate: float
    delay_periods: int = 0
    velocity_filter_hz: float = 0.0


def key_of(
    controller: str,
    robot_name: str,
    gains: VPPGains,
    performance: Performance,
    rate: float,
    delay_periods: int = 0,
    velocity_filter_hz: float = 0.0,
) -> Key:
    own = law(controller).takes_vpp_gains  # the impedance laws' figures do not follow the sliders
    return Key(
        controller,
        robot_name,
        gains if own else None,
        performance if own else None,
        float(rate),
        int(delay_periods),
        float(velocity_filter_hz),
    )


def check(key: Key) -> Stability:
    """vpp.sampling.zoh_stability of ``key``'s loop, computed outside this interpreter (app.live.offload: a child at
    a lower priority, which remembers its figures as vpp does); its CPU time is charged to the asker's payer there."""
    return offload.call(check_here, key)


def check_here(key: Key) -> Stability:
    """vpp.sampling.zoh_stability of ``key``'s loop (over the task's poses; vpp remembers it), in this process."""
    return zoh_stability(
        key.controller,
        fresh_robot(key.robot_name),
        key.gains,
        key.performance,
        key.rate,
        delay_periods=key.delay_periods,
        velocity_filter_hz=key.velocity_filter_hz,
    )


class StabilityChecks:
    """One session's sampled-data figures: :meth:`get` never computes; :meth:`want` asks the pool (latest only)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._known: collections.OrderedDict[Key, Stability] = collections.OrderedDict()
        self._want: tuple[Key, costs.Payer | None] | None = None  # the latest values asked for, not yet taken
        self._queued = False  # a job of this session is in the pool
        self.computed = 0  # checks run (a figure for tests)

    def known(self, key: Key) -> Stability | None:
        with self._lock:
            return self._known.get(key)

    def get(self, key: Key) -> Stability | None:
        """The figures of ``key`` if known, else None (and they are asked for, with nobody paying: a first frame)."""
        hit = self.known(key)
        if hit is None:
            self.want(key, None, replace=False)
        return hit

    def want(self, key: Key, payer: costs.Payer | None, replace: bool = True) -> None:
        """Ask for ``key``'s figures (``payer`` pays their CPU time); returns at once. ``replace=False``: only if
        nothing else is asked for (the readout's ask never displaces an edit's)."""
        with self._lock:
            if key in self._known:
                return
            if self._want is not None and not replace:
                return
            self._want = (key, payer)
            if self._queued:
                return  # the job waiting (or running) takes the latest values next
            self._queued = True
        try:
            POOL.submit(self._run)
        except RuntimeError:  # the pool is shut down (the interpreter is exiting)
            with self._lock:
                self._queued = False

    def _run(self) -> None:
        while True:
            with self._lock:
                asked, self._want = self._want, None
                if asked is None:
                    self._queued = False
                    return
            key, payer = asked
            if self.known(key) is not None:
                continue
            out: list[Stability] = []

            def work(key: Key = key, out: list[Stability] = out) -> None:
                out.append(check(key))

            t0 = time.perf_counter()
            try:
                costs.charged(payer, work)
            except Exception:  # a figure that cannot be computed: the readout keeps saying "checking…"
                continue
            finally:
                time.sleep(min(REST_MAX_S, (time.perf_counter() - t0) * (1.0 - DUTY) / DUTY))
            with self._lock:
                self._known[key] = out[0]
                while len(self._known) > KEPT:
                    self._known.popitem(last=False)
                self.computed += 1

    def settle(self, timeout: float = 10.0) -> bool:
        """Wait until nothing is asked for or running (tests); True if so."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if not self._queued and self._want is None:
                    return True
            time.sleep(0.005)
        return False
