"""Lesson 6 — The robot in operational space: (25)-(30), Mp positive definite, Mp' - 2 Cp skew-symmetric (and Mp' - Cp not)."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import viser.transforms as vtf
from matplotlib.figure import Figure

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.experiments import pulse_experiment
from vpp.robot import Robot, load
from vpp.simulation import run
from vpp.task_inertia import task_poses
from vpp.theorem2 import mp_eigen_range

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 6
TITLE = "The robot in operational space"
MARKDOWN = "06_operational_space.md"


def _end_accel() -> float:
    """p''_x [m/s^2] of a 1 N push along x at the task's end pose, at rest: (Mp^-1)_xx (exercise 3's answer)."""
    robot = load("paper")
    return float(np.linalg.inv(robot.Mp(task_poses(robot)[-1]))[0, 0])


EXERCISES = (
    Exercise(
        "l06_accel",
        "The acceleration p''_x [m/s^2] of the hand at rest at the task's end pose under a 1 N push along x, gravity held:",
        _end_accel,
        tol=0.02,
        unit="m/s^2",
        hint="p'' = Mp^-1 F: read the xx entry of Mp^-1",
    ),
    Exercise(
        "l06_lam_min",
        "The ratio lam_max/lam_min of Mp's extreme eigenvalues over the paper's task (no unit):",
        lambda: mp_eigen_range(load("paper"))[1] / mp_eigen_range(load("paper"))[0],
        tol=0.05,
        hint="the extremes are at different poses: the page's readout along the task",
    ),
)


def mp_dot(robot: Robot, q: np.ndarray, v: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """dMp/dt along q' = v by a central finite difference: (Mp(q + eps v) - Mp(q - eps v)) / (2 eps)."""
    return (robot.Mp(q + eps * v) - robot.Mp(q - eps * v)) / (2.0 * eps)


def skew_residual(a: np.ndarray) -> float:
    """||A + A^T|| / ||A||: 0 for a skew-symmetric matrix."""
    return float(np.linalg.norm(a + a.T) / np.linalg.norm(a))


def check() -> list[str]:
    c = Claims("lesson 6")
    robot = load("paper")
    _, res = pulse_experiment(10.0, robot=robot)  # the paper's motion, with a 10 N pulse
    idx = np.linspace(50, res.t.size - 700, 40).astype(int)  # while the arm moves (it stops at T = 3 s)
    sym, lam_min, lam_max, skew2, skew1, model_err, mp_err = 0.0, np.inf, 0.0, 0.0, np.inf, 0.0, 0.0
    for i in idx:
        q, v, u, fc = res.q[i], res.qd[i], res.u[i], res.fc[i]
        Mp, Cp, Gp, J = robot.Mp(q), robot.Cp(q, v), robot.Gp(q), robot.jacobian(q)
        sym = max(sym, float(np.linalg.norm(Mp - Mp.T) / np.linalg.norm(Mp)))
        lam = np.linalg.eigvalsh(0.5 * (Mp + Mp.T))
        lam_min, lam_max = min(lam_min, float(lam[0])), max(lam_max, float(lam[-1]))
        # (26) measured: push the end effector at rest with a unit force along each axis (gravity held by u = G);
        # the forward dynamics (ABA) gives p'' = J q'', and Mp p'' = -F must hold for every F
        for f in np.eye(3):
            qdd_f = robot.forward_dynamics(q, np.zeros(3), robot.gravity(q) - J.T @ f)
            mp_err = max(mp_err, float(np.linalg.norm(Mp @ (J @ qdd_f) + f)))
        Md = mp_dot(robot, q, v)
        skew2 = max(skew2, skew_residual(Md - 2.0 * Cp))
        skew1 = min(skew1, skew_residual(Md - Cp))
        # (25): Mp p'' + Cp p' + Gp + Fc = up = J^-T u, with q'' from the joint-space dynamics (ABA)
        qdd = robot.forward_dynamics(q, v, u - J.T @ fc)
        pdd = J @ qdd + robot.jacobian_dot(q, v) @ v
        lhs = Mp @ pdd + Cp @ (J @ v) + Gp + fc
        up = np.linalg.solve(J.T, u)
        model_err = max(model_err, float(np.linalg.norm(lhs - up) / np.linalg.norm(up)))
    n = idx.size
    # the range of Mp's eigenvalues over the task, the same one lessons 7 and 8 use (start pose + poses along p_d),
    # against the eigenvalues read along the simulated run (every 10th control instant, end pose included)
    task_min, task_max = mp_eigen_range(robot)
    every = res.q[::10]
    t_every = res.t[::10]
    lam_run = np.array([np.linalg.eigvalsh(robot.Mp(q)) for q in every])
    i_min, i_max = int(np.argmin(lam_run[:, 0])), int(np.argmax(lam_run[:, 2]))
    c.claim(
        abs(lam_run[i_min, 0] / task_min - 1.0) < 1e-3 and abs(lam_run[i_max, 2] / task_max - 1.0) < 1e-3 and t_every[i_min] >= 2.9,
        f"over the task Mp's eigenvalues span [{task_min:.3f}, {task_max:.2f}] kg (start pose + 61 poses of p_d);"
        f" along the run the lightest is {lam_run[i_min, 0]:.3f} kg at t = {t_every[i_min]:.2f} s (the end pose),"
        f" the heaviest {lam_run[i_max, 2]:.2f} kg at t = {t_every[i_max]:.2f} s",
    )
    c.value("task_min", task_min, "{:.3f}")
    c.value("task_max", task_max, "{:.2f}")
    c.value("t_lightest", float(t_every[i_min]), "{:.1f}")
    # exercise 3: a 1 N push along x at the end pose, at rest: p''_x = (Mp^-1)_xx F (derived) against ABA (measured)
    q_end = res.q[-1]
    J_end = robot.jacobian(q_end)
    derived = float(np.linalg.inv(robot.Mp(q_end))[0, 0])
    qdd = robot.forward_dynamics(q_end, np.zeros(3), robot.gravity(q_end) - J_end.T @ np.array([1.0, 0.0, 0.0]))
    measured = -float((J_end @ qdd)[0])
    c.claim(
        abs(measured - derived) < 1e-9 * derived,
        f"a 1 N push along x at the end pose: p''_x = {measured:.4f} m/s^2 (ABA) = (Mp^-1)_xx, i.e. an apparent mass along x"
        f" of {1.0 / derived:.3f} kg, more than the lightest eigenvalue {task_min:.3f} kg",
    )
    c.value("acc_x", measured, "{:.3f}")
    c.value("m_x", 1.0 / derived, "{:.3f}")
    c.claim(
        mp_err < 1e-9,
        f"(26) Mp is the apparent mass: a unit force on the end effector at rest accelerates it by Mp^-1 F (ABA; deviation {mp_err:.1e} N)",
    )
    c.claim(
        model_err < 1e-9, f"(25) Mp p'' + Cp p' + Gp + Fc = up = J^-T u at {n} instants of the run (relative deviation {model_err:.1e})"
    )
    c.value("n_instants", n, "{:d}")
    c.value("lam_min", lam_min, "{:.3f}")
    c.value("lam_max", lam_max, "{:.2f}")
    c.claim(task_min <= lam_min and lam_max <= task_max, "the 40 instants of the moving part lie inside the task's range")
    c.value("skew1", skew1, "{:.2f}")
    c.claim(
        sym < 1e-12 and lam_min > 0.0, f"Mp is symmetric positive definite: eigenvalues in [{lam_min:.3f}, {lam_max:.3f}] kg along the run"
    )
    c.claim(skew2 < 1e-6, f"Mp' - 2 Cp is skew-symmetric (Mp' by finite differences): ||N + N^T|| / ||N|| <= {skew2:.1e}")
    c.claim(
        skew1 > 0.1, f"Mp' - Cp (as printed in the paper) is NOT: ||S + S^T|| / ||S|| >= {skew1:.2f} — a typo, the proof needs the factor 2"
    )
    # the consequence used in lesson 7: s^T (Mp' - 2 Cp) s = 0 for any s
    rng = np.random.default_rng(6)
    i = idx[n // 2]
    N = mp_dot(robot, res.q[i], res.qd[i]) - 2.0 * robot.Cp(res.q[i], res.qd[i])
    quad = max(abs(float(s @ N @ s)) / float(s @ s) / np.linalg.norm(N) for s in rng.normal(size=(20, 3)))
    c.claim(quad < 1e-6, f"hence s^T (Mp' - 2 Cp) s = 0 for any s (20 random s: max relative {quad:.1e})")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l06_apparent_mass.png: the eigenvalues of Mp along the paper's motion, and the task's range."""
    robot = load("paper")
    res = run(3.0, robot)
    sl = slice(None, None, 10)
    lam = np.array([np.linalg.eigvalsh(robot.Mp(q)) for q in res.q[sl]])
    lo, hi = mp_eigen_range(robot)
    fig = Figure(figsize=(6.4, 3.0), layout="constrained")
    ax = fig.subplots()
    for j, name in enumerate(("lightest", "middle", "heaviest")):
        ax.plot(res.t[sl], lam[:, j], label=name)
    for v in (lo, hi):
        ax.axhline(v, color="k", lw=0.7, ls=":")
    ax.text(0.05, lo * 1.15, f"task range {lo:.3f}-{hi:.2f} kg", fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("t [s] (the end pose at t = 3 s)")
    ax.set_ylabel("eigenvalues of Mp [kg]")
    ax.set_title("apparent mass along the paper's motion", fontsize=10)
    ax.legend(fontsize=8)
    return {"l06_apparent_mass.png": fig}


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    q0 = robot.ik(robot.spec.start)
    with page.folder("Configuration q and joint velocity q'"):
        qs = [gui.add_slider(f"q{i + 1} [rad]", min=-3.1, max=3.1, step=0.01, initial_value=float(q0[i])) for i in range(3)]
        vs = [gui.add_slider(f"q{i + 1}' [rad/s]", min=-2.0, max=2.0, step=0.05, initial_value=[0.3, -0.5, 0.8][i]) for i in range(3)]
        readout = page.readout()
    p_l = page.plot("eigenvalues of Mp along the paper's run [kg]", ["lambda_min", "lambda_mid", "lambda_max"])
    res = run(3.0, robot)
    sl = slice(None, None, 20)
    lam = np.array([np.linalg.eigvalsh(robot.Mp(q)) for q in res.q[sl]])
    p_l.update(res.t[sl], lam[:, 0], lam[:, 1], lam[:, 2])
    arm = page.arm(robot)
    ellipsoid = page.server.scene.add_icosphere("/Mp", radius=1.0, color=(255, 127, 14), opacity=0.4)

    def update() -> None:
        q = np.array([s.value for s in qs], dtype=float)
        v = np.array([s.value for s in vs], dtype=float)
        arm.show(q)
        try:
            Mp, Cp = robot.Mp(q), robot.Cp(q, v)
        except Exception as exc:  # a singular configuration: say so and keep serving
            readout.content = f"**{type(exc).__name__}**: {exc}"
            ellipsoid.visible = False
            return
        w, R = np.linalg.eigh(Mp)
        if np.linalg.det(R) < 0:
            R[:, 0] = -R[:, 0]
        ellipsoid.visible = True
        ellipsoid.position = tuple(robot.fk(q))
        ellipsoid.wxyz = vtf.SO3.from_matrix(R).wxyz
        a, b, cc = (float(x) for x in np.clip(0.1 * w, 0.01, 0.6))
        ellipsoid.scale = (a, b, cc)
        Md = mp_dot(robot, q, v)
        rows = "\n".join("| " + " | ".join(f"{x:8.4f}" for x in row) + " |" for row in Mp)
        readout.content = (
            "Mp [kg]:\n\n| | | |\n|---|---|---|\n" + rows + "\n\n"
            f"eigenvalues {', '.join(f'{x:.3f}' for x in w)} kg (all > 0: positive definite), cond(J) = {robot.condition(q):.1f}\n\n"
            f"skew residual ||A + A^T|| / ||A||: **Mp' - 2 Cp: {skew_residual(Md - 2 * Cp):.1e}**, Mp' - Cp: {skew_residual(Md - Cp):.2f}"
        )

    page.recompute(update, [*qs, *vs])


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the paper's motion, undisturbed, with Mp's eigenvalues along it."""
    from lessons.shown import Replay, Shown, SitePlot, paper_robot, single, thin, x_plot

    def make() -> Shown:
        robot = paper_robot()
        res = run(3.0, robot)
        sl = thin(res.t.size)
        lam = np.array([np.linalg.eigvalsh(robot.Mp(q)) for q in res.q[sl]])

        def mp_plot(ax: Any) -> None:
            for i, name in enumerate(("λ_min", "λ_mid", "λ_max")):
                ax.semilogy(res.t[sl], lam[:, i], lw=1.3, label=name)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("eigenvalues of Mp [kg]")

        caption = "The apparent masses: the eigenvalues of Mp(q) along the run (log scale) [kg] (computed)."
        return Shown(
            single(res, "vpp replay: the paper's motion, undisturbed"),
            (x_plot("l06-x.svg", [("", res)]), SitePlot("l06-mp.svg", caption, mp_plot)),
        )

    caption = "The paper's 3 s quintic without a disturbance: the poses along which Mp is read."
    return (Replay("l06", "The paper's motion", caption, make),)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
