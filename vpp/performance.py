"""The performance function rho(t) of prescribed performance control (paper eq. (2)-(3)).

rho(t) = (rho0 - rho_inf) exp(-l t) + rho_inf                       (3)
alpha(t) = -rho_dot / rho >= 0, decreasing, alpha -> 0              (below (14))

The system is in *nominal* mode while |e(t)| < rho(t), i.e. |x| < 1 with the
modulated error x = e / rho; it is in *contact reaction* mode when |x| >= 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vpp.errors import InvalidParameter, check_positive


@dataclass(frozen=True)
class Performance:
    """Exponential performance function (3), the same on every axis.

    rho0:    rho(0) [m], must exceed |e(0)| (better: |e(0)| / varsigma2, Remark 1)
    rho_inf: steady-state bound [m], 0 < rho_inf < rho0
    l:       decay rate [1/s]
    """

    rho0: float = 0.02
    rho_inf: float = 1e-3
    l: float = 20.0

    def __post_init__(self) -> None:
        for name in ("rho0", "rho_inf", "l"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if self.rho_inf >= self.rho0:
            raise InvalidParameter(
                f"rho_inf must be smaller than rho0 (the funnel shrinks), got rho_inf={self.rho_inf} >= rho0={self.rho0}"
            )

    # -- vectorised (numpy) ------------------------------------------------
    def rho(self, t: ArrayLike) -> NDArray[np.float64]:
        """rho(t), eq. (3)."""
        t = np.asarray(t, dtype=float)
        return (self.rho0 - self.rho_inf) * np.exp(-self.l * t) + self.rho_inf

    def rho_dot(self, t: ArrayLike) -> NDArray[np.float64]:
        """d rho / dt = -l (rho0 - rho_inf) exp(-l t)."""
        t = np.asarray(t, dtype=float)
        return -self.l * (self.rho0 - self.rho_inf) * np.exp(-self.l * t)

    def alpha(self, t: ArrayLike) -> NDArray[np.float64]:
        """alpha(t) = -rho_dot / rho (definition below (14)); 0 < alpha <= alpha(0) < l."""
        return -self.rho_dot(t) / self.rho(t)

    def alpha_dot(self, t: ArrayLike) -> NDArray[np.float64]:
        """d alpha / dt = -l^2 a rho_inf / rho^2 with a = (rho0 - rho_inf) exp(-l t)."""
        t = np.asarray(t, dtype=float)
        a = (self.rho0 - self.rho_inf) * np.exp(-self.l * t)
        rho = a + self.rho_inf
        return -(self.l**2) * a * self.rho_inf / rho**2

    # -- scalar fast path (used once per control step) ---------------------
    def terms(self, t: float) -> tuple[float, float, float, float]:
        """(rho, rho_dot, alpha, alpha_dot) at a scalar time t, in plain floats."""
        a = (self.rho0 - self.rho_inf) * math.exp(-self.l * t)
        rho = a + self.rho_inf
        rho_dot = -self.l * a
        alpha = self.l * a / rho
        alpha_dot = -self.l * self.l * a * self.rho_inf / (rho * rho)
        return rho, rho_dot, alpha, alpha_dot
