"""Implementation effects of a real arm (not in the paper): computation delay, sensor noise, model error, torque limits.

The paper's laws, and every figure of this project by default, assume an ideal implementation: the torque
computed from the sample at t_k acts from t_k on, the controller measures q and q' exactly, its model is the
plant, and a motor gives any torque asked of it. :class:`Effects` names what a real arm adds; its default is
that ideal case (so a run with ``Effects()`` is the very run without it, step for step):

* ``delay_periods`` d >= 0 whole control periods: the torque applied over [t_{k+d}, t_{k+d+1}) is the one
  computed from the sample at t_k (before the first d torques are ready, the one computed at t_0 is held);
* ``noise_q`` [rad], ``noise_v`` [rad/s]: standard deviations of white Gaussian noise added to each joint's
  measured angle and speed at every control instant (drawn from ``seed``: reproducible);
* ``velocity_filter_hz``: a first-order low-pass on the measured joint speeds, cut-off in Hz (0: none),
  discretised exactly at the control rate, v_f <- v_f + beta (v_meas - v_f), beta = 1 - exp(-2 pi f_c dt);
* ``payload_kg``: a point mass at the end effector that the plant carries and the controller's model does not
  (:func:`with_payload` adds it to the plant's last link only);
* ``torque_limit`` [N m]: every applied torque saturates at |u_i| <= torque_limit (0: no limit); the time spent
  saturated is recorded (``Simulation.saturated_s``).

:class:`Measurement` is the controller's side (noise, filter, delay line, saturation) that a simulation steps.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from vpp.errors import InvalidParameter, check_nonnegative
from vpp.robot import Robot

__all__ = ["IDEAL", "MAX_DELAY_PERIODS", "Effects", "Measurement", "filter_beta", "with_payload"]

MAX_DELAY_PERIODS = 20
"""Longest computation delay accepted [control periods]."""

MAX_PAYLOAD_KG = 50.0
"""Heaviest payload accepted [kg]."""


@dataclass(frozen=True)
class Effects:
    """What a real arm adds to the paper's ideal implementation (the default: none of it).

    delay_periods:      computation delay d [control periods], an integer >= 0
    noise_q:            std of the noise on each measured joint angle [rad]
    noise_v:            std of the noise on each measured joint speed [rad/s]
    velocity_filter_hz: cut-off of a first-order low-pass on the measured speeds [Hz] (0: no filter)
    payload_kg:         point mass at the end effector the controller does not know [kg]
    torque_limit:       |u_i| <= torque_limit per joint [N m] (0: no limit)
    seed:               seed of the noise (the same seed, the same noise)
    """

    delay_periods: int = 0
    noise_q: float = 0.0
    noise_v: float = 0.0
    velocity_filter_hz: float = 0.0
    payload_kg: float = 0.0
    torque_limit: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        d = self.delay_periods
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= MAX_DELAY_PERIODS:
            raise InvalidParameter(f"delay_periods must be a whole number of control periods from 0 to {MAX_DELAY_PERIODS}, got {d!r}")
        object.__setattr__(self, "delay_periods", int(d))
        for name in ("noise_q", "noise_v", "velocity_filter_hz", "payload_kg", "torque_limit"):
            object.__setattr__(self, name, check_nonnegative(name, getattr(self, name)))
        if self.payload_kg > MAX_PAYLOAD_KG:
            raise InvalidParameter(f"payload_kg must be <= {MAX_PAYLOAD_KG:g} kg, got {self.payload_kg}")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise InvalidParameter(f"seed must be an integer >= 0, got {s!r}")
        object.__setattr__(self, "seed", int(s))

    @property
    def ideal(self) -> bool:
        """True iff nothing is added to the paper's implementation (the seed alone changes nothing)."""
        return self.delay_periods == 0 and not self.noisy and self.payload_kg == 0.0 and self.torque_limit == 0.0

    @property
    def noisy(self) -> bool:
        """True iff the measurement differs from the state (noise or a velocity filter)."""
        return self.noise_q > 0.0 or self.noise_v > 0.0 or self.velocity_filter_hz > 0.0

    def as_json(self) -> dict[str, float | int]:
        """The effects by field name (``vpp pulse --json``'s ``effects``; a replay's and a CSV's header)."""
        return asdict(self)

    def label(self) -> str:
        """One line naming the effects that are on ("ideal implementation" if none), with units."""
        parts = []
        if self.delay_periods:
            parts.append(f"delay {self.delay_periods} period{'s' if self.delay_periods > 1 else ''}")
        if self.noise_q:
            parts.append(f"noise on q {self.noise_q:g} rad")
        if self.noise_v:
            parts.append(f"noise on q' {self.noise_v:g} rad/s")
        if self.noise_q or self.noise_v:
            parts.append(f"seed {self.seed}")
        if self.velocity_filter_hz:
            parts.append(f"velocity filter {self.velocity_filter_hz:g} Hz")
        if self.payload_kg:
            parts.append(f"unmodelled payload {self.payload_kg:g} kg")
        if self.torque_limit:
            parts.append(f"torque limit {self.torque_limit:g} N m")
        return ", ".join(parts) if parts else "ideal implementation"


IDEAL = Effects()
"""The paper's implementation: no delay, exact measurement, exact model, unlimited torque."""


def filter_beta(cutoff_hz: float, control_dt: float) -> float:
    """beta = 1 - exp(-2 pi f_c dt) of the low-pass v_f <- v_f + beta (v - v_f) (1: no filter, f_c = 0)."""
    if cutoff_hz <= 0.0:
        return 1.0
    return 1.0 - math.exp(-2.0 * math.pi * cutoff_hz * control_dt)


def with_payload(robot: Robot, payload_kg: float) -> Robot:
    """The same arm carrying a point mass ``payload_kg`` [kg] at its end effector (the plant's model only).

    The mass is added to the inertia of the link that holds the end-effector frame, at the frame's origin;
    the geometry (kinematics, Jacobian) is unchanged. The returned Robot has a model and data of its own.
    """
    m = check_nonnegative("payload_kg", payload_kg)
    other = robot.clone()
    model = pin.Model(robot.model)
    frame = model.frames[robot.frame_id]
    joint = frame.parentJoint
    model.inertias[joint] = model.inertias[joint] + pin.Inertia(m, frame.placement.translation.copy(), np.zeros((3, 3)))
    other.model = model
    other.data = model.createData()
    return other


class Measurement:
    """The controller's view of the arm under :class:`Effects`, stepped once per control instant.

    :meth:`measure` turns the true state into the measured one (noise, then the velocity filter);
    :meth:`apply` puts a computed torque into the delay line and returns the one to apply now, saturated;
    ``saturated_steps`` counts the control periods in which some applied torque hit the limit.
    """

    def __init__(self, effects: Effects, control_dt: float) -> None:
        self.effects = effects
        self.control_dt = control_dt
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self.effects.seed)
        self._vf: NDArray[np.float64] | None = None
        self._queue: deque[list[float]] = deque()
        self.saturated_steps = 0
        self.saturated_s = 0.0

    def set_control_dt(self, control_dt: float) -> None:
        self.control_dt = control_dt

    def measure(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(q, v) as the controller sees them at this instant."""
        e = self.effects
        if e.noise_q > 0.0:
            q = q + self._rng.normal(0.0, e.noise_q, 3)
        if e.noise_v > 0.0:
            v = v + self._rng.normal(0.0, e.noise_v, 3)
        if e.velocity_filter_hz > 0.0:
            if self._vf is None:
                self._vf = np.array(v, dtype=float)
            else:
                self._vf = self._vf + filter_beta(e.velocity_filter_hz, self.control_dt) * (v - self._vf)
            v = self._vf.copy()
        return q, v

    def apply(self, u: list[float]) -> list[float]:
        """The torque applied over this control period: the one computed d periods ago (the first one until then),
        saturated at the limit."""
        d = self.effects.delay_periods
        if d:
            q = self._queue
            if not q:
                q.extend([u] * d)
            q.append(u)
            u = q.popleft()
        lim = self.effects.torque_limit
        if lim > 0.0 and (abs(u[0]) > lim or abs(u[1]) > lim or abs(u[2]) > lim):
            u = [min(lim, max(-lim, c)) for c in u]
            self.saturated_steps += 1
            self.saturated_s += self.control_dt
        return u
