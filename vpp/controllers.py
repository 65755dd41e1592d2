"""Controllers with one interface: VPP (31)-(32), impedance, switched impedance, classical PPC.

Every law here is model based and evaluated in the joint-space form of
docs/model.md §2, which gives the same torques as the operational-space form but never
forms Mp or Cp:

    q_r' = J^-1 p_r',   q_r'' = J^-1 (p_r'' - J' q_r'),
    u = H q_r'' + C q_r' + G - J^T F_fb

(J^T Mp = H J^-1, J^T Cp = (C - H J^-1 J') J^-1, J^T Gp = G). The laws
differ in the reference (p_r', p_r'') and the feedback force F_fb:

* VPP (31)-(32):   p_r' = p_d' - (alpha + ks) e - k h(x),  F_fb = Kv s,  s = p' - p_r'
* impedance:       p_r' = p_d',                            F_fb = Kp e + Kd e'
* classical PPC:   as VPP with h replaced by the log transformation eps(x),
                   which is undefined outside the funnel (raises FunnelViolation).

Gains are frozen dataclasses validated on construction; a controller's
``gains`` may be replaced mid-run (``dataclasses.replace``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol

from vpp.errors import FunnelViolation, InvalidParameter, check_nonnegative, check_positive
from vpp.robot import Kinematics
from vpp.transformation import ppc_field

_PI = math.pi
_QUARTER_PI = math.pi / 4.0
_QUARTER_PI2 = math.pi**2 / 4.0
_sin = math.sin
_cos = math.cos

Ref = tuple[list[float], list[float], list[float]]  # (p_d, p_d', p_d'')
Funnel = tuple[float, float, float]  # (rho, alpha, alpha')


# ----------------------------------------------------------------------------- gains
@dataclass(frozen=True)
class VPPGains:
    """Gains of (31)-(32), equal on all three axes: k [m/s] of the field, ks [1/s], Kv [N s/m]."""

    k: float = 0.4
    ks: float = 5.0
    kv: float = 30.0

    def __post_init__(self) -> None:
        for name in ("k", "ks", "kv"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))


@dataclass(frozen=True)
class ImpedanceGains:
    """Impedance Mp e'' + (Cp + Kd) e' + Kp e + Fc = 0: Kp [N/m], Kd [N s/m] on all axes."""

    kp: float
    kd: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", check_positive("kp", self.kp))
        object.__setattr__(self, "kd", check_positive("kd", self.kd))


STIFF = ImpedanceGains(kp=24500.0, kd=450.0)
"""The paper's high-stiffness impedance (Section IV)."""
COMPLIANT = ImpedanceGains(kp=400.0, kd=50.0)
"""The paper's compliant impedance (Section IV)."""


SWITCH_DELAY_S = 0.2
"""The switched impedance's delay from contact onset to the compliant gains [s] (the paper's; every default)."""


@dataclass(frozen=True)
class SwitchedGains:
    """Switched impedance: ``stiff`` until contact onset + ``delay`` [s], ``compliant`` after."""

    stiff: ImpedanceGains = STIFF
    compliant: ImpedanceGains = COMPLIANT
    delay: float = SWITCH_DELAY_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay", check_nonnegative("delay", self.delay))
        for name in ("stiff", "compliant"):
            if not isinstance(getattr(self, name), ImpedanceGains):
                raise InvalidParameter(f"{name} must be ImpedanceGains, got {getattr(self, name)!r}")


# ----------------------------------------------------------------------------- shared law
def model_based_torque(kin: Kinematics, pr_d: list[float], pr_dd: list[float], f_fb: list[float]) -> list[float]:
    """u = H q_r'' + C q_r' + G - J^T f_fb with q_r' = J^-1 p_r', q_r'' = J^-1 (p_r'' - J' q_r')."""
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = kin.J_inv
    (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = kin.J_dot
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = kin.J
    a0, a1, a2 = pr_d
    qr0 = i00 * a0 + i01 * a1 + i02 * a2
    qr1 = i10 * a0 + i11 * a1 + i12 * a2
    qr2 = i20 * a0 + i21 * a1 + i22 * a2
    b0 = pr_dd[0] - (d00 * qr0 + d01 * qr1 + d02 * qr2)
    b1 = pr_dd[1] - (d10 * qr0 + d11 * qr1 + d12 * qr2)
    b2 = pr_dd[2] - (d20 * qr0 + d21 * qr1 + d22 * qr2)
    qa0 = i00 * b0 + i01 * b1 + i02 * b2
    qa1 = i10 * b0 + i11 * b1 + i12 * b2
    qa2 = i20 * b0 + i21 * b1 + i22 * b2
    f0, f1, f2 = f_fb
    (h00, h01, h02), (h10, h11, h12), (h20, h21, h22) = kin.H
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = kin.C
    g0, g1, g2 = kin.G
    return [
        h00 * qa0 + h01 * qa1 + h02 * qa2 + c00 * qr0 + c01 * qr1 + c02 * qr2 + g0 - (j00 * f0 + j10 * f1 + j20 * f2),
        h10 * qa0 + h11 * qa1 + h12 * qa2 + c10 * qr0 + c11 * qr1 + c12 * qr2 + g1 - (j01 * f0 + j11 * f1 + j21 * f2),
        h20 * qa0 + h21 * qa1 + h22 * qa2 + c20 * qr0 + c21 * qr1 + c22 * qr2 + g2 - (j02 * f0 + j12 * f1 + j22 * f2),
    ]


# ----------------------------------------------------------------------------- interface
class Controller(Protocol):
    """torque(t, kin, ref, funnel, contact_onset) -> (u, s): joint torques and the sliding variable (or None)."""

    name: ClassVar[str]
    gains: Any  # a frozen dataclass of the law's gains, replaceable mid-run

    def torque(
        self, t: float, kin: Kinematics, ref: Ref, funnel: Funnel, contact_onset: float | None
    ) -> tuple[list[float], list[float] | None]: ...


@dataclass
class VPP:
    """The proposed law (31)-(32): passivity-based control with the vanishing field h (13)."""

    gains: VPPGains = field(default_factory=VPPGains)
    name: ClassVar[str] = "vpp"

    def reference(self, kin: Kinematics, ref: Ref, funnel: Funnel) -> tuple[list[float], list[float]]:
        """(p_r', p_r''): (31) and its derivative p_r'' = p_d'' - alpha' e - (alpha+ks) e' - k f'(x) x', x' = (e' + alpha e)/rho,
        per axis, with the law's field f (:meth:`field`)."""
        g = self.gains
        k, ks = g.k, g.ks
        rho, alpha, alpha_dot = funnel
        pd, vd, ad = ref
        p, pdot = kin.p, kin.p_dot
        a_ks = alpha + ks
        field = self.field
        prd = [0.0, 0.0, 0.0]
        prdd = [0.0, 0.0, 0.0]
        for i in range(3):
            e = p[i] - pd[i]
            ed = pdot[i] - vd[i]
            f, fp = field(e / rho, i, e, rho)
            prd[i] = vd[i] - a_ks * e - k * f
            prdd[i] = ad[i] - alpha_dot * e - a_ks * ed - k * fp * (ed + alpha * e) / rho
        return prd, prdd

    @staticmethod
    def field(x: float, axis: int, e: float, rho: float) -> tuple[float, float]:
        """(h(x), h'(x)) of (13) (transformation.field, inlined): in D only; outside it the field has vanished (10)."""
        if -1.0 < x < 1.0:
            a = _PI * x
            return _QUARTER_PI * _sin(a), _QUARTER_PI2 * _cos(a)
        return 0.0, 0.0

    def torque(
        self, t: float, kin: Kinematics, ref: Ref, funnel: Funnel, contact_onset: float | None
    ) -> tuple[list[float], list[float] | None]:
        prd, prdd = self.reference(kin, ref, funnel)
        kv = self.gains.kv
        pdot = kin.p_dot
        s = [pdot[0] - prd[0], pdot[1] - prd[1], pdot[2] - prd[2]]
        return model_based_torque(kin, prd, prdd, [kv * s[0], kv * s[1], kv * s[2]]), s


@dataclass
class ClassicalPPC(VPP):
    """Classical prescribed performance control: (31)-(32) with the log transformation.

    eps(x) = (pi^2/8) ln((1+x)/(1-x)) replaces h(x); eps -> inf at the funnel
    boundary, so the control effort grows without bound there, and the law is
    undefined once |x| >= 1: ``torque`` raises FunnelViolation.
    """

    name: ClassVar[str] = "ppc"

    @staticmethod
    def field(x: float, axis: int, e: float, rho: float) -> tuple[float, float]:
        """(eps(x), eps'(x)) of the log transformation; FunnelViolation outside (-1, 1), where it is undefined."""
        if not -1.0 < x < 1.0:
            raise FunnelViolation(
                f"classical PPC left its funnel on axis {'xyz'[axis]}: |x|={abs(x):.3g} >= 1 "
                f"(e={e * 1000:.3g} mm, rho={rho * 1000:.3g} mm); its log transformation is undefined there"
            )
        return ppc_field(x)


@dataclass
class Impedance:
    """Impedance with fixed gains: up = Mp p_d'' + Cp p_d' + Gp - Kd e' - Kp e (docs/model.md §3)."""

    gains: ImpedanceGains = STIFF
    name: ClassVar[str] = "impedance"

    def torque(
        self, t: float, kin: Kinematics, ref: Ref, funnel: Funnel, contact_onset: float | None
    ) -> tuple[list[float], list[float] | None]:
        return _impedance_torque(self.gains, kin, ref), None


def _impedance_torque(g: ImpedanceGains, kin: Kinematics, ref: Ref) -> list[float]:
    pd, vd, ad = ref
    p, pdot = kin.p, kin.p_dot
    kp, kd = g.kp, g.kd
    f = [kp * (p[i] - pd[i]) + kd * (pdot[i] - vd[i]) for i in range(3)]
    return model_based_torque(kin, vd, ad, f)


@dataclass
class SwitchedImpedance:
    """Stiff impedance until contact onset + delay, compliant from then on.

    The contact onset is what an ideal detector reports (the simulation's
    first instant at which a disturbance is engaged); ``delay`` models the
    detection and reaction time of a real one.
    """

    gains: SwitchedGains = field(default_factory=SwitchedGains)
    name: ClassVar[str] = "switched"

    def active_gains(self, t: float, contact_onset: float | None) -> ImpedanceGains:
        """The impedance in force at time t."""
        if contact_onset is not None and t >= contact_onset + self.gains.delay - 1e-12:
            return self.gains.compliant
        return self.gains.stiff

    def torque(
        self, t: float, kin: Kinematics, ref: Ref, funnel: Funnel, contact_onset: float | None
    ) -> tuple[list[float], list[float] | None]:
        return _impedance_torque(self.active_gains(t, contact_onset), kin, ref), None


def is_finite3(v: list[float]) -> bool:
    """True iff the three floats are finite."""
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])
