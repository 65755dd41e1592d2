"""What a person takes home from a session: its recording as a replay shows it, and as a CSV.

Both are read under the session's lock (the rings copied) and made outside it, so the ticker never waits on
an export; :func:`state` names the recording's state (the task, the lane, the newest recorded instant, the
comparison's), and a CSV is made once per state (a paused run's CSV is served again; a playing run's state
changes every tick, so each export is the state at its click). The CSV's text is made outside this interpreter
(app.live.offload), as a replay's is.
"""

from __future__ import annotations

from typing import Any

from app.live import offload
from app.live.lane import ring_copy
from app.live.snapshot import PATH_POINTS, Live
from vpp.laws import law
from vpp.records import Recording

State = tuple[Any, ...]
"""What a recording's content depends on (equal states: equal exports)."""


def state(s: Live) -> State:
    """The recording's state now (call under the session's lock): the task's revision, the chosen law's lane and
    its newest instant and length, the comparison's label and newest instant, the gains and the funnel (a replay's
    subtitle)."""
    lane, twin = s.lane, s.twin
    theirs = None if twin is None else (twin.label, twin.ring.last_t(), twin.fault is not None)
    return (s.revision, id(lane), lane.label, lane.ring.last_t(), len(lane.ring), theirs, s.gains, s.performance)


def recording(s: Live) -> Recording:
    """The recording as a replay shows it (copies): the robot, the chosen law's run and label, the comparison's
    (None without one) and when its law failed (None if it runs), the desired path, rho_inf [m], and the law's
    gains as the replay's subtitle."""
    with s.lock:
        twin = s.twin
        label = s.lane.label
        g, perf = s.gains, s.performance
        gains = f"k {g.k:g} m/s, ks {g.ks:g} 1/s, Kv {g.kv:g} N s/m, ρ0 {perf.rho0 * 1e3:g} mm, ρ∞ {perf.rho_inf * 1e3:g} mm"
        return Recording(
            robot=s.robot_name,
            run=s.lane.ring.run(),
            label=label,
            rho_inf=float(perf.rho_inf),
            twin=None if twin is None else twin.ring.run(),
            twin_label=None if twin is None else twin.label,
            twin_stopped_at=float(twin.sim.t) if twin is not None and twin.fault is not None else None,
            path=s.path(PATH_POINTS),
            title=f"vpp replay: {label}" + (f" vs {twin.label}" if twin is not None else "") + f" on the {s.robot_name} arm",
            gains=gains if law(s.controller_name).takes_vpp_gains else f"ρ0 {perf.rho0 * 1e3:g} mm, ρ∞ {perf.rho_inf * 1e3:g} mm",
        )


def recording_and_state(s: Live) -> tuple[Recording, State]:
    """:func:`recording` and the :func:`state` it is of, read in one hold of the lock."""
    with s.lock:
        return recording(s), state(s)


def _csv(ring: Any, label: str, other: Any) -> bytes:
    """The CSV text of a copied ring (in a child process: app.live.offload)."""
    return bytes(ring.csv(label, other))


class CsvCache:
    """A session's CSV, made once per recording state (the rings copied under the lock, the text made outside)."""

    def __init__(self) -> None:
        self._last: tuple[State, bytes] | None = None
        self.built = 0  # CSVs made (a figure for tests)

    def csv(self, s: Live) -> bytes:
        """The recording of the chosen law, and the comparison's beside it (cmp_ columns) while it runs."""
        with s.lock:
            lane, twin = s.lane, s.twin
            now = state(s)
            last = self._last
            if last is not None and last[0] == now:
                return last[1]
            ring, label = ring_copy(lane.ring), lane.label
            other = None if twin is None else (twin.label, ring_copy(twin.ring))
        text = offload.call(_csv, ring, label, other)  # outside this interpreter (app.live.offload)
        self.built += 1
        with s.lock:
            self._last = (now, text)
        return text
