"""The linearised zero-order-hold loop with a computation delay and a velocity filter (not in the paper).

:mod:`vpp.zoh_loop` linearises a law's sampled loop with no delay: per eigen-direction of Mp (eigenvalue lambda)
a 2-state loop e'' = b_e e_k + b_v e'_k held over [t_k, t_k + dt). On a real controller the acceleration
computed from the sample at t_k acts only d periods later, w_k = b_e e_k + b_v nu_k applied over
[t_{k+d}, t_{k+d+1}), and the velocity nu_k it uses may be low-passed, nu_k = nu_{k-1} + beta (e'_k - nu_{k-1})
(beta = 1 - exp(-2 pi f_c dt), :func:`vpp.effects.filter_beta`; beta = 1: no filter). The loop's state is then

    X_k = (e_k, e'_k, [nu_{k-1}], w_{k-d}, ..., w_{k-1})       (2 + [1] + d states)

and X_{k+1} = Phi_d X_k (:func:`delayed_maps`: a companion-like matrix, one per mode). Without a filter its
characteristic polynomial is, in closed form (:func:`delay_polynomial`),

    P_d(z) = z^d (z - 1)^2 - (dt^2 b_e / 2)(z + 1) - dt b_v (z - 1),

which for d = 0 is the 2x2 map of :mod:`vpp.zoh_loop` (tr, det there). For d = 1 the Jury conditions of the
monic cubic z^3 - 2 z^2 + (1 + g_e + g_v) z + (g_e - g_v), g_e = -dt^2 b_e/2, g_v = -dt b_v, are

    P(1) = 2 g_e > 0,   -P(-1) = 4 + 2 g_v > 0,   |g_e - g_v| < 1,   1 - (g_e - g_v)^2 > |1 + 3 g_e - g_v|

(:func:`jury_stable_d1`, a closed-form test). For d >= 2 no such short form is given here: the spectral radius
of Phi_d decides (the roots of P_d, equally). The critical rate is bisected on it (:mod:`vpp.zoh_margins`),
and the simulation (:class:`vpp.effects.Effects`) is the check of the model.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def delayed_maps(
    b_e: NDArray[np.float64], b_v: NDArray[np.float64], dt: float, delay_periods: int, beta: float = 1.0
) -> NDArray[np.float64]:
    """Phi_d of each 2-state loop (arrays of scalars b_e, b_v): shape (n, m, m), m = 2 + (beta < 1) + d."""
    b_e = np.atleast_1d(np.asarray(b_e, dtype=float))
    b_v = np.atleast_1d(np.asarray(b_v, dtype=float))
    d = int(delay_periods)
    filt = beta < 1.0
    m = 2 + int(filt) + d
    n = b_e.size
    e, ev = 0, 1
    f = 2 if filt else -1
    q0 = 2 + int(filt)

    def unit(i: int) -> NDArray[np.float64]:
        r = np.zeros(m)
        r[i] = 1.0
        return r

    if filt:
        nu = (1.0 - beta) * unit(f) + beta * unit(ev)
    else:
        nu = unit(ev)
    w = b_e[:, None] * unit(e)[None, :] + b_v[:, None] * nu[None, :]  # (n, m)
    a = np.broadcast_to(unit(q0), (n, m)) if d else w
    phi = np.zeros((n, m, m))
    phi[:, e, :] = unit(e) + dt * unit(ev) + 0.5 * dt * dt * a
    phi[:, ev, :] = unit(ev) + dt * a
    if filt:
        phi[:, f, :] = nu
    for j in range(d - 1):
        phi[:, q0 + j, :] = unit(q0 + j + 1)
    if d:
        phi[:, q0 + d - 1, :] = w
    return phi


def delayed_radii(
    b_e: NDArray[np.float64], b_v: NDArray[np.float64], dt: float, delay_periods: int, beta: float = 1.0
) -> NDArray[np.float64]:
    """max |z| of each loop's Phi_d (one per pair b_e, b_v)."""
    phi = delayed_maps(b_e, b_v, dt, delay_periods, beta)
    return np.asarray(np.max(np.abs(np.linalg.eigvals(phi)), axis=-1), dtype=float)


def delay_polynomial(b_e: float, b_v: float, dt: float, delay_periods: int) -> NDArray[np.float64]:
    """Coefficients (highest power first) of P_d(z) = z^d (z-1)^2 - (dt^2 b_e/2)(z+1) - dt b_v (z-1) (no filter)."""
    d = int(delay_periods)
    p = np.zeros(d + 3)
    p[:3] = (1.0, -2.0, 1.0)
    p[-2] -= 0.5 * dt * dt * b_e + dt * b_v
    p[-1] -= 0.5 * dt * dt * b_e - dt * b_v
    return p


def jury_stable_d1(b_e: float, b_v: float, dt: float) -> bool:
    """The Jury conditions of P_1 (one period of delay, no filter) in closed form: True iff its three roots lie
    inside the unit circle."""
    g_e = -0.5 * dt * dt * b_e
    g_v = -dt * b_v
    a0 = g_e - g_v
    return bool(g_e > 0.0 and 4.0 + 2.0 * g_v > 0.0 and abs(a0) < 1.0 and 1.0 - a0 * a0 > abs(1.0 + 3.0 * g_e - g_v))
