"""Disturbance forces Fc on the end effector (Section IV; docs/model.md §2-§3).

Sign: Fc is the force the robot exerts on the environment; the environment
pushes the robot with -Fc, so the joint-space plant is
H q'' + C q' + G = u - J^T Fc. Each disturbance gives ``force(t, p, v)``,
whether it is ``engaged`` (in contact, for an ideal contact detector) and
whether it is ``finished`` (can be dropped).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import ClassVar, Protocol

from vpp.errors import InvalidParameter, check_finite, check_nonnegative, check_positive, check_vector3

Vec3 = tuple[float, float, float]

_tanh = math.tanh


def unit(name: str, v: object) -> Vec3:
    """v / |v| as floats; InvalidParameter for a zero or non-finite vector."""
    x, y, z = check_vector3(name, v)
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        raise InvalidParameter(f"{name} must be a non-zero direction, got (0, 0, 0)")
    if not math.isfinite(n):  # components near the float limit: |v| overflows and v/|v| would be (0, 0, 0)
        raise InvalidParameter(f"{name} is too large to normalise (|{name}| overflows), got ({x:g}, {y:g}, {z:g})")
    return (x / n, y / n, z / n)


AXES: dict[str, Vec3] = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


class Disturbance(Protocol):
    """A force on the end effector: what the robot exerts on the environment, Fc.

    ``needs_state`` is False when the force depends on time only (then the
    simulation may call ``force(t, p, v)`` with p = v = None). ``kind`` names
    the source ("pulse", "obstacle", "drag"): the simulation records Fc split by it.
    """

    kind: ClassVar[str]

    @property
    def needs_state(self) -> bool: ...

    def force(self, t: float, p: list[float], v: list[float]) -> Vec3: ...

    def engaged(self, t: float) -> bool: ...

    def finished(self, t: float) -> bool: ...

    def on_control_step(self, t: float, p: list[float]) -> None: ...


PAPER_PULSE_S = 0.1
"""How long the paper's pulse lasts [s] (tanh rise at 0.95 s, fall at 1.05 s): every pulse's default width."""


@dataclass(frozen=True)
class Pulse:
    """Smooth pulse Fc(t) = FE/2 [tanh(sigma (t - start)) - tanh(sigma (t - start - width))] n.

    The paper's pulse: FE along x, start 0.95 s, width 0.1 s, sigma = 100 1/s.
    ``width`` is the push's duration (between the two half-amplitude instants; :attr:`duration`):
    0.1 s is the paper's short pulse, a width of 1 s or more is a sustained push.
    FE may be negative (push the other way). The pulse counts as engaged
    while start <= t <= start + width.
    """

    amplitude: float
    direction: Vec3 = (1.0, 0.0, 0.0)
    start: float = 0.95
    width: float = PAPER_PULSE_S
    sharpness: float = 100.0
    kind: ClassVar[str] = "pulse"

    def __post_init__(self) -> None:
        object.__setattr__(self, "amplitude", check_finite("amplitude", self.amplitude))
        object.__setattr__(self, "direction", unit("direction", self.direction))
        object.__setattr__(self, "start", check_finite("start", self.start))
        object.__setattr__(self, "width", check_positive("width", self.width))
        object.__setattr__(self, "sharpness", check_positive("sharpness", self.sharpness))

    @classmethod
    def now(cls, t: float, amplitude: float, direction: Vec3, width: float = PAPER_PULSE_S, lead: float = 0.05) -> Pulse:
        """A pulse injected at time t: its rise is centred ``lead`` s later so it starts smoothly."""
        return cls(amplitude=amplitude, direction=direction, start=t + lead, width=width)

    @property
    def end(self) -> float:
        return self.start + self.width

    @property
    def duration(self) -> float:
        """How long the push lasts [s]: ``width``, from the rise's half-amplitude instant to the fall's."""
        return self.width

    @property
    def off(self) -> float:
        """When the push has ended: the fall is below 1e-8 of the amplitude [s] (end + 10 / sharpness)."""
        return self.start + self.width + 10.0 / self.sharpness

    @property
    def needs_state(self) -> bool:
        return False

    def magnitude(self, t: float) -> float:
        s = self.sharpness
        return 0.5 * self.amplitude * (math.tanh(s * (t - self.start)) - math.tanh(s * (t - self.start - self.width)))

    def force(self, t: float, p: list[float], v: list[float]) -> Vec3:
        s = self.sharpness  # magnitude(t), inlined: the plant calls this at every stage
        m = 0.5 * self.amplitude * (_tanh(s * (t - self.start)) - _tanh(s * (t - self.start - self.width)))
        n = self.direction
        return (m * n[0], m * n[1], m * n[2])

    def engaged(self, t: float) -> bool:
        return self.start <= t <= self.start + self.width

    def finished(self, t: float) -> bool:
        return t > self.start + self.width + 10.0 / self.sharpness

    def on_control_step(self, t: float, p: list[float]) -> None:
        return None


@dataclass
class SpringObstacle:
    """A spring obstacle appearing at t_contact where the end effector is (docs/model.md §3).

    For t_contact <= t <= t_contact + duration the robot exerts
    Fc = K max(0, (p - p_c) . n) n, with p_c = p(t_contact) latched at the first
    control step at or after t_contact, and n the blocked direction (the
    trajectory's direction of motion). Then the obstacle is gone.
    """

    normal: Vec3
    t_contact: float = 1.0
    duration: float = 0.5
    stiffness: float = 1000.0
    point: Vec3 | None = None
    kind: ClassVar[str] = "obstacle"

    def __post_init__(self) -> None:
        self.normal = unit("normal", self.normal)
        self.t_contact = check_nonnegative("t_contact", self.t_contact)
        self.duration = check_positive("duration", self.duration)
        self.stiffness = check_positive("stiffness", self.stiffness)
        if self.point is not None:
            self.point = check_vector3("point", self.point)

    @property
    def needs_state(self) -> bool:
        return True

    def on_control_step(self, t: float, p: list[float]) -> None:
        if self.point is None and t >= self.t_contact - 1e-12:
            self.point = (p[0], p[1], p[2])

    def penetration(self, t: float, p: list[float]) -> float:
        """max(0, (p - p_c) . n) while the obstacle is present, else 0 [m]."""
        c = self.point
        if c is None or not self.engaged(t):
            return 0.0
        n = self.normal
        return max(0.0, (p[0] - c[0]) * n[0] + (p[1] - c[1]) * n[1] + (p[2] - c[2]) * n[2])

    def force(self, t: float, p: list[float], v: list[float]) -> Vec3:
        d = self.penetration(t, p)
        if d == 0.0:
            return (0.0, 0.0, 0.0)
        f = self.stiffness * d
        n = self.normal
        return (f * n[0], f * n[1], f * n[2])

    def engaged(self, t: float) -> bool:
        return self.t_contact - 1e-12 <= t <= self.t_contact + self.duration

    def finished(self, t: float) -> bool:
        return t > self.t_contact + self.duration


@dataclass(frozen=True)
class UserSpring:
    """A spring (and damper) pulling the end effector toward ``anchor`` (a mouse drag).

    The force on the robot is K (anchor - p) - D p', so Fc = K (p - anchor) + D p'.
    """

    anchor: Vec3
    stiffness: float = 200.0
    damping: float = 0.0
    kind: ClassVar[str] = "drag"

    def __post_init__(self) -> None:
        object.__setattr__(self, "anchor", check_vector3("anchor", self.anchor))
        object.__setattr__(self, "stiffness", check_positive("stiffness", self.stiffness))
        object.__setattr__(self, "damping", check_nonnegative("damping", self.damping))

    @property
    def needs_state(self) -> bool:
        return True

    def force(self, t: float, p: list[float], v: list[float]) -> Vec3:
        k, d, a = self.stiffness, self.damping, self.anchor
        return (k * (p[0] - a[0]) + d * v[0], k * (p[1] - a[1]) + d * v[1], k * (p[2] - a[2]) + d * v[2])

    def engaged(self, t: float) -> bool:
        return True

    def finished(self, t: float) -> bool:
        return False

    def on_control_step(self, t: float, p: list[float]) -> None:
        return None


class Disturbances:
    """The disturbances acting on one simulation: their forces add, Fc = sum_j Fc_j (the one place they are summed).

    ``needs_state`` is True iff some member's force depends on the end-effector state; members that
    are ``finished`` are dropped by :meth:`prune`. Iterates over its members.
    """

    def __init__(self, items: Iterable[Disturbance] = ()) -> None:
        self._items: list[Disturbance] = list(items)
        self.needs_state = any(d.needs_state for d in self._items)

    def __iter__(self) -> Iterator[Disturbance]:
        return iter(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def __bool__(self) -> bool:
        return bool(self._items)

    def __contains__(self, d: object) -> bool:
        return d in self._items

    def add(self, d: Disturbance) -> None:
        self._items.append(d)
        self.needs_state = self.needs_state or d.needs_state

    def remove(self, d: Disturbance) -> None:
        """Drop ``d`` if present."""
        if d in self._items:
            self._items.remove(d)
            self.needs_state = any(x.needs_state for x in self._items)

    def prune(self, t: float) -> None:
        """Drop the members that are finished at time t."""
        if any(d.finished(t) for d in self._items):
            self._items[:] = [d for d in self._items if not d.finished(t)]
            self.needs_state = any(x.needs_state for x in self._items)

    def force(self, t: float, p: list[float] | None, v: list[float] | None) -> list[float]:
        """Fc at time t for the end-effector position p and velocity v (None allowed when not ``needs_state``)."""
        fx = fy = fz = 0.0
        for d in self._items:
            f = d.force(t, p, v)  # type: ignore[arg-type]
            fx += f[0]
            fy += f[1]
            fz += f[2]
        return [fx, fy, fz]

    def split(self, t: float, p: list[float] | None, v: list[float] | None) -> tuple[list[float], dict[str, list[float]]]:
        """(Fc, Fc by kind): the total of :meth:`force` and the part of each ``kind`` of member present ("pulse", ...)."""
        parts: dict[str, list[float]] = {}
        fx = fy = fz = 0.0
        for d in self._items:
            f = d.force(t, p, v)  # type: ignore[arg-type]
            fx += f[0]
            fy += f[1]
            fz += f[2]
            part = parts.get(d.kind)
            if part is None:
                parts[d.kind] = [f[0], f[1], f[2]]
            else:
                part[0] += f[0]
                part[1] += f[1]
                part[2] += f[2]
        return [fx, fy, fz], parts

    def engaged(self, t: float) -> bool:
        """True iff some member is engaged (in contact, for an ideal contact detector)."""
        for d in self._items:  # any(...) without a generator: called at every control step until the first contact
            if d.engaged(t):
                return True
        return False

    def on_control_step(self, t: float, p: list[float]) -> None:
        for d in self._items:
            d.on_control_step(t, p)
