"""A recorded run as a standalone HTML replay: viser's own client playing the scene of the app, offline.

One recorder for the static site (lessons.site), the app's "Save replay" button and the tests. A
vpp.records.Recording holds the recorded run of one arm, or of two when a comparison ran beside it;
:func:`replay_html` draws it with the app's own scene
(viewer.scene.SceneView: the arm, the desired path, the magnified funnel and its label, the force
arrows, the trail) on a ViserServer of its own (127.0.0.1, a port the system picks, no browser ever
connects), records what the scene sends through viser's scene serializer, one frame every 1/FPS s of
simulated time, and returns ``StateSerializer.as_html()``: one self-contained file (viser's client, about
0.8 MB, with the recording inlined) that plays the motion with a timeline from ``file://`` or any static host.
Beside the scene the file shows the run's title (law, robot) and gains, the clock and x(t) against ±1 with a
cursor in step with the player's timeline (viewer.replay_overlay). The player loops at the last frame (no hold
after it: its counter ends where the run ends).

Poses are Pinocchio's forward kinematics of the recorded q (the SceneView's visualiser displays q), so a
replay shows exactly what was simulated.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import viser
from numpy.typing import NDArray

from viewer.replay_overlay import overlay_html
from viewer.scene import TRAIL_POINTS, TRAIL_S, SceneView, framing
from vpp.records import Record, Recording, RunResult
from vpp.robot import fresh_robot

FPS = 30.0
"""Frames per second of simulated time (played back at real time)."""
PATH_POINTS = 60
"""Points of the desired path when it is read off the recorded p_d."""

_build_lock = threading.Lock()
"""One replay at a time per process (a Robot's Pinocchio data is not shared, but a replay is a burst of CPU)."""


def frame_times(run: RunResult, fps: float = FPS) -> NDArray[np.float64]:
    """The instants of the frames: every 1/fps s from the first recorded instant to the last (included)."""
    t0, t1 = float(run.t[0]), float(run.t[-1])
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    ts = t0 + np.arange(n) / fps
    return ts if ts[-1] >= t1 - 1e-9 else np.append(ts, t1)


def _trail(run: RunResult, t: float) -> NDArray[np.float64]:
    """End-effector positions over [t - TRAIL_S, t] at TRAIL_POINTS instants (the newest last)."""
    ts = np.linspace(t - TRAIL_S, t, TRAIL_POINTS)
    ts = ts[ts >= run.t[0] - 1e-9]
    if ts.size < 2:
        ts = np.array([run.t[0], t])
    return run.p[run.at(ts)]


def replay_frames(rec: Recording, fps: float = FPS) -> list[tuple[Record, Record | None]]:
    """(instant, the comparison's instant or None) of every frame: the newest recorded at or before each frame's time."""
    ts = frame_times(rec.run, fps)
    main = [rec.run.record(int(i)) for i in rec.run.at(ts)]
    if rec.twin is None:
        return [(r, None) for r in main]
    twin = [rec.twin.record(int(i)) for i in rec.twin.at(ts)]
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
    path = rec.path if rec.path is not None else _path(rec.run)
    eye, centre = framing(robot, path)
    server.initial_camera.up = (0.0, 0.0, 1.0)
    server.initial_camera.position = np.asarray(eye)
    server.initial_camera.look_at = np.asarray(centre)
    scene = SceneView(server, on_drag=None)  # its lighting: viewer.scene.plain_lighting
    scene.load_robot(robot, path, twin=rec.twin_label, main=rec.label)
    stopped = rec.twin_stopped_at
    if stopped is None and rec.twin is not None and rec.twin.t[-1] < rec.run.t[-1] - 1.0 / fps:
        stopped = float(rec.twin.t[-1])  # its recording ends before the chosen law's: it stopped there
    frames = replay_frames(rec, fps)
    for k, (row, twin_row) in enumerate(frames):
        if k:
            serializer.insert_sleep(1.0 / fps)
        t = row.t
        scene.twin_stopped = stopped is not None and t > stopped
        trail = _trail(rec.run, t) if k == 0 or scene.wants_trail() else None
        scene.update(row, rec.rho_inf, twin_row=twin_row, trail=trail)
    html = serializer.as_html()
    title = rec.title.replace("&", "&amp;").replace("<", "&lt;")
    html = html.replace("<title>Viser</title>", f"<title>{title}</title>", 1)
    ts = np.array([row.t for row, _ in frames])
    xs = np.array([(np.asarray(row.p) - np.asarray(row.pd)) / row.rho for row, _ in frames])
    overlay = overlay_html(rec.title, rec.gains or "", ts, xs)
    head, body, tail = html.rpartition("</body>")
    return head + overlay + body + tail if body else html + overlay


def _path(run: RunResult) -> NDArray[np.float64]:
    """The desired path read off the recorded p_d (at most PATH_POINTS points, the last one kept)."""
    pd = run.pd
    stride = max(1, -(-pd.shape[0] // PATH_POINTS))
    out = pd[::stride]
    return out if np.array_equal(out[-1], pd[-1]) else np.vstack([out, pd[-1:]])
