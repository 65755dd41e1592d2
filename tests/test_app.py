"""The live app without a browser: the session's rules, the recording, the theory readout, the CLI, the Dockerfile.

The browser tests (a real headless Chromium) are in test_app_browser.py.
"""

from __future__ import annotations

import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from app.live import record as R
from app.live.session import Session
from app.main import build_parser, main
from app.page.panel import CONTROLLERS
from app.page.theory import X_RANGE, mode_markdown, potential_series, readout_markdown, response_markdown, theory
from app.serve.server import App
from testkit.scripted import free_port, port_is_free
from vpp.controllers import VPPGains
from vpp.disturbances import UserSpring
from vpp.errors import InvalidParameter, UnreachableTarget
from vpp.invariant_set import invariant_set
from vpp.performance import Performance
from vpp.records import Record
from vpp.robot import fresh_robot
from vpp.sampling import control_rate, zoh_stability

ROOT = pathlib.Path(__file__).resolve().parents[1]


def run_for(s: Session, seconds: float, frame: float = 1 / 30) -> list[str]:
    """Advance like the ticker does (frames of 1/30 s); the fault messages seen."""
    faults = []
    for _ in range(int(round(seconds / frame))):
        msg = s.advance(frame)
        if msg is not None:
            faults.append(msg)
    return faults


# ----------------------------------------------------------------------------- recording
def _rec(t: float, rho: float = 1e-3, px: float = 0.0, fill: float = 0.0) -> Record:
    """A recorded instant at time t: p = (px, fill, fill), everything else ``fill``, rho as given."""
    three = [fill, fill, fill]
    return Record(t, np.full(3, fill), np.full(3, fill), [px, fill, fill], three, rho, None, three, three)


def test_ring_keeps_the_newest_rows_in_order() -> None:
    """A ring of capacity 5 fed 8 instants holds instants 3..7, oldest first; `at` picks the newest at or before t."""
    ring = R.Ring(capacity=5)
    for i in range(8):
        ring.push(_rec(float(i)))
    assert len(ring) == 5
    assert ring.run().t.tolist() == [3.0, 4.0, 5.0, 6.0, 7.0]
    assert ring.span() == (3.0, 7.0)
    assert ring.at(5.5).t == 5.0
    assert ring.at(-1.0).t == 3.0


def test_ring_keeps_every_recorded_field() -> None:
    """What goes in comes out by name: q, qd, p, pd, rho, s, Fc, u and Fc's split by source."""
    ring = R.Ring(capacity=4)
    rec = Record(
        0.5, np.array([0.1, 0.2, 0.3]), np.array([1.0, 2.0, 3.0]), [0.4, 0.5, 0.6], [0.4, 0.5, 0.59], 0.02, [7.0, 8.0, 9.0],
        [1.5, 0.0, -2.0], [3.0, 4.0, 5.0], {"pulse": [1.0, 0.0, 0.0], "drag": [0.5, 0.0, -2.0]},
    )  # fmt: skip
    ring.push(rec)
    back = ring.last()
    assert back is not None and back.t == 0.5 and back.q.tolist() == [0.1, 0.2, 0.3] and back.v.tolist() == [1.0, 2.0, 3.0]
    assert back.p == rec.p and back.pd == rec.pd and back.rho == 0.02 and back.s == rec.s and back.fc == rec.fc and back.u == rec.u
    assert back.fc_by_kind["pulse"] == [1.0, 0.0, 0.0] and back.fc_by_kind["drag"] == [0.5, 0.0, -2.0]
    run = ring.run()
    assert run.x[0, 2] == pytest.approx(0.01 / 0.02) and not run.mode.any()
    assert run.force("obstacle").tolist() == [[0.0, 0.0, 0.0]]


def test_thinning_keeps_a_short_peak() -> None:
    """A one-instant spike of x in 5 s at 100 Hz survives thinning to 120 points (a fixed stride would step over it)."""
    ring = R.Ring(capacity=1000)
    for i in range(501):
        ring.push(_rec(i * 0.01, px=5e-3 if i == 250 else 0.0))
    w = ring.window(5.0, 5.0, 120)
    assert len(w.t) <= 120 and np.abs(w.x).max() == pytest.approx(5.0)


def test_window_thins_but_keeps_the_newest_row() -> None:
    ring = R.Ring(capacity=1000)
    for i in range(1000):
        ring.push(_rec(i * 0.01, rho=1.0, fill=1.0))
    w = ring.window(9.99, 5.0, 100)
    assert len(w.t) <= 100
    assert w.t[-1] == pytest.approx(9.99)
    assert w.t[0] >= 9.99 - 5.0 - 1e-9


def test_csv_has_one_header_name_per_column() -> None:
    s = Session()
    run_for(s, 0.5)
    lines = s.csv().decode().splitlines()
    assert lines[0].startswith("# units") and lines[1] == "# law: VPP (proposed)"
    header = lines[2].split(",")
    assert header == R.CSV_HEADER
    first = [float(v) for v in lines[3].split(",")]
    assert len(first) == len(header)
    assert first[0] == 0.0  # the t = 0 row
    assert len(lines) - 3 == len(s.ring)


def test_csv_of_a_comparison_holds_both_laws_at_the_same_instants(tmp_path: pathlib.Path) -> None:
    """With Compare on, the download has the comparison's columns (cmp_) beside the chosen law's, read back with
    vpp.tables: after a 40 N push VPP yields (its error many times the stiff impedance's, 40 N / Kp = 1.6 mm)."""
    from vpp.tables import read_csv

    s = Session()
    s.set_compare("impedance")
    run_for(s, 0.5)
    s.push((1.0, 0.0, 0.0), amplitude=40.0)
    run_for(s, 1.0)
    path = tmp_path / "session.csv"
    path.write_bytes(s.csv())
    table = read_csv(path)
    assert set(table) == {*R.CSV_HEADER, *(f"cmp_{c}" for c in R.CSV_HEADER)}
    t, t_cmp = np.asarray(table["t_s"]), np.asarray(table["cmp_t_s"])
    assert np.all(t_cmp <= t + 1e-12) and np.all(t - t_cmp < 2.0 / R.RECORD_HZ)
    x = np.abs(np.asarray(table["x_x"]))
    x_cmp = np.abs(np.asarray(table["cmp_x_x"]))
    assert x.max() > 10.0 * x_cmp.max() and x_cmp.max() < 2.0
    assert "the comparison, stiff impedance" in path.read_text().splitlines()[2]


# ----------------------------------------------------------------------------- real time and the run
def test_advance_follows_the_wall_clock_times_speed() -> None:
    """1 s of wall clock in 30 frames is 1 s simulated (1000 steps at 1 kHz), recorded at 100 Hz; 0.5x gives half."""
    s = Session()
    run_for(s, 1.0)
    assert s.t == pytest.approx(1.0, abs=1e-3)
    t = s.ring.run().t
    assert len(t) == 100 and t[0] == 0.0 and np.all(np.diff(t) > 0)  # t = 0, 0.01, ..., 0.99, each once (1.0 comes with the next step)
    s.set_speed(0.5)
    run_for(s, 1.0)
    assert s.t == pytest.approx(1.5, abs=1e-3)


def test_a_paused_session_does_not_move_but_steps_on_request() -> None:
    s = Session()
    s.set_playing(False)
    run_for(s, 0.5)
    assert s.t == 0.0
    s.step_once()
    assert s.t == pytest.approx(0.01)


def test_a_large_push_leaves_the_funnel_then_returns() -> None:
    """Paper Section IV: a 40 N pulse puts the arm in contact reaction (|x| >= 1); after it, x returns inside (Remark 2)."""
    s = Session()
    run_for(s, 0.5)
    s.push((1.0, 0.0, 0.0), amplitude=40.0)  # 0.1 s: the paper's contact-reaction run (the default is Fig. 4's 10 N)
    t_push = s.t
    run_for(s, 2.5)
    w = s.ring.window(s.t, s.t - t_push, 10_000)
    assert np.abs(w.x[:, 0]).max() > 1.0
    assert w.mode[:, 0].any()
    assert not w.mode[-1].any()  # back to nominal at the end
    # the arm was pushed toward +x: the force on it, -Fc, points along +x
    assert (-w.force("pulse")[:, 0]).max() > 30.0


def test_a_small_push_keeps_the_nominal_mode() -> None:
    """A 5 N pulse stays below the paper's ~12 N threshold: |x| < 1 throughout."""
    s = Session()
    run_for(s, 0.5)
    s.push((1.0, 0.0, 0.0), amplitude=5.0)
    run_for(s, 1.5)
    assert not s.ring.window(s.t, 2.0, 10_000).mode.any()


def test_classical_ppc_leaving_its_funnel_is_reported_and_resets() -> None:
    """Its log barrier holds a 40 N pulse (|x| stays near 0.8) but not 100 N: then its law is undefined (FunnelViolation)."""
    s = Session()
    s.set_controller("ppc")
    run_for(s, 0.5)
    s.push((1.0, 0.0, 0.0), amplitude=100.0)
    faults = run_for(s, 1.0)
    assert len(faults) == 1 and "FunnelViolation" in faults[0]
    assert s.faults == faults
    assert s.t < 1.0  # restarted at t = 0 and went on


def test_gains_apply_live_to_the_running_controller() -> None:
    s = Session()
    run_for(s, 0.2)
    s.set_gains(k=0.8)
    assert s.sim.controller.gains == VPPGains(k=0.8)
    assert s.t > 0.0  # not restarted


def test_rho_inf_above_rho0_is_refused_and_the_last_good_value_kept() -> None:
    s = Session()
    with pytest.raises(InvalidParameter):
        s.set_performance(rho_inf=0.05)
    assert s.performance == Performance()
    assert s.sim.performance == Performance()


def test_an_unreachable_target_is_refused() -> None:
    s = Session()
    run_for(s, 0.2)
    with pytest.raises(UnreachableTarget):
        s.set_target((3.0, 3.0, 3.0))
    assert s.target == s.sim.robot.spec.target
    assert s.t > 0.0  # the run went on untouched


def test_stiff_impedance_runs_at_a_stable_control_rate_keeping_time() -> None:
    """Kd = 450 at 1 kHz is past the ZOH limit on the paper arm (vpp wall warns), so the app runs it at 2 kHz."""
    assert control_rate("vpp", fresh_robot("paper")) == 1000.0
    s = Session()
    run_for(s, 0.3)
    t = s.t
    s.set_controller("impedance")
    assert s.control_hz == 2000.0
    assert s.t == pytest.approx(t, abs=1e-3)
    assert run_for(s, 4.0) == []  # stable: no divergence
    s.set_controller("vpp")
    assert s.control_hz == 1000.0


@pytest.mark.parametrize("label", list(CONTROLLERS))
def test_every_controller_of_the_dropdown_tracks_the_looping_task(label: str) -> None:
    s = Session()
    s.set_controller(CONTROLLERS[label])
    assert run_for(s, 7.0) == []
    assert s.t == pytest.approx(7.0, abs=2e-3)


def test_the_loop_goes_out_and_back() -> None:
    s = Session(loop=True)
    run_for(s, 6.0)
    pd = np.asarray(s.shown_row().pd)
    assert np.allclose(pd, s.sim.robot.spec.desired_start, atol=1e-3)  # back at the start after 2T
    s.set_loop(False)
    assert s.t == 0.0  # a task change restarts
    run_for(s, 4.0)
    assert np.allclose(np.asarray(s.shown_row().pd), s.target, atol=1e-9)


def test_the_drag_spring_pulls_and_lets_go() -> None:
    s = Session()
    run_for(s, 0.2)
    p = np.asarray(s.shown_row().p)
    s.drag(p + np.array([0.0, 0.0, 0.05]))
    run_for(s, 0.3)
    assert any(isinstance(d, UserSpring) for d in s.sim.disturbances)
    assert -s.shown_row().fc_by_kind["drag"][2] > 0.0  # pulled up
    s.drag(None)
    assert not any(isinstance(d, UserSpring) for d in s.sim.disturbances)


def test_a_drag_on_a_paused_run_plays_it_and_the_readout_names_the_drag() -> None:
    """As a push does: a spring held on a still run pulls nothing, and would be gone (0 N) by the time Play is pressed."""
    s = Session()
    run_for(s, 0.2)
    s.set_playing(False)
    p = np.asarray(s.shown_row().p)
    s.drag(p + np.array([0.0, 0.0, 0.05]))
    assert s.playing and s.last_disturbance_kind == "drag"
    run_for(s, 0.3)
    s.drag(None)
    (since,) = s.since_disturbance()
    assert since.peak_force == pytest.approx(200.0 * 0.05, rel=0.3)  # the 200 N/m spring stretched by about 5 cm at first
    text = response_markdown(s.since_disturbance(), s.last_disturbance_t, None, s.last_disturbance_kind)
    assert "(a drag of the gizmo)" in text and f"{since.peak_force:.1f} N" in text, text


class _Handle:
    visible = False


class _Scene:
    """What viewer.arm.Arrows asks of a scene."""

    def add_arrows(self, *a: object, **k: object) -> _Handle:
        return _Handle()


def test_a_push_between_two_frames_is_held_at_its_recorded_peak() -> None:
    """A busy page draws a frame now and then: a 0.1 s push may start and end between two of them. Its arrow is drawn
    from the next frame on, at the peak the recording holds (the push mark's), not at what the frames caught."""
    from app.live.snapshot import pushes
    from viewer.arm import Arrows

    s = Session()
    run_for(s, 0.5)
    before = s.shown_row()
    s.push((1.0, 0.0, 0.0), amplitude=40.0)
    run_for(s, 0.3)  # the pulse (0.1 s) is over
    after = s.shown_row()
    assert "pulse" not in after.fc_by_kind
    arrows = Arrows(_Scene(), "/forces")
    arrows.update(before)
    assert arrows.lines() == []
    arrows.update(after, between=s.lane.ring.peaks(before.t, after.t))
    ((_, peak),) = pushes(s.lane.ring.window(after.t, 5.0, 10**6))
    assert arrows.lines() == [f"pulse peak {peak:.1f} N"] and peak > 39.0
    arrows.update(after, between=s.lane.ring.peaks(after.t, after.t))  # the same frame again: nothing new, still held
    assert arrows.lines() == [f"pulse peak {peak:.1f} N"]


def test_the_spring_obstacle_pushes_back_against_the_motion() -> None:
    s = Session()
    run_for(s, 1.0)  # mid-motion
    s.add_obstacle()
    run_for(s, 0.4)
    f = s.ring.window(s.t, 0.4, 10_000).force("obstacle")
    assert np.linalg.norm(f, axis=1).max() > 0.1


def test_scrubbing_shows_a_recorded_instant_while_paused() -> None:
    s = Session()
    run_for(s, 2.0)
    s.set_playing(False)
    s.scrub(0.5)
    assert s.shown_row().t == pytest.approx(0.5)
    s.set_playing(True)
    assert s.shown_row().t == pytest.approx(s.t, abs=0.011)


# ----------------------------------------------------------------------------- comparison
def test_compare_runs_a_second_law_on_the_same_task_at_its_own_rate() -> None:
    """Compare with the stiff impedance: a second vpp.Simulation at 2 kHz, in step with VPP's 1 kHz in simulated time."""
    s = Session()
    run_for(s, 0.5)
    s.set_compare("impedance")
    assert s.t == 0.0  # switching the comparison restarts the run
    assert s.twin is not None and s.twin.sim is not s.sim
    assert (s.control_hz, s.twin.control_hz) == (1000.0, 2000.0)
    run_for(s, 1.0)
    assert s.twin.sim.t == pytest.approx(s.t, abs=1e-9)
    assert s.twin.ring.last_t() == pytest.approx(s.ring.last_t())
    s.set_compare(None)
    assert s.twin is None and s.lanes == [s.lane]


def test_every_disturbance_reaches_both_arms() -> None:
    """A push, the spring obstacle and the drag spring act on both laws; the readout's 'since' figures are measured per law."""
    s = Session()
    s.set_compare("impedance")
    run_for(s, 0.5)
    s.push((1.0, 0.0, 0.0), amplitude=40.0)
    run_for(s, 0.5)
    since = s.since_disturbance()
    assert [x.law for x in since] == ["VPP (proposed)", "stiff impedance"]
    for lane in s.lanes:  # the same 40 N pulse on each
        w = lane.ring.window(lane.sim.t, 0.5, 10_000)
        assert (-w.force("pulse")[:, 0]).max() == pytest.approx(40.0, rel=0.01)
    vpp_, stiff = since
    assert vpp_.max_error > 10 * stiff.max_error  # VPP yields, the stiff impedance holds (Fig. 5 vs Fig. 6)
    run_for(s, 0.5)
    s.add_obstacle()
    run_for(s, 0.4)
    for lane in s.lanes:
        f = lane.ring.window(lane.sim.t, 0.4, 10_000).force("obstacle")
        assert np.linalg.norm(f, axis=1).max() > 0.1
    p = np.asarray(s.shown_row().p)
    s.drag(p + np.array([0.0, 0.0, 0.05]))
    run_for(s, 0.2)
    assert all(any(isinstance(d, UserSpring) for d in lane.sim.disturbances) for lane in s.lanes)
    s.drag(None)
    assert not any(isinstance(d, UserSpring) for lane in s.lanes for d in lane.sim.disturbances)


# ----------------------------------------------------------------------------- scenarios
def _x_max(s: Session, lane: int = 0) -> float:
    ln = s.lanes[lane]
    return float(np.abs(ln.ring.window(ln.sim.t, ln.sim.t, 100_000).x).max())


def test_fig4_keeps_the_nominal_mode_and_fig5_leaves_it_and_returns() -> None:
    """The paper's Fig. 4 (10 N) stays inside the funnel; Fig. 5 (40 N) goes into contact reaction, then back. Both pause at 3 s."""
    s = Session()
    run_for(s, 0.7)
    s.run_scenario("fig4")
    assert s.t == 0.0 and s.scenario is not None and "10 N" in s.scenario.caption
    run_for(s, 3.5)
    assert s.t == pytest.approx(3.0) and not s.playing
    assert _x_max(s) < 1.0
    assert np.abs(s.ring.window(3.0, 3.0, 10_000).force("pulse")).max() == pytest.approx(10.0, rel=0.01)
    s.run_scenario("fig5")
    assert s.playing
    run_for(s, 3.5)
    w = s.ring.window(3.0, 3.0, 100_000)
    out = w.mode.any(axis=1)
    assert out.any() and not out[-1]  # left the funnel, and back inside by 3 s
    assert w.t[np.flatnonzero(out)[0]] >= 0.95  # not before the pulse


def test_fig7_puts_the_spring_obstacle_on_the_motion_at_1_s() -> None:
    s = Session()
    s.set_compare("switched")
    s.run_scenario("fig7")
    run_for(s, 3.5)
    for lane in s.lanes:
        w = lane.ring.window(3.0, 3.0, 100_000)
        f = np.linalg.norm(w.force("obstacle"), axis=1)
        assert f[w.t < 1.0].max() == 0.0 and f.max() > 1.0
    assert len(s.since_disturbance()) == 2 and s.last_disturbance_t == pytest.approx(1.0)


def test_the_threshold_ramp_stops_at_the_first_pulse_that_leaves_the_funnel() -> None:
    """The live ramp: pulses 1 N apart; it reports the first one after which some |x_i| >= 1, and no pulse follows it."""
    from app.live.scenarios import RAMP

    s = Session()
    run = s.run_scenario("ramp")
    for _ in range(30 * 40):
        s.advance(1 / 30)
        if not s.playing:
            break
    assert run.result is not None and "VPP (proposed)" in run.result
    w = s.ring.window(s.t, s.t, 100_000)
    first_out = float(w.t[np.flatnonzero(w.mode.any(axis=1))[0]])
    k = RAMP.index_at(first_out)
    assert k is not None and f"**{RAMP.amplitude(k):g} N**" in run.result
    before = w.t < RAMP.pulse(k).start - 0.05
    assert not w.mode[before].any()  # every earlier pulse kept the nominal mode
    assert 5.0 < RAMP.amplitude(k) < 40.0  # near the paper's ~12 N (vpp.experiments.threshold bisects it offline)
    pulses = np.abs(w.force("pulse")[:, 0])
    assert pulses[w.t > RAMP.pulse(k).end + 0.2].max() < 0.01  # the ramp stopped


def test_a_comparison_law_that_fails_stops_alone_and_the_chosen_law_runs_on() -> None:
    """Classical PPC as the comparison, pushed at 100 N: its law becomes undefined (FunnelViolation). Its lane stops
    where it failed and says why; the chosen law (VPP) is not reset; a reset starts both again, in step."""
    s = Session()
    s.set_compare("ppc")
    run_for(s, 0.5)
    s.push((1.0, 0.0, 0.0), amplitude=100.0)
    assert run_for(s, 1.5) == []  # no reset of the session
    assert s.twin is not None and s.twin_fault is not None and "FunnelViolation" in s.twin_fault
    assert s.faults == [s.twin_fault]
    assert s.t == pytest.approx(2.0, abs=0.05)  # VPP ran on
    assert s.twin.sim.t < 1.0  # the comparison stopped where its law failed
    assert len(s.since_disturbance()) == 2
    s.reset()
    assert s.twin_fault is None
    run_for(s, 0.2)
    assert s.twin.sim.t == pytest.approx(s.t, abs=2e-3)


def test_the_ramp_reports_the_pulse_at_which_classical_ppc_fails() -> None:
    """With classical PPC the first pulse out of the funnel is a FunnelViolation: the run resets, and the ramp's
    result (the pulse's amplitude, and why that run stopped) stays on the page."""
    import re

    from app.live.scenarios import RAMP

    s = Session()
    s.set_controller("ppc")
    run = s.run_scenario("ramp")
    faults = []
    for _ in range(30 * 120):
        message = s.advance(1 / 30)
        if message is not None:
            faults.append(message)
            break
    assert len(faults) == 1 and "FunnelViolation" in faults[0]
    assert s.scenario is run and run.result is not None
    assert "classical PPC" in run.result and "undefined outside the funnel" in run.result
    found = re.search(r"\*\*([0-9.]+) N\*\*", run.result)
    failed_at = re.search(r"at t = ([0-9.]+) s", faults[0])
    assert found is not None and failed_at is not None
    k = RAMP.index_at(float(failed_at.group(1)))
    assert k is not None and float(found.group(1)) == RAMP.amplitude(k)
    assert RAMP.amplitude(k) > 40.0  # it holds the 40 N pulse (test_classical_ppc_leaving_its_funnel_is_reported_and_resets)
    run_for(s, 1.0)  # the session goes on from t = 0, the result kept
    assert s.scenario is run and s.t < 1.1


def test_an_unknown_scenario_is_refused() -> None:
    s = Session()
    with pytest.raises(InvalidParameter):
        s.run_scenario("fig99")


# ----------------------------------------------------------------------------- theory
def test_readout_numbers_are_theorem_1s() -> None:
    """h_M k = pi k / 4 (17); the force limit Kv pi k / 4 = 9.42 N with the paper's gains (Kv = 30, k = 0.4)."""
    g = VPPGains()
    th = theory(g, np.array([3.0, 0.0, 0.0]), 1e-3)
    assert th.bound == pytest.approx(math.pi * 0.4 / 4)
    assert th.force_limit == pytest.approx(30 * math.pi * 0.4 / 4)
    assert th.delta == pytest.approx(3.0 / 30.0)
    assert th.d0 == invariant_set(0.1, 0.4)
    paper = Session().sim.robot
    text = readout_markdown(th, g, Performance(), "vpp", np.array([0.2, 1.3, 0.0]), 1000.0, (1.3, 2.6), paper)
    assert "9.42 N" in text and "✓" in text and "1.3 N" in text and "2.6 N" in text and "transient" in text
    assert "estimated" in text and "not a sufficient condition" in text  # issue 11: the estimate is named as such
    assert "contact reaction" in mode_markdown(np.array([0.2, 1.3, 0.0]))
    assert theory(g, np.array([20.0, 0.0, 0.0]), 1e-3).d0 is None  # 20 N / 30 > pi 0.4 / 4
    # the sampled-data line is vpp.sampling.zoh_stability's: the paper's gains are stable at 1 kHz, k = 0.8 is not
    assert "< 1, stable" in text
    # and the margin: where k leaves the stable region at this rate, and the lowest stable rate (vpp.sampling's figures)
    st = zoh_stability("vpp", paper, g, Performance(), 1000.0)
    assert st.critical_k is not None and st.critical_rate_hz is not None
    assert f"unstable from k = {st.critical_k:.3g} m/s" in text and f"stable above {st.critical_rate_hz:.0f} Hz" in text
    fast = VPPGains(k=0.8)
    warned = readout_markdown(theory(fast, np.zeros(3), 1e-3), fast, Performance(), "vpp", np.zeros(3), 1000.0, (1.3, 2.6), paper)
    assert "unstable" in warned


def test_potential_series_shades_d0_and_marks_each_axis() -> None:
    d0 = invariant_set(0.1, 0.4)
    xs, v, shade, *markers = potential_series(np.array([0.3, -2.0, 0.0]), d0)
    assert xs[0] == -X_RANGE and xs[-1] == X_RANGE and np.all(np.diff(xs) > 0)
    assert np.all(shade[np.abs(xs) <= d0.varsigma2] == 1.0) and np.all(shade[np.abs(xs) > d0.varsigma2] == 0.0)
    for m, xi in zip(markers, (0.3, -X_RANGE, 0.0), strict=True):  # -2 is drawn at the edge of the plot
        assert np.count_nonzero(~np.isnan(m)) == 1
        assert xs[~np.isnan(m)][0] == pytest.approx(xi)
    assert v[np.argmin(np.abs(xs))] == 0.0 and np.all(v[np.abs(xs) >= 1.0] == 1.0)


# ----------------------------------------------------------------------------- start
def test_cli_defaults_match_the_issue() -> None:
    a = build_parser().parse_args([])
    assert (a.host, a.port, a.robot, a.shared) == ("127.0.0.1", 8080, "paper", False)
    assert build_parser().parse_args(["--robot", "ur5", "--shared"]).shared


def test_cli_refuses_a_bad_rate(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--rate", "0"]) == 2
    assert "--rate" in capsys.readouterr().err


@pytest.mark.slow
def test_python_dash_m_app_answers_help() -> None:
    out = subprocess.run([sys.executable, "-m", "app", "--help"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 0 and "--shared" in out.stdout and "--robot" in out.stdout


def test_dockerfile_installs_the_package_and_serves_on_8080() -> None:
    text = (ROOT / "Dockerfile").read_text()
    assert "pip install" in text
    assert "EXPOSE 8080" in text
    cmd = [line for line in text.splitlines() if line.startswith(("CMD", "ENTRYPOINT"))]
    assert cmd and "vpp-app" in cmd[-1] and "0.0.0.0" in cmd[-1] and "8080" in cmd[-1]


@pytest.mark.slow
def test_the_server_stops_and_frees_its_port() -> None:
    port = free_port()
    app = App(port=port).start()
    assert app.server is not None and app.server.get_port() == port
    assert not port_is_free(port)
    app.stop()
    assert port_is_free(port)


@pytest.mark.slow
def test_lesson_launcher_starts_a_lesson_once_and_stops_it() -> None:
    """The app's Lessons menu: a lesson's page starts on demand, serves its text, is reused, and stops with the app."""
    import urllib.request

    from app.serve.pool import LessonPool as LessonLauncher
    from app.serve.pool import listening

    a, b = LessonLauncher("127.0.0.1"), None
    try:
        url = a.open(3)
        port = int(url.rsplit(":", 1)[1])
        assert listening("127.0.0.1", port)
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        b = LessonLauncher("127.0.0.1", a.registry)  # a second worker of the same app
        assert b.open(3) == url  # reused, not started twice
        with pytest.raises(ValueError, match="no lesson 99"):
            a.open(99)
    finally:
        if b is not None:
            b.stop()
        a.stop()
    assert not listening("127.0.0.1", port)


def test_a_forged_menu_value_is_refused_with_the_choices() -> None:
    """A dropdown value that is not one of its options (a forged message) is an InvalidParameter, not a KeyError."""
    from app.page.panel import COMPARE_WITH, _choice

    assert _choice(CONTROLLERS, "classical PPC", "controller") == "ppc"
    with pytest.raises(InvalidParameter, match="stiff impedance"):
        _choice(COMPARE_WITH, "VPP (proposed)", "compare with")


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["paper", "ur5"])
def test_every_drawn_part_of_the_arm_sits_where_pinocchio_places_it(robot: str) -> None:
    """The scene moves one node per joint, nested as the kinematic tree; each part hangs under its joint's node,
    at its placement on the joint. Composed along the node names as the browser composes them (a node
    "/a/b" is posed in "/a"), every part's world pose is Pinocchio's oMg, at two moving configurations
    (only what moved is re-sent); the joints' positions on their parents are sent once."""
    from unittest.mock import patch

    import pinocchio as pin
    import viser

    import viewer.arm
    from viewer.scene import SceneView

    def se3(handle: object) -> pin.SE3:
        w, x, y, z = handle.wxyz  # type: ignore[attr-defined]
        return pin.SE3(pin.Quaternion(w, x, y, z).matrix(), np.asarray(handle.position, dtype=float))  # type: ignore[attr-defined]

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        s = Session(robot)
        view = SceneView(server, on_drag=lambda anchor: None)
        view.load_robot(s.sim.robot, s.path())
        vis = view.vis
        assert vis is not None
        nodes = {joint.node.name: joint.node for joint in vis._joints.values()} | vis.frames
        for root in ("/robot", "/robot/visual"):  # the visualizer's own roots: not moved
            assert root not in nodes or se3(nodes[root]).isIdentity()

        def world(name: str) -> pin.SE3:
            parts = name.split("/")
            M = pin.SE3.Identity()
            for k in range(2, len(parts) + 1):
                prefix = "/".join(parts[:k])
                if prefix in nodes:
                    M = M * se3(nodes[prefix])
            return M

        data = pin.GeometryData(vis.visual_model)
        sent = []
        for dq in ([0.3, -0.2, 0.25], [0.3, 0.1, -0.4]):
            with patch("viewer.arm.send_position", wraps=viewer.arm.send_position) as positions:
                vis.display(s.sim.q + np.array(dq))
            sent.append(positions.call_count)
            pin.updateGeometryPlacements(vis.model, vis.data, vis.visual_model, data)
            for gid, g in enumerate(vis.visual_model.geometryObjects):
                part = [name for name in vis.frames if name.endswith(f"/joint{g.parentJoint}/{g.name}")]
                assert len(part) == 1, (g.name, part)
                want = data.oMg[gid]
                got = world(part[0])
                np.testing.assert_allclose(got.translation, want.translation, atol=1e-6, err_msg=g.name)
                np.testing.assert_allclose(got.rotation, want.rotation, atol=1e-6, err_msg=g.name)
        assert sent[1] == 0, "a revolute joint's position on its parent does not move"
    finally:
        server.stop()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["paper", "ur5"])
def test_the_arm_is_drawn_opaque_and_the_comparison_arm_translucent(robot: str) -> None:
    """viser draws any part given an opacity in its sorted transparent pass, where the translucent funnel box hid
    the end-effector sphere inside it in some poses (seen in Chromium): the arm's parts carry no opacity, the
    comparison arm's carry its alpha."""
    import viser

    from viewer.scene import TWIN_RGBA, SceneView

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        s = Session(robot)
        view = SceneView(server, on_drag=lambda anchor: None)
        view.load_robot(s.sim.robot, s.path(), twin="stiff impedance")
        assert view.vis is not None and view.twin is not None
        for vis, want in ((view.vis, None), (view.twin, TWIN_RGBA[3])):
            root = vis.visualRootNodeName
            parts = [vis.frames[name] for name in vis.frames if name.startswith(f"{root}/")]
            assert len(parts) == len(vis.visual_model.geometryObjects)
            assert [getattr(part, "opacity", None) for part in parts] == [want] * len(parts)
    finally:
        server.stop()


@pytest.mark.slow
def test_mesh_files_are_read_once_per_process() -> None:
    """A tab's UR5 (and a comparison arm) are built from meshes read once: a second build reads no file."""
    import viser

    from viewer import arm
    from viewer.scene import SceneView

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        s = Session("ur5")
        SceneView(server, on_drag=lambda anchor: None).load_robot(s.sim.robot, s.path(), twin="stiff impedance")
        # counted after the first build: an App of an earlier test may still be warming the caches in its own thread.
        # The first build read the meshes (the solid arm as GLB or in the arm's colours as triangles: which one depends
        # on the model's colours) unless an earlier test of this process did.
        glb, tri = arm._glb.cache_info().misses, arm._triangles.cache_info().misses
        files = {g.meshPath for g in s.sim.robot.visual_model.geometryObjects if g.meshPath.endswith(".dae")}
        assert 0 < len(files) and glb + tri >= 1
        SceneView(server, on_drag=lambda anchor: None).load_robot(s.sim.robot, s.path(), twin="stiff impedance")
        assert (arm._glb.cache_info().misses, arm._triangles.cache_info().misses) == (glb, tri)
    finally:
        server.stop()


@pytest.mark.slow
def test_the_compare_widgets_follow_a_comparison_switched_from_elsewhere() -> None:
    """A comparison switched on (or off) not by this panel's checkbox (another tab of a shared session, a script):
    the next frame ticks (or unticks) Compare and shows the law in "compare with", without restarting the run again."""
    import viser

    from app.live.lane import law_label
    from app.page.view import View

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        s = Session("paper")
        view = View(server, s, server)
        view.publish(None)
        assert view.panel.compare.value is False
        s.set_compare("switched")
        revision = s.revision
        view.publish(None)
        assert view.panel.compare.value is True and view.panel.compare_with.value == law_label("switched")
        assert s.revision == revision and s.compare == "switched"  # shown, not acted on
        s.set_compare(None)
        view.publish(None)
        assert view.panel.compare.value is False and s.twin is None
    finally:
        server.stop()


@pytest.mark.slow
def test_the_figures_of_a_comparison_that_stopped_say_where_they_end() -> None:
    """Classical PPC as the comparison fails under a 100 N push: the readout's peak |Fc| and largest |e| of that law
    cover its run until it stopped, and its line says when (the lane's own time); the chosen law's line does not."""
    import viser

    from app.page.view import READOUT_EVERY, View

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        s = Session()
        view = View(server, s, server)
        s.set_compare("ppc")
        run_for(s, 0.5)
        s.push((1.0, 0.0, 0.0), amplitude=100.0)
        run_for(s, 1.0)
        assert s.twin is not None and s.twin_fault is not None
        for _ in range(READOUT_EVERY):
            view.publish(None)
        lines = str(view.readouts.response.content).split("  \n")
        ppc = [line for line in lines if line.startswith(f"**{s.twin.label}**")]
        vpp_ = [line for line in lines if line.startswith(f"**{s.lane.label}**")]
        assert len(ppc) == 1 and len(vpp_) == 1
        assert f"until its law failed at t = {s.twin.sim.t:.2f} s" in ppc[0] and "until" not in vpp_[0]
    finally:
        server.stop()


# ----------------------------------------------------------------------------- play state (issue 25)
def test_a_push_on_a_paused_run_plays_it() -> None:
    """A push (or the obstacle) on a paused run plays it: a paused run would hold the push, unseen, at its paused instant."""
    s = Session()
    run_for(s, 0.3)
    s.set_playing(False)
    s.push((1.0, 0.0, 0.0))
    assert s.playing
    t0 = s.t
    run_for(s, 0.3)
    assert s.t > t0 + 0.2 and s.since_disturbance()[0].peak_force > 1.0
    s.set_playing(False)
    s.add_obstacle()
    assert s.playing


def test_restarts_keep_the_play_state_the_person_chose() -> None:
    """Reset, a robot switch and Compare restart at t = 0 playing if the person had it playing (a scenario's end pause
    is not their choice), paused if they had paused it."""
    s = Session()
    s.run_scenario("fig4")
    run_for(s, 3.5)
    assert not s.playing and s.scenario is not None and s.scenario.result is not None and "ended" in s.scenario.result
    s.reset()
    assert s.playing and s.t == 0.0
    s.set_playing(False)
    s.set_compare("impedance")
    assert not s.playing
    s.set_playing(True)
    s.set_compare(None)
    assert s.playing
    s.set_playing(False)
    s.reset()
    assert not s.playing
    s.run_scenario("fig5")  # a scenario plays
    assert s.playing


def test_the_default_push_is_the_default_scenarios_pulse() -> None:
    """The pulse amplitude's default is the 10 N of the default scenario, Fig. 4 (nominal), not Fig. 5's 40 N."""
    from app.live.scenarios import SCENARIO_LABELS
    from vpp.scenarios import PULSE_N

    assert Session().pulse_amplitude == PULSE_N[next(iter(SCENARIO_LABELS.values()))] == 10.0


@pytest.mark.slow
def test_a_robot_switch_sends_every_parts_pose_even_the_default() -> None:
    """The paper arm's base sits 0.15 m below its root, the UR5's at it: after a switch in the same tab the UR5's
    base plate (a node of the same name) must be sent to (0, 0, 0), or the browser keeps the old pose (it floated)."""
    from unittest.mock import patch

    import viser

    import viewer.arm
    from viewer.scene import SceneView

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = SceneView(server, on_drag=lambda anchor: None)
        view.load_robot(Session("paper").sim.robot, Session("paper").path())
        ur5 = Session("ur5")
        with patch("viewer.arm.send_position", wraps=viewer.arm.send_position) as positions:
            view.load_robot(ur5.sim.robot, ur5.path())
        sent = {h.name: list(p) for (h, p), _ in positions.call_args_list}
        base = next(name for name in sent if name.endswith("/base_link_0"))
        assert sent[base] == [0.0, 0.0, 0.0]
    finally:
        server.stop()
