"""Lesson 9's look between the control instants: the paper's task run with the plant recorded after every plant step,
the envelope of x over each control period, the growth rate measured from it, and the figure l09_between.png.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from matplotlib.figure import Figure

from vpp.controllers import VPPGains
from vpp.disturbances import Pulse
from vpp.performance import Performance
from vpp.plant_trace import PlantTrace
from vpp.records import RunResult
from vpp.robot import Robot, load
from vpp.simulation import SimConfig, run_traced
from vpp.task_inertia import lambda_min_along_task
from vpp.trajectory import paper_trajectory
from vpp.zoh_loop import vpp_critical_rate_hz

TRACE_SECONDS = 8.0
"""Traced no-push runs last this long [s]: the task (3 s), then 5 s holding its end pose, where an unstable mode grows."""
TRACE_SUBSTEPS = 8
"""Plant steps per control period in the traced runs: what the plant does between two control instants."""
LINEAR_TOP = 1e-3
"""The growth of an unstable mode is fitted while its envelope (max ||x|| over a control period) is below this: linear regime."""


@functools.cache
def traced(k: float, kv: float, hz: float) -> tuple[RunResult, PlantTrace]:
    """The no-push run of the paper's task at ``hz`` with the plant recorded after every one of TRACE_SUBSTEPS steps a period."""
    config = SimConfig(control_dt=1.0 / hz, substeps=TRACE_SUBSTEPS)
    return run_traced(TRACE_SECONDS, load("paper"), "vpp", gains=VPPGains(k=k, kv=kv), config=config)


SEED = Pulse(amplitude=0.1, direction=(1.0, 1.0, 1.0), start=3.5, width=0.01)
"""The perturbation the "nothing grows" runs are seeded with: 0.1 N along (1, 1, 1) for 10 ms, half a second after the
task, when the arm holds its end pose (it excites every eigen-direction of Mp far above round-off)."""
SEEDED_SECONDS = 6.0
"""Seeded runs last this long [s]: the seed, then 2 s in which a growing mode shows."""


@functools.cache
def seeded(k: float, kv: float, hz: float) -> tuple[float, float]:
    """(max ||x|| over the plant steps in the 0.2 s after the seed, the same over the last 0.5 s) of the paper's task at
    ``hz`` with SEED: whether a perturbation far above round-off dies out (measured)."""
    config = SimConfig(control_dt=1.0 / hz, substeps=TRACE_SUBSTEPS)
    _, trace = run_traced(SEEDED_SECONDS, load("paper"), "vpp", gains=VPPGains(k=k, kv=kv), disturbances=[SEED], config=config)
    t, env = envelope(trace)
    after = (t >= SEED.start) & (t <= SEED.start + 0.2)
    return float(np.max(env[after])), float(np.max(env[t >= SEEDED_SECONDS - 0.5]))


def envelope(trace: PlantTrace) -> tuple[np.ndarray, np.ndarray]:
    """(t at the end of each control period, max ||x|| over the plant steps of that period): what the samples may hide."""
    n = TRACE_SUBSTEPS
    m = (trace.t.size // n) * n
    e = np.linalg.norm(trace.x[:m], axis=1).reshape(-1, n).max(axis=1)
    return trace.t[:m].reshape(-1, n)[:, -1], e


def measured_growth(trace: PlantTrace, after: float) -> tuple[float, float, float]:
    """(growth rate [1/s], window start, window end): a least-squares line through ln(envelope) once the pose is held
    (t >= ``after``), from 0.1 s past the envelope's minimum to where it reaches LINEAR_TOP (measured)."""
    t, e = envelope(trace)
    hold = np.flatnonzero(t >= after)
    i0 = int(hold[0] + np.argmin(e[hold]))
    w = (np.arange(t.size) >= i0) & (t >= t[i0] + 0.1) & (e <= LINEAR_TOP)
    if int(w.sum()) < 20:
        return math.nan, math.nan, math.nan
    return float(np.polyfit(t[w], np.log(e[w]), 1)[0]), float(t[w][0]), float(t[w][-1])


def between_figure(robot: Robot, g: VPPGains, rate: Callable[[float], float]) -> Figure:
    """l09_between.png: the boundary along the task; the envelope of x between samples at 570 Hz and 1 kHz against the model's
    growth (``rate(lambda)``: the model's growth rate [1/s] at 570 Hz for an eigenvalue of Mp); x_x in a few control
    periods at 570 Hz, the plant after every step and the samples."""
    t_task, lam_task = lambda_min_along_task(robot)
    t_end = paper_trajectory(robot).T
    fig = Figure(figsize=(9.6, 3.0), layout="constrained")
    ax0, ax1, ax2 = fig.subplots(1, 3)
    ax0.plot(t_task, [vpp_critical_rate_hz(g, Performance(), float(lam)) for lam in lam_task], "o-", ms=3)
    ax0.axhline(570.0, color="C3", ls=":", lw=0.8, label="570 Hz")
    ax0.set_xlabel("t along the task [s]")
    ax0.set_ylabel("critical rate [Hz]")
    ax0.set_title("(a + Kv/lambda_min)/2 along the task", fontsize=8)
    ax0.legend(fontsize=6.5)
    for hz, col in ((570.0, "C3"), (1000.0, "C0")):
        _, tr = traced(g.k, g.kv, hz)
        t_env, env = envelope(tr)
        ax1.semilogy(t_env, env, color=col, lw=0.8, label=f"{hz:.0f} Hz: max ||x|| between samples")
    meas, w0, w1 = measured_growth(traced(g.k, g.kv, 570.0)[1], t_end)
    growth = rate(float(lam_task[-1]))
    t_env, env = envelope(traced(g.k, g.kv, 570.0)[1])
    e0 = float(np.interp(w0, t_env, env))
    ts = np.linspace(w0, w1, 50)
    ax1.semilogy(ts, e0 * np.exp(growth * (ts - w0)), "k--", lw=1.0, label=f"model: growth {growth:.2f} 1/s")
    ax1.axvline(t_end, color="0.6", ls=":", lw=0.8)
    ax1.set_ylim(1e-12, 3.0)
    ax1.set_xlabel("t [s]")
    ax1.set_title("no push: the end pose's mode grows at 570 Hz", fontsize=8)
    ax1.legend(fontsize=6.5, loc="lower right")
    res, tr = traced(g.k, g.kv, 570.0)
    w = (tr.t >= TRACE_SECONDS - 0.02) & (tr.t <= TRACE_SECONDS)
    ax2.plot(tr.t[w], tr.x[w, 0], "-", color="C3", lw=1.0, label="x_x, plant after every step")
    ws = (res.t >= TRACE_SECONDS - 0.02) & (res.t <= TRACE_SECONDS)
    ax2.plot(res.t[ws], res.x[ws, 0], "o", color="k", ms=3, label="x_x at the control instants")
    ax2.set_xlabel("t [s]")
    ax2.set_title("570 Hz, last 20 ms: hidden by the samples", fontsize=8)
    ax2.legend(fontsize=6.5, loc="lower right")
    return fig
