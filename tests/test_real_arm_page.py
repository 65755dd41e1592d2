"""The live app's "Real arm" folder without a browser: the session's effects, Compare, Reset, exports, the readout."""

from __future__ import annotations

import numpy as np
import pytest

from app.live.checks import check_here
from app.live.session import Session
from app.page.real_arm import WIDGETS, readout_text, stability_key
from vpp.effects import IDEAL, Effects
from vpp.errors import InvalidParameter


def _run(s: Session, seconds: float) -> None:
    for _ in range(int(round(seconds * 30))):
        s.advance(1 / 30)


def test_effects_go_to_both_laws_and_survive_reset_and_a_new_task() -> None:
    s = Session(loop=False)
    s.set_compare("impedance")
    fx = s.set_effects(delay_periods=1, payload_kg=0.3)
    assert all(lane.sim.effects == fx for lane in s.lanes)
    s.reset()
    assert all(lane.sim.effects == fx for lane in s.lanes)
    s.set_compare("compliant")
    assert s.twin is not None and s.twin.sim.effects == fx
    s.set_robot("paper")
    assert s.lane.sim.effects == fx
    with pytest.raises(InvalidParameter, match="delay_periods"):
        s.set_effects(delay_periods=-1)
    assert s.effects == fx  # a refused edit leaves the effects as they were


def test_one_period_of_delay_at_1khz_makes_the_live_arm_oscillate() -> None:
    s = Session(loop=False)
    assert s.control_hz == 1000.0
    s.set_effects(delay_periods=1)
    _run(s, 1.5)
    w = s.ring.run()
    assert float(np.abs(w.x[w.t >= 1.0]).max()) > 0.2


def test_exports_name_the_effects() -> None:
    s = Session(loop=False)
    _run(s, 0.2)
    assert b"torque limit" not in s.csv() and "torque limit" not in s.recording().title
    s.set_effects(torque_limit=20.0, noise_v=0.01)
    _run(s, 0.2)
    assert b"torque limit 20 N m" in s.csv() and b"noise on q' 0.01 rad/s" in s.csv()
    assert "torque limit 20 N m" in s.recording().title


def test_the_readout_gives_the_critical_rate_for_the_delay_and_warns_below_it() -> None:
    s = Session(loop=False)
    s.set_effects(delay_periods=1)
    snap = s.snapshot()
    st = check_here(stability_key(snap, s))
    text = readout_text(st, s.effects.label())
    assert "1224 Hz" in text and "below it" in text and "delay 1 period" in text
    s.set_effects(delay_periods=0)
    st0 = check_here(stability_key(s.snapshot(), s))
    assert "573 Hz" in readout_text(st0, IDEAL.label()) and "below" not in readout_text(st0, IDEAL.label())
    assert all("[" in label and "]" in label for label, *_ in WIDGETS.values())  # a unit on every label
    assert set(WIDGETS) <= set(Effects.__dataclass_fields__)


def test_the_folders_figure_comes_from_the_sessions_checks_one_figure_with_the_readout_when_ideal() -> None:
    """The folder asks the session's bounded check pool (latest values only, computed off the interpreter, paid by the
    asker), not a thread of its own per new value; with no delay and no filter its key is the readout's."""
    s = Session(loop=False)
    snap = s.snapshot()
    assert stability_key(snap, s) == s.stability_key(snap)  # the ideal loop: the readout's own figure
    s.set_effects(delay_periods=1)
    key = stability_key(s.snapshot(), s)
    assert key != s.stability_key(s.snapshot()) and key.delay_periods == 1
    before = s.checks.computed
    if s.checks.get(key) is None:  # asked for: computed by the pool
        assert s.checks.settle(60.0)
    st = s.checks.known(key)
    assert st is not None and st.delay_periods == 1 and s.checks.computed == before + 1
    assert st.critical_rate_hz is not None and 1200.0 < st.critical_rate_hz < 1250.0  # lesson 10's 1224 Hz
    assert "1224 Hz" in readout_text(st, s.effects.label())
