"""The scene label's layout (viewer.label_layout): projection and its inverse, and a label kept inside the canvas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from viewer.arm import Arrows
from viewer.label_layout import EM_OF_HEIGHT, MARGIN, SHEET_TOP, Camera, lay_out, place, project, text_box, unproject

LONG = "funnel ×50\nVPP (proposed) (solid): CONTACT REACTION\nstiff impedance (translucent): nominal\npulse peak 40.0 N"


SHAPES = [(608, 768, False), (1493, 1080, False), (390, 844, True), (195, 422, True)]
"""(canvas width, height, a phone's): a laptop's between the panels, a projector's, a phone's, a phone's at half resolution."""


def looking(eye: tuple[float, float, float], at: tuple[float, float, float], width: float = 608, height: float = 768) -> Camera:
    """A camera at ``eye`` looking at ``at`` with +z up (viser's convention: x right, y down, z forward)."""
    e, a = np.asarray(eye, float), np.asarray(at, float)
    z = (a - e) / np.linalg.norm(a - e)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    q = (w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w))
    return Camera(wxyz=q, position=eye, fov=math.radians(75.0), width=width, height=height)


def test_the_point_looked_at_is_the_canvas_centre_and_up_is_up() -> None:
    cam = looking((1.0, -1.3, 0.75), (0.2, 0.1, 0.3))
    uv, z = project(cam, np.array([[0.2, 0.1, 0.3], [0.2, 0.1, 0.5]]))
    assert uv[0] == pytest.approx([304.0, 384.0]) and z[0] > 0
    assert uv[1][1] < uv[0][1]  # 20 cm higher is higher on the canvas (y grows downward)


@given(st.floats(-300, 900), st.floats(-300, 1100), st.floats(0.3, 5.0))
def test_unproject_inverts_project(u: float, v: float, depth: float) -> None:
    cam = looking((1.0, -1.3, 0.75), (0.2, 0.1, 0.3))
    p = unproject(cam, (u, v), depth)
    uv, z = project(cam, p[None, :])
    assert uv[0] == pytest.approx([u, v], abs=1e-6) and z[0] == pytest.approx(depth)


@given(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-0.5, 1.5), st.sampled_from(SHAPES))
def test_a_label_laid_out_lies_inside_the_canvas_wherever_the_box_is(x: float, y: float, z: float, shape: tuple[int, int, bool]) -> None:
    """Even a box off the canvas (zoomed in, panned away) gets its label inside it, while it is in front of the camera;
    on a canvas too narrow for the text at EM_OF_HEIGHT the text is smaller, never cut."""
    *size, phone = shape  # a laptop's canvas between the two panels is taller than wide too: only a phone has the sheet
    cam = looking((2.0, -2.6, 1.5), (0.0, 0.0, 0.3), *size)
    centre = np.array([x, y, z])
    layout = lay_out(cam, centre, 0.05, LONG, phone=phone)
    _, depth = project(cam, centre[None, :])
    if depth[0] <= 0.1:  # behind the camera, or the box around it: nothing to lay out against
        return
    assert layout is not None
    u, v = project(cam, (centre + layout.offset)[None, :])[0][0].tolist()
    assert (u, v) == pytest.approx(layout.corner)
    w, h = text_box(LONG, layout.em)
    m = MARGIN * size[1]
    bottom = size[1] * (SHEET_TOP if phone else 1.0) - m  # a phone's control sheet covers the rest
    assert m - 1e-6 <= u and u + w <= size[0] - m + 1e-6
    assert m - 1e-6 <= v and v + h <= bottom + 1e-6
    assert layout.em <= EM_OF_HEIGHT * size[1] + 1e-9
    # the em the label is drawn with in the scene, projected at the box's depth, is the em laid out
    assert layout.height * cam.focal / depth[0] == pytest.approx(layout.em)


def test_the_text_is_the_same_fraction_of_the_canvas_whatever_its_pixels() -> None:
    """The camera reports device pixels (a pixel ratio of 2, or viser's lowered resolution under load): the layout
    is the same in fractions of the canvas."""
    a = lay_out(looking((2.0, -2.6, 1.5), (0.0, 0.0, 0.3), 608, 768), np.zeros(3), 0.05, LONG)
    b = lay_out(looking((2.0, -2.6, 1.5), (0.0, 0.0, 0.3), 2 * 608, 2 * 768), np.zeros(3), 0.05, LONG)
    assert a is not None and b is not None
    assert b.offset == pytest.approx(a.offset) and b.height == pytest.approx(a.height) and b.em == pytest.approx(2 * a.em)


def test_the_label_goes_under_the_box_where_there_is_room_and_above_it_where_not() -> None:
    cam = looking((1.0, -1.3, 0.75), (0.2, 0.1, 0.3), 1000, 768)
    corners = 0.3 + 0.02 * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
    uv, _ = project(cam, corners)
    spot = place(cam, corners, (100.0, 40.0))
    assert spot is not None and spot[1] > uv[:, 1].max()  # under
    low = looking((1.0, -1.3, 0.75), (0.3, 0.3, 0.75), 1000, 768)  # the box near the canvas's bottom edge
    uv, _ = project(low, corners)
    spot = place(low, corners, (100.0, 300.0))
    assert spot is not None and spot[1] + 300.0 < uv[:, 1].min()  # above
    tall = looking((1.0, -1.3, 0.75), (0.2, 0.1, 0.3), 390, 844)
    spot = place(tall, corners, (100.0, 40.0))
    assert spot is not None and spot[1] > project(tall, corners)[0][:, 1].max()  # a tall canvas between two panels: under
    spot = place(tall, corners, (100.0, 40.0), phone=True)
    assert spot is not None and spot[1] + 40.0 <= SHEET_TOP * 844  # a phone's: above the control sheet


def test_the_text_box_grows_with_lines_capitals_and_em() -> None:
    one, two = text_box("nominal"), text_box("nominal\nnominal")
    assert two[1] > one[1] and two[0] == one[0]
    assert text_box("NOMINAL")[0] > one[0]
    assert text_box("nominal", 13.0) == pytest.approx((13.0 * one[0], 13.0 * one[1]))


def test_a_camera_without_a_canvas_is_refused() -> None:
    with pytest.raises(ValueError, match="canvas"):
        Camera(wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 0.0), fov=1.0, width=0.0, height=100.0)


def test_the_force_arrows_make_no_labels_of_their_own() -> None:
    """The scene has one label (viewer.scene): the arrows give it their lines, so no two labels can overlap."""

    class Scene:
        labels = 0

        def add_label(self, *a: object, **k: object) -> None:
            Scene.labels += 1

        def add_arrows(self, *a: object, **k: object) -> object:
            return type("Handle", (), {"visible": False})()

    Arrows(Scene(), "/forces")
    assert Scene.labels == 0
