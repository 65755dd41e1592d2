"""The 3D scene of one view: the arm (Pinocchio's ViserVisualizer), the desired path and point, the
magnified funnel, the force arrows, a trail of the end effector, the drag gizmo, and, while
comparing, a second translucent arm.

The funnel is the box |e_i| < rho(t) around the desired point, drawn
``magnify`` times larger (its factor written beside it, "funnel ×50"; the factor
adapts so that the box is never more than ARM_FRACTION of the arm's size: at
t = 0, rho0 = 20 mm, it is ×5, then ×50 once rho(t) nears rho_inf), with a
dot at pd + magnify·e for each arm: the dot is inside the box exactly when
the arm is in the nominal mode. Box colour and the label's text both say the
mode. Each force on an end effector (-Fc of each source: pulse, obstacle,
drag) is an arrow of FORCE_SCALE m/N. The scene has one label: the funnel's
factor, each arm's mode and each arrow's magnitude in N, a line each; in a tab
of its own it is laid out with the tab's camera under the funnel box and inside
the canvas (viewer.label_layout).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from viewer.arm import POSE_TOL, Arrows, ScopedVisualizer, moved
from viewer.label_layout import Camera, lay_out, text_box
from viewer.viser_private import send_position
from vpp.records import Record
from vpp.robot import Robot

NOMINAL_RGB = (40, 170, 90)
CONTACT_RGB = (220, 50, 50)
TWIN_RGBA = (0.35, 0.45, 0.95, 0.35)
FUNNEL_SIDE = 0.1
"""Side of the drawn funnel box at rho = rho_inf [m]: sets the magnification (rounded to 1, 2, 5 x 10^n)."""
ARM_FRACTION = 0.25
"""The drawn box's side is at most this fraction of the arm's size (arm_size): a wide funnel (rho0) is drawn less magnified."""
DOT_CLIP = 3.0
"""The error dots stay within ±DOT_CLIP ρ per axis (three boxes' half-widths; the x plot is clipped alike)."""
TRAIL_S = 1.0
"""Length of the end-effector trail [s]."""
TRAIL_POINTS = 20
"""Points of the trail."""
TRAIL_EVERY = 6
"""Frames between two updates of the trail."""

LABEL_SCALE = 1.0
"""The scene label's font_screen_scale (viser: 12 px per em at 1)."""
LAYOUT_TOL = 0.02
"""The label is laid out again when the desired point moved this far [m] (or the camera, the box or its text did)."""

GIZMO_EVERY = 3
"""Frames between two moves of the drag gizmo to the end effector."""
GIZMO_PX = 110.0
"""The drag gizmo's arrows' length on screen [CSS px] (drei's PivotControls ``fixed``: the same at every zoom and on
every robot; at 0.15 m they were 40 px at the default framing, and a drag that missed them turned the view)."""
GIZMO_LINE = 5.0
"""Its arrows' and squares' line width [px] (viser's default is 2.5)."""


HEMISPHERE = 2.0
"""Intensity of the hemisphere light that stands in for viser's environment map."""


def plain_lighting(scene: Any) -> None:
    """No environment map, a hemisphere light in its place, and no shadows (a scope's scene API: a server's or a tab's).

    Both are for a software-rendered WebGL (a laptop or a VM without GPU acceleration, and every headless test):
    viser's default environment map is prefiltered in the browser, which holds such a page for about 15 s after
    it opens; and the default light's cascaded shadow maps (three passes before the scene's own) take about half
    of each frame there (benchmarks/page.py measures the page's frame rate and how long it takes to answer).
    """
    scene.configure_environment_map(hdri=None)
    scene.configure_default_lights(enabled=True, cast_shadow=False)
    scene.add_light_hemisphere("/light/sky", sky_color=(255, 255, 255), ground_color=(120, 120, 130), intensity=HEMISPHERE)


def magnification(rho_inf: float, rho: float | None = None, largest: float | None = None) -> float:
    """The 1-2-5 number nearest below FUNNEL_SIDE / (2 rho_inf) (at least 1), and below largest / (2 rho) if given
    (the box of half-width rho then has a side of at most ``largest`` [m])."""
    raw = FUNNEL_SIDE / (2.0 * rho_inf)
    if rho is not None and largest is not None and rho > 0.0:
        raw = min(raw, largest / (2.0 * rho))
    if raw <= 1.0:
        return 1.0
    decade = 10.0 ** math.floor(math.log10(raw))
    return max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= raw)


def _mode(contact: bool) -> str:
    return "CONTACT REACTION" if contact else "nominal"


def _start_joints(robot: Robot) -> NDArray[np.float64]:
    """The joints' positions at the arm's start pose (n, 3) [m]."""
    q = robot.ik(robot.spec.start)
    pin.forwardKinematics(robot.model, robot.data, q)
    return np.array([m.translation for m in robot.data.oMi])


def arm_size(robot: Robot) -> float:
    """The arm's size at its start pose: the diagonal of its joints' bounding box [m]."""
    joints = _start_joints(robot)
    return float(np.linalg.norm(joints.max(axis=0) - joints.min(axis=0)))


Point = tuple[float, float, float]


def framing(robot: Robot, path: NDArray[np.float64], portrait: bool = False) -> tuple[Point, Point]:
    """(camera position, look-at) showing the arm at its start pose and the desired path.

    ``portrait``: a phone, whose lower part the control sheet covers: farther, and the arm in the upper part.
    """
    pts = np.vstack([_start_joints(robot), path, np.zeros((1, 3))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.25, 0.5 * float(np.linalg.norm(hi - lo)))
    direction = np.array([1.0, -1.3, 0.75])
    distance = (5.0 if portrait else 2.7) * radius
    if portrait:
        centre = centre - np.array([0.0, 0.0, 0.9 * radius])
    eye = centre + distance * direction / np.linalg.norm(direction)
    return (float(eye[0]), float(eye[1]), float(eye[2])), (float(centre[0]), float(centre[1]), float(centre[2]))


class SceneView:
    """Scene nodes of one view and their update from recorded instants (vpp.records.Record)."""

    def __init__(self, scope: Any, on_drag: Callable[[NDArray[np.float64] | None], None] | None) -> None:
        """``on_drag`` None: a replay (viewer.replay), without the drag gizmo."""
        self.scope = scope
        self.scene = scope.scene
        self._on_drag = on_drag
        self._dragging = False
        self._q: list[float] | None = None
        self._tq: list[float] | None = None
        self._pd: list[float] | None = None
        self._frame = 0
        self._box = (-1.0, -1.0)  # (rho, magnify) drawn
        self.largest_box = FUNNEL_SIDE * 2.0  # the drawn box's largest side [m] (ARM_FRACTION of the arm, set with it)
        self._label = ""
        self._contact: bool | None = None
        self._sent: dict[int, list[float]] = {}  # id(handle) -> last position sent
        self.vis: ScopedVisualizer | None = None
        self.twin: ScopedVisualizer | None = None
        self.twin_label = ""
        self.twin_stopped = False  # the comparison's law failed (classical PPC out of its funnel): its arm holds its last pose
        self.main_label = ""
        plain_lighting(self.scene)
        self.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, position=(0.0, 0.0, 0.0))
        self.desired = self.scene.add_frame("/desired", show_axes=False)
        self.scene.add_icosphere("/desired/point", radius=0.008, color=(250, 200, 0))
        self.funnel = self.scene.add_box(
            "/desired/funnel", color=NOMINAL_RGB, dimensions=(0.04, 0.04, 0.04), opacity=0.3, cast_shadow=False
        )
        self.dot = self.scene.add_icosphere("/desired/error", radius=0.007, color=(20, 20, 20))
        self.twin_dot = self.scene.add_icosphere("/desired/error_twin", radius=0.007, color=(90, 110, 240), visible=False)
        # the scene's one label; without a camera to lay it out with (shared mode, a replay) at the box's corner away
        # from the arm (toward +x +y, the camera's right), beside the box
        self.label_scale = 1.0  # the projector option's (set_label_scale)
        self.funnel_label = self.scene.add_label("/desired/label", text="", anchor="bottom-left", font_screen_scale=LABEL_SCALE)
        self.camera: Camera | None = None  # the tab's camera (lay_out): the label goes under the box, inside the canvas
        self.phone = False  # the tab is a phone's (its panel a sheet over the canvas's lower part): set by the view
        self._laid: tuple[object, ...] | None = None  # what the label was last laid out for
        self.forces = Arrows(self.scene, "/forces")
        self.twin_forces: Arrows | None = None
        self.trail = self.scene.add_line_segments(
            "/trail", np.zeros((1, 2, 3), dtype=np.float32), (60, 60, 60), thickness=2.5, thickness_units="screen"
        )
        self.gizmo: Any = None
        if on_drag is not None:
            self.gizmo = self.scene.add_transform_controls(
                "/drag", scale=GIZMO_PX, fixed=True, line_width=GIZMO_LINE, disable_rotations=True, depth_test=False
            )
            self.gizmo.on_update(self._gizmo_moved)
        self.path: Any = None

    # ------------------------------------------------------------------ robot and path
    def load_robot(self, robot: Robot, path: NDArray[np.float64], twin: str | None = None, main: str = "") -> None:
        """(Re)build the arm's nodes (law ``main``, and the comparison arm's, law ``twin``) and the desired path."""
        self.main_label = main
        for vis in (self.vis, self.twin):
            if vis is not None:  # removing the roots removes their children
                vis.visualRootFrame.remove()
                vis.collisionRootFrame.remove()
                vis.framesRootFrame.remove()
        if self.twin_forces is not None:
            self.twin_forces.remove()
            self.twin_forces = None
        self.largest_box = ARM_FRACTION * arm_size(robot)
        self.vis = ScopedVisualizer(robot.model, pin.GeometryModel(), robot.visual_model)
        self.vis.initViewer(self.scope)
        self.vis.loadViewerModel(rootNodeName="/robot")
        self.twin = None
        self.twin_label = twin or ""
        if twin is not None:
            self.twin = ScopedVisualizer(robot.model, pin.GeometryModel(), robot.visual_model)
            self.twin.initViewer(self.scope)
            self.twin.loadViewerModel(rootNodeName="/twin", visual_color=list(TWIN_RGBA))
            self.twin_forces = Arrows(self.scene, "/twin_forces", tag=f"{twin}: ", light=True)
            if self.label_scale != 1.0:
                self.set_label_scale(self.label_scale)
        self.twin_dot.visible = twin is not None
        self._q = self._tq = self._pd = None
        self._label = ""
        if self.path is not None:
            self.path.remove()
        self.path = self.scene.add_spline_catmull_rom("/path", points=path, color=(250, 200, 0), thickness=2.0, thickness_units="screen")

    # ------------------------------------------------------------------ per frame
    def update(
        self,
        row: Record,
        rho_inf: float,
        twin_row: Record | None = None,
        trail: NDArray[np.float64] | None = None,
        peaks: dict[str, list[float]] | None = None,
        twin_peaks: dict[str, list[float]] | None = None,
    ) -> None:
        """Show one recorded instant (and the comparison's at the same instant); ``peaks``, ``twin_peaks``: each arm's
        largest force of each kind recorded since the instant shown before (viewer.arm.Arrows.update)."""
        assert self.vis is not None
        q = row.q.tolist()
        if q != self._q:
            self.vis.display(np.asarray(q))
            self._q = q
        p = np.asarray(row.p)
        pd = list(row.pd)
        rho = float(row.rho)
        if self._pd is None or moved(pd, self._pd, POSE_TOL):
            send_position(self.desired, pd)
            self._pd = pd
        mag = magnification(rho_inf, rho, self.largest_box)
        if abs(rho - self._box[0]) > 1e-6 or mag != self._box[1]:
            half = rho * mag
            self.funnel.dimensions = (2 * half, 2 * half, 2 * half)
            self._box = (rho, mag)
        e = p - np.asarray(pd)
        clip = DOT_CLIP * rho
        self._move(self.dot, (mag * np.clip(e, -clip, clip)).tolist())
        contact = bool(np.any(np.abs(e) >= rho))
        modes = [("", _mode(contact))]
        if twin_row is not None and self.twin is not None:
            tq = twin_row.q.tolist()
            if tq != self._tq:
                self.twin.display(np.asarray(tq))
                self._tq = tq
            te = np.asarray(twin_row.p) - np.asarray(twin_row.pd)
            self._move(self.twin_dot, (mag * np.clip(te, -clip, clip)).tolist())
            twin_mode = "STOPPED (its law failed)" if self.twin_stopped else _mode(bool(np.any(np.abs(te) >= twin_row.rho)))
            modes.append((f"{self.twin_label} (translucent): ", twin_mode))
            modes[0] = (f"{self.main_label}: ", _mode(contact))  # the solid arm (the other line says translucent)
            if self.twin_forces is not None:  # a stopped law feels no force any more: no arrow frozen on its arm
                self.twin_forces.update(twin_row, shown=not self.twin_stopped, between=twin_peaks)
        if contact != self._contact:
            self.funnel.color = CONTACT_RGB if contact else NOMINAL_RGB
            self._contact = contact
        self.forces.update(row, between=peaks)
        forces = self.forces.lines() + (self.twin_forces.lines() if self.twin_forces is not None and twin_row is not None else [])
        label = "\n".join([f"funnel ×{mag:g}", *(f"{tag}{mode}" for tag, mode in modes), *forces])
        if label != self._label:
            self.funnel_label.text = label
            self._label = label
        self.lay_out()
        self._frame += 1
        if trail is not None and trail.shape[0] >= 2:
            self.trail.points = np.stack([trail[:-1], trail[1:]], axis=1).astype(np.float32)
        if self.gizmo is not None and not self._dragging and self._frame % GIZMO_EVERY == 0:
            self._move(self.gizmo, p.tolist())

    def set_label_scale(self, scale: float) -> None:
        """The scene's label ``scale`` times its size (the projector option)."""
        self.label_scale = scale
        self.funnel_label.font_screen_scale = LABEL_SCALE * scale
        self.lay_out()

    def lay_out(self, camera: Camera | None = None) -> None:
        """Put the label under the funnel box and inside the canvas of ``camera`` (the tab's, as last reported; None:
        the one given before), its text sized in the scene to a fraction of the canvas (viewer.label_layout). Without
        a camera, at the box's corner in viser's screen size. Sent only when what it depends on changed: the camera,
        the box, the text's estimated box, the scale, the phone's sheet, the desired point by LAYOUT_TOL."""
        if camera is not None:
            self.camera = camera
        rho, mag = self._box
        if self._pd is None or rho <= 0.0:
            return
        half = rho * mag
        cam = self.camera
        # the label is the desired point's child: as that point moves a little along the path, its offset still holds
        near = tuple(round(c / LAYOUT_TOL) for c in self._pd)
        key = (cam, half, near, text_box(self._label), self.label_scale, self.phone)
        if key == self._laid:
            return
        self._laid = key
        label = self.funnel_label
        layout = None if cam is None else lay_out(cam, np.asarray(self._pd), half, self._label, self.label_scale, self.phone)
        if layout is None:  # no camera (shared, replay) or the box behind it: beside the box's corner
            anchor, position, mode = "bottom-left", [half, half, half], "screen"
        else:
            anchor, position, mode = "top-left", layout.offset.tolist(), "scene"
            if abs(label.font_scene_height - layout.height) > 1e-3 * layout.height:
                label.font_scene_height = layout.height
        if label.anchor != anchor:
            label.anchor = anchor
        if label.font_size_mode != mode:
            label.font_size_mode = mode
        self._move(label, position)

    def wants_trail(self) -> bool:
        """True on the frames that redraw the trail (every TRAIL_EVERY)."""
        return (self._frame + 1) % TRAIL_EVERY == 0

    def _move(self, handle: Any, position: list[float]) -> None:
        """Set a node's position unless it moved less than POSE_TOL since it was last sent."""
        last = self._sent.get(id(handle))
        if last is None or moved(position, last, POSE_TOL):
            send_position(handle, position)
            self._sent[id(handle)] = position

    # ------------------------------------------------------------------ drag to push
    def _gizmo_moved(self, event: Any) -> None:
        assert self._on_drag is not None  # a gizmo exists only with a drag callback
        if event.phase == "end":
            self._dragging = False
            self._sent.pop(id(self.gizmo), None)  # where the hand left it: sent again to the arm's next position
            self._on_drag(None)
        else:
            self._dragging = True
            self._on_drag(np.asarray(event.target.position, dtype=float))
