"""Scene pieces of the arm: Pinocchio's ViserVisualizer in one scope, its force arrows, and pose updates
sent only when they changed.
"""

from __future__ import annotations

import functools
import io
import math
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import NDArray
from pinocchio.visualize import ViserVisualizer
from pinocchio.visualize.viser_visualizer import MESH_TYPES

from viewer.viser_private import MeshFilesOnce, send_position, send_wxyz
from vpp.records import Record

FORCE_SCALE = 0.006
"""Arrow length per newton [m/N]."""
MIN_FORCE = 0.05
"""Forces below this are not drawn [N]."""
FORCES = (("pulse", (220, 0, 150)), ("obstacle", (0, 150, 140)), ("drag", (70, 70, 70)))
"""(kind of source (vpp.records.FORCE_KINDS), colour): colours apart from the arms' own (the paper arm is blue and orange)."""
FADE_S = 1.5
"""A force that ended stays drawn at its peak this long, fading [s of simulated time]."""
FADE_STEPS = 8
"""Colour steps of the fade (a colour message per step, not per frame)."""
FADE_TO = 245
"""The grey level the arrow fades to (near the background)."""
POSE_TOL = 1e-5
"""Pose changes below this (m, or quaternion components) are not sent."""


def moved(a: list[float], b: list[float], tol: float) -> bool:
    """Some component differs by more than tol (a loop: a generator in any() costs twice as much here)."""
    for x, y in zip(a, b, strict=True):
        if abs(x - y) > tol:
            return True
    return False


def _turns_in_place(joint: Any) -> bool:
    """A revolute joint (Pinocchio's JointModelR*: RX, RY, RZ, RevoluteUnaligned, the unbounded ones): it turns
    about an axis through its origin, so its placement on its parent (liMi) keeps its translation."""
    return bool(joint.shortname().startswith("JointModelR"))


@dataclass(slots=True)
class _Joint:
    """A joint's scene node and what was last sent of its pose on its parent joint."""

    node: Any
    fixed: bool  # a revolute joint (or the universe): its position on its parent never changes
    position: list[float] | None = None
    wxyz: list[float] | None = None


@functools.lru_cache(maxsize=64)
def _glb(path: str, scale: tuple[float, ...]) -> bytes:
    """A mesh file, scaled, as the GLB viser sends (parsing a UR5 .dae costs ~0.1 s: once, not per tab)."""
    scene = trimesh.load_scene(path)
    scene.apply_scale(np.asarray(scale))
    with io.BytesIO() as buffer:
        scene.export(buffer, file_type="glb")
        return buffer.getvalue()


@functools.lru_cache(maxsize=64)
def _triangles(path: str, scale: tuple[float, ...]) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A mesh file, scaled, as one triangle mesh (vertices, faces), for a one-colour (translucent) arm."""
    mesh = trimesh.load_scene(path).to_mesh()
    mesh.apply_scale(np.asarray(scale))
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _scale(scale: Any) -> tuple[float, ...]:
    """A mesh scale as a cache key."""
    return tuple(np.ravel(scale).tolist())


def warm_meshes(visual_model: Any) -> None:
    """Read a robot's mesh files into the caches now (at start-up, not in the first tab's connect): the geometries
    that Pinocchio's visualizer loads from a file (its MESH_TYPES, and a convex hull that has a file), as the
    solid arm draws them (GLB) and as the translucent comparison arm does (one triangle mesh)."""
    for g in visual_model.geometryObjects:
        if isinstance(g.geometry, MESH_TYPES) or (isinstance(g.geometry, coal.Convex) and g.meshPath):
            _glb(g.meshPath, _scale(g.meshScale))
            _triangles(g.meshPath, _scale(g.meshScale))


class ScopedVisualizer(MeshFilesOnce, ViserVisualizer):
    """Pinocchio's ViserVisualizer drawing into one scope: a ViserServer (shared) or a ClientHandle (one tab).

    ViserVisualizer only uses ``viewer.scene``; its initViewer insists on a
    ViserServer, so this one takes anything with a scene. A colour override
    applies to mesh files of every format (Pinocchio's ignores it for .dae,
    the UR5's), so the comparison arm is translucent on every robot.
    """

    def initViewer(self, viewer: Any = None, **_: Any) -> None:  # noqa: N802 - Pinocchio's name
        self.viewer = viewer
        self.frames: dict[str, Any] = {}
        self._joints: dict[int, _Joint] = {}  # joint index -> its node

    def _joint_node(self, j: int, prefix: str) -> str:
        """The name of joint j's node, a child of its parent joint's node (made first if need be; the universe's: of prefix)."""
        if j not in self._joints:
            name = f"{prefix if j == 0 else self._joint_node(int(self.model.parents[j]), prefix)}/joint{j}"
            joint = _Joint(self.viewer.scene.add_frame(name, show_axes=False), j == 0 or _turns_in_place(self.model.joints[j]))
            if joint.fixed:  # where it stays on its parent (the universe does not move); sent even if (0, 0, 0), as above
                joint.position = self.model.jointPlacements[j].translation.tolist()
                send_position(joint.node, joint.position)
            self._joints[j] = joint
        return str(self._joints[j].node.name)

    def loadViewerGeometryObject(self, geometry_object: Any, prefix: str = "", color: Any = None) -> None:  # noqa: N802
        """As Pinocchio's, but a visual geometry hangs under a node of its joint, at its fixed placement on it.

        The joints' nodes are nested as the kinematic tree is: each one is posed relative to its parent
        joint (Pinocchio's liMi). Per frame only what moved is then sent: a revolute joint's rotation, its
        position on its parent being fixed (the paper arm and the UR5: at most 3 messages, not 5 or 6 world poses).
        """
        if prefix != self.visualRootNodeName:
            return super().loadViewerGeometryObject(geometry_object, prefix, color)
        parent = self._joint_node(int(geometry_object.parentJoint), prefix)
        super().loadViewerGeometryObject(geometry_object, parent, color)
        M = geometry_object.placement  # of the geometry on its joint
        x, y, z, w = pin.Quaternion(M.rotation).coeffs().tolist()
        node = self.frames[f"{parent}/{geometry_object.name}"]
        # sent even when it equals viser's default: a tab that showed another robot keeps a node of the same name's
        # old pose otherwise (the UR5's base plate stayed where the paper arm's base sits, 0.15 m below)
        send_position(node, M.translation.tolist())
        send_wxyz(node, [w, x, y, z])
        if getattr(node, "opacity", None) == 1.0:
            # Pinocchio passes every colour's alpha; viser draws any part given an opacity in the transparent
            # pass, sorted by distance, where the translucent funnel box drawn first hid the end-effector
            # sphere inside it in some poses. An opaque part is drawn as opaque.
            node.opacity = None

    def add_mesh_file(self, name: str, mesh_path: str, color: Any, scale: Any) -> Any:
        """As Pinocchio's (the file's own materials, or one colour), from meshes read once per process."""
        if color is None:
            return self.viewer.scene.add_glb(name, glb_data=_glb(mesh_path, _scale(scale)))
        vertices, faces = _triangles(mesh_path, _scale(scale))
        # an alpha of 1 is dropped by loadViewerGeometryObject, as for every part
        return self.viewer.scene.add_mesh_simple(name, vertices, faces, color=color[:3], opacity=color[3])

    def updatePlacements(self, geometry_type: Any) -> None:  # noqa: N802 - Pinocchio's name
        """The visual model: each joint's node to its pose on its parent joint (``display`` ran the forward
        kinematics, which sets liMi), sent only when it moved.

        viser's own check (np.allclose on every set) costs more than the message; a fixed joint placement
        (the position of a revolute joint) then costs nothing after the first frame.
        """
        if geometry_type != pin.GeometryType.VISUAL:
            return super().updatePlacements(geometry_type)
        liMi = self.data.liMi
        for j, joint in self._joints.items():
            if j == 0:  # the universe's node: posed when made
                continue
            M = liMi[j]
            if not joint.fixed:  # a joint that turns in place keeps the position it was given when made
                pos = M.translation.tolist()
                if joint.position is None or moved(pos, joint.position, POSE_TOL):
                    send_position(joint.node, pos)
                    joint.position = pos
            x, y, z, w = pin.Quaternion(M.rotation).coeffs().tolist()
            wxyz = [w, x, y, z]
            if joint.wxyz is None or moved(wxyz, joint.wxyz, POSE_TOL):
                send_wxyz(joint.node, wxyz)
                joint.wxyz = wxyz


_ZERO = (0.0, 0.0, 0.0)


class _Held:
    """What one arrow shows of its force: the peak so far (magnitude [N], force [N]) and when the force ended [s]."""

    __slots__ = ("peak", "force", "ended", "last_t", "step")

    def __init__(self) -> None:
        self.peak = 0.0
        self.force: NDArray[np.float64] | None = None
        self.ended: float | None = None
        self.last_t = -math.inf
        self.step = -1  # the fade step last sent (-1: full colour)


class Arrows:
    """The force arrows of one arm (one per source), and a line of text for each one shown: its magnitude in N.

    A push is short (the paper's pulse lasts 0.1 s): once a force ends, its arrow stays at the force's peak with
    the line "pulse peak 40.0 N" and fades to white over FADE_S of simulated time (then hides), so that a push
    cannot pass unseen. A force acting again, or the time going back (a restart, scrubbing), starts over. The lines
    are printed by the scene's one label (viewer.scene), not at the arrows' tips: labels of their own overlapped
    the funnel's beside the end effector.
    """

    def __init__(self, scene: Any, root: str, tag: str = "", light: bool = False) -> None:
        self.tag = tag
        self.arrows, self._shown = {}, {}
        self.texts: dict[str, str] = {}  # source -> the line of each arrow shown
        self.colours: dict[str, tuple[int, int, int]] = {}
        self._held: dict[str, _Held] = {}
        for name, rgb in FORCES:
            colour = tuple(int(c + (255 - c) * 0.5) for c in rgb) if light else rgb
            self.colours[name] = (colour[0], colour[1], colour[2])
            self.arrows[name] = scene.add_arrows(
                f"{root}/{name}", np.zeros((1, 2, 3)), colour, shaft_radius=0.01, head_radius=0.025, head_length=0.04, visible=False
            )
            self._shown[name] = False
            self._held[name] = _Held()

    def _fade(self, name: str, step: int) -> None:
        """The arrow's colour at fade step ``step`` of FADE_STEPS (0: its own colour), sent only when it changes."""
        held = self._held[name]
        if step == held.step:
            return
        k = step / FADE_STEPS
        self.arrows[name].colors = np.array([round(c + (FADE_TO - c) * k) for c in self.colours[name]], dtype=np.uint8)
        held.step = step

    def update(self, rec: Record, shown: bool = True, between: dict[str, list[float]] | None = None) -> None:
        """Each force of the recorded instant as an arrow at the end effector (none if not ``shown``); a force that
        ended is held at its peak, fading (FADE_S).

        ``between``: each kind's Fc of largest magnitude recorded after the instant drawn before (app.live.record.Ring.
        peaks). The peak is the recording's, not the frames': a busy page draws a few frames a second, and a 0.1 s
        push may fall between two of them (it is then held from this frame at its recorded peak)."""
        p: NDArray[np.float64] | None = None
        t = float(rec.t)
        for name, _ in FORCES:
            held = self._held[name]
            if t < held.last_t - 1e-9 or not shown:  # the time went back (a restart, scrubbing): nothing is held
                self._held[name] = held = _Held()
            held.last_t = t
            present = rec.fc_by_kind.get(name)
            passed = between.get(name) if between else None
            if present is None and passed is None and held.force is None and not self._shown[name]:
                continue  # no such force, none held, no arrow drawn: the frame of nearly every tab, at no cost
            if p is None:
                p = np.asarray(rec.p)
            f = -np.asarray(present if present is not None else _ZERO)  # the force on the robot
            mag = math.hypot(f[0], f[1], f[2])
            fp = -np.asarray(passed if passed is not None else _ZERO)
            mp = math.hypot(fp[0], fp[1], fp[2])
            show = shown and mag >= MIN_FORCE
            if show:
                if held.ended is not None:  # a new force: its own peak
                    held.peak, held.ended = 0.0, None
                for m, g in ((mag, f), (mp, fp)):
                    if m >= held.peak:
                        held.peak, held.force = m, g
                tip = p + FORCE_SCALE * f
                peak = f" (peak {held.peak:.1f} N)" if held.peak - mag > 0.05 * held.peak else ""
                text = f"{self.tag}{name} {mag:.1f} N{peak}"
                self._fade(name, 0)
            elif shown and (held.force is not None or mp >= MIN_FORCE):  # ended: held at its peak, fading, for FADE_S
                if mp >= MIN_FORCE:  # it acted since the last frame
                    if held.force is None or held.ended is not None:  # it came and went between two frames: its own peak
                        held.peak, held.force = 0.0, None
                    if mp >= held.peak:
                        held.peak, held.force = mp, fp
                    held.ended = t
                if held.ended is None:
                    held.ended = t
                age = t - held.ended
                show = age < FADE_S
                assert held.force is not None
                tip = p + FORCE_SCALE * held.force
                text = f"{self.tag}{name} peak {held.peak:.1f} N"
                if show:
                    self._fade(name, min(FADE_STEPS, 1 + int(age / FADE_S * FADE_STEPS)))
                else:
                    held.force = None
            if show:
                self.arrows[name].points = np.array([[p, tip]], dtype=np.float32)
                self.texts[name] = text
            else:
                self.texts.pop(name, None)
            if show != self._shown[name]:
                self.arrows[name].visible = show
                self._shown[name] = show

    def lines(self) -> list[str]:
        """The line of each arrow shown, in FORCES's order."""
        return [self.texts[name] for name, _ in FORCES if name in self.texts]

    def remove(self) -> None:
        for h in self.arrows.values():
            h.remove()
