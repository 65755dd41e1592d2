"""The one table of recorded quantities: what each is called, its SI unit, the unit it is shown in and its symbol.

A run (:class:`vpp.records.RunResult`) holds every quantity in SI units; a :class:`Quantity` says how a page,
a plot or a CSV shows it: ``unit`` and ``scale`` (display value = SI value × scale, e.g. e in mm: 1e3), its
symbol as the texts write it, and its columns (one per axis or joint). Everything that names or converts a
recorded quantity reads it here: the live session's ring (app.live.record), both CSVs (the page's export and the
reproduction's docs/*.csv), the page's plot labels and axes, and the figures' tables (vpp.reproduce.tables).

Column names carry their unit, ``<name>[_<tag>]_<unit>`` in lower case (``t_s``, ``e_x_mm``, ``fc_x_n``,
``fc_norm_vpp_n``; a dimensionless quantity has no unit part: ``x_x``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

XYZ = ("x", "y", "z")
"""The Cartesian axes of a task-space vector."""
JOINTS = ("1", "2", "3")
"""The joints of the 3-DOF arm."""
FORCE_KINDS = ("pulse", "obstacle", "drag")
"""The kinds of disturbance (vpp.disturbances' ``kind``) whose share of Fc a run keeps apart."""


def unit_slug(unit: str) -> str:
    """A unit as a column name writes it: lower case, ``/`` as ``_per_``, a space as ``_`` (``N s/m`` -> ``n_s_per_m``;
    the dimensionless ``-``: empty)."""
    return "" if unit == "-" else unit.lower().replace("/", "_per_").replace(" ", "_")


@dataclass(frozen=True)
class Column:
    """One column of a quantity: its axis (or joint) ``axis``, "" for a scalar."""

    quantity: Quantity
    axis: str = ""

    @property
    def name(self) -> str:
        """The column's name without its unit (``e_x``, ``q1``, ``rho``)."""
        q = self.quantity
        if not self.axis:
            return q.name
        return f"{q.name}{self.axis}" if self.axis.isdigit() else f"{q.name}_{self.axis}"

    @property
    def symbol(self) -> str:
        """As the page's legends and the texts write it (``e_x``, ``ρ``, ``|Fc|``)."""
        q = self.quantity
        if not self.axis:
            return q.symbol
        return f"{q.symbol}{self.axis}" if self.axis.isdigit() else f"{q.symbol}_{self.axis}"

    def csv(self, tag: str = "") -> str:
        """The column's CSV name, its unit in it (``e_x_mm``; ``tag`` names a run: ``fc_norm_vpp_n``)."""
        slug = unit_slug(self.quantity.unit)
        return "_".join(p for p in (self.name, tag, slug) if p)


@dataclass(frozen=True)
class Quantity:
    """A recorded quantity.

    name:   its field of vpp.records.RunResult (``e``), or of a derived series (``fc_norm``, ``contact``)
    symbol: how the texts write it (``e``, ``ρ``, ``|Fc|``)
    si:     its SI unit, the unit vpp computes in
    unit:   the unit a page, a plot and a CSV show it in
    scale:  display value per SI value (``unit`` per ``si``)
    axes:   its axes (:data:`XYZ`) or joints (:data:`JOINTS`), () for a scalar
    what:   what it is, in a few words
    """

    name: str
    symbol: str
    si: str
    unit: str
    scale: float
    axes: tuple[str, ...]
    what: str

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"{self.name}: scale must be a positive number, got {self.scale}")
        if self.si == self.unit and self.scale != 1.0:
            raise ValueError(f"{self.name}: the same unit needs scale 1, got {self.scale}")

    @property
    def columns(self) -> tuple[Column, ...]:
        return tuple(Column(self, a) for a in self.axes) if self.axes else (Column(self),)

    @property
    def width(self) -> int:
        """Values per instant (3 for a vector, 1 for a scalar)."""
        return max(1, len(self.axes))

    def column(self, axis: str = "") -> Column:
        """The column of one axis (``"x"``, ``"1"``; "" for a scalar)."""
        for c in self.columns:
            if c.axis == axis:
                return c
        raise ValueError(f"{self.name} has no axis {axis!r}; its axes: {', '.join(self.axes) or 'none (a scalar)'}")

    @property
    def label(self) -> str:
        """Symbol and display unit, as a plot's axis or a slider says it (``e [mm]``)."""
        return f"{self.symbol} [{self.unit}]"

    def show(self, si: ArrayLike) -> NDArray[np.float64]:
        """SI values in the display unit."""
        a = np.asarray(si, dtype=float)
        return a if self.scale == 1.0 else a * self.scale

    def shown(self, si: float) -> float:
        """One SI value in the display unit."""
        return float(si) * self.scale

    def to_si(self, shown: float) -> float:
        """A value in the display unit (a slider's) in SI."""
        return float(shown) / self.scale

    def text(self, si: float, fmt: str = "g") -> str:
        """A value with its unit, as a caption writes it (``20 mm``)."""
        return f"{format(self.shown(si), fmt)} {self.unit}"


T = Quantity("t", "t", "s", "s", 1.0, (), "simulated time")
Q = Quantity("q", "q", "rad", "rad", 1.0, JOINTS, "joint angles")
QD = Quantity("qd", "q̇", "rad/s", "rad/s", 1.0, JOINTS, "joint speeds")
P = Quantity("p", "p", "m", "m", 1.0, XYZ, "end-effector position")
PD = Quantity("pd", "pd", "m", "m", 1.0, XYZ, "desired position")
E = Quantity("e", "e", "m", "mm", 1e3, XYZ, "tracking error e = p - pd")
RHO = Quantity("rho", "ρ", "m", "mm", 1e3, (), "performance function ρ(t), the funnel's half-width")
X = Quantity("x", "x", "-", "-", 1.0, XYZ, "modulated error x = e/ρ")
S = Quantity("s", "s", "m/s", "m/s", 1.0, XYZ, "sliding variable s = p' - p_r' (NaN for laws without one)")
FC = Quantity("fc", "Fc", "N", "N", 1.0, XYZ, "force Fc of the robot on the environment (the robot feels -Fc)")
U = Quantity("u", "u", "N m", "N m", 1.0, JOINTS, "joint torques (held until the next instant)")
FC_BY_KIND = {
    kind: Quantity(f"fc_{kind}", f"Fc_{kind}", "N", "N", 1.0, XYZ, f"the share of Fc of the {kind} disturbances") for kind in FORCE_KINDS
}
CONTACT = Quantity("contact", "contact", "-", "-", 1.0, XYZ, "1 in contact reaction (|x_i| >= 1), else 0")
FC_NORM = Quantity("fc_norm", "|Fc|", "N", "N", 1.0, (), "magnitude |Fc| of the contact force")

QUANTITIES = {q.name: q for q in (T, Q, QD, P, PD, E, RHO, X, S, FC, U, *FC_BY_KIND.values(), CONTACT, FC_NORM)}
"""Every recorded or derived quantity by name."""

RECORDED = (T, Q, P, PD, RHO, FC, U, *FC_BY_KIND.values())
"""What a recorded instant holds beyond its joint speeds and s (the ring stores these, then QD and S)."""
DERIVED = (E, X, CONTACT)
"""What a CSV adds to the recorded quantities, derived from them (e = p - pd, x = e/ρ, the mode)."""
CSV_QUANTITIES = RECORDED + DERIVED
"""The quantities of a recording's CSV, in order."""


def csv_header(quantities: tuple[Quantity, ...] = CSV_QUANTITIES, tag: str = "") -> list[str]:
    """The CSV column names of ``quantities``, in order (``tag``: a run's name in each)."""
    return [c.csv(tag) for q in quantities for c in q.columns]


def units_note(quantities: tuple[Quantity, ...] = CSV_QUANTITIES) -> str:
    """A CSV's comment line saying what its columns are (their units are in their names)."""
    return "units: in each column's name (t_s [s], e_x_mm [mm], fc_x_n [N]; none: dimensionless); " + "; ".join(
        f"{q.name}: {q.what}" for q in quantities
    )
