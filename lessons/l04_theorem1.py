"""Lesson 4 — Theorem 1: the scalar law (14), invariance of D0 for Delta <= pi k / 4, varsigma1, varsigma2 and ell (24)."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.figure import Figure

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.errors import NoInvariantSet
from vpp.invariant_set import balance, invariant_set, invariant_set_numeric, max_disturbance, max_disturbance_with_ks
from vpp.performance import Performance
from vpp.scalar import simulate_scalar
from vpp.transformation import h

NUMBER = 4
TITLE = "Theorem 1"
MARKDOWN = "04_theorem1.md"


EXERCISES = (
    Exercise(
        "l04_smallest_k",
        "The smallest k [m/s] for which x stays below 0.1 under a constant Delta = 0.2 m/s (by (24)):",
        lambda: design_k(0.2, 0.1),
        tol=0.005,
        unit="m/s",
        hint="require ell = arcsin(4 Delta/(pi k))/pi <= 0.1",
    ),
    Exercise(
        "l04_ell",
        "ell of (24) for Delta = 0.2 m/s, k = 0.4 m/s (the size of the set x settles in):",
        lambda: invariant_set(0.2, 0.4).ell,
        tol=0.001,
        hint="ell = arcsin(4 Delta/(pi k))/pi",
    ),
)


KS = 5.0
FUNNEL = Performance()  # rho0 = 20 mm, rho_inf = 1 mm, l = 20 1/s

DISTURBANCES: dict[str, Callable[[float], Callable[[float], float]]] = {
    "constant +Δ (worst case)": lambda delta: lambda t: delta,
    "Δ sin(2π·3 t)": lambda delta: lambda t: delta * math.sin(6.0 * math.pi * t),
    "Δ cos(7 t) sin(3 t + 1)": lambda delta: lambda t: delta * math.cos(7.0 * t) * math.sin(3.0 * t + 1.0),
}


def constant(delta: float) -> Callable[[float], float]:
    """d(t) = Delta."""
    return lambda t: delta


def crossing(t: np.ndarray, x: np.ndarray, level: float = 1.0) -> float:
    """The first time |x| reaches ``level``, interpolated linearly between the output samples (nan if never)."""
    ax = np.abs(x)
    out = np.flatnonzero(ax >= level)
    if not out.size:
        return math.nan
    i = int(out[0])
    if i == 0:
        return float(t[0])
    return float(t[i - 1] + (level - ax[i - 1]) * (t[i] - t[i - 1]) / (ax[i] - ax[i - 1]))


def settle(delta: float, k: float, t_end: float = 1.5) -> float:
    """x at t_end of the scalar run from x(0) = 0 under the constant d = Delta (measured; rho(1.5 s) - rho_inf < 1e-14 m)."""
    return float(simulate_scalar(lambda t: delta, 0.0, t_end, FUNNEL, k=k, ks=KS, n_out=751).x[-1])


def design_k(delta: float, x_max: float) -> float:
    """The smallest k for which (24) puts varsigma1 = ell at x_max: k = 4 Delta / (pi sin(pi x_max)) (the exercise's answer)."""
    return 4.0 * delta / (math.pi * math.sin(math.pi * x_max))


def check() -> list[str]:
    c = Claims("lesson 4")
    # closed form (24) against the numerical roots of h(|x|) = Delta / k (brentq on the library's h)
    worst = 0.0
    for k in (0.1, 0.4, 1.0, 3.0):
        for frac in (0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 0.99):
            delta = frac * max_disturbance(k)
            a, b = invariant_set(delta, k), invariant_set_numeric(delta, k)
            worst = max(worst, abs(a.varsigma1 - b.varsigma1), abs(a.varsigma2 - b.varsigma2))
    c.claim(
        worst < 1e-9, f"(24) varsigma1 = ell, varsigma2 = 1 - ell match the numerical roots of h(|x|) = Delta/k (max deviation {worst:.1e})"
    )
    peak = invariant_set_numeric(max_disturbance(0.4), 0.4)
    c.claim(
        abs(peak.varsigma2 - 0.5) < 1e-6 and abs(peak.varsigma1 - 0.5) < 1e-6,
        f"at Delta = pi k/4 the roots merge at the numerical peak of h, x = {peak.varsigma2:.6f}: D0 = {{|x| <= 1/2}}",
    )
    k = 0.4
    try:
        invariant_set(1.001 * max_disturbance(k), k)
        raised = False
    except NoInvariantSet:
        raised = True
    c.claim(
        raised, f"(17) Delta <= h_M k = pi k/4 = {max_disturbance(k):.4f} for k = {k}; beyond it Theorem 1 gives no set (NoInvariantSet)"
    )
    c.value("dmax04", max_disturbance(0.4), "{:.3f}")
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
        f"D0 is invariant: {runs} runs from |x(0)| = varsigma2, max_t |x| - varsigma2 = {worst_excess:.1e} < 1e-6 (k in 0.1..1)",
    )
    c.value("runs", runs, "{:d}")
    # where x settles: not at varsigma1, at the balance k h(x) + ks rho_inf x = Delta
    s04 = invariant_set(0.2, 0.4)
    x_end = settle(0.2, 0.4)
    x_bal = balance(0.2, 0.4, KS, FUNNEL.rho_inf)
    c.claim(
        abs(x_end - x_bal) < 1e-6 and x_end < s04.varsigma1 - 1e-3,
        f"Delta = 0.2, k = 0.4: x settles at {x_end:.5f} (run, t = 1.5 s), the root {x_bal:.5f} of k h(x) + ks rho_inf x = Delta"
        f" (brentq), below varsigma1 = {s04.varsigma1:.5f}",
    )
    c.value("s1_02", s04.varsigma1, "{:.4f}")
    c.value("s2_02", s04.varsigma2, "{:.4f}")
    c.value("x_settle", x_end, "{:.4f}")
    c.value("x_balance", x_bal, "{:.4f}")
    # (17) is sufficient: with ks the loop holds a constant Delta up to Delta* = max(k h(x) + ks rho_inf x) > pi k/4
    star = max_disturbance_with_ks(0.4, KS, FUNNEL.rho_inf)
    between = 0.5 * (max_disturbance(0.4) + star)
    held = {f: simulate_scalar(constant(f * star), 0.0, 3.0, FUNNEL, k=0.4, ks=KS, n_out=3001) for f in (0.998, 1.002)}
    mid = simulate_scalar(lambda t: between, 0.0, 3.0, FUNNEL, k=0.4, ks=KS, n_out=3001)
    leave = crossing(held[1.002].t, held[1.002].x)
    c.claim(
        float(np.max(np.abs(mid.x))) < 1.0 and float(np.max(np.abs(held[0.998].x))) < 1.0 and math.isfinite(leave),
        f"with ks: Delta* = {star:.5f} > pi k/4 = {max_disturbance(0.4):.5f}; constant Delta = {between:.5f} and 0.998 Delta* stay in D"
        f" for 3 s (max|x| = {np.max(np.abs(mid.x)):.3f}, {np.max(np.abs(held[0.998].x)):.3f}); 1.002 Delta* leaves at {leave:.3f} s",
    )
    c.value("dstar04", star, "{:.4f}")
    c.value("dmid04", between, "{:.4f}")
    c.value("xmid04", float(np.max(np.abs(mid.x))), "{:.2f}")
    # escape: a constant disturbance 10 % above pi k/4 (also above Delta*) pushes x out of D
    escapes = []
    for k in (0.1, 0.4, 1.0):
        delta = 1.1 * max_disturbance(k)
        run = simulate_scalar(DISTURBANCES["constant +Δ (worst case)"](delta), 0.0, 2.0, FUNNEL, k=k, ks=KS, n_out=2001)
        escapes.append(crossing(run.t, run.x))
    c.claim(
        all(math.isfinite(t) for t in escapes),
        "Delta = 1.1 pi k/4 (constant): x leaves D at t = " + ", ".join(f"{t:.3f} s" for t in escapes) + " for k = 0.1, 0.4, 1",
    )
    for kk, te in zip(("01", "04", "1"), escapes, strict=True):
        c.value(f"escape_{kk}", te, "{:.3f}")
    # exercise 4 (design): the smallest k that keeps x below 0.1 under a constant Delta = 0.2
    k_min = design_k(0.2, 0.1)
    x_at, x_below = settle(0.2, k_min), settle(0.2, 0.97 * k_min)
    c.claim(
        x_at <= 0.1 < x_below,
        f"design: k = 4 Delta/(pi sin(0.1 pi)) = {k_min:.4f} m/s settles x at {x_at:.4f} <= 0.1 (run); 0.97 k: {x_below:.4f} > 0.1",
    )
    c.value("k_design", k_min, "{:.3f}")
    c.value("x_design", x_at, "{:.4f}")
    c.value("x_design_low", x_below, "{:.4f}")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l04_phase_line.png: the phase line of (16) at k = 0.4 and x(t) of three constant disturbances."""
    k = 0.4
    xs = np.linspace(0.0, 1.2, 601)
    fig = Figure(figsize=(8.0, 3.2), layout="constrained")
    a, b = fig.subplots(1, 2)
    a.plot(xs, k * h(xs), label="k h(x)")
    a.plot(xs, k * h(xs) + KS * FUNNEL.rho_inf * xs, "--", label=r"k h(x) + k$_s\rho_\infty$ x")
    a.axhline(0.2, color="k", lw=0.8)
    s = invariant_set(0.2, k)
    for x, name in ((s.varsigma1, r"$\varsigma_1$"), (s.varsigma2, r"$\varsigma_2$")):
        a.plot([x], [0.2], "o", color="C2")
        a.annotate(name, (x, 0.2), textcoords="offset points", xytext=(4, -14))
    a.axhline(max_disturbance(k), color="C3", lw=0.8, ls=":")
    a.text(0.02, max_disturbance(k) + 0.004, r"$\pi k/4$", color="C3")
    a.set_ylim(-0.01, 0.36)
    a.text(0.02, 0.205, r"$\Delta = 0.2$")
    a.set_xlabel("x = e/rho")
    a.set_ylabel("m/s")
    a.set_title("phase line of (16): field against the disturbance", fontsize=10)
    a.legend(fontsize=8, loc="upper right")
    for delta, label in (
        (0.2, r"$\Delta$ = 0.2"),
        (max_disturbance_with_ks(k, KS, FUNNEL.rho_inf) * 0.998, r"0.998 $\Delta^*$"),
        (1.1 * max_disturbance(k), r"1.1 $\pi k/4$"),
    ):
        run = simulate_scalar(constant(delta), 0.0, 1.5, FUNNEL, k=k, ks=KS, n_out=751)
        b.plot(run.t, np.clip(run.x, -0.1, 1.6), label=label)
    b.axhline(1.0, color="k", lw=0.8)
    b.set_ylim(-0.05, 1.6)
    b.set_xlabel("t [s]")
    b.set_ylabel("x (clipped at 1.6)")
    b.set_title("x(t) from 0 under a constant d, k = 0.4 m/s", fontsize=10)
    b.legend(fontsize=8, loc="center right")
    return {"l04_phase_line.png": fig}


def build(page: Page) -> None:
    gui = page.gui
    with page.folder("Theorem 1: x' = (-k h(x) + d(t)) / rho(t) - ks x"):
        k_s = gui.add_slider("k", min=0.05, max=1.0, step=0.01, initial_value=0.4)
        d_s = gui.add_slider("Δ", min=0.0, max=0.8, step=0.005, initial_value=0.2)
        shape = gui.add_dropdown("d(t)", tuple(DISTURBANCES), initial_value="constant +Δ (worst case)")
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
                f"**D0 = {{|x| <= varsigma2 = {s.varsigma2:.4f}}}**, ell = {s.ell:.4f}. max|x| = {np.max(np.abs(run.x)):.4f}; "
                f"a constant Delta settles at k h(x) + ks rho_inf x = Delta: x = {balance(delta, k, KS, FUNNEL.rho_inf):.4f}"
            )
        else:
            d0.visible = False
            d0_label.visible = False
            star = max_disturbance_with_ks(k, KS, FUNNEL.rho_inf)
            beyond = "Theorem 1 gives no set, but Delta <= Delta* (the ks term holds it)" if delta <= star else "**beyond Delta* too**"
            readout.content = (
                f"(17) fails: Delta = {delta:.3f} > pi k/4 = {dmax:.3f}; Delta* = max(k h + ks rho_inf x) = {star:.4f}: {beyond}. "
                f"From x = 0.99, max|x| = {np.max(np.abs(run.x)):.2f}" + (" (left D)" if np.max(np.abs(run.x)) >= 1 else "")
            )

    page.recompute(update, [k_s, d_s, shape])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
