"""The saturated transformation T, the potential V and the vanishing field h (Section II-B).

T(x) = sin(pi x / 2) on [-1, 1], +-1 outside                        (7)
V(x) = T(x)^2 = (1 - cos(pi x)) / 2 in D = (-1, 1), 1 outside         (6), (8)
h(x) = T'(x) T(x) = (1/2) dV/dx = (pi/4) sin(pi x) in D, 0 outside   (9), (13)

Properties (10)-(12): h = 0 outside D; 0 <= x h(x) <= c_h x^2 with
c_h = pi^2/4; |h| <= h_M = pi/4. h is continuous at +-1, h' is not
(it jumps from -pi^2/4 to 0).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

H_M = math.pi / 4.0
"""h_M of (12) for the sine transformation: max |h(x)| = pi/4 at |x| = 1/2."""

C_H = math.pi**2 / 4.0
"""c_h of (11): sup h(x)/x = h'(0) = pi^2/4."""

_HALF_PI = math.pi / 2.0
_QUARTER_PI = math.pi / 4.0
_QUARTER_PI2 = math.pi**2 / 4.0


def T(x: ArrayLike) -> NDArray[np.float64]:
    """Transformation (7): sin(pi x / 2) inside [-1, 1], saturated at +-1 outside."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) <= 1.0, np.sin(_HALF_PI * np.clip(x, -1.0, 1.0)), np.sign(x))


def T_prime(x: ArrayLike) -> NDArray[np.float64]:
    """dT/dx: (pi/2) cos(pi x / 2) in D, 0 outside."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) < 1.0, _HALF_PI * np.cos(_HALF_PI * x), 0.0)


def V(x: ArrayLike) -> NDArray[np.float64]:
    """Potential (8): (1 - cos(pi x)) / 2 in D, 1 outside; V = T^2."""
    x = np.asarray(x, dtype=float)
    # sin^2(pi x / 2) == (1 - cos(pi x)) / 2, without the cancellation near x = 0
    return np.where(np.abs(x) < 1.0, np.sin(_HALF_PI * x) ** 2, 1.0)


def h(x: ArrayLike) -> NDArray[np.float64]:
    """Vanishing field (13): (pi/4) sin(pi x) in D, 0 outside (= T' T = dV/dx / 2)."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) < 1.0, _QUARTER_PI * np.sin(math.pi * x), 0.0)


def h_prime(x: ArrayLike) -> NDArray[np.float64]:
    """dh/dx: (pi^2/4) cos(pi x) in D, 0 outside (discontinuous at +-1)."""
    x = np.asarray(x, dtype=float)
    return np.where(np.abs(x) < 1.0, _QUARTER_PI2 * np.cos(math.pi * x), 0.0)


def field(x: float) -> tuple[float, float]:
    """(h(x), h'(x)) for one float: the per-step fast path of (13)."""
    if -1.0 < x < 1.0:
        a = math.pi * x
        return _QUARTER_PI * math.sin(a), _QUARTER_PI2 * math.cos(a)
    return 0.0, 0.0


# --- the classical prescribed-performance transformation (the design the paper replaces) ---

PPC_SLOPE = _QUARTER_PI2
"""Scale of the log transformation so that its slope at 0 equals h'(0) = pi^2/4."""


def ppc_epsilon(x: ArrayLike) -> NDArray[np.float64]:
    """Classical PPC transformed error eps(x) = (pi^2/8) ln((1+x)/(1-x)) on D; NaN outside.

    Scaled so that eps'(0) = h'(0): with the same k both laws act alike near
    x = 0, but eps -> +-inf at the funnel boundary and is undefined beyond it.
    """
    x = np.asarray(x, dtype=float)
    inside = np.abs(x) < 1.0
    xc = np.where(inside, x, 0.0)
    return np.where(inside, PPC_SLOPE * np.arctanh(xc), np.nan)


def ppc_field(x: float) -> tuple[float, float]:
    """(eps(x), eps'(x)) for one float inside D. Caller must check |x| < 1."""
    return PPC_SLOPE * math.atanh(x), PPC_SLOPE / (1.0 - x * x)
