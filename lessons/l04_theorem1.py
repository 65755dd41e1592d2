"""Lesson 4 — Theorem 1: the scalar law (14), invariance of D0 for Delta <= pi k / 4, varsigma1, varsigma2 and ell (24)."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence

import numpy as np

from lessons._page import Claims, Page, lesson_main
from vpp.errors import NoInvariantSet
from vpp.invariant_set import condition_17, invariant_set, invariant_set_numeric, max_disturbance
from vpp.performance import Performance
from vpp.scalar import simulate_scalar
from vpp.transformation import h

NUMBER = 4
TITLE = "Theorem 1"
MARKDOWN = "04_theorem1.md"

KS = 5.0
FUNNEL = Performance()  # rho0 = 20 mm, rho_inf = 1 mm, l = 20 1/s

DISTURBANCES: dict[str, Callable[[float], Callable[[float], float]]] = {
    "constant +Delta (worst case)": lambda delta: lambda t: delta,
    "Delta sin(2 pi 3 t)": lambda delta: lambda t: delta * math.sin(6.0 * math.pi * t),
    "Delta cos(7 t) sin(3 t + 1)": lambda delta: lambda t: delta * math.cos(7.0 * t) * math.sin(3.0 * t + 1.0),
}


def check() -> list[str]:
    c = Claims("lesson 4")
    # closed form (24) against the numerical roots of h(|x|) = Delta / k
    worst = 0.0
    for k in (0.1, 0.4, 1.0, 3.0):
        for frac in (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 1.0):
            delta = frac * max_disturbance(k)
            a, b = invariant_set(delta, k), invariant_set_numeric(delta, k)
            worst = max(worst, abs(a.varsigma1 - b.varsigma1), abs(a.varsigma2 - b.varsigma2))
            if 0.0 < frac:
                worst = max(worst, abs(float(h(a.varsigma2)) - delta / k), abs(a.varsigma1 - a.ell), abs(a.varsigma2 - (1 - a.ell)))
    c.claim(
        worst < 1e-9,
        f"(24) varsigma1 = ell, varsigma2 = 1 - ell, ell = arcsin(4 Delta/(pi k))/pi match the numerical roots (max deviation {worst:.1e})",
    )
    c.value("roots_dev", worst, "{:.0e}")
    c.claim(
        invariant_set(max_disturbance(0.4), 0.4).varsigma2 == 0.5,
        "at Delta = pi k / 4 the set shrinks to |x| <= 1/2 (varsigma1 = varsigma2 = 1/2)",
    )
    k = 0.4
    try:
        invariant_set(1.001 * max_disturbance(k), k)
        raised = False
    except NoInvariantSet:
        raised = True
    c.claim(
        raised and condition_17(max_disturbance(k), k) and not condition_17(1.001 * max_disturbance(k), k),
        f"(17) Delta <= h_M k = pi k/4 = {max_disturbance(k):.4f} for k = {k}; beyond it there is no invariant set",
    )
    # invariance: start on the boundary of D0, |x(0)| = varsigma2, any |d| <= Delta
    worst_excess = -1.0
    runs = 0
    for k in (0.1, 0.4, 1.0):
        for frac in (0.25, 0.75, 0.95, 1.0):
            delta = frac * max_disturbance(k)
            s2 = invariant_set(delta, k).varsigma2
            for make in DISTURBANCES.values():
                run = simulate_scalar(make(delta), s2 * FUNNEL.rho0, 0.6, FUNNEL, k=k, ks=KS, n_out=601)  # rho(0.6 s) ~ rho_inf
                worst_excess = max(worst_excess, float(np.max(np.abs(run.x))) - s2)
                runs += 1
    c.claim(
        worst_excess < 1e-6,
        f"D0 is invariant: {runs} runs from |x(0)| = varsigma2, max_t |x| - varsigma2 = {worst_excess:.1e} (k in 0.1..1, Delta <= pi k/4)",
    )
    c.value("runs", runs, "{:d}")
    c.value("excess", max(worst_excess, 0.0), "{:.0e}")
    # escape: a constant disturbance above pi k / 4 pushes x out of D
    escapes = []
    for k in (0.1, 0.4, 1.0):
        delta = 1.1 * max_disturbance(k)
        run = simulate_scalar(DISTURBANCES["constant +Delta (worst case)"](delta), 0.0, 2.0, FUNNEL, k=k, ks=KS, n_out=2001)
        out = np.flatnonzero(np.abs(run.x) >= 1.0)
        escapes.append(float(run.t[out[0]]) if out.size else math.nan)
    c.claim(
        all(math.isfinite(t) for t in escapes),
        "Delta = 1.1 pi k/4 (constant): x leaves D at t = " + ", ".join(f"{t:.3f} s" for t in escapes) + " for k = 0.1, 0.4, 1",
    )
    for kk, te in zip(("01", "04", "1"), escapes, strict=True):
        c.value(f"escape_{kk}", te, "{:.3f}")
    s04 = invariant_set(0.2, 0.4)
    c.value("s1_02", s04.varsigma1, "{:.4f}")
    c.value("s2_02", s04.varsigma2, "{:.4f}")
    c.value("dmax04", max_disturbance(0.4), "{:.3f}")
    return c.done()


def build(page: Page) -> None:
    gui = page.gui
    with page.folder("Theorem 1: x' = (-k h(x) + d(t)) / rho(t) - ks x"):
        k_s = gui.add_slider("k", min=0.05, max=1.0, step=0.01, initial_value=0.4)
        d_s = gui.add_slider("Delta", min=0.0, max=0.8, step=0.005, initial_value=0.2)
        shape = gui.add_dropdown("d(t)", tuple(DISTURBANCES), initial_value="constant +Delta (worst case)")
        readout = page.readout()
    p_h = page.plot("k h(x) and the level Delta: the roots are varsigma1, varsigma2", ["k h(x)", "Delta"], x_label="x")
    p_x = page.plot("x(t) from the edge of D0 (or from 0.99 if there is none)", ["x", "+varsigma2", "edge of D"])
    scene = page.server.scene
    scene.add_box("/D", color=(200, 200, 200), dimensions=(2.0, 0.1, 0.02), position=(0.0, 0.0, 0.0))
    d0 = scene.add_box("/D0", color=(44, 160, 44), dimensions=(1.0, 0.12, 0.04), position=(0.0, 0.0, 0.01))
    scene.add_label("/D/label", "D = (-1, 1)", position=(0.85, 0.0, 0.08))
    d0_label = scene.add_label("/D0/label", "D0", position=(0.0, 0.0, 0.08))
    page.server.initial_camera.position = (0.0, -2.2, 1.0)
    page.server.initial_camera.look_at = (0.0, 0.0, 0.0)
    xs = np.linspace(0.0, 1.3, 521)

    def update() -> None:
        k, delta = float(k_s.value), float(d_s.value)
        p_h.update(xs, k * h(xs), np.full(xs.size, delta))
        dmax = max_disturbance(k)
        try:
            s = invariant_set(delta, k)
        except NoInvariantSet:
            s = None
        x0 = s.varsigma2 if s is not None else 0.99
        run = simulate_scalar(DISTURBANCES[shape.value](delta), x0 * FUNNEL.rho0, 1.5, FUNNEL, k=k, ks=KS, n_out=751)
        p_x.update(run.t, run.x, np.full(run.t.size, s.varsigma2 if s else np.nan), np.ones(run.t.size))
        if s is not None:
            d0.visible = True
            d0.scale = (2.0 * s.varsigma2, 1.0, 1.0)
            d0_label.visible = True
            readout.content = (
                f"(17) holds: Delta = {delta:.3f} <= pi k/4 = {dmax:.3f}. varsigma1 = {s.varsigma1:.4f}, "
                f"**D0 = {{|x| <= varsigma2 = {s.varsigma2:.4f}}}**, ell = {s.ell:.4f}. max|x| = {np.max(np.abs(run.x)):.4f}"
            )
        else:
            d0.visible = False
            d0_label.visible = False
            readout.content = (
                f"(17) fails: Delta = {delta:.3f} > pi k/4 = {dmax:.3f}: **no invariant set**. "
                f"From x = 0.99, max|x| = {np.max(np.abs(run.x)):.2f}" + (" (left D)" if np.max(np.abs(run.x)) >= 1 else "")
            )

    page.recompute(update, [k_s, d_s, shape])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
