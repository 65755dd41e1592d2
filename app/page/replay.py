"""What a tab takes home: the "Download CSV" and "Save replay" files, at most one in flight per address.

A replay is a session's recording as one offline HTML file (viewer.replay), built in a thread of its own (never on
the ticker, never under the session's lock), once per recording state (:class:`ReplayCache`: a paused run's replay
is served again; a playing run's state changes every tick, so a click takes the state at the click). Its thread's
CPU time is charged to the payer of the click (app.live.costs: the tab's address) when it ends.

:class:`Exports` is the gate of both buttons: per payer (an address; a tab without one: itself) one export in
flight at a time, and the next one not before its cost window has passed (the CPU time the last one took over
EXPORT_SHARE, at least MIN_GAP_S); a click refused by it says why in the tab, and costs nothing.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Callable

import viser

from app.live import costs, offload
from app.live.export import State
from app.live.session import Session
from viewer.replay import replay_html
from vpp.records import Recording

EXPORT_SHARE = 0.25
"""Share of a core an address's exports may take, sustained: after an export that took c CPU seconds the next waits
c / EXPORT_SHARE (app.serve.budget's CPU_RATE, the budget's sustained rate, is the same quarter of a core)."""
MIN_GAP_S = 1.0
"""Shortest interval between two exports of one address [s] (as the guard's costly actions: one a second)."""
KEPT = 256
"""Addresses remembered by the gate."""


def replay_filename(recorded: Recording, stamp: str) -> str:
    """The download's name: the law, the robot and the time, e.g. ``vpp-replay_VPP-proposed_paper_2024-05-01_14-03-22.html``."""
    law = "".join(c if c.isalnum() else "-" for c in recorded.label).strip("-")
    while "--" in law:
        law = law.replace("--", "-")
    vs = ""
    if recorded.twin_label:
        vs = "_vs_" + "".join(c if c.isalnum() else "-" for c in recorded.twin_label).strip("-").replace("--", "-")
    return f"vpp-replay_{law}{vs}_{recorded.robot}_{stamp}.html"


def payer_key(client: viser.ClientHandle | None) -> str:
    """Who an export is counted against: the payer of the running callback (its address), else the tab itself."""
    p = costs.payer()
    return p.key if p is not None else f"tab {getattr(client, 'client_id', id(client))}"


class Exports:
    """One export in flight per payer, and none again within the last one's cost window."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._busy: dict[str, str] = {}  # key -> what it exports now
        self._free_at: dict[str, float] = {}  # key -> monotonic time its next export may start
        self.refused = 0  # clicks refused (a figure for tests)

    def begin(self, key: str, what: str) -> str | None:
        """Start an export of ``what`` for ``key``; None if it may, else why not (a sentence for the tab)."""
        now = time.monotonic()
        with self._lock:
            busy = self._busy.get(key)
            if busy is not None:
                self.refused += 1
                return f"this computer's {busy} is still being made; one file at a time"
            wait = self._free_at.get(key, 0.0) - now
            if wait > 0.0:
                self.refused += 1
                return f"this computer's last file cost the server {wait:.1f} s more of its share: try again then"
            if len(self._free_at) > KEPT:
                self._free_at = {k: t for k, t in self._free_at.items() if t > now}
            self._busy[key] = what
            return None

    def end(self, key: str, cost_s: float) -> None:
        """The export of ``key`` is done; it took ``cost_s`` CPU seconds (its cost window starts now)."""
        with self._lock:
            self._busy.pop(key, None)
            self._free_at[key] = time.monotonic() + max(MIN_GAP_S, cost_s / EXPORT_SHARE)

    def in_flight(self) -> int:
        with self._lock:
            return len(self._busy)


EXPORTS = Exports()
"""The process's gate (one worker process serves many tabs; an address is one key over all of them)."""


class ReplayCache:
    """A session's replay HTML, built once per recording state (app.live.session.Session.recording_state)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._last: weakref.WeakKeyDictionary[Session, tuple[State, bytes]] = weakref.WeakKeyDictionary()
        self.built = 0  # replays built (a figure for tests)

    def get(self, session: Session, state: State) -> bytes | None:
        with self._lock:
            hit = self._last.get(session)
        return hit[1] if hit is not None and hit[0] == state else None

    def put(self, session: Session, state: State, html: bytes) -> None:
        with self._lock:
            self._last[session] = (state, html)
            self.built += 1


REPLAYS = ReplayCache()


def download_csv(
    client: viser.ClientHandle | None, session: Session, send: Callable[[str, bytes], None], refused: Callable[[str], None]
) -> bool:
    """The CSV for ``client`` (in its click's callback: its CPU is the callback's, charged by the guard), through the
    gate; True if sent. The CSV is the recording's state at the click (made once per state: app.live.export)."""
    key = payer_key(client)
    why = EXPORTS.begin(key, "CSV")
    if why is not None:
        refused(why)
        return False
    t0 = time.thread_time()
    try:
        send("vpp-session.csv", session.csv())
        return True
    finally:
        EXPORTS.end(key, time.thread_time() - t0)


def save_in_background(
    session: Session,
    send: Callable[[str, bytes], None],
    failed: Callable[[str], None],
    done: Callable[[], None] = lambda: None,
    client: viser.ClientHandle | None = None,
    refused: Callable[[str], None] | None = None,
) -> threading.Thread | None:
    """Through the gate, build the replay of ``session``'s recording at this instant in a thread of its own (never on
    the ticker), or take it from :data:`REPLAYS` if the recording has not changed, then ``send(filename, html
    bytes)``; ``failed(message)`` if it cannot be built; ``done()`` in every case. The thread's CPU time is charged
    to the click's payer. None (and ``refused(why)``, then ``done()``) if the gate refuses the click."""
    key, payer = payer_key(client), costs.payer()
    why = EXPORTS.begin(key, "replay")
    if why is not None:
        if refused is not None:
            refused(why)
        done()
        return None
    recorded, state = session.recording_and_state()

    def build() -> None:
        stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
        html = REPLAYS.get(session, state)
        if html is None:
            html = offload.call(replay_html, recorded).encode("utf-8")  # outside this interpreter (app.live.offload)
            REPLAYS.put(session, state, html)
        send(replay_filename(recorded, stamp), html)

    def work() -> None:
        used = 0.0
        try:
            used = costs.charged(payer, build)
        except Exception as exc:  # a replay that cannot be built must not break the tab
            failed(f"{type(exc).__name__}: {exc}")
        finally:
            EXPORTS.end(key, used)
            done()

    thread = threading.Thread(target=work, name="vpp-replay", daemon=True)
    thread.start()
    return thread
