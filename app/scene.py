"""The 3D scene of one view: the arm (Pinocchio's ViserVisualizer), the desired path and point,
the performance region, the force arrows and the drag gizmo.

The performance region is the box |p_i - pd_i| < rho(t) around the desired
point (half-size rho per axis), green in the nominal mode and red once any
axis is in contact reaction (|x_i| >= 1). Each force on the end effector
(-Fc of each source: pulse, obstacle, drag) is an arrow of FORCE_SCALE m/N
with its magnitude in N written at the tip.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from pinocchio.visualize import ViserVisualizer

from app import record as R
from vpp.robot import Robot

FORCE_SCALE = 0.005
"""Arrow length per newton [m/N]."""
MIN_FORCE = 0.05
"""Forces below this are not drawn [N]."""
NOMINAL_RGB = (40, 170, 90)
CONTACT_RGB = (220, 50, 50)
FORCES = (("pulse", R.F_PULSE, (230, 120, 20)), ("obstacle", R.F_OBSTACLE, (140, 60, 200)), ("drag", R.F_DRAG, (30, 120, 230)))


POSE_TOL = 1e-5
"""Pose changes below this (m, or quaternion components) are not sent."""
GIZMO_EVERY = 3
"""Frames between two moves of the drag gizmo to the end effector."""


def _moved(a: list[float], b: list[float], tol: float) -> bool:
    return any(abs(x - y) > tol for x, y in zip(a, b, strict=True))


class ScopedVisualizer(ViserVisualizer):
    """Pinocchio's ViserVisualizer drawing into one scope: a ViserServer (shared) or a ClientHandle (one tab).

    ViserVisualizer only uses ``viewer.scene``; its initViewer insists on a
    ViserServer, so this one takes anything with a scene.
    """

    def initViewer(self, viewer: Any = None, **_: Any) -> None:  # noqa: N802 - Pinocchio's name
        self.viewer = viewer
        self.frames: dict[str, Any] = {}
        self._poses: dict[str, tuple[list[float], list[float]]] = {}

    def updatePlacements(self, geometry_type: Any) -> None:  # noqa: N802 - Pinocchio's name
        """As Pinocchio's, for the visual model, but a pose is sent only when it changed.

        viser's own check (np.allclose on every set) costs more than the
        message; a static base and a link turning about its own axis then cost nothing.
        """
        if geometry_type != pin.GeometryType.VISUAL:
            return super().updatePlacements(geometry_type)
        pin.updateGeometryPlacements(self.model, self.data, self.visual_model, self.visual_data)
        prefix = self.viewerRootNodeName + "/visual/"
        for gid, geometry_object in enumerate(self.visual_model.geometryObjects):
            M = self.visual_data.oMg[gid]
            name = prefix + geometry_object.name
            pos = M.translation.tolist()
            wxyz = pin.Quaternion(M.rotation).coeffs()[[3, 0, 1, 2]].tolist()
            frame = self.frames[name]
            last_pos, last_wxyz = self._poses.get(name, (None, None))
            if last_pos is None or _moved(pos, last_pos, POSE_TOL):
                frame.position = last_pos = pos
            if last_wxyz is None or _moved(wxyz, last_wxyz, POSE_TOL):
                frame.wxyz = last_wxyz = wxyz
            self._poses[name] = (last_pos, last_wxyz)


class SceneView:
    """Scene nodes of one view and their update from a recorded row."""

    def __init__(self, scope: Any, on_drag: Callable[[NDArray[np.float64] | None], None]) -> None:
        self.scope = scope
        self.scene = scope.scene
        self._on_drag = on_drag
        self._dragging = False
        self._q: list[float] | None = None
        self._pd: list[float] | None = None
        self._frame = 0
        self._rho = -1.0
        self._contact: bool | None = None
        self._shown: dict[str, bool] = {}
        self.vis: ScopedVisualizer | None = None
        self.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, position=(0.0, 0.0, 0.0))
        self.desired = self.scene.add_frame("/desired", show_axes=False)
        self.scene.add_icosphere("/desired/point", radius=0.012, color=(250, 200, 0))
        self.funnel = self.scene.add_box(
            "/desired/funnel", color=NOMINAL_RGB, dimensions=(0.04, 0.04, 0.04), opacity=0.35, cast_shadow=False
        )
        self.arrows = {}
        self.labels = {}
        for name, _, rgb in FORCES:
            self.arrows[name] = self.scene.add_arrows(
                f"/forces/{name}", np.zeros((1, 2, 3)), rgb, shaft_radius=0.01, head_radius=0.025, head_length=0.04, visible=False
            )
            self.labels[name] = self.scene.add_label(f"/forces/{name}_label", text="", visible=False)
            self._shown[name] = False
        self.gizmo = self.scene.add_transform_controls("/drag", scale=0.15, disable_rotations=True, depth_test=False)
        self.gizmo.on_update(self._gizmo_moved)
        self.path = None

    # ------------------------------------------------------------------ robot and path
    def load_robot(self, robot: Robot, path: NDArray[np.float64]) -> None:
        """(Re)build the arm's nodes and the desired path (after a robot or task change)."""
        if self.vis is not None:  # removing the roots removes their children
            self.vis.visualRootFrame.remove()
            self.vis.collisionRootFrame.remove()
            self.vis.framesRootFrame.remove()
        self.vis = ScopedVisualizer(robot.model, pin.GeometryModel(), robot.visual_model)
        self.vis.initViewer(self.scope)
        self.vis.loadViewerModel(rootNodeName="/robot")
        self._q = None
        self._pd = None
        if self.path is not None:
            self.path.remove()
        self.path = self.scene.add_spline_catmull_rom("/path", points=path, color=(250, 200, 0), thickness=2.0, thickness_units="screen")

    # ------------------------------------------------------------------ per frame
    def update(self, row: NDArray[np.float64]) -> None:
        """Show the state of one recorded row."""
        assert self.vis is not None
        q = row[R.Q : R.Q + 3].tolist()
        if q != self._q:
            self.vis.display(np.asarray(q))
            self._q = q
        p = row[R.P : R.P + 3]
        pd = row[R.PD : R.PD + 3].tolist()
        rho = float(row[R.RHO])
        if self._pd is None or _moved(pd, self._pd, POSE_TOL):
            self.desired.position = pd
            self._pd = pd
        if abs(rho - self._rho) > 1e-6:
            self.funnel.dimensions = (2 * rho, 2 * rho, 2 * rho)
            self._rho = rho
        contact = bool(np.any(np.abs(p - pd) >= rho))
        if contact != self._contact:
            self.funnel.color = CONTACT_RGB if contact else NOMINAL_RGB
            self._contact = contact
        for name, col, _ in FORCES:
            f = -row[col : col + 3]  # the force on the robot
            mag = float(np.linalg.norm(f))
            show = mag >= MIN_FORCE
            if show:
                tip = p + FORCE_SCALE * f
                self.arrows[name].points = np.array([[p, tip]], dtype=np.float32)
                self.labels[name].position = tip
                self.labels[name].text = f"{name} {mag:.1f} N"
            if show != self._shown[name]:
                self.arrows[name].visible = show
                self.labels[name].visible = show
                self._shown[name] = show
        self._frame += 1
        if not self._dragging and self._frame % GIZMO_EVERY == 0:
            self.gizmo.position = p

    # ------------------------------------------------------------------ drag to push
    def _gizmo_moved(self, event: Any) -> None:
        if event.phase == "end":
            self._dragging = False
            self._on_drag(None)
        else:
            self._dragging = True
            self._on_drag(np.asarray(event.target.position, dtype=float))
