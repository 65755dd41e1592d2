"""The "Scenario" control: the paper's experiments in one click, performed live on a session.

Each scenario restarts the run and gives every lane (the chosen law and the
comparison) the disturbances of vpp.scenarios at the paper's instants. The
fixed ones pause at the end of the paper's run so the plots hold the whole
experiment; the threshold ramp (vpp.scenarios.Ramp) adds one pulse after the
other until the chosen law leaves its funnel, then reports that pulse's
amplitude. The caption says what to watch and why it looks as it does; the end of a run says so (``result``).

A scenario acts on what it is given through :class:`Stage` (a Session is one):
it reads the lanes and the time, adds disturbances and pauses the run; it
never reaches into the session itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from app.live.lane import Lane
from vpp.columns import E
from vpp.disturbances import Disturbance
from vpp.errors import InvalidParameter
from vpp.experiments import paper_obstacle, paper_pulse
from vpp.scenarios import PULSE_N, SCENARIOS, Ramp, scenario_disturbances, scenario_duration
from vpp.trajectory import Quintic


class Stage(Protocol):
    """What a scenario needs of the run it performs on (app.live.session.Session provides it)."""

    @property
    def lanes(self) -> Sequence[Lane]:
        """The chosen law's lane, then the comparison's if any."""
        ...

    @property
    def t(self) -> float:
        """The chosen law's simulated time [s]."""
        ...

    @property
    def trajectory(self) -> Quintic: ...

    def disturb(self, d: Disturbance, start: float) -> None:
        """Give d to every lane; ``start``: when it begins."""
        ...

    def end_scenario(self) -> None:
        """Pause at the scenario's end (the play state the teacher chose is kept for the next restart)."""
        ...


RAMP = Ramp()
"""The live threshold ramp."""

AFTER_EXIT_S = 1.0
"""The ramp pauses this long after the first pulse that left the funnel [s] (its return is on the plots)."""


def _pulse_caption(name: str) -> str:
    p = paper_pulse(PULSE_N[name])
    watch = (
        "x stays inside ±1 (nominal mode): the arm is stiff"
        if name == "fig4"
        else "x_x leaves ±1 (contact reaction): the arm yields to the push instead of resisting it, "
        "so it falls behind the target moving along x; once the pulse ends it comes back inside the funnel"
    )
    # what the response reaches is a property of this run: the end of the run quotes it (ScenarioRun.measured)
    return f"{PULSE_N[name]:g} N pulse along x at t = {p.start:g} s for {p.width:g} s. Watch: {watch}. The run's numbers follow at its end."


def _obstacle_caption() -> str:
    from vpp.robot import load

    o = paper_obstacle(load("paper"))
    return (
        f"spring obstacle {o.stiffness:g} N/m across the motion from t = {o.t_contact:g} s for {o.duration:g} s: "
        "watch |F| and x: VPP yields once |x| reaches 1 (contact reaction) instead of pressing on to follow the target "
        "(Compare with a stiff law shows the difference). The run's numbers follow at its end."
    )


SCENARIO_LABELS = {
    "Fig. 4: 10 N pulse (nominal)": "fig4",
    "Fig. 5: 40 N pulse (contact reaction)": "fig5",
    "Fig. 7: spring obstacle": "fig7",
    "find the threshold (pulse ramp)": "ramp",
}
"""Dropdown label -> scenario name (vpp.scenarios.SCENARIOS, or the ramp)."""


def caption(name: str) -> str:
    if name in PULSE_N:
        return _pulse_caption(name)
    if name == "fig7":
        return _obstacle_caption()
    if name == "ramp":
        return (
            f"pulses along x, {RAMP.start:g} N then {RAMP.step:g} N more every {RAMP.period:g} s from t = {RAMP.first:g} s: "
            "watch x: the run stops at the first pulse that drives it out of ±1 and says which one."
        )
    raise InvalidParameter(f"unknown scenario {name!r}; choose one of {', '.join((*SCENARIOS, 'ramp'))}")


def _num(v: float, fmt: str = ".3g") -> str:
    """A number as the page writes it (a true minus sign)."""
    return format(v, fmt).replace("-", "−")


def measured(name: str, lanes: Sequence[Lane]) -> str:
    """What the run did, read off each lane's recording (measured, the page's units): for a pulse scenario the
    extreme x_x and its time, the largest |e| and the peak |Fc|; for the obstacle the peak |Fc| and the largest |x_i|."""
    parts = []
    for lane in lanes:
        w = lane.ring.run()
        if len(w.t) == 0:
            continue
        e = np.linalg.norm(w.e, axis=1)
        f = np.linalg.norm(w.fc, axis=1)
        xx = w.x[:, 0]
        i = int(np.argmax(np.abs(xx)))
        j = int(np.argmax(np.max(np.abs(w.x), axis=1)))
        worst = float(np.max(np.abs(w.x[j])))
        if name in PULSE_N:
            largest = E.text(float(e.max()), ".2f")
            what = f"x_x reached **{_num(xx[i])}** at t = {w.t[i]:.2f} s; largest |e| {largest}, peak |Fc| {f.max():.1f} N"
        else:
            what = f"peak |Fc| **{f.max():.1f} N** at t = {w.t[int(np.argmax(f))]:.2f} s; largest |x_i| {_num(worst)} at t = {w.t[j]:.2f} s"
        parts.append(f"{lane.label}: {what}")
    return "This run (measured): " + "; ".join(parts) if parts else ""


class ScenarioRun:
    """One scenario in progress on a stage (driven by the session's stepping)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.caption = caption(name)  # refuses an unknown name
        self.outcome: str | None = None  # what the run found (the ramp's threshold)
        self.ended_at: float | None = None  # when the run paused at its end
        self.went_on = False  # the run was played on after its end
        self.pause_at: float | None = None
        self._next = 0  # the ramp's next pulse
        self._checked = 0.0  # the ramp has looked for contact reaction up to this time
        self._exits: dict[int, int | None] = {}  # lane index -> pulse index of its first exit

    @property
    def result(self) -> str | None:
        """What the page shows under the caption: the outcome, and that the scenario ended (and what to do next)."""
        ended = None
        if self.ended_at is not None and self.went_on:
            ended = f"**Scenario ended** at t = {self.ended_at:.2f} s; the run went on after it (Reset starts again)."
        elif self.ended_at is not None:
            ended = f"**Scenario ended** at t = {self.ended_at:.2f} s (paused): Play or a push goes on, Reset starts again."
        parts = [p for p in (self.outcome, ended) if p]
        return "  \n".join(parts) if parts else None

    def start(self, stage: Stage) -> None:
        if self.name == "ramp":
            return
        for d in scenario_disturbances(self.name, stage.lanes[0].sim.robot, stage.trajectory):
            stage.disturb(d, float(getattr(d, "start", getattr(d, "t_contact", 0.0))))
        self.pause_at = scenario_duration(self.name)

    def clamp(self, lane: Lane, n: int) -> int:
        """Steps of n that stay before the pause (then the session pauses)."""
        if self.pause_at is None:
            return n
        return max(0, min(n, lane.steps_to(self.pause_at)))

    def after_step(self, stage: Stage) -> None:
        t = stage.t
        if self.ended_at is not None and t > self.ended_at + 1e-9:
            self.went_on = True  # played (or stepped) on after its end: the result no longer says "paused"
        if self.name == "ramp" and self.outcome is None:
            self._ramp(stage, t)
        if self.pause_at is not None and t >= self.pause_at - 1e-9:
            stage.end_scenario()
            self.ended_at = t
            self.pause_at = None
            if self.name != "ramp":
                self.outcome = measured(self.name, stage.lanes) or None

    def faulted(self, stage: Stage, lane: int, t: float) -> ScenarioRun | None:
        """Lane ``lane`` (0: the chosen law) failed at time t (classical PPC leaving its funnel); returns what
        the page keeps of this run once the session is reset: the ramp's result if it is one, else nothing."""
        if self.name != "ramp" or self.outcome is not None:
            return None
        self._exits.setdefault(lane, RAMP.index_at(t))
        if lane == 0:
            self._finish(stage, failed=True)
            self.pause_at = None  # the session restarts at t = 0, the result kept on the page
            return self
        return None

    def _ramp(self, stage: Stage, t: float) -> None:
        lanes = stage.lanes
        for i, lane in enumerate(lanes):
            if i in self._exits:
                continue
            w = lane.ring.window(t, t - self._checked, 10**6)
            hit = np.flatnonzero(w.mode.any(axis=1) & (w.t > self._checked))
            if hit.size:
                self._exits[i] = RAMP.index_at(float(w.t[hit[0]]))
        self._checked = t
        if 0 in self._exits:
            self._finish(stage)
            return
        if self._next >= RAMP.count:
            self.outcome = f"no pulse up to {RAMP.amplitude(RAMP.count - 1):g} N left the funnel"
            return
        pulse = RAMP.pulse(self._next)
        if t >= pulse.start - 0.1:  # added a little ahead: the pulse's smooth rise begins before its start
            stage.disturb(pulse, pulse.start)
            self._next += 1

    def _finish(self, stage: Stage, failed: bool = False) -> None:
        def said(i: int, label: str) -> str:
            if i not in self._exits:
                return f"{label}: none of the pulses up to {RAMP.amplitude(self._next - 1):g} N"
            k = self._exits[i]
            if k is None:
                return f"{label}: left the funnel before the first pulse (the motion alone)"
            stopped = (i == 0 and failed) or (i > 0 and stage.lanes[i].fault is not None)
            how = " — its law is undefined outside the funnel, so that run stopped" if stopped else ""
            return f"{label}: **{RAMP.amplitude(k):g} N** (t = {RAMP.pulse(k).start:.2f} s){how}"

        parts = [said(i, lane.label) for i, lane in enumerate(stage.lanes)]
        self.outcome = "first pulse that left the funnel — " + "; ".join(parts)
        self.pause_at = stage.t + AFTER_EXIT_S
