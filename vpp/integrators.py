"""Fixed-step integrators of the plant q'' = f(t, q, q') as Butcher tables.

An explicit Runge-Kutta method (a, b, c) applied to the second-order system
(q, v)' = (v, f) has the stages

    Q_i = q0 + h sum_j a_ij V_j,      V_i = v0 + h sum_j a_ij A_j,      A_i = f(t0 + c_i h, Q_i, V_i),
    q1  = q0 + h sum_i b_i V_i,       v1  = v0 + h sum_i b_i A_i,

with c_i = sum_j a_ij. The weights are kept as integers over a common
denominator (RK3: b = (1, 4, 1) / 6), which is how the step is evaluated.
Semi-implicit (symplectic) Euler, v1 = v0 + h A(q0, v0), q1 = q0 + h v1, is the
one-stage table b = (1) with the position update taking the new velocity
(``symplectic``). All arithmetic is on plain floats of a 3-DOF arm (numpy on
3-vectors costs more than the whole step); the step of every table is generated
from the table, unrolled, with its zero coefficients left out.

Accuracy on the paper's pulse runs against a 10x finer step (measured; the test
suite checks the default to 1 %): semi-implicit Euler 28 %, midpoint 5 %, Kutta's
RK3 2.4e-5, RK4 3.6e-6 on max|x| at 40 N. RK3 is the default.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from vpp.errors import InvalidParameter

Accel = Callable[[float, list[float], list[float], int], list[float]]
"""f(t, q, v, stage) -> q''; ``stage`` is the stage index (0: the first, at t0, q0, v0)."""

Step = Callable[[Accel, float, float, list[float], list[float]], tuple[list[float], list[float]]]
"""step(f, t0, h, q, v) -> (q1, v1)."""


@dataclass(frozen=True)
class Tableau:
    """An explicit Butcher table: a strictly lower triangular (row i has i entries), b = weights / denominator."""

    name: str
    a: tuple[tuple[float, ...], ...]
    weights: tuple[float, ...]
    denominator: float = 1.0
    symplectic: bool = False

    def __post_init__(self) -> None:
        if len(self.a) != len(self.weights) or any(len(row) != i for i, row in enumerate(self.a)):
            raise InvalidParameter(f"table {self.name!r}: a must be strictly lower triangular with one row per weight")
        if abs(sum(self.weights) - self.denominator) > 1e-12 * self.denominator:
            raise InvalidParameter(f"table {self.name!r}: the weights must sum to 1 (consistency)")

    @property
    def stages(self) -> int:
        return len(self.weights)

    @property
    def b(self) -> tuple[float, ...]:
        return tuple(w / self.denominator for w in self.weights)

    @property
    def c(self) -> tuple[float, ...]:
        return tuple(sum(row) for row in self.a)


TABLEAUS: dict[str, Tableau] = {
    "euler": Tableau("euler", a=((),), weights=(1.0,), symplectic=True),
    "midpoint": Tableau("midpoint", a=((), (0.5,)), weights=(0.0, 1.0)),
    "rk3": Tableau("rk3", a=((), (0.5,), (-1.0, 2.0)), weights=(1.0, 4.0, 1.0), denominator=6.0),
    "rk4": Tableau("rk4", a=((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), weights=(1.0, 2.0, 2.0, 1.0), denominator=6.0),
}
"""'euler' is semi-implicit Euler; 'midpoint' RK2; 'rk3' Kutta's third order; 'rk4' the classical method."""


def _combination(coefficients: tuple[float, ...], names: list[str]) -> str:
    """'c0 * n0 + c1 * n1 ...' with the zero coefficients left out and the unit ones unwritten (1.0 * x == x exactly)."""
    return " + ".join(n if c == 1.0 else f"{c!r} * {n}" for c, n in zip(coefficients, names, strict=False) if c != 0.0)


def _source(tab: Tableau) -> str:
    """Python source of one step of ``tab`` on three coordinates (see :func:`compile_step`).

    Stage i's velocity and acceleration are kept as scalars Vi_c, Ai_c (coordinate c): unpacked once, not indexed
    at every use; the arithmetic is the same."""
    lines = ["def step(f, t0, h, q, v):", "    q0, q1, q2 = q", "    v0, v1, v2 = v", "    A0_0, A0_1, A0_2 = f(t0, q, v, 0)"]

    def vel(j: int, c: int) -> str:  # stage j's velocity, coordinate c (stage 0's is v itself)
        return f"v{c}" if j == 0 else f"V{j}_{c}"

    for i in range(1, tab.stages):
        row = tab.a[i]
        qs = [f"q{c} + h * ({_combination(row, [vel(j, c) for j in range(i)])})" for c in range(3)]
        vs = [f"v{c} + h * ({_combination(row, [f'A{j}_{c}' for j in range(i)])})" for c in range(3)]
        lines.append(f"    V{i}_0, V{i}_1, V{i}_2 = {', '.join(vs)}")
        lines.append(f"    A{i}_0, A{i}_1, A{i}_2 = f(t0 + {tab.c[i]!r} * h, [{', '.join(qs)}], [V{i}_0, V{i}_1, V{i}_2], {i})")
    hb = "h"
    if tab.denominator != 1.0:
        lines.append(f"    hb = h / {tab.denominator!r}")
        hb = "hb"
    vn = [f"v{c} + {hb} * ({_combination(tab.weights, [f'A{i}_{c}' for i in range(tab.stages)])})" for c in range(3)]
    if tab.symplectic:
        lines.append(f"    w = [{', '.join(vn)}]")
        lines.append("    return [q0 + h * w[0], q1 + h * w[1], q2 + h * w[2]], w")
    else:
        qn = [f"q{c} + {hb} * ({_combination(tab.weights, [vel(i, c) for i in range(tab.stages)])})" for c in range(3)]
        lines.append(f"    return [{', '.join(qn)}], [{', '.join(vn)}]")
    return "\n".join(lines) + "\n"


def compile_step(tab: Tableau) -> Step:
    """step(f, t0, h, q, v) -> (q1, v1): one step of size h of the table from (q, v) at t0.

    Generated from the table: the same arithmetic as a loop over the table, without the loop's
    cost, which on a 3-DOF arm is comparable to the dynamics itself.
    """
    namespace: dict[str, object] = {}
    exec(compile(_source(tab), f"<{tab.name} step>", "exec"), namespace)  # source built from our own tables
    return namespace["step"]  # type: ignore[return-value]


STEPS: dict[str, Step] = {name: compile_step(tab) for name, tab in TABLEAUS.items()}
"""The step function of every table, by name."""


def rk_step(tab: Tableau, f: Accel, t0: float, h: float, q: list[float], v: list[float]) -> tuple[list[float], list[float]]:
    """One step of any table by a plain loop over it (the reference :data:`STEPS` is tested against)."""
    Vs: list[list[float]] = []
    As: list[list[float]] = []
    for i, row in enumerate(tab.a):
        Q = [q[c] + h * sum(a * Vs[j][c] for j, a in enumerate(row)) for c in range(3)]
        V = [v[c] + h * sum(a * As[j][c] for j, a in enumerate(row)) for c in range(3)]
        Vs.append(V)
        As.append(f(t0 + tab.c[i] * h, Q, V, i))
    b = tab.b
    v1 = [v[c] + h * sum(bi * A[c] for bi, A in zip(b, As, strict=True)) for c in range(3)]
    if tab.symplectic:
        return [q[c] + h * v1[c] for c in range(3)], v1
    return [q[c] + h * sum(bi * V[c] for bi, V in zip(b, Vs, strict=True)) for c in range(3)], v1
