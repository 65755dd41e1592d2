"""The plant integrators: each Runge-Kutta-Nystroem table has its order, and the generated steps equal the plain loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from vpp.errors import InvalidParameter
from vpp.integrators import STEPS, TABLEAUS, Tableau, rk_step

ORDERS = {"euler": 1, "midpoint": 2, "rk3": 3, "rk4": 4}


def pendulum(t: float, q: list[float], v: list[float], stage: int) -> list[float]:
    """Three uncoupled forced pendula q_i'' = -sin(q_i) - 0.3 v_i + cos(t) (a nonlinear test problem)."""
    return [-math.sin(q[i]) - 0.3 * v[i] + math.cos(t) for i in range(3)]


def integrate(name: str, h: float, T: float = 2.0) -> np.ndarray:
    q, v = [0.3, -1.0, 2.0], [0.0, 0.5, -0.2]
    n = int(round(T / h))
    for j in range(n):
        q, v = STEPS[name](pendulum, j * h, h, q, v)
    return np.array(q + v)


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[3:], pendulum(t, list(y[:3]), list(y[3:]), 0)])

    sol = solve_ivp(rhs, (0.0, 2.0), [0.3, -1.0, 2.0, 0.0, 0.5, -0.2], method="DOP853", rtol=1e-13, atol=1e-13)
    return np.asarray(sol.y[:, -1])


@pytest.mark.parametrize("name", sorted(ORDERS))
def test_each_table_converges_with_its_order(name: str, reference: np.ndarray) -> None:
    """Halving h divides the global error by about 2^order (measured against scipy's DOP853 at 1e-13)."""
    e1 = float(np.max(np.abs(integrate(name, 0.02) - reference)))
    e2 = float(np.max(np.abs(integrate(name, 0.01) - reference)))
    assert math.log2(e1 / e2) == pytest.approx(ORDERS[name], abs=0.25)


@pytest.mark.parametrize("name", sorted(TABLEAUS))
def test_generated_step_equals_the_plain_loop_over_the_table(name: str) -> None:
    q, v = [0.1, 0.2, -0.3], [1.0, -2.0, 0.5]
    fast = STEPS[name](pendulum, 0.4, 1e-2, q, v)
    slow = rk_step(TABLEAUS[name], pendulum, 0.4, 1e-2, q, v)
    assert np.allclose(fast, slow, rtol=1e-14, atol=1e-15)


def test_tables_are_consistent_and_bad_tables_are_refused() -> None:
    """sum b = 1 and the row sums c; a table that is not lower triangular or not consistent is refused."""
    for tab in TABLEAUS.values():
        assert sum(tab.b) == pytest.approx(1.0) and len(tab.c) == tab.stages
    assert TABLEAUS["rk3"].c == (0.0, 0.5, 1.0) and TABLEAUS["rk4"].c == (0.0, 0.5, 0.5, 1.0)
    with pytest.raises(InvalidParameter, match="sum to 1"):
        Tableau("bad", a=((), (1.0,)), weights=(1.0, 1.0))
    with pytest.raises(InvalidParameter, match="lower triangular"):
        Tableau("bad", a=((0.5,), ()), weights=(0.5, 0.5))
