"""Where the scene's one label goes on a tab's canvas, and how large: under the funnel box, never past the canvas's
edges, its text a fixed fraction of the canvas's height.

viser (1.1) draws a scene label in WebGL at a 3D point and anchors its text box there; it knows nothing of the
canvas's edges or of other labels, and the page gets no box to read back. So the scene has one label only (the
funnel's factor, each arm's mode and each force's magnitude, a line each: nothing to overlap), and the server lays
it out with the tab's own camera, which viser reports on every move: its pose, vertical field of view and canvas
size. The size is in device pixels, which the browser scales by its pixel ratio (and viser's adaptive resolution
changes under load), while a "screen"-sized label is a fixed number of CSS pixels: the server cannot tell one from
the other. So the label is sized in the scene (viser's ``font_size_mode="scene"``, its em ``font_scene_height``
metres tall), chosen at its depth so that its em is EM_OF_HEIGHT of the canvas's height: every length below is then a
fraction of the canvas, whatever the pixel ratio. The layout projects the funnel box to the canvas, puts the label's
top-left corner under it, slides it inside the canvas and turns that point back into 3D at the box's depth.

An upstream option on viser's label that keeps it inside the canvas (as three.js's CSS2D overlays or drei's ``Html``
with ``calculatePosition`` allow), or the canvas's CSS size in the camera message, would make this module unnecessary.

The text's width is estimated from its characters (viser's label font, measured on Chromium's screenshots at 12 px
per em: 0.55-0.58 em per lower-case character, 1.29 em per line; upper case and wide glyphs up to 1 em): the estimate
is on the large side, so a label laid out by it fits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

NARROW_EM = 0.6
"""Estimated width of a lower-case letter, digit or sign [em]."""
WIDE_EM = 0.84
"""Estimated width of an upper-case letter (and of the wide lower-case m and w) [em]."""
LINE_EM = 1.34
"""Estimated height of one line [em]."""
PAD_EM = 0.5
"""Extra width and height of the label's box (its background's padding) [em]."""
EM_OF_HEIGHT = 0.017
"""The label's em as a fraction of the canvas's height at scale 1 (13 CSS px on a 768 px tall canvas, 18 px on 1080)."""
MARGIN = 0.012
"""The least distance kept between the label's box and the canvas's edges, as a fraction of the canvas's height."""
GAP = 0.015
"""Gap between the funnel box's lowest projected point and the label's top, as a fraction of the canvas's height."""
SHEET_TOP = 0.46
"""On a phone the control panel is a sheet over the canvas's lower part, from this fraction of its height down
(viser's mobile layout, as first drawn): the label stays above it."""


@dataclass(frozen=True)
class Camera:
    """A tab's camera as viser reports it: ``wxyz`` and ``position`` are the camera's pose in the world (x right, y
    down, z forward, as OpenCV), ``fov`` the vertical field of view [rad], ``width`` x ``height`` the canvas [px]
    (device pixels, as viser reports them: only their ratios matter here)."""

    wxyz: tuple[float, float, float, float]
    position: tuple[float, float, float]
    fov: float
    width: float
    height: float

    def __post_init__(self) -> None:
        if not (0.0 < self.fov < math.pi) or not (self.width > 0 and self.height > 0):
            raise ValueError(f"a camera needs 0 < fov < pi and a canvas, got fov={self.fov}, {self.width}x{self.height}")

    @property
    def rotation(self) -> NDArray[np.float64]:
        """Camera-to-world rotation (columns: the camera's x, y, z axes in the world)."""
        w, x, y, z = self.wxyz
        n = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )

    @property
    def focal(self) -> float:
        """Focal length [px] (square pixels: the same across)."""
        return 0.5 * self.height / math.tan(0.5 * self.fov)


def project(camera: Camera, points: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World points (n, 3) -> (canvas px (n, 2) from the top-left corner, depth along the view (n,) [m])."""
    local = (np.asarray(points, dtype=float) - np.asarray(camera.position)) @ camera.rotation
    z = local[:, 2]
    f = camera.focal
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([0.5 * camera.width + f * local[:, 0] / z, 0.5 * camera.height + f * local[:, 1] / z], axis=1)
    return uv, z


def unproject(camera: Camera, uv: tuple[float, float], depth: float) -> NDArray[np.float64]:
    """The world point at canvas px ``uv`` and ``depth`` [m] along the view (project's inverse)."""
    f = camera.focal
    local = np.array([(uv[0] - 0.5 * camera.width) * depth / f, (uv[1] - 0.5 * camera.height) * depth / f, depth])
    return np.asarray(camera.position) + camera.rotation @ local


def text_box(text: str, em: float = 1.0) -> tuple[float, float]:
    """Estimated (width, height) of a label's text whose em is ``em`` long (on the large side)."""
    lines = text.split("\n")
    widest = max(sum(WIDE_EM if (c.isupper() or c in "mwMW") else NARROW_EM for c in line) for line in lines)
    return em * (widest + PAD_EM), em * (LINE_EM * len(lines) + PAD_EM)


def em_px(camera: Camera, text: str, scale: float = 1.0) -> float:
    """The label's em on ``camera``'s canvas [its px]: EM_OF_HEIGHT x ``scale`` of the height, less if the text would
    not fit across the canvas between the margins."""
    em = EM_OF_HEIGHT * scale * camera.height
    w, _ = text_box(text, em)
    room = camera.width - 2.0 * MARGIN * camera.height
    return em * min(1.0, room / w) if w > 0 else em


def place(camera: Camera, box: NDArray[np.float64], size: tuple[float, float], phone: bool = False) -> tuple[float, float] | None:
    """The canvas point [px] for the top-left corner of a label of ``size`` (w, h) [px] under the points ``box``
    (n, 3) (the funnel box's corners): centred under their lowest projection, GAP below it (above the box if there is
    no room below), and slid inside the canvas by MARGIN (on a ``phone``, above SHEET_TOP). None if the box is behind
    the camera."""
    uv, z = project(camera, box)
    if not np.all(z > 1e-6):
        return None
    w, h = size
    H = camera.height
    bottom = H * (SHEET_TOP if phone else 1.0) - MARGIN * H
    u = 0.5 * float(uv[:, 0].min() + uv[:, 0].max()) - 0.5 * w
    v = float(uv[:, 1].max()) + GAP * H
    if v + h > bottom:  # no room below the box: above it
        v = float(uv[:, 1].min()) - GAP * H - h
    u = max(min(u, camera.width - MARGIN * H - w), MARGIN * H)
    v = max(min(v, bottom - h), MARGIN * H)
    return u, v


@dataclass(frozen=True)
class Layout:
    """Where the label goes: ``offset`` from the box's centre [m] (a top-left anchor) and its em ``height`` [m] (viser's
    ``font_scene_height``); ``em`` and ``corner`` are the same on the canvas [px] (for tests)."""

    offset: NDArray[np.float64]
    height: float
    em: float
    corner: tuple[float, float]


def lay_out(camera: Camera, centre: NDArray[np.float64], half: float, text: str, scale: float = 1.0, phone: bool = False) -> Layout | None:
    """The label of ``text`` for the funnel box of centre ``centre`` and half-side ``half`` [m] on ``camera``'s canvas,
    its em EM_OF_HEIGHT x ``scale`` of the canvas's height: under the box and inside the canvas. None if the box is
    behind the camera."""
    c = np.asarray(centre, dtype=float)
    corners = c + half * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    em = em_px(camera, text, scale)
    spot = place(camera, corners, text_box(text, em), phone)
    if spot is None:
        return None
    _, depth = project(camera, c[None, :])
    d = float(depth[0])
    return Layout(offset=unproject(camera, spot, d) - c, height=em * d / camera.focal, em=em, corner=spot)
