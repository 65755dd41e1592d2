"""vpp.scenarios: the paper's experiments as disturbance schedules, and the pulse ramp of "find the threshold"."""

from __future__ import annotations

import pytest

from vpp.disturbances import Pulse, SpringObstacle
from vpp.errors import InvalidParameter
from vpp.experiments import paper_obstacle, paper_pulse
from vpp.robot import load
from vpp.scenarios import PULSE_N, SCENARIOS, Ramp, scenario_disturbances, scenario_duration
from vpp.trajectory import Quintic


def test_the_pulse_scenarios_are_the_papers_pulses() -> None:
    robot = load("paper")
    assert PULSE_N == {"fig4": 10.0, "fig5": 40.0}
    for name, amplitude in PULSE_N.items():
        (d,) = scenario_disturbances(name, robot)
        assert isinstance(d, Pulse) and d == paper_pulse(amplitude, "x")
        assert (d.start, d.width) == (0.95, 0.1)
    assert all(scenario_duration(n) == 3.0 for n in SCENARIOS)


def test_the_obstacle_scenario_blocks_the_runs_own_motion() -> None:
    robot = load("paper")
    (d,) = scenario_disturbances("fig7", robot)
    ref = paper_obstacle(robot)
    assert isinstance(d, SpringObstacle) and (d.t_contact, d.duration, d.stiffness, d.normal) == (1.0, 0.5, 1000.0, ref.normal)
    other = Quintic(robot.spec.desired_start, (0.3, 0.2, 0.3), 3.0)
    (d2,) = scenario_disturbances("fig7", robot, other)
    assert isinstance(d2, SpringObstacle) and d2.normal == pytest.approx(other.direction)


def test_an_unknown_scenario_is_refused() -> None:
    with pytest.raises(InvalidParameter, match="fig4, fig5, fig7"):
        scenario_disturbances("fig6", load("paper"))
    with pytest.raises(InvalidParameter):
        scenario_duration("ramp")


def test_the_ramp_schedules_growing_pulses_of_the_papers_shape() -> None:
    ramp = Ramp(start=2.0, step=0.5, period=0.4, first=1.0, count=10)
    p3 = ramp.pulse(3)
    shape = paper_pulse(1.0)
    assert (
        p3.amplitude == 3.5
        and p3.start == pytest.approx(2.2)
        and (p3.width, p3.sharpness, p3.direction) == (shape.width, shape.sharpness, shape.direction)
    )
    assert ramp.index_at(0.99) is None and ramp.index_at(1.0) == 0 and ramp.index_at(2.39) == 3 and ramp.index_at(99.0) == 9
    assert ramp.end == pytest.approx(5.0)
    with pytest.raises(InvalidParameter):
        ramp.pulse(10)


@pytest.mark.parametrize(
    "kw", [{"step": 0.0}, {"period": 0.05}, {"axis": "w"}, {"count": 0}, {"start": float("nan")}], ids=lambda kw: next(iter(kw))
)
def test_a_bad_ramp_is_refused(kw: dict[str, object]) -> None:
    with pytest.raises(InvalidParameter):
        Ramp(**kw)  # type: ignore[arg-type]
