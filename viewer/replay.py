"""A recorded run as a standalone HTML replay: viser's own client playing the scene of the app, offline.

One recorder for the static site (lessons.site), the app's "Save replay" button and the tests. A
:class:`Recording` holds the recorded rows (app.live.record.COLUMNS) of one arm, or of two when a
comparison ran beside it; :func:`replay_html` draws them with the app's own scene
(app.page.scene.SceneView: the arm, the desired path, the magnified funnel and its label, the force
arrows, the trail) on a ViserServer of its own (127.0.0.1, a port the system picks, no browser ever
connects), records what the scene sends through viser's scene serializer, one frame every 1/FPS s of
simulated time, and returns ``StateSerializer.as_html()``: one self-contained file (viser's client, about
0.8 MB, with the recording inlined) that plays the motion with a timeline from ``file://`` or any static host.

Poses are Pinocchio's forward kinematics of the recorded q (the SceneView's visualiser displays q), so a
replay shows exactly what was simulated. A run of vpp (vpp.records.RunResult) becomes rows with
:func:`rows_from_run`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import viser
from numpy.typing import NDArray

from app.live import record as R
from app.live.lane import fresh_robot
from app.page.scene import TRAIL_POINTS, TRAIL_S, SceneView, framing
from vpp.records import RunResult

FPS = 30.0
"""Frames per second of simulated time (played back at real time)."""
PATH_POINTS = 60
"""Points of the desired path when it is read off the recorded p_d."""

_build_lock = threading.Lock()
"""One replay at a time per process (a Robot's Pinocchio data is not shared, but a replay is a burst of CPU)."""


@dataclass(frozen=True)
class Recording:
    """What a replay shows: the recorded rows of one law (and of the comparison beside it).

    robot: the arm's name (vpp.robot.load); rows: (n, NCOL) rows of app.live.record.COLUMNS, oldest first;
    label: the law's label; twin_rows, twin_label: the comparison's rows (its own instants) and label, or
    None; twin_stopped_at: when the comparison's law failed (its arm holds its last pose from then on);
    rho_inf: the funnel's final half-width [m] (sets the magnification); path: the desired path (m, 3) [m],
    None: read off the recorded p_d; title: the page title of the replay.
    """

    robot: str
    rows: NDArray[np.float64]
    label: str
    rho_inf: float
    twin_rows: NDArray[np.float64] | None = None
    twin_label: str | None = None
    twin_stopped_at: float | None = None
    path: NDArray[np.float64] | None = None
    title: str = "vpp replay"

    def __post_init__(self) -> None:
        for name, rows in (("rows", self.rows), ("twin_rows", self.twin_rows)):
            if rows is not None and (rows.ndim != 2 or rows.shape[1] != R.NCOL or rows.shape[0] == 0):
                raise ValueError(f"{name} must be a non-empty (n, {R.NCOL}) array of app.live.record.COLUMNS, got shape {rows.shape}")
        if (self.twin_rows is None) != (self.twin_label is None):
            raise ValueError("twin_rows and twin_label go together")
        if not (math.isfinite(self.rho_inf) and self.rho_inf > 0.0):
            raise ValueError(f"rho_inf must be a positive length [m], got {self.rho_inf}")

    @property
    def duration(self) -> float:
        """Recorded simulated time [s]."""
        return float(self.rows[-1, R.T] - self.rows[0, R.T])


def rows_from_run(res: RunResult, kind: str = "pulse") -> NDArray[np.float64]:
    """A vpp run as rows of app.live.record.COLUMNS; its whole Fc is put in the column of ``kind`` (the run's one
    disturbance kind: "pulse", "obstacle" or "drag"; a run records only the total)."""
    if kind not in R.FORCE_KINDS:
        raise ValueError(f"kind must be one of {', '.join(R.FORCE_KINDS)}, got {kind!r}")
    n = res.t.size
    rows = np.zeros((n, R.NCOL))
    rows[:, R.T] = res.t
    rows[:, R.Q : R.Q + 3] = res.q
    rows[:, R.P : R.P + 3] = res.p
    rows[:, R.PD : R.PD + 3] = res.pd
    rows[:, R.RHO] = res.rho
    rows[:, R.FC : R.FC + 3] = res.fc
    rows[:, R.U : R.U + 3] = res.u
    col = (R.F_PULSE, R.F_OBSTACLE, R.F_DRAG)[R.FORCE_KINDS.index(kind)]
    rows[:, col : col + 3] = res.fc
    return rows


def frame_times(rows: NDArray[np.float64], fps: float = FPS) -> NDArray[np.float64]:
    """The instants of the frames: every 1/fps s from the first row to the last (the last row's instant included)."""
    t0, t1 = float(rows[0, R.T]), float(rows[-1, R.T])
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    ts = t0 + np.arange(n) / fps
    return ts if ts[-1] >= t1 - 1e-9 else np.append(ts, t1)


def _at(rows: NDArray[np.float64], ts: NDArray[np.float64]) -> NDArray[np.int64]:
    """For each instant, the index of the newest row at or before it (the first row before the recording)."""
    i = np.searchsorted(rows[:, R.T], ts + 1e-9, side="right") - 1
    return np.clip(i, 0, rows.shape[0] - 1)


def _trail(rows: NDArray[np.float64], t: float) -> NDArray[np.float64]:
    """End-effector positions over [t - TRAIL_S, t] at TRAIL_POINTS instants (the newest last)."""
    ts = np.linspace(t - TRAIL_S, t, TRAIL_POINTS)
    ts = ts[ts >= rows[0, R.T] - 1e-9]
    if ts.size < 2:
        ts = np.array([rows[0, R.T], t])
    return rows[_at(rows, ts), R.P : R.P + 3]


def replay_frames(rec: Recording, fps: float = FPS) -> list[tuple[NDArray[np.float64], NDArray[np.float64] | None]]:
    """(row, twin row or None) of every frame: the newest recorded row at or before each frame's instant."""
    ts = frame_times(rec.rows, fps)
    main = rec.rows[_at(rec.rows, ts)]
    if rec.twin_rows is None:
        return [(r, None) for r in main]
    twin = rec.twin_rows[_at(rec.twin_rows, ts)]
    return list(zip(main, twin, strict=True))


def replay_html(rec: Recording, fps: float = FPS) -> str:
    """The recording as one standalone HTML file (viser's client with the recorded scene inlined)."""
    with _build_lock:
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
        try:
            return _record(server, rec, fps)
        finally:
            server.stop()


def _record(server: viser.ViserServer, rec: Recording, fps: float) -> str:
    serializer = server.get_scene_serializer()
    robot = fresh_robot(rec.robot)
    path = rec.path if rec.path is not None else _path(rec.rows)
    eye, centre = framing(robot, path)
    server.initial_camera.up = (0.0, 0.0, 1.0)
    server.initial_camera.position = np.asarray(eye)
    server.initial_camera.look_at = np.asarray(centre)
    scene = SceneView(server, on_drag=None)  # its lighting: app.page.scene.plain_lighting
    scene.load_robot(robot, path, twin=rec.twin_label, main=rec.label)
    stopped = rec.twin_stopped_at
    if stopped is None and rec.twin_rows is not None and rec.twin_rows[-1, R.T] < rec.rows[-1, R.T] - 1.0 / fps:
        stopped = float(rec.twin_rows[-1, R.T])  # its recording ends before the chosen law's: it stopped there
    for k, (row, twin_row) in enumerate(replay_frames(rec, fps)):
        if k:
            serializer.insert_sleep(1.0 / fps)
        t = float(row[R.T])
        scene.twin_stopped = stopped is not None and t > stopped
        trail = _trail(rec.rows, t) if k == 0 or scene.wants_trail() else None
        scene.update(row, rec.rho_inf, twin_row=twin_row, trail=trail)
    serializer.insert_sleep(1.0)  # the last pose held a second before the player loops
    html = serializer.as_html()
    title = rec.title.replace("&", "&amp;").replace("<", "&lt;")
    return html.replace("<title>Viser</title>", f"<title>{title}</title>", 1)


def _path(rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """The desired path read off the recorded p_d (at most PATH_POINTS points, the last one kept)."""
    pd = rows[:, R.PD : R.PD + 3]
    stride = max(1, -(-pd.shape[0] // PATH_POINTS))
    out = pd[::stride]
    return out if np.array_equal(out[-1], pd[-1]) else np.vstack([out, pd[-1:]])


def recording_from_session(recorded: dict[str, Any]) -> Recording:
    """A Recording of what app.live.session.Session.recording() returned (the rows the timeline scrubs)."""
    return Recording(
        robot=recorded["robot"],
        rows=recorded["rows"],
        label=recorded["label"],
        rho_inf=recorded["rho_inf"],
        twin_rows=recorded["twin_rows"],
        twin_label=recorded["twin_label"],
        twin_stopped_at=recorded["twin_stopped_at"],
        path=recorded["path"],
        title=f"vpp replay: {recorded['label']}" + (f" vs {recorded['twin_label']}" if recorded["twin_label"] else ""),
    )


def replay_filename(recorded: dict[str, Any], stamp: str) -> str:
    """The download's name: the law, the robot and the time, e.g. ``vpp-replay_VPP-proposed_paper_2024-05-01_14-03-22.html``."""
    law = "".join(c if c.isalnum() else "-" for c in str(recorded["label"])).strip("-")
    while "--" in law:
        law = law.replace("--", "-")
    vs = ""
    if recorded["twin_label"]:
        vs = "_vs_" + "".join(c if c.isalnum() else "-" for c in str(recorded["twin_label"])).strip("-").replace("--", "-")
    return f"vpp-replay_{law}{vs}_{recorded['robot']}_{stamp}.html"


def save_in_background(
    recorded: dict[str, Any],
    send: Callable[[str, bytes], None],
    failed: Callable[[str], None],
    done: Callable[[], None] = lambda: None,
) -> threading.Thread:
    """Build the replay of ``recorded`` (Session.recording()) in a thread of its own (never on the ticker), then
    ``send(filename, html bytes)``; ``failed(message)`` if it cannot be built; ``done()`` in every case."""

    def work() -> None:
        try:
            stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
            html = replay_html(recording_from_session(recorded))
            send(replay_filename(recorded, stamp), html.encode("utf-8"))
        except Exception as exc:  # a replay that cannot be built must not break the tab
            failed(f"{type(exc).__name__}: {exc}")
        finally:
            done()

    thread = threading.Thread(target=work, name="vpp-replay", daemon=True)
    thread.start()
    return thread
