"""Lesson 0 — The toolkit: Lyapunov functions and sublevel sets, ultimate bounds, ISS, the comparison lemma,
the manipulator equations with the Christoffel C, and the Slotine-Li idea, each on a small example."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.figure import Figure
from scipy.integrate import solve_ivp

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.robot import Robot, load
from vpp.theorem2 import mp_eigen_range

NUMBER = 0
TITLE = "The toolkit"
MARKDOWN = "00_toolkit.md"

A = 2.0
"""Rate [1/s] of the scalar example x' = -A x + d(t)."""
DELTA = 0.5
"""Bound of its disturbance, |d(t)| <= DELTA."""
LAMBDA = 5.0
"""Slotine-Li's Lambda [1/s] in the example s = e' + Lambda e."""


def scalar_run(x0: float, d: Callable[[float], float], a: float = A, t_end: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    """(t, x) of x' = -a x + d(t) from x0 (RK45, tight tolerances)."""
    sol = solve_ivp(lambda t, x: [-a * x[0] + d(t)], (0.0, t_end), [x0], rtol=1e-10, atol=1e-12, max_step=0.01, dense_output=False)
    return sol.t, sol.y[0]


DISTURBANCES: dict[str, Callable[[float], float]] = {
    "Δ (constant)": lambda t: DELTA,
    "Δ sin(5 t)": lambda t: DELTA * math.sin(5.0 * t),
    "Δ sign(sin(3 t))": lambda t: DELTA * math.copysign(1.0, math.sin(3.0 * t)),
}


def christoffel_c(robot: Robot, q: np.ndarray, v: np.ndarray, d: float = 1e-6) -> np.ndarray:
    """C(q, q')_ij = sum_k Gamma_ijk q'_k, Gamma_ijk = (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i)/2, by central differences of H."""
    n = q.size
    dH = np.empty((n, n, n))  # dH[k] = dH/dq_k
    for k in range(n):
        step = np.zeros(n)
        step[k] = d
        dH[k] = (robot.mass_matrix(q + step) - robot.mass_matrix(q - step)) / (2 * d)
    c = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            c[i, j] = sum(0.5 * (dH[k][i, j] + dH[j][i, k] - dH[i][j, k]) * v[k] for k in range(n))
    return c


def pendulum_c(q: float, v: float) -> float:
    """C of the one-joint example H(q) = 2 + cos q: C = H'(q) q' / 2 (Christoffel, n = 1)."""
    return 0.5 * (-math.sin(q)) * v


def _ratio() -> float:
    lam_min, lam_max = mp_eigen_range(load("paper"))
    return math.sqrt(lam_max / lam_min)


def _decade_time() -> float:
    """Time [s] for L to fall a hundredfold under L' <= -(2 kv / lam_M) L (lesson 7's free motion), by the comparison lemma."""
    _, lam_max = mp_eigen_range(load("paper"))
    return math.log(100.0) * lam_max / (2.0 * VPPGains().kv)


EXERCISES = (
    Exercise(
        "l00_ultimate",
        "x' = -2 x + d(t), |d| <= 0.5 (x and d pure numbers): the infimum of the ultimate bounds on |x|:",
        lambda: DELTA / A,
        tol=0.002,
        hint="V = x^2/2 decreases wherever |x| > |d|/a",
    ),
    Exercise(
        "l00_norm_bound",
        "Lesson 7's arm: an energy bound ||s|| <= mu in the metric of Mp becomes ||s|| <= sqrt(lam_M/lam_m) mu."
        " The factor sqrt(lam_M/lam_m):",
        _ratio,
        tol=0.02,
        hint="lam_m = 0.195 kg, lam_M = 2.57 kg over the task",
    ),
    Exercise(
        "l00_comparison",
        "The comparison lemma on L' <= -(2 kv/lam_M) L with kv = 30 N s/m, lam_M = 2.57 kg: the time in s after which the bound"
        " guarantees that L has fallen a hundredfold:",
        _decade_time,
        tol=0.002,
        unit="s",
        hint="L(t) <= L(0) exp(-2 kv t / lam_M)",
    ),
    Exercise(
        "l00_christoffel",
        "One joint with H(q) = 2 + cos q in kg m^2: the Christoffel C in kg m^2/s at q = pi/2 rad, q' = 2 rad/s:",
        lambda: pendulum_c(math.pi / 2, 2.0),
        tol=0.005,
        unit="kg m^2/s",
        hint="n = 1: C = (1/2) H'(q) q'",
    ),
    Exercise(
        "l00_slotine",
        "Slotine-Li: s = e' + 5 e is held at 0 from t = 0 and e(0) = 1 mm. The error e(0.5 s) in mm:",
        lambda: math.exp(-LAMBDA * 0.5),
        tol=0.001,
        unit="mm",
        hint="s = 0 means e' = -Lambda e",
    ),
)


def check() -> list[str]:
    c = Claims("lesson 0")
    # Lyapunov and sublevel sets: V = x^2/2, V' = -a x^2 + x d <= -|x| (a |x| - Delta) < 0 outside |x| <= Delta/a
    bound = DELTA / A
    worst_in, worst_out = -1.0, math.inf
    for name, d in DISTURBANCES.items():
        t, x = scalar_run(bound, d)
        worst_in = max(worst_in, float(np.max(np.abs(x))) - bound)
        t2, x2 = scalar_run(3.0, d)
        late = float(np.max(np.abs(x2[t2 >= 3.0])))
        worst_out = min(worst_out, bound - late)
        c.note(
            f"{name}: from the edge max|x| - Delta/a = {float(np.max(np.abs(x))) - bound:.1e}; from x = 3, max|x| after 3 s = {late:.4f}"
        )
    c.claim(
        worst_in < 1e-8,
        f"the sublevel set |x| <= Delta/a = {bound:.3f} is invariant: three disturbances from its edge (excess {worst_in:.1e})",
    )
    c.claim(
        worst_out > -3.0 * math.exp(-3.0 * A) - 1e-9,
        f"ultimate bound: from x = 3 every run is within |x| <= {bound:.3f} + 3 e^(-3a) after 3 s (margin to {bound:.3f}: {worst_out:.1e})",
    )
    c.value("ultimate", bound, "{:.2f}")
    # the ball itself need not be entered: with d = Delta from x = 3, x(t) = Delta/a + (3 - Delta/a) e^(-a t) > Delta/a
    t_c, x_c = scalar_run(3.0, DISTURBANCES["Δ (constant)"], t_end=8.0)
    c.claim(
        bool(np.all(x_c > bound)),
        f"d = Delta from x = 3: x(t) stays above Delta/a for all 8 s (min x - Delta/a = {float(np.min(x_c)) - bound:.1e}):"
        " the ultimate bound Delta/a is an infimum, not reached",
    )
    # ISS: |x(t)| <= |x0| e^{-a t} + sup|d| / a; the bound is met by the constant disturbance at the end
    t, x = scalar_run(3.0, DISTURBANCES["Δ (constant)"])
    iss = 3.0 * np.exp(-A * t) + bound
    c.claim(bool(np.all(np.abs(x) <= iss + 1e-9)), "ISS estimate |x0| e^(-a t) + sup|d|/a holds along the run from x = 3")
    c.value("x_end_const", float(x[-1]), "{:.4f}")
    # comparison lemma: v = x^2 under d = 0 obeys v' = -2 a v; the bound v0 e^(-2 a t) is met with equality
    t0, x0 = scalar_run(1.0, lambda t: 0.0)
    dev = float(np.max(np.abs(x0**2 - np.exp(-2 * A * t0))))
    c.claim(dev < 1e-8, f"comparison lemma, equality case: x(t)^2 = e^(-2 a t) to {dev:.1e}")
    c.value("ratio", _ratio(), "{:.2f}")
    lam_min, lam_max = mp_eigen_range(load("paper"))
    c.value("lam_m", lam_min, "{:.3f}")
    c.value("lam_M", lam_max, "{:.2f}")
    c.value("decade_ms", 1e3 * _decade_time(), "{:.0f}")
    # the manipulator equations: Pinocchio's C is the Christoffel one, and H' - 2C is skew
    robot = load("paper")
    rng = np.random.default_rng(0)
    worst_c, worst_skew = 0.0, 0.0
    for _ in range(5):
        q, v = rng.uniform(-1.5, 1.5, 3), rng.uniform(-2.0, 2.0, 3)
        cc = christoffel_c(robot, q, v)
        cp = robot.coriolis_matrix(q, v)
        worst_c = max(worst_c, float(np.max(np.abs(cc - cp))) / float(np.max(np.abs(cp))))
        step = 1e-6
        h_dot = (robot.mass_matrix(q + step * v) - robot.mass_matrix(q - step * v)) / (2 * step)
        n = h_dot - 2.0 * cp
        worst_skew = max(worst_skew, float(np.max(np.abs(n + n.T))) / float(np.max(np.abs(n))))
    c.claim(
        worst_c < 1e-6, f"Christoffel C by finite differences of H = Pinocchio's coriolis matrix at 5 random states (rel. {worst_c:.1e})"
    )
    c.claim(worst_skew < 1e-6, f"H' - 2C is skew-symmetric at the same states (|N + N^T|/|N| = {worst_skew:.1e})")
    c.value("pendulum_c", pendulum_c(math.pi / 2, 2.0), "{:.2f}")
    # Slotine-Li: with s = 0, e' = -Lambda e
    c.value("slotine_e", math.exp(-LAMBDA * 0.5), "{:.4f}")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l00_toolkit.png: x' = -a x + d(t) from the edge of its sublevel set and from outside; the comparison bound."""
    fig = Figure(figsize=(8.0, 3.0), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    bound = DELTA / A
    for name, d in DISTURBANCES.items():
        t, x = scalar_run(3.0, d)
        ax1.plot(t, x, lw=1.0, label=f"from 3, d = {name}")
        t, x = scalar_run(-bound, d)
        ax1.plot(t, x, lw=0.8, ls="--")
    ax1.axhspan(-bound, bound, color="C2", alpha=0.15, label="|x| <= Delta/a")
    ax1.set_xlabel("t [s]")
    ax1.set_ylabel("x")
    ax1.set_title("x' = -2x + d, |d| <= 0.5: invariance and ultimate bound", fontsize=8)
    ax1.legend(fontsize=6)
    t, x = scalar_run(3.0, DISTURBANCES["Δ sin(5 t)"])
    ax2.semilogy(t, np.abs(x), lw=1.0, label="|x(t)|, d = Delta sin(5t)")
    ax2.semilogy(t, 3.0 * np.exp(-A * t) + bound, "k--", lw=1.0, label="ISS: |x0| e^(-at) + sup|d|/a")
    ax2.semilogy(t, 3.0 * np.exp(-A * t), ":", color="0.4", lw=1.0, label="|x0| e^(-at) (d = 0)")
    ax2.set_xlabel("t [s]")
    ax2.set_title("the comparison lemma's bound", fontsize=8)
    ax2.legend(fontsize=6)
    return {"l00_toolkit.png": fig}


def build(page: Page) -> None:
    gui = page.gui
    with page.folder("x' = -a x + d(t), |d| <= Delta"):
        a_s = gui.add_slider("a [1/s]", min=0.5, max=10.0, step=0.1, initial_value=A)
        d_s = gui.add_slider("Δ", min=0.0, max=2.0, step=0.05, initial_value=DELTA)
        x0_s = gui.add_slider("x(0)", min=-3.0, max=3.0, step=0.1, initial_value=3.0)
        shape = gui.add_dropdown("d(t)", tuple(DISTURBANCES), initial_value="Δ sin(5 t)")
        readout = page.readout()
    p_x = page.plot("x(t) against the ultimate bound Delta/a", ["x", "+Delta/a", "-Delta/a"])

    def update() -> None:
        a, delta, x0 = float(a_s.value), float(d_s.value), float(x0_s.value)
        base = DISTURBANCES[shape.value]
        t, x = scalar_run(x0, lambda tt: (delta / DELTA) * base(tt), a=a)
        b = delta / a
        p_x.update(t, x, np.full(t.size, b), np.full(t.size, -b))
        late = float(np.max(np.abs(x[t >= t[-1] - 1.0])))
        readout.content = (
            f"ultimate bound Delta/a = **{b:.3f}**; max|x| over the last second = {late:.3f} (measured);"
            f" ISS: |x(t)| <= {abs(x0):.1f} e^(-{a:.1f} t) + {b:.3f}"
        )

    page.recompute(update, [a_s, d_s, x0_s, shape])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
