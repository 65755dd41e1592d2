"""The claims of the paper's Section IV, judged from summary.json, and REPRODUCTION.md rendered from it.

:func:`claims` turns the measured numbers into rows (claim, paper, measured,
criterion, pass); :func:`reproduction_markdown` renders a summary dict (as
read back from summary.json) and never computes a number of its own beyond
formatting. Criteria are fixed here, stated in the table, and never tuned to
make a row pass.
"""

from __future__ import annotations

from typing import Any

THRESHOLD_REL_TOL = 0.25
"""'approximately 12 N' is read as: within 25 % of 12 N."""
K_RATIO_TARGET, K_RATIO_REL_TOL = 2.0, 0.25
"""'regulated by k': doubling k should roughly double the threshold (ratio within 25 % of 2)."""
CLUSTER_RATIO_MIN = 10.0
LABELS = {"vpp": "VPP", "impedance": "stiff impedance", "switched_1ms": "switched (0.001 s)", "switched_200ms": "switched (0.2 s)"}
TRACKING_FRACTION = 0.01
"""'perfect tracking' in free motion: |e| below 1 % of rho_inf after the funnel transient."""


def _row(cid: str, claim: str, paper: str, measured: str, criterion: str, ok: bool) -> dict[str, Any]:
    return {"id": cid, "claim": claim, "paper": paper, "measured": measured, "criterion": criterion, "pass": bool(ok)}


def _mm(v: float) -> str:
    return f"{v * 1e3:.3g} mm"


def _um(v: float) -> str:
    return f"{v * 1e6:.3g} µm"


def claims(s: dict[str, Any]) -> list[dict[str, Any]]:
    """One row per claim of Section IV, from the measured numbers in the summary ``s``."""
    rows = []
    axis = s["setup"]["axis"]
    i = "xyz".index(axis)
    p10, p40 = s["pulse_10n"], s["pulse_40n"]
    mx10 = ", ".join(f"{v:.3g}" for v in p10["max_abs_x"])
    rows.append(
        _row(
            "pulse_10n_nominal",
            "A 10 N pulse keeps the nominal performance mode (Fig. 4)",
            "nominal",
            f"max|x| = [{mx10}] (x, y, z); {'nominal throughout' if p10['nominal'] else 'left the funnel'}",
            "every |x_i| < 1 for the whole run",
            p10["nominal"],
        )
    )
    back = p40["back_to_nominal_s"]
    back_txt = f"back {back:.3f} s after the pulse" if back is not None else "not back by the end of the run"
    rows.append(
        _row(
            "pulse_40n_leaves_returns",
            "A 40 N pulse leaves the funnel (contact reaction) and returns to nominal after it (Fig. 5)",
            "leaves, returns",
            f"max|x_{axis}| = {p40['max_abs_x'][i]:.3g}, max|e_{axis}| = {_mm(p40['max_abs_error_m'][i])}; {back_txt}",
            "some |x_i| >= 1, and all |x_i| < 1 again before t = 3 s",
            (not p40["nominal"]) and back is not None,
        )
    )
    c = s["sweep"]["clusters"]
    ratio = c["ratio_min_nominal_to_max_contact"]
    if ratio is None:
        clus = f"only one mode in the sweep ({c['nominal_count']} nominal, {c['contact_count']} contact)"
    else:
        clus = (
            f"nominal {c['nominal_min_n_per_m']:.4g}-{c['nominal_max_n_per_m']:.4g} N/m ({c['nominal_count']} runs), "
            f"contact {c['contact_min_n_per_m']:.4g}-{c['contact_max_n_per_m']:.4g} N/m ({c['contact_count']} runs); ratio {ratio:.1f}x"
        )
    rows.append(
        _row(
            "two_stiffness_clusters",
            "Two distinct stiffness clusters: high in nominal mode, low in contact reaction (Fig. 6)",
            "two clusters",
            clus,
            f"both modes present and min K(nominal) / max K(contact) > {CLUSTER_RATIO_MIN:g}",
            ratio is not None and ratio > CLUSTER_RATIO_MIN,
        )
    )
    th = s["threshold"]["threshold_n"]
    thf = s["threshold_fast"]["threshold_n"]
    rate, fast = s["threshold"]["control_rate_hz"], s["threshold_fast"]["control_rate_hz"]
    paper_th = s["paper"]["threshold_n"]
    dev = (th - paper_th) / paper_th
    rows.append(
        _row(
            "threshold_12n",
            f"Nominal performance for pulses up to approximately {paper_th:g} N (k = {s['threshold']['k']:g})",
            f"≈ {paper_th:g} N",
            f"{th:.2f} N at {rate:g} Hz (bisection to {s['setup']['threshold_tol_n']:g} N), {dev:+.1%} from {paper_th:g} N; "
            f"{thf:.2f} N at {fast:g} Hz",
            f"within {THRESHOLD_REL_TOL:.0%} of {paper_th:g} N",
            abs(dev) <= THRESHOLD_REL_TOL,
        )
    )
    th2 = s["threshold_k2"]["threshold_n"]
    k1, k2 = s["threshold"]["k"], s["threshold_k2"]["k"]
    kr = th2 / thf if thf > 0 else float("inf")
    rows.append(
        _row(
            "threshold_tunable_by_k",
            f"The threshold is regulated by k (here k = {k1:g} -> {k2:g}; both at {fast:g} Hz, see the note on k = {k2:g} below)",
            "tunable by k",
            f"{th2:.2f} N at k = {k2:g} vs {thf:.2f} N at k = {k1:g}: ratio {kr:.2f}",
            f"ratio within {K_RATIO_REL_TOL:.0%} of {K_RATIO_TARGET:g} (Theorem 1's bound is linear in k)",
            abs(kr - K_RATIO_TARGET) <= K_RATIO_REL_TOL * K_RATIO_TARGET,
        )
    )
    est, est2 = s["theorem1"]["estimate_n"], s["theorem1"]["estimate_k2_n"]
    rows.append(
        _row(
            "theorem1_estimate",
            "Theorem 1's condition (17), the force acting as a velocity disturbance F/Kv: nominal if F <= Kv π k / 4",
            "sufficient condition",
            f"k = {k1:g}: estimate {est:.2f} N vs measured {th:.2f} N at {rate:g} Hz ({(est - th) / th:+.1%}), {thf:.2f} N at {fast:g} Hz; "
            f"k = {k2:g}: {est2:.2f} N vs {th2:.2f} N at {fast:g} Hz ({(est2 - th2) / th2:+.1%})",
            "estimate <= every measured threshold (a sufficient condition is conservative)",
            est <= min(th, thf) and est2 <= th2,
        )
    )
    w = s["wall"]["controllers"]
    others = {k: v["peak_force_n"] for k, v in w.items() if k != "vpp"}
    peaks = ", ".join(f"{LABELS.get(k, k)} {v['peak_force_n']:.1f} N" for k, v in w.items())
    rows.append(
        _row(
            "wall_lowest_force",
            f"The proposed law gives the lowest interaction force of all in the obstacle test "
            f"(Fig. 7, {s['wall']['control_rate_hz']:g} Hz)",
            "lowest",
            f"peak |Fc|: {peaks}",
            "VPP peak below every impedance peak",
            w["vpp"]["peak_force_n"] < min(others.values()),
        )
    )
    f = s["free_motion"]
    rho_inf = s["setup"]["performance"]["rho_inf"]
    lim = TRACKING_FRACTION * rho_inf
    v, z = f["vpp"], f["impedance"]
    rows.append(
        _row(
            "free_motion_tracking",
            f"In free motion the proposed law tracks as well as the high-stiffness impedance ({f['control_rate_hz']:g} Hz)",
            "negligible difference",
            f"max|e| for t >= {f['transient_s']:g} s: VPP {_um(v['max_abs_error_after_transient_m'])}, impedance "
            f"{_um(z['max_abs_error_after_transient_m'])}; final |e|: VPP {_um(v['final_error_m'])}, impedance {_um(z['final_error_m'])}; "
            f"max over the run (the initial error, 1 mm per axis): VPP {_mm(v['max_abs_error_m'])}, impedance {_mm(z['max_abs_error_m'])}",
            f"both below {TRACKING_FRACTION:.0%} of rho_inf ({_um(lim)}) for t >= {f['transient_s']:g} s",
            v["max_abs_error_after_transient_m"] < lim and z["max_abs_error_after_transient_m"] < lim,
        )
    )
    return rows


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def table_rows(summary: dict[str, Any]) -> list[str]:
    """The Markdown rows of the reproduction table, one per claim in ``summary['claims']``."""
    out = []
    for n, r in enumerate(summary["claims"], 1):
        cells = [str(n), r["claim"], r["paper"], r["measured"], r["criterion"], "pass" if r["pass"] else "**FAIL**"]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return out


def reproduction_markdown(s: dict[str, Any]) -> str:
    """REPRODUCTION.md from a summary read back from summary.json."""
    g, st = s["setup"]["gains"], s["setup"]
    perf = st["performance"]
    n_pass = sum(r["pass"] for r in s["claims"])
    base = s["wall_base_rate"]
    bw = ", ".join(f"{LABELS.get(k, k)} {v['peak_force_n']:.1f} N" for k, v in base["controllers"].items())
    p10, p40 = s["pulse_10n"]["invariant_set"], s["pulse_40n"]["invariant_set"]

    def d0(inv: dict[str, Any]) -> str:
        if not inv["exists"]:
            return f"Δ = max|s| = {inv['delta_m_per_s']:.3f} m/s exceeds πk/4 = {3.141592653589793 * g['k'] / 4:.3f}: no invariant set"
        inside = "inside" if inv["inside_d0"] else "outside"
        return (
            f"Δ = max|s| = {inv['delta_m_per_s']:.3f} m/s, ς1 = {inv['varsigma1']:.3f}, ς2 = {inv['varsigma2']:.3f}; "
            f"max|x| = {inv['max_abs_x_axis']:.3f}, {inside} D0"
        )

    lines = [
        "# Reproduction of the paper's Section IV",
        "",
        "Generated by `vpp figures --out docs` from `summary.json` (do not edit by hand).",
        "",
        f"Set-up: robot `{st['robot']}`, pulse axis {st['axis']}, k = {g['k']:g}, ks = {g['ks']:g}, Kv = {g['kv']:g}, "
        f"ρ0 = {perf['rho0']:g}, ρ∞ = {perf['rho_inf']:g}, l = {perf['l']:g}. "
        f"Pulses, the Fig. 6 sweep ({st['n_amplitudes']} amplitudes, {st['amplitude_range_n'][0]:g}-{st['amplitude_range_n'][1]:g} N) "
        f"and the thresholds: {st['control_rate_hz']:g} Hz zero-order-hold control. "
        f"Obstacle (Fig. 7) and free-motion comparisons: **{st['wall_control_rate_hz']:g} Hz control** for all four laws.",
        "",
        f"**{n_pass} of {len(s['claims'])} claims pass.**",
        "",
        "| # | Paper's claim (Section IV) | Paper | Measured here | Pass criterion | Result |",
        "|---|---|---|---|---|---|",
        *table_rows(s),
        "",
        "## Control rate of the obstacle comparison",
        "",
        base["note"] + f" Peak interaction forces at {base['control_rate_hz']:g} Hz, for reference only: {bw}.",
        "",
        f"## k = {s['k2_base_rate']['k']:g} at {s['k2_base_rate']['control_rate_hz']:g} Hz",
        "",
        s["k2_base_rate"]["note"],
        "",
        "## Theorem 1 along the pulse runs (beyond the paper)",
        "",
        "In the robot loop the scalar system (1) holds per axis with d(t) = s(t) (ė = -(α+ks)e - k h(x) + s), "
        "so Δ is taken as max|s| on the pulse axis over the run (see `funnel.png`, `potential.png`).",
        "",
        f"- FE = 10 N: {d0(p10)}.",
        f"- FE = 40 N: {d0(p40)}.",
        "",
        "## Files",
        "",
        "fig4.png-fig7.png as in the paper; funnel.png (x_i(t) against ±1 and ±ς2) and potential.png (V, |h|, D0) are extra. "
        "Each figure's curves are the columns of the CSV of the same name (fig7.csv at 1 ms spacing; "
        "peak forces in the table are from the full-rate runs). All numbers: summary.json.",
        "",
    ]
    return "\n".join(lines)


def readme_section(s: dict[str, Any], prefix: str = "docs/") -> str:
    """The README section of the figure set (figures from ``prefix``, the claims table), from summary.json."""
    st = s["setup"]
    n_pass = sum(r["pass"] for r in s["claims"])
    fast, base = st["wall_control_rate_hz"], st["control_rate_hz"]
    return "\n".join(
        [
            "## Reproducing the paper's simulation results (Section IV)",
            "",
            "One headless command runs every experiment of the paper's Section IV and writes the figures, the CSV behind every curve, "
            "`summary.json` and a reproduction table (under a minute on two cores; `python benchmarks/figures.py` times it):",
            "",
            "```sh",
            "vpp figures --out docs          # add --json for one JSON object; vpp sweep --json for the Fig. 6 sweep alone",
            "```",
            "",
            f"Pulses and the Fig. 6 sweep use {base:g} Hz zero-order-hold control; the obstacle comparison (Fig. 7) runs all four laws at "
            f"{fast:g} Hz, because the paper's stiff impedance (Kd = 450) is discretely unstable at {base:g} Hz on this arm.",
            "",
            "| Fig. 4: FE = 10 N, nominal mode | Fig. 5: FE = 40 N, contact reaction and return |",
            "|---|---|",
            f"| ![Fig. 4]({prefix}fig4.png) | ![Fig. 5]({prefix}fig5.png) |",
            f"| **Fig. 6: apparent stiffness, {st['n_amplitudes']} amplitudes** | **Fig. 7: interaction force, spring obstacle** |",
            f"| ![Fig. 6]({prefix}fig6.png) | ![Fig. 7]({prefix}fig7.png) |",
            "",
            f"Also: [`funnel.png`]({prefix}funnel.png) (x_i(t) against ±1 and Theorem 1's ±ς2) and "
            f"[`potential.png`]({prefix}potential.png) (V, |h| and D0, the paper's Fig. 3).",
            "",
            f"**{n_pass} of {len(s['claims'])} claims reproduce** (generated from [`summary.json`]({prefix}summary.json); "
            f"details and notes in [`REPRODUCTION.md`]({prefix}REPRODUCTION.md)):",
            "",
            "| # | Paper's claim (Section IV) | Paper | Measured here | Pass criterion | Result |",
            "|---|---|---|---|---|---|",
            *table_rows(s),
            "",
        ]
    )


if __name__ == "__main__":
    import json
    import sys

    # python -m vpp.figures_claims docs/summary.json > docs/README_SECTION.md
    with open(sys.argv[1], encoding="utf-8") as f:
        sys.stdout.write(readme_section(json.load(f), *sys.argv[2:]))
