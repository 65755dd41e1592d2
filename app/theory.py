"""The live theory readout and the potential plot, every number from vpp (Section II, Theorem 1).

The robot's disturbance on each axis is read as Delta_i = |Fc_i| / Kv: in the
closed loop (33) a steady force Fc gives s = -Kv^-1 Fc, and s enters the
error dynamics as the d of (1). So Theorem 1's bound Delta <= h_M k (17)
predicts a steady force limit of Kv h_M k = Kv pi k / 4.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from vpp.controllers import VPPGains
from vpp.errors import NoInvariantSet
from vpp.invariant_set import InvariantSet, invariant_set, max_disturbance, min_rho0
from vpp.performance import Performance
from vpp.sampling import SAMPLING_LIMIT, SAMPLING_WARN, vpp_sampling_ratio
from vpp.transformation import V

X_RANGE = 1.5
"""The potential plot spans x in [-X_RANGE, X_RANGE]."""
_GRID = np.linspace(-X_RANGE, X_RANGE, 121)
_EDGE = 1e-6


class Theory(NamedTuple):
    """What Theorem 1 and Remark 1 say for the current gains, funnel and force."""

    bound: float  # h_M k [m/s]
    force_limit: float  # Kv h_M k [N]
    delta: float  # max_i |Fc_i| / Kv [m/s]
    d0: InvariantSet | None  # None: Delta > h_M k, no invariant set
    rho0_min: float | None  # Remark 1: |e(0)| / varsigma2 [m]


def theory(gains: VPPGains, fc: NDArray[np.float64], e0: float) -> Theory:
    """Theorem 1 for the force fc (3,) [N] with the VPP gains, and Remark 1 for the initial error |e(0)| = e0 [m]."""
    delta = float(np.max(np.abs(fc))) / gains.kv
    try:
        d0: InvariantSet | None = invariant_set(delta, gains.k)
        rho0_min: float | None = min_rho0(e0, delta, gains.k)
    except NoInvariantSet:
        d0, rho0_min = None, None
    return Theory(max_disturbance(gains.k), gains.kv * max_disturbance(gains.k), delta, d0, rho0_min)


def readout_markdown(th: Theory, gains: VPPGains, perf: Performance, controller: str, x: NDArray[np.float64], control_hz: float) -> str:
    """The readout panel: Theorem 1, Remark 1 and the mode of each axis."""
    lines = [
        f"**Theorem 1** (17): Δ ≤ h_M·k = π·{gains.k:.3g}/4 = **{th.bound:.4g} m/s**",
        f"Steady force limit ≈ Kv·πk/4 = **{th.force_limit:.3g} N**",
        f"Now: Δ = max|Fc|/Kv = {th.delta:.3g} m/s",
    ]
    if th.d0 is None:
        lines.append("ℓ, ς2: **no invariant set** (Δ > h_M·k): contact reaction")
    else:
        lines.append(f"ℓ = {th.d0.ell:.3f}, ς2 = {th.d0.varsigma2:.3f} (D0 = [−ς2, ς2])")
    if th.rho0_min is None:
        lines.append("Remark 1: no ς2, no nominal start")
    else:
        ok = perf.rho0 >= th.rho0_min
        lines.append(
            f"Remark 1: ρ0 = {perf.rho0 * 1e3:.3g} mm {'≥' if ok else '<'} |e(0)|/ς2 = {th.rho0_min * 1e3:.3g} mm {'✓' if ok else '✗'}"
        )
    modes = ", ".join(
        f"{a}: {'**contact reaction**' if abs(v) >= 1.0 else 'nominal'} ({abs(v):.2f})" for a, v in zip("xyz", x, strict=True)
    )
    lines.append(f"Mode |x|: {modes}")
    if controller != "vpp":
        lines.append(f"_Theorem 1 is about the VPP law; running {controller}._")
    lines.append(f"Control {control_hz / 1000:g} kHz, zero-order hold")
    if controller in ("vpp", "ppc"):
        ratio = vpp_sampling_ratio(gains, perf, 1.0 / control_hz)
        if ratio >= SAMPLING_WARN:
            lines.append(
                f"⚠ k·h′(0)·dt/ρ∞ = **{ratio:.2f}**: at the sampled-data limit (≈ {SAMPLING_LIMIT:g}) the loop "
                "oscillates out of the funnel; lower k or raise ρ∞"
            )
    return "  \n".join(lines)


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
