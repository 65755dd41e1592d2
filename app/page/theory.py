"""The live theory readout and the potential plot, every number from vpp (Section II, Theorems 1 and 2).

The robot's disturbance on each axis is read as Delta_i = |Fc_i| / Kv: in the
closed loop (33) a steady force Fc gives s = -Kv^-1 Fc, and s enters the
error dynamics as the d of (1). Three force levels are kept apart and named:

* proven: vpp.theorem2.proven_force_level, from (41) with the range of the
  eigenvalues of Mp over the poses of the task (a sufficient condition);
* estimated: Kv h_M k = Kv pi k / 4, Theorem 1's bound (17) read through the
  steady-state s = -Kv^-1 Fc (an approximation, not a sufficient condition);
* measured: the peak |Fc| the simulation recorded since the last disturbance.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from vpp.columns import FC_NORM, RHO, E
from vpp.controllers import VPPGains
from vpp.errors import NoInvariantSet
from vpp.invariant_set import InvariantSet, invariant_set, max_disturbance, min_rho0
from vpp.laws import LAWS
from vpp.performance import Performance
from vpp.robot import Robot
from vpp.sampling import Stability, zoh_stability
from vpp.theorem2 import force_level_estimate, invariance_force_level, proven_force_level, velocity_disturbance
from vpp.transformation import V

X_RANGE = 1.5
"""The potential plot spans x in [-X_RANGE, X_RANGE]."""
_GRID = np.linspace(-X_RANGE, X_RANGE, 121)
_EDGE = 1e-6


class Theory(NamedTuple):
    """What Theorem 1 and Remark 1 say for the current gains, funnel and force."""

    bound: float  # h_M k [m/s]
    force_limit: float  # Kv h_M k [N], estimated
    delta: float  # max_i |Fc_i| / Kv [m/s]
    d0: InvariantSet | None  # None: Delta > h_M k, no invariant set
    rho0_min: float | None  # Remark 1: |e(0)| / varsigma2 [m]


def proven_level(gains: VPPGains, eigen_range: tuple[float, float]) -> tuple[float, float]:
    """vpp.theorem2's two proven force levels [N] for the range (lam_min, lam_max) of Mp over the task's poses:
    the paper's (41), and the invariance of a sublevel set of L (no factor 2 of the split (38))."""
    return float(proven_force_level(gains, *eigen_range)), float(invariance_force_level(gains, *eigen_range))


def theory(gains: VPPGains, fc: NDArray[np.float64], e0: float) -> Theory:
    """Theorem 1 for the force fc (3,) [N] with the VPP gains, and Remark 1 for the initial error |e(0)| = e0 [m]."""
    delta = velocity_disturbance(fc, gains)
    try:
        d0: InvariantSet | None = invariant_set(delta, gains.k)
        rho0_min: float | None = min_rho0(e0, delta, gains.k)
    except NoInvariantSet:
        d0, rho0_min = None, None
    return Theory(max_disturbance(gains.k), force_level_estimate(gains), delta, d0, rho0_min)


def stability(controller: str, robot: Robot, gains: VPPGains, perf: Performance, control_hz: float) -> Stability:
    """vpp.sampling.zoh_stability of the running loop (vpp remembers it: it linearises over the task's poses)."""
    own = LAWS[controller].takes_vpp_gains  # the impedance laws have gains of their own
    return zoh_stability(controller, robot, gains if own else None, perf if own else None, control_hz)


CHECKING = "checking…"
"""What the sampled-data line says while its figures are being computed (the live page never computes them on its ticker)."""


class _Compute(enum.Enum):
    COMPUTE = "compute"


COMPUTE = _Compute.COMPUTE
"""``st`` default of :func:`sampling_line` and :func:`readout_markdown`: compute the figures here (a script, a test)."""
Figures = Stability | None | Literal[_Compute.COMPUTE]
"""What :func:`sampling_line` is given: the figures, None while they are checked, or COMPUTE."""


def sampling_line(controller: str, gains: VPPGains, perf: Performance, control_hz: float, robot: Robot, st: Figures = COMPUTE) -> str:
    """The control rate and what vpp.sampling.zoh_stability says of the sampled loop there (a warning if unstable).

    ``st``: the figures (a Stability) if the caller has them, None while they are being checked (the line says
    CHECKING), by default computed here."""
    head = f"Control {control_hz:g} Hz, zero-order hold"
    if st is None:
        return f"{head}: spectral radius {CHECKING}"
    if st is COMPUTE:
        st = stability(controller, robot, gains, perf, control_hz)
    margin = "; estimated on the linearised loop (vpp.sampling): "
    margin += f"unstable from k = {st.critical_k:.3g} m/s at this rate, " if st.critical_k is not None else ""
    margin += f"stable above {st.critical_rate_hz:.0f} Hz" if st.critical_rate_hz is not None else ""
    if st.stable:
        return f"{head}: spectral radius {st.spectral_radius:.3f} < 1, stable{margin}"
    return f"{head}  \n⚠ spectral radius **{st.spectral_radius:.3f} > 1: unstable** at this rate; lower k or Kv, or raise ρ∞{margin}"


def readout_markdown(
    th: Theory,
    gains: VPPGains,
    perf: Performance,
    controller: str,
    x: NDArray[np.float64],
    control_hz: float,
    proven: tuple[float, float] | None,
    robot: Robot,
    st: Figures = COMPUTE,
) -> str:
    """The theory readout: the force levels, Theorem 1, Remark 1 and the mode of each axis.

    ``proven``: Theorem 2's two proven levels (:func:`proven_level`), None for a law the theorem is not about;
    ``st``: the sampled loop's figures as :func:`sampling_line` takes them.
    """
    lines = [
        f"**In short:** a push held on the hand up to about **{th.force_limit:.3g} N** leaves the arm stiff (every |x_i| < 1, "
        "the nominal mode); a harder one makes it yield (contact reaction), and it comes back once the push ends. "
        "The lines below are where that number comes from.",
        "**Force levels** on the end effector:",
        f"- proven (Theorem 2, over the task's poses, once (40)'s transient has passed and with every x_i in D0 then): "
        f"**{proven[0]:.3g} N** by (41), **{proven[1]:.3g} N** by the invariance of a sublevel set of L"
        if proven is not None
        else "- proven (Theorem 2): about the VPP law only",
        f"- estimated Kv·πk/4 = **{th.force_limit:.3g} N**: what a sustained push meets (an approximation, not a sufficient condition)",
        f"**Theorem 1** (17): Δ ≤ h_M·k = π·{gains.k:.3g}/4 = **{th.bound:.4g} m/s**; now Δ = max|Fc|/Kv = {th.delta:.3g} m/s",
    ]
    if th.d0 is None:
        lines.append("ℓ, ς2: **no invariant set** (Δ > h_M·k): contact reaction")
    else:
        lines.append(
            f"ς2 = {th.d0.varsigma2:.3f}: under this Δ, x stays within ±ς2 (the set D0); "
            f"ℓ = 1 − ς2 = {th.d0.ell:.3f} (24): the margin D0 keeps from the funnel's edge |x| = 1"
        )
    if th.rho0_min is None:
        lines.append("Remark 1: no ς2, no nominal start")
    else:
        ok = perf.rho0 >= th.rho0_min
        lines.append(
            f"Remark 1: ρ0 = {RHO.text(perf.rho0, '.3g')} {'≥' if ok else '<'} "
            f"|e(0)|/ς2 = {RHO.text(th.rho0_min, '.3g')} {'✓' if ok else '✗'}"
        )
    if not LAWS[controller].theorem1:
        lines.append(f"_Theorems 1 and 2 are about the VPP law; running {LAWS[controller].label}._")
    lines.append(sampling_line(controller, gains, perf, control_hz, robot, st))
    return "  \n".join(lines)


def mode_markdown(x: NDArray[np.float64]) -> str:
    """Per axis: nominal or contact reaction, with |x_i|."""
    return "Mode: " + ", ".join(
        f"{a} {'**contact reaction**' if abs(v) >= 1.0 else 'nominal'} ({abs(v):.2f})" for a, v in zip("xyz", x, strict=True)
    )


DISTURBANCE_WORDS = {"pulse": "a push", "obstacle": "the spring obstacle", "drag": "a drag of the gizmo"}
"""What the readout calls the last disturbance, by its source's kind (vpp.disturbances)."""


def response_markdown(
    rows: Sequence[tuple[str, float, float]], since: float | None, stopped: dict[str, float] | None = None, kind: str | None = None
) -> str:
    """Measured: per law, the peak |Fc| and the largest |e| since the last disturbance (of source ``kind``) began.

    ``stopped``: law -> the time its run stopped (a comparison whose law failed); its figures end there, and say so.
    """
    if since is None or not rows:
        return (
            "_Push, drag the gizmo's arrows at the hand, or run a scenario: the peak force and the largest error of each law"
            " show here (measured)._"
        )
    stopped = stopped or {}
    what = f" ({DISTURBANCE_WORDS[kind]})" if kind in DISTURBANCE_WORDS else ""
    head = f"Since the last disturbance{what}, from t = {since:.2f} s (measured; kept past the 30 s recording):  \n"
    return head + "  \n".join(
        f"**{law}**: peak |Fc| **{FC_NORM.text(f, '.1f')}**, largest |e| **{E.text(e, '.2f')}**"
        + (f" _(until its law failed at t = {stopped[law]:.2f} s)_" if law in stopped else "")
        for law, f, e in rows
    )


def potential_series(x: NDArray[np.float64], d0: InvariantSet | None) -> tuple[NDArray[np.float64], ...]:
    """Data of the V(x) plot: (xs, V, D0 shade, marker x, marker y, marker z).

    xs is a grid on [-1.5, 1.5] with the edges of D0 and the three live x_i
    (clipped to the range) inserted; the shade is 1 on D0 and 0 elsewhere;
    marker i is V(x_i) at x_i and NaN elsewhere (uPlot draws no point there).
    """
    xi = np.clip(np.asarray(x, dtype=float), -X_RANGE, X_RANGE)
    extra = [xi]
    if d0 is not None:
        s = d0.varsigma2
        extra.append(np.array([-s - _EDGE, -s, s, s + _EDGE]))
    xs = np.unique(np.concatenate([_GRID, *extra]))
    shade = np.zeros_like(xs)
    if d0 is not None:
        shade[np.abs(xs) <= d0.varsigma2] = 1.0
    markers = []
    for v in xi:
        m = np.full_like(xs, np.nan)
        i = int(np.searchsorted(xs, v))
        m[i] = float(V(v))
        markers.append(m)
    return (xs, V(xs), shade, *markers)
