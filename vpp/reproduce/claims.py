"""The claims of the paper's Section IV, one small judge each, applied to a :class:`Summary`.

A judge reads measured numbers from the summary and returns one
:class:`~vpp.reproduce.summary.Claim` (claim, the paper's statement, what was
measured, the pass criterion, pass). :data:`JUDGES` is the table, in the order
of the reproduction table. The criteria are fixed here, stated in the table,
and never tuned to make a row pass.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from vpp.columns import E
from vpp.experiments import WALL_CASES
from vpp.reproduce.summary import Claim, Summary

THRESHOLD_REL_TOL = 0.25
"""'approximately 12 N' is read as: within 25 % of 12 N."""
K_RATIO_TARGET, K_RATIO_REL_TOL = 2.0, 0.25
"""'regulated by k': doubling k should roughly double the threshold (ratio within 25 % of 2)."""
CLUSTER_RATIO_MIN = 10.0
LABELS = {w.key: w.label for w in WALL_CASES}
TRACKING_FRACTION = 0.01
"""'perfect tracking' in free motion: |e| below 1 % of rho_inf after the funnel transient."""

Judge = Callable[[Summary], Claim]


def _mm(v: float) -> str:
    """An error [m] as the page and the CSVs show it (vpp.columns.E: mm)."""
    return E.text(v, ".3g")


def _um(v: float) -> str:
    return f"{v * 1e6:.3g} µm"


def pulse_10n_nominal(s: Summary) -> Claim:
    p = s.pulse_10n
    mx = ", ".join(f"{v:.3g}" for v in p.max_abs_x)
    return Claim(
        "pulse_10n_nominal",
        "A 10 N pulse keeps the nominal performance mode (Fig. 4)",
        "nominal",
        f"max|x| = [{mx}] (x, y, z); {'nominal throughout' if p.nominal else 'left the funnel'}",
        "every |x_i| < 1 for the whole run",
        p.nominal,
    )


def pulse_40n_leaves_returns(s: Summary) -> Claim:
    p, axis = s.pulse_40n, s.setup.axis
    i = "xyz".index(axis)
    back = p.back_to_nominal_s
    back_txt = f"back {back:.3f} s after the pulse" if back is not None else "not back by the end of the run"
    return Claim(
        "pulse_40n_leaves_returns",
        "A 40 N pulse leaves the funnel (contact reaction) and returns to nominal after it (Fig. 5)",
        "leaves, returns",
        f"max|x_{axis}| = {p.max_abs_x[i]:.3g}, max|e_{axis}| = {_mm(p.max_abs_error_m[i])}; {back_txt}",
        "some |x_i| >= 1, and all |x_i| < 1 again before t = 3 s",
        (not p.nominal) and back is not None,
    )


def two_stiffness_clusters(s: Summary) -> Claim:
    c = s.sweep.clusters
    ratio = c.ratio_min_nominal_to_max_contact
    if ratio is None:
        text = f"only one mode in the sweep ({c.nominal_count} nominal, {c.contact_count} contact)"
    else:
        text = (
            f"nominal {c.nominal_min_n_per_m:.4g}-{c.nominal_max_n_per_m:.4g} N/m ({c.nominal_count} runs), "
            f"contact {c.contact_min_n_per_m:.4g}-{c.contact_max_n_per_m:.4g} N/m ({c.contact_count} runs); ratio {ratio:.1f}x"
        )
    return Claim(
        "two_stiffness_clusters",
        "Two distinct stiffness clusters: high in nominal mode, low in contact reaction (Fig. 6)",
        "two clusters",
        text,
        f"both modes present and min K(nominal) / max K(contact) > {CLUSTER_RATIO_MIN:g}",
        ratio is not None and ratio > CLUSTER_RATIO_MIN,
    )


def threshold_12n(s: Summary) -> Claim:
    th, thf, paper = s.threshold, s.threshold_fast, s.paper.threshold_n
    dev = (th.threshold_n - paper) / paper
    return Claim(
        "threshold_12n",
        f"Nominal performance for pulses up to approximately {paper:g} N (k = {th.k:g} m/s; the paper's 0.1 s tanh pulse)",
        f"≈ {paper:g} N",
        f"{th.threshold_n:.2f} N at {th.control_rate_hz:g} Hz (bisection to {s.setup.threshold_tol_n:g} N), {dev:+.1%} from {paper:g} N; "
        f"{thf.threshold_n:.2f} N at {thf.control_rate_hz:g} Hz (a push held 1 s leaves earlier, near Kv·πk/4: lesson 7)",
        f"within {THRESHOLD_REL_TOL:.0%} of {paper:g} N",
        abs(dev) <= THRESHOLD_REL_TOL,
    )


def threshold_tunable_by_k(s: Summary) -> Claim:
    thf, th2 = s.threshold_fast, s.threshold_k2
    kr = th2.threshold_n / thf.threshold_n if thf.threshold_n > 0 else math.inf
    return Claim(
        "threshold_tunable_by_k",
        f"The threshold is regulated by k (here k = {thf.k:g} -> {th2.k:g} m/s; both at {thf.control_rate_hz:g} Hz, "
        f"see the note on k = {th2.k:g} m/s below)",
        "tunable by k",
        f"{th2.threshold_n:.2f} N at k = {th2.k:g} m/s vs {thf.threshold_n:.2f} N at k = {thf.k:g} m/s: ratio {kr:.2f}",
        f"ratio within {K_RATIO_REL_TOL:.0%} of {K_RATIO_TARGET:g} (Theorem 1's bound is linear in k)",
        abs(kr - K_RATIO_TARGET) <= K_RATIO_REL_TOL * K_RATIO_TARGET,
    )


def theorem2_force_level(s: Summary) -> Claim:
    """Proven (41), estimated (Kv pi k / 4) and measured (bisection) apart; the a-posteriori check against the mode."""
    t, th, thf, th2 = s.theorem1, s.threshold, s.threshold_fast, s.threshold_k2
    a = t.a_posteriori
    measured = min(th.threshold_n, thf.threshold_n)
    level = "no run" if a.level_n is None else f"pulses up to {a.level_n:.2f} N"
    proven_ok = t.proven_n <= measured and t.proven_k2_n <= th2.threshold_n
    check_ok = a.certified_runs_nominal == a.certified_runs and (a.level_n is None or a.level_n <= th.threshold_n)
    return Claim(
        "theorem2_force_level",
        "Theorem 2: the nominal mode holds for contact forces up to a level set by k; proven, estimated and measured levels kept apart",
        "‖s‖ ∼ ‖Fc‖/kv at steady state, so ≈ Kv π k / 4",
        f"k = {th.k:g} m/s: proven {t.proven_n:.2f} N (from (41), λ(Mp) in [{t.mp_lambda_min_kg:.3g}, {t.mp_lambda_max_kg:.3g}] kg), "
        f"estimated {t.estimate_n:.2f} N, measured {th.threshold_n:.2f} N (the paper's 0.1 s pulse) at {th.control_rate_hz:g} Hz "
        f"({thf.threshold_n:.2f} N at {thf.control_rate_hz:g} Hz); "
        f"k = {th2.k:g} m/s: proven {t.proven_k2_n:.2f} N, estimated {t.estimate_k2_n:.2f} N, measured {th2.threshold_n:.2f} N "
        f"at {th2.control_rate_hz:g} Hz; a posteriori, max|s_i| <= πk/4 certifies {level}, "
        f"and {a.certified_runs_nominal} of {a.certified_runs} certified runs are nominal",
        "proven level <= every measured threshold (it is sufficient), and every run that the a-posteriori check "
        "certifies is nominal; the estimate is reported, not judged",
        proven_ok and check_ok,
    )


def wall_lowest_force(s: Summary) -> Claim:
    w = s.wall.controllers
    peaks = ", ".join(f"{LABELS.get(k, k)} {v.peak_force_n:.1f} N" for k, v in w.items())
    others = [v.peak_force_n for k, v in w.items() if k != "vpp"]
    return Claim(
        "wall_lowest_force",
        f"The proposed law gives the lowest interaction force of all in the obstacle test (Fig. 7, {s.wall.control_rate_hz:g} Hz)",
        "lowest",
        f"peak |Fc|: {peaks}",
        "VPP peak below every impedance peak",
        w["vpp"].peak_force_n < min(others),
    )


def free_motion_tracking(s: Summary) -> Claim:
    f = s.free_motion
    lim = TRACKING_FRACTION * s.setup.performance.rho_inf
    v, z = f.vpp, f.impedance
    return Claim(
        "free_motion_tracking",
        f"In free motion the proposed law tracks as well as the high-stiffness impedance ({f.control_rate_hz:g} Hz)",
        "negligible difference",
        f"max|e| for t >= {f.transient_s:g} s: VPP {_um(v.max_abs_error_after_transient_m)}, impedance "
        f"{_um(z.max_abs_error_after_transient_m)}; final |e|: VPP {_um(v.final_error_m)}, impedance {_um(z.final_error_m)}; "
        f"max over the run (the initial error, 1 mm per axis): VPP {_mm(v.max_abs_error_m)}, impedance {_mm(z.max_abs_error_m)}",
        f"both below {TRACKING_FRACTION:.0%} of rho_inf ({_um(lim)}) for t >= {f.transient_s:g} s",
        v.max_abs_error_after_transient_m < lim and z.max_abs_error_after_transient_m < lim,
    )


JUDGES: tuple[Judge, ...] = (
    pulse_10n_nominal,
    pulse_40n_leaves_returns,
    two_stiffness_clusters,
    threshold_12n,
    threshold_tunable_by_k,
    theorem2_force_level,
    wall_lowest_force,
    free_motion_tracking,
)


def claims(s: Summary) -> tuple[Claim, ...]:
    """Every judge applied to ``s``, in table order."""
    return tuple(judge(s) for judge in JUDGES)
