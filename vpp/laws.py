"""The registry of control laws: one entry per law, used by the CLI, the app, the figures and the lessons.

Each :class:`Law` says what the law is (name, label, class, gains type), whether
the paper's theory covers it (Theorem 1 applies to the VPP law (31)-(32) only),
and which control rate it needs under zero-order hold (:func:`control_rate`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from vpp.controllers import (
    COMPLIANT,
    STIFF,
    SWITCH_DELAY_S,
    VPP,
    ClassicalPPC,
    Controller,
    Impedance,
    ImpedanceGains,
    SwitchedGains,
    SwitchedImpedance,
    VPPGains,
)
from vpp.errors import InvalidParameter, check_nonnegative

CONTROL_RATES = (1000.0, 2000.0, 5000.0, 10000.0)
"""Control rates [Hz] a law may be given, tried in order by :func:`control_rate`."""


@dataclass(frozen=True, kw_only=True)
class Law:
    """A control law of the comparison.

    name:            the registry key (CLI ``--controller``, app state)
    label:           what a menu shows
    cls:             the controller class
    gains_type:      the type of its ``gains``
    theorem1:        True iff Theorem 1 (and Theorem 2's force levels) are about this law
    build:           (vpp gains, switching delay [s]) -> a fresh controller
    impedance:       the impedance whose damping mode limits the sampled loop (the stiff one for the switched
                     law), None for the VPP family
    """

    name: str
    label: str
    cls: type
    gains_type: type
    theorem1: bool
    build: Callable[[VPPGains, float], Controller]
    impedance: ImpedanceGains | None = None

    @property
    def takes_vpp_gains(self) -> bool:
        """True iff it is built from the VPP gains (k, ks, Kv) the user edits (its gains are VPPGains)."""
        return self.gains_type is VPPGains

    @property
    def switches(self) -> bool:
        """True iff the law switches gains after a contact (it takes a switching delay)."""
        return self.gains_type is SwitchedGains


LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law(name="vpp", label="VPP (proposed)", cls=VPP, gains_type=VPPGains, theorem1=True,
            build=lambda g, d: VPP(g)),
        Law(name="impedance", label="stiff impedance", cls=Impedance, gains_type=ImpedanceGains, theorem1=False,
            build=lambda g, d: Impedance(STIFF), impedance=STIFF),
        Law(name="compliant", label="compliant impedance", cls=Impedance, gains_type=ImpedanceGains, theorem1=False,
            build=lambda g, d: Impedance(COMPLIANT), impedance=COMPLIANT),
        Law(name="switched", label="switched impedance", cls=SwitchedImpedance, gains_type=SwitchedGains, theorem1=False,
            build=lambda g, d: SwitchedImpedance(SwitchedGains(delay=check_nonnegative("delay", d))), impedance=STIFF),
        Law(name="ppc", label="classical PPC", cls=ClassicalPPC, gains_type=VPPGains, theorem1=False,
            build=lambda g, d: ClassicalPPC(g)),
    )
}  # fmt: skip
"""Every law, in menu order."""

ALIASES = {"stiff": "impedance"}


def law(name: str) -> Law:
    """The law of that name (InvalidParameter naming the choices otherwise)."""
    entry = LAWS.get(ALIASES.get(name, name))
    if entry is None:
        raise InvalidParameter(f"unknown controller {name!r}; choose one of {', '.join(LAWS)}")
    return entry


def make_controller(name: str, vpp_gains: VPPGains | None = None, delay: float = SWITCH_DELAY_S) -> Controller:
    """A fresh controller by name: 'vpp', 'impedance' (stiff), 'compliant', 'switched' (delay s), 'ppc'."""
    return law(name).build(vpp_gains if vpp_gains is not None else VPPGains(), delay)
