"""Lesson 3 — A potential that lets go: T, V, h of (7)-(13), the properties (10)-(12) and h_M = pi/4."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.transformation import C_H, H_M, T, T_prime, V, h, h_prime

NUMBER = 3
TITLE = "A potential that lets go"
MARKDOWN = "03_potential.md"


EXERCISES = (
    Exercise(
        "l03_half",
        "The smallest x in (0, 1) (a pure number, a fraction of the funnel) where the field is at half its peak, h(x) = h_M / 2:",
        lambda: brentq(lambda v: float(h(v)) - H_M / 2, 0.0, 0.5, xtol=1e-14),
        tol=0.002,
        hint="sin(pi x) = 1/2",
    ),
    Exercise(
        "l03_slope",
        "The field's slope at the origin, h'(0) (a pure number):",
        lambda: float(h(1e-6)) / 1e-6,
        tol=0.005,
        hint="h(x) = (pi/4) sin(pi x) for |x| < 1",
    ),
)


def check() -> list[str]:
    c = Claims("lesson 3")
    x = np.linspace(-3.0, 3.0, 60001)  # step 1e-4, includes -1, 0 and 1
    rng = np.random.default_rng(3)
    xr = np.concatenate([x, rng.uniform(-3.0, 3.0, 20000)])
    inside = np.abs(xr) < 1.0
    tt = T(xr)
    c.claim(
        bool(np.allclose(tt[inside], np.sin(np.pi * xr[inside] / 2), atol=1e-15) and np.all(tt[~inside] == np.sign(xr[~inside]))),
        "(7) T(x) = sin(pi x / 2) on D, saturated at +-1 outside",
    )
    c.claim(bool(np.allclose(V(xr), tt**2, atol=1e-15)), "(8) V = T^2 = (1 - cos pi x)/2 in D, 1 outside")
    c.claim(bool(np.allclose(h(xr), T_prime(xr) * tt, atol=1e-15)), "(9) h = T' T")
    c.claim(bool(np.all(h(xr[~inside]) == 0.0)), "(10) h(x) = 0 outside D = (-1, 1)")
    xh = xr * h(xr)
    c.claim(bool(np.all(xh >= 0.0) and np.all(xh <= C_H * xr**2 + 1e-15)), "(11) 0 <= x h(x) <= c_h x^2 with c_h = pi^2/4")
    small = np.array([1e-4, -1e-4])
    c.claim(bool(np.allclose(h(small) / small, C_H, rtol=1e-7)), f"... and c_h is tight: h(x)/x -> h'(0) = pi^2/4 = {C_H:.6f} as x -> 0")
    # (12): the peak of |h| by a bounded numerical maximisation of the library's h, against h_M = pi/4
    peak = minimize_scalar(lambda v: -float(h(v)), bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-10})
    hmax, arg = -float(peak.fun), float(peak.x)
    c.claim(
        abs(hmax - math.pi / 4) < 1e-12 and abs(arg - 0.5) < 1e-6 and float(np.max(np.abs(h(xr)))) <= hmax + 1e-15,
        f"(12) |h| <= h_M: the numerical peak {hmax:.12f} at |x| = {arg:.6f} is pi/4 = {H_M:.12f}, and no grid point exceeds it",
    )
    # exercise 4: where the field is at half its peak; derived x = 1/6 and 5/6, found by root finding on the library's h
    half = [brentq(lambda v: float(h(v)) - H_M / 2, a, b, xtol=1e-14) for a, b in ((0.0, 0.5), (0.5, 1.0))]
    c.claim(
        abs(half[0] - 1 / 6) < 1e-9 and abs(half[1] - 5 / 6) < 1e-9,
        f"h(x) = h_M / 2 at x = {half[0]:.6f} and {half[1]:.6f} (brentq): 1/6 and 5/6",
    )
    c.value("half1", half[0], "{:.4f}")
    c.value("half2", half[1], "{:.4f}")
    # h = (1/2) dV/dx by central finite differences, away from the kinks at +-1
    d = 1e-6
    xi = x[np.abs(np.abs(x) - 1.0) > 1e-3]
    fd = (V(xi + d) - V(xi - d)) / (2 * d)
    err = float(np.max(np.abs(h(xi) - fd / 2)))
    c.claim(err < 1e-8, f"(9) h = (1/2) dV/dx by finite differences (max deviation {err:.1e} < 1e-8)")
    c.value("h_over_x", float(h(1e-4)) / 1e-4, "{:.4f}")
    c.value("h_M", hmax, "{:.3f}")
    c.value("h099", float(h(0.99)), "{:.3f}")
    c.value("n_points", xr.size, "{:d}")
    fdh = (h(xi + d) - h(xi - d)) / (2 * d)
    errh = float(np.max(np.abs(h_prime(xi) - fdh)))
    c.claim(errh < 1e-6, f"h' matches the finite difference of h (max deviation {errh:.1e})")
    jump = [float(h(1 - 1e-9)), float(h(1 + 1e-9)), float(h(-1 + 1e-9)), float(h(-1 - 1e-9))]
    c.claim(max(abs(j) for j in jump) < 1e-8, "h is continuous at +-1 (it goes to 0 from inside)")
    hp_in, hp_out = float(h_prime(1 - 1e-9)), float(h_prime(1 + 1e-9))
    c.claim(abs(hp_in + C_H) < 1e-6 and hp_out == 0.0, f"h' is not: it jumps from {hp_in:.4f} = -pi^2/4 to {hp_out} at x = 1")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def build(page: Page) -> None:
    gui = page.gui
    xs = np.linspace(-1.6, 1.6, 641)
    with page.folder("Move the error"):
        x0 = gui.add_slider("x = e / ρ", min=-1.6, max=1.6, step=0.01, initial_value=0.5)
        readout = page.readout()
    p1 = page.plot("T(x), V(x) = T^2 and h(x) = T' T = V'/2", ["T", "V", "h"], x_label="x")
    p1.update(xs, T(xs), V(xs), h(xs))
    p2 = page.plot("(11): 0 <= x h(x) <= c_h x^2", ["x h(x)", "c_h x^2 (clipped at 1)"], x_label="x")
    p2.update(xs, xs * h(xs), np.minimum(C_H * xs**2, 1.0))
    # the scene: V(x) as a valley, a ball at x, an arrow for the restoring field -h(x)
    scene = page.server.scene
    pts = np.stack([xs, np.zeros_like(xs), V(xs)], axis=1)
    scene.add_spline_catmull_rom("/potential", points=pts, color=(30, 30, 30), thickness=0.01)
    scene.add_label("/potential/label", "V(x)", position=(1.3, 0.0, 1.1))
    ball = scene.add_icosphere("/ball", radius=0.05, color=(214, 39, 40))
    arrow = scene.add_spline_catmull_rom("/field", points=np.zeros((2, 3)) + 1e-3 * np.eye(3)[:2], color=(31, 119, 180), thickness=0.02)
    page.server.initial_camera.position = (0.0, -3.2, 0.9)
    page.server.initial_camera.look_at = (0.0, 0.0, 0.5)

    def update() -> None:
        x = float(x0.value)
        hx, vx = float(h(x)), float(V(x))
        mode = "inside D: nominal" if abs(x) < 1 else "outside D: the field has let go (h = 0)"
        readout.content = f"x = {x:.2f} ({mode}): T = {float(T(x)):.3f}, V = {vx:.3f}, h = {hx:.3f} (h_M = pi/4 = {H_M:.3f})"
        ball.position = (x, 0.0, vx + 0.05)
        tip = x - 0.8 * hx
        arrow.points = np.array([[x, 0.0, vx + 0.12], [tip if abs(tip - x) > 1e-3 else x + 1e-3, 0.0, vx + 0.12]])

    page.recompute(update, [x0])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
