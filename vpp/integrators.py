"""Fixed-step integrators of the plant q'' = f(t, q, q') as Runge-Kutta-Nystroem tables.

An explicit Runge-Kutta method applied to the second-order system (q, v)' = (v, f)
is a Runge-Kutta-Nystroem (RKN) method in which only the accelerations A_i are
stage derivatives:

    V_i = v0 + h sum_j a_ij A_j,            Q_i = q0 + c_i h v0 + h^2 sum_j abar_ij A_j,
    A_i = f(t0 + c_i h, Q_i, V_i),
    v1  = v0 + h sum_i b_i A_i,             q1  = q0 + h v0 + h^2 sum_i bbar_i A_i,

with abar = a a and bbar = b a for a method (a, b, c) of the first-order form.
Semi-implicit (symplectic) Euler, v1 = v0 + h A(q0, v0), q1 = q0 + h v1, is the
one-stage RKN table b = bbar = 1. All arithmetic is on plain floats of a 3-DOF
arm (numpy on 3-vectors costs more than the whole step).

Accuracy on the paper's pulse runs against a 10x finer step (measured; the test
suite checks the default to 1 %): semi-implicit Euler 28 %, midpoint 5 %, Kutta's
RK3 2.4e-5, RK4 3.6e-6 on max|x| at 40 N. RK3 is the default.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

Accel = Callable[[float, list[float], list[float], int], list[float]]
"""f(t, q, v, stage) -> q''; ``stage`` is the stage index (0: the first, at t0, q0, v0)."""


@dataclass(frozen=True)
class Tableau:
    """An explicit RKN table (see the module docstring): c (s,), a and abar strictly lower triangular (s, s), b, bbar (s,)."""

    name: str
    c: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    abar: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    bbar: tuple[float, ...]

    @property
    def stages(self) -> int:
        return len(self.c)

    @classmethod
    def from_rk(cls, name: str, a: tuple[tuple[float, ...], ...], b: tuple[float, ...]) -> Tableau:
        """The RKN form of an explicit RK method (a, b) of the first-order form; c_i = sum_j a_ij."""
        s = len(b)
        full = [[a[i][j] if j < len(a[i]) else 0.0 for j in range(s)] for i in range(s)]
        a2 = [[sum(full[i][m] * full[m][j] for m in range(s)) for j in range(s)] for i in range(s)]
        ba = [sum(b[m] * full[m][j] for m in range(s)) for j in range(s)]
        return cls(
            name,
            c=tuple(sum(row) for row in full),
            a=tuple(tuple(full[i][:i]) for i in range(s)),
            abar=tuple(tuple(a2[i][:i]) for i in range(s)),
            b=tuple(b),
            bbar=tuple(ba),
        )


TABLEAUS: dict[str, Tableau] = {
    "euler": Tableau("euler", c=(0.0,), a=((),), abar=((),), b=(1.0,), bbar=(1.0,)),
    "midpoint": Tableau.from_rk("midpoint", ((), (0.5,)), (0.0, 1.0)),
    "rk3": Tableau.from_rk("rk3", ((), (0.5,), (-1.0, 2.0)), (1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0)),
    "rk4": Tableau.from_rk("rk4", ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)), (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)),
}
"""'euler' is semi-implicit Euler; 'midpoint' RK2; 'rk3' Kutta's third order; 'rk4' the classical method."""


def _term(coef: float, name: str) -> str:
    return f" + {coef!r} * {name}"


def _source(tab: Tableau) -> str:
    """Python source of one step of ``tab``, unrolled on the three coordinates with the zero coefficients left out."""
    lines = ["def step(f, t0, h, q, v):", "    q0, q1, q2 = q", "    v0, v1, v2 = v", "    hh = h * h"]
    for i, ci in enumerate(tab.c):
        if i == 0:
            lines.append("    A0 = f(t0, q, v, 0)")
            continue
        qs, vs = [], []
        for c in range(3):
            qt = f"q{c}" + (_term(ci, f"h * v{c}") if ci else "")
            qt += "".join(_term(ab, f"hh * A{j}[{c}]") for j, ab in enumerate(tab.abar[i]) if ab)
            vt = f"v{c}" + "".join(_term(a, f"h * A{j}[{c}]") for j, a in enumerate(tab.a[i]) if a)
            qs.append(qt)
            vs.append(vt)
        lines.append(f"    A{i} = f(t0 + {ci!r} * h, [{', '.join(qs)}], [{', '.join(vs)}], {i})")
    qn = [f"q{c} + h * v{c}" + "".join(_term(bb, f"hh * A{i}[{c}]") for i, bb in enumerate(tab.bbar) if bb) for c in range(3)]
    vn = [f"v{c}" + "".join(_term(b, f"h * A{i}[{c}]") for i, b in enumerate(tab.b) if b) for c in range(3)]
    lines.append(f"    return [{', '.join(qn)}], [{', '.join(vn)}]")
    return "\n".join(lines) + "\n"


Step = Callable[[Accel, float, float, list[float], list[float]], tuple[list[float], list[float]]]


def compile_step(tab: Tableau) -> Step:
    """step(f, t0, h, q, v) -> (q1, v1): one step of size h of the table from (q, v) at t0.

    The function is generated from the table (unrolled, zero coefficients skipped): the same arithmetic as a
    loop over the table, without the loop's cost, which on a 3-DOF arm is comparable to the dynamics itself.
    """
    namespace: dict[str, object] = {}
    exec(compile(_source(tab), f"<rkn {tab.name}>", "exec"), namespace)  # noqa: S102 - source built from our own tables
    return namespace["step"]  # type: ignore[return-value]


STEPS: dict[str, Step] = {name: compile_step(tab) for name, tab in TABLEAUS.items()}
"""The step function of every table, by name."""


def rkn_step(tab: Tableau, f: Accel, t0: float, h: float, q: list[float], v: list[float]) -> tuple[list[float], list[float]]:
    """One step of size h of any table from (q, v) at t0 (the plain loop; :data:`STEPS` holds the fast versions)."""
    q0, q1, q2 = q
    v0, v1, v2 = v
    hh = h * h
    acc: list[list[float]] = []
    for i, ci in enumerate(tab.c):
        if i == 0:
            A = f(t0, q, v, 0)
        else:
            qa, qb, qc = q0 + ci * h * v0, q1 + ci * h * v1, q2 + ci * h * v2
            va, vb, vc = v0, v1, v2
            for aij, abij, Aj in zip(tab.a[i], tab.abar[i], acc, strict=True):
                if aij != 0.0:
                    w = h * aij
                    va += w * Aj[0]
                    vb += w * Aj[1]
                    vc += w * Aj[2]
                if abij != 0.0:
                    w = hh * abij
                    qa += w * Aj[0]
                    qb += w * Aj[1]
                    qc += w * Aj[2]
            A = f(t0 + ci * h, [qa, qb, qc], [va, vb, vc], i)
        acc.append(A)
    for bi, bbi, Ai in zip(tab.b, tab.bbar, acc, strict=True):
        if bi != 0.0:
            w = h * bi
            v0 += w * Ai[0]
            v1 += w * Ai[1]
            v2 += w * Ai[2]
        if bbi != 0.0:
            w = hh * bbi
            q0 += w * Ai[0]
            q1 += w * Ai[1]
            q2 += w * Ai[2]
    # q1 = q0 + h v0 + h^2 sum bbar_i A_i: the h v0 term uses the step's initial velocity
    return [q0 + h * v[0], q1 + h * v[1], q2 + h * v[2]], [v0, v1, v2]
