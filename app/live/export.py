"""What a person takes home from a session: its recording as a replay shows it, and as a CSV.

Both are read under the session's lock (the rings copied) and made outside it, so the ticker never waits on
an export; app.live.session.Session.recording_state names the recording's state (the task, the lane, the newest
recorded instant, the comparison's), and a CSV is made once per state (a paused run's CSV is served again; a playing run's state
changes every tick, so each export is the state at its click). The CSV's text is made outside this interpreter
(app.live.offload), as a replay's is.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from app.live import offload
from app.live.record import Ring
from vpp.columns import RHO
from vpp.controllers import VPPGains
from vpp.laws import law
from vpp.performance import Performance

State = tuple[object, ...]
"""What a recording's content depends on (equal states: equal exports; app.live.session.Session.recording_state)."""
Rings = tuple[Ring, str, tuple[str, Ring] | None]
"""What a CSV is made of: the chosen law's ring (a copy) and label, and the comparison's label and ring, or None."""


def subtitle(controller: str, gains: VPPGains, perf: Performance) -> str:
    """A replay's subtitle: the law's gains (if it takes VPP's) and the funnel, each with its unit."""
    funnel = f"ρ0 {RHO.text(perf.rho0)}, ρ∞ {RHO.text(perf.rho_inf)}"
    if not law(controller).takes_vpp_gains:
        return funnel
    return f"k {gains.k:g} m/s, ks {gains.ks:g} 1/s, Kv {gains.kv:g} N s/m, " + funnel


def _csv(ring: Ring, label: str, other: tuple[str, Ring] | None) -> bytes:
    """The CSV text of a copied ring (in a child process: app.live.offload)."""
    return bytes(ring.csv(label, other))


class CsvCache:
    """A session's CSV, made once per recording state (the rings copied under the lock, the text made outside)."""

    def __init__(self) -> None:
        self._last: tuple[State, bytes] | None = None
        self.built = 0  # CSVs made (a figure for tests)

    def csv(self, lock: threading.RLock, state: Callable[[], State], rings: Callable[[], Rings]) -> bytes:
        """The CSV of ``rings()`` (copies, taken under ``lock`` with ``state()``), made outside the lock unless the
        state is the last one's."""
        with lock:
            now = state()
            last = self._last
            if last is not None and last[0] == now:
                return last[1]
            ring, label, other = rings()
        text = offload.call(_csv, ring, label, other)  # outside this interpreter (app.live.offload)
        self.built += 1
        with lock:
            self._last = (now, text)
        return text
