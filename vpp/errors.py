"""Exceptions raised by vpp. Every message names the offending value."""

from __future__ import annotations

import math


class VppError(Exception):
    """Base class of every error vpp raises on purpose."""


class InvalidParameter(VppError, ValueError):
    """A parameter is out of range, not finite, or inconsistent with another."""


class UnreachableTarget(VppError, ValueError):
    """Inverse kinematics found no configuration reaching the target."""


class SingularConfiguration(VppError):
    """The end-effector Jacobian is (nearly) singular: the operational-space law is undefined."""


class NoInvariantSet(VppError, ValueError):
    """Condition (17) fails: Delta > h_M k, so Theorem 1 gives no invariant set."""


class FunnelViolation(VppError):
    """Classical prescribed performance control left its funnel: its transformation is undefined."""


class SimulationDiverged(VppError):
    """The simulated state became non-finite."""


def check_finite(name: str, value: float) -> float:
    """Return ``value`` as float, or raise InvalidParameter if it is not a finite number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidParameter(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InvalidParameter(f"{name} must be finite, got {v}")
    return v


def check_positive(name: str, value: float) -> float:
    """Return ``value`` as float, or raise InvalidParameter unless it is finite and > 0."""
    v = check_finite(name, value)
    if v <= 0.0:
        raise InvalidParameter(f"{name} must be > 0, got {v}")
    return v


def check_nonnegative(name: str, value: float) -> float:
    """Return ``value`` as float, or raise InvalidParameter unless it is finite and >= 0."""
    v = check_finite(name, value)
    if v < 0.0:
        raise InvalidParameter(f"{name} must be >= 0, got {v}")
    return v


def check_vector3(name: str, value: object) -> tuple[float, float, float]:
    """Return a 3-tuple of finite floats, or raise InvalidParameter."""
    try:
        items = [float(c) for c in value]  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise InvalidParameter(f"{name} must be 3 numbers, got {value!r}") from None
    if len(items) != 3:
        raise InvalidParameter(f"{name} must have 3 components, got {len(items)}")
    for i, c in enumerate(items):
        if not math.isfinite(c):
            raise InvalidParameter(f"{name}[{i}] must be finite, got {c}")
    return (items[0], items[1], items[2])
