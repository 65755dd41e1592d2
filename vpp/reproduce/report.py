"""REPRODUCTION.md and the README section, rendered from a :class:`Summary` read back from summary.json.

Nothing here measures anything: every number is formatted from the summary
(or derived from its numbers by the formula named next to it).

``python -m vpp.reproduce docs/summary.json [--readme README.md]`` (:func:`main`) writes
docs/README_SECTION.md next to the summary and, with ``--readme``, replaces the
README's block between the ``figures:start`` / ``figures:end`` markers by it.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from vpp.columns import RHO
from vpp.invariant_set import max_disturbance
from vpp.pulse_metrics import InvariantSetCheck
from vpp.reproduce.claims import LABELS
from vpp.reproduce.summary import Summary
from vpp.theorem2 import invariance_force_level

HEADER = ["| # | Paper's claim (Section IV) | Paper | Measured here | Pass criterion | Result |", "|---|---|---|---|---|---|"]
START, END = "<!-- figures:start", "<!-- figures:end -->"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def table_rows(s: Summary) -> list[str]:
    """The Markdown rows of the reproduction table, one per claim of ``s``."""
    out = []
    for n, r in enumerate(s.claims or (), 1):
        cells = [str(n), r.claim, r.paper, r.measured, r.criterion, "pass" if r.passed else "**FAIL**"]
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return out


def _passed(s: Summary) -> tuple[int, int]:
    rows = s.claims or ()
    return sum(r.passed for r in rows), len(rows)


def _d0(inv: InvariantSetCheck, k: float) -> str:
    if not inv.exists:
        return f"Δ = max|s| = {inv.delta_m_per_s:.3f} m/s exceeds πk/4 = {max_disturbance(k):.3f} m/s: no invariant set"
    inside = "inside" if inv.inside_d0 else "outside"
    return (
        f"Δ = max|s| = {inv.delta_m_per_s:.3f} m/s, ς1 = {inv.varsigma1:.3f}, ς2 = {inv.varsigma2:.3f}; "
        f"max|x| = {inv.max_abs_x_axis:.3f}, {inside} D0"
    )


def force_levels(s: Summary) -> list[str]:
    """The section on Theorem 2's force level: what is proven, estimated and measured, and the a-posteriori check."""
    t, g = s.theorem1, s.setup.gains
    a = t.a_posteriori
    ratio = math.sqrt(t.mp_lambda_max_kg / t.mp_lambda_min_kg)
    limit = max_disturbance(g.k)
    bound0 = ratio * t.s0_norm_m_per_s
    rate = g.kv / (2 * t.mp_lambda_max_kg)
    if bound0 > limit:
        transient = (
            f"From rest with the task's initial error, (40)'s transient term √(λM/λm)‖s(0)‖ = {bound0:.3f} m/s starts above "
            f"πk/4 = {limit:.3f} m/s and falls below it after {math.log(bound0 / limit) / rate:.3f} s "
            f"(rate kv/(2λM) = {rate:.2f} 1/s), so (42) alone does not cover the first instants; the a-posteriori check does. "
            "Hypotheses of this level: H1, the bound holds from then on; H2, x_i lies in D0 (|x_i| ≤ ς2 = 1/2 at Δ = πk/4) "
            "at that instant (read from the run by the a-posteriori check)."
        )
    else:
        transient = f"(40)'s transient term √(λM/λm)‖s(0)‖ = {bound0:.3f} m/s is below πk/4 = {limit:.3f} m/s from the start."
    level = "no pulse" if a.level_n is None else f"pulses up to {a.level_n:.2f} N (the boundary by bisection, {a.level_runs} runs)"
    n_cert = sum(a.sweep_certified)
    return [
        "## Theorem 2's force level: proven, estimated, measured",
        "",
        f"- **Proven** (from (41)): ‖s‖ ≤ √(λM/λm)·2‖Fc‖/kv keeps every |s_i| ≤ πk/4, Theorem 1's condition on each row of (43), "
        f"for ‖Fc‖ ≤ kv·πk/(8√(λM/λm)). With λ(Mp) in [{t.mp_lambda_min_kg:.3f}, {t.mp_lambda_max_kg:.3f}] kg along the task "
        f"(√(λM/λm) = {ratio:.2f}): **{t.proven_n:.2f} N** (k = {s.threshold_k2.k:g} m/s: {t.proven_k2_n:.2f} N). {transient}",
        f"- **Proven, without the factor 2** (invariance of the sublevel set {{L ≤ λM (‖Fc‖/kv)²/2}}: (37) kept whole instead of "
        f"split as in (38)): ‖s‖ ≤ √(λM/λm)·‖Fc‖/kv, so **{invariance_force_level(g, t.mp_lambda_min_kg, t.mp_lambda_max_kg):.2f} N**, "
        "under the same hypotheses H1 and H2 (lesson 7 derives both).",
        f"- **Estimated** (the paper's steady-state reading ‖s‖ ∼ ‖Fc‖/kv put into πk/4): Kv·πk/4 = **{t.estimate_n:.2f} N** "
        f"(k = {s.threshold_k2.k:g} m/s: {t.estimate_k2_n:.2f} N). An approximation, not a bound: "
        "nothing guarantees that it lies below the threshold. It is the right figure for a sustained force (s settles at "
        "-Fc/Kv): a push held 1 s leaves the funnel at about that level (`vpp threshold --duration 1`, lesson 7).",
        f"- **Measured** (bisection on the amplitude of the paper's 0.1 s tanh pulse, which its transient helps): "
        f"**{s.threshold.threshold_n:.2f} N** at {s.threshold.control_rate_hz:g} Hz, "
        f"{s.threshold_fast.threshold_n:.2f} N at {s.threshold_fast.control_rate_hz:g} Hz "
        f"(k = {s.threshold_k2.k:g} m/s: {s.threshold_k2.threshold_n:.2f} N).",
        f"- **A-posteriori check** ({a.rule}): it certifies {level}; {n_cert} of {len(a.sweep_certified)} sweep runs are certified; "
        f"{a.certified_runs_nominal} of {a.certified_runs} certified runs (sweep, the two pulses, the bisection) are nominal, "
        "as Theorem 1 says they must be.",
        "",
    ]


def reproduction_markdown(s: Summary) -> str:
    """REPRODUCTION.md."""
    st = s.setup
    g, perf = st.gains, st.performance
    n_pass, n = _passed(s)
    base = s.wall_base_rate
    bw = ", ".join(f"{LABELS.get(k, k)} {v.peak_force_n:.1f} N" for k, v in base.controllers.items())
    lines = [
        "# Reproduction of the paper's Section IV",
        "",
        "Generated by `vpp figures --out docs` from `summary.json` (do not edit by hand). "
        "The set-up of every run is described in [`model.md`](model.md) §3.",
        "",
        f"Set-up: robot `{st.robot}`, pulse axis {st.axis}, k = {g.k:g} m/s, ks = {g.ks:g} 1/s, Kv = {g.kv:g} N s/m, "
        f"ρ0 = {RHO.text(perf.rho0)}, ρ∞ = {RHO.text(perf.rho_inf)}, l = {perf.l:g} 1/s. "
        f"Pulses, the Fig. 6 sweep ({st.n_amplitudes} amplitudes, {st.amplitude_range_n[0]:g}-{st.amplitude_range_n[1]:g} N) "
        f"and the thresholds: {st.control_rate_hz:g} Hz zero-order-hold control. "
        f"Obstacle (Fig. 7) and free-motion comparisons: **{st.wall_control_rate_hz:g} Hz control** for all four laws.",
        "",
        f"**{n_pass} of {n} claims pass.**",
        "",
        *HEADER,
        *table_rows(s),
        "",
        *force_levels(s),
        "## Control rate of the obstacle comparison",
        "",
        f"{base.note} Peak interaction forces at {base.control_rate_hz:g} Hz, for reference only: {bw}.",
        "",
        f"## k = {s.k2_base_rate.k:g} m/s at {s.k2_base_rate.control_rate_hz:g} Hz",
        "",
        s.k2_base_rate.note,
        "",
        "## Theorem 1 along the pulse runs (beyond the paper)",
        "",
        "In the robot loop the scalar system (1) holds per axis with d(t) = s(t) (ė = -(α+ks)e - k h(x) + s), "
        "so Δ is taken as max|s| on the pulse axis over the run (see `funnel.png`, `potential.png`).",
        "",
        f"- FE = 10 N: {_d0(s.pulse_10n.d0, g.k)}.",
        f"- FE = 40 N: {_d0(s.pulse_40n.d0, g.k)}.",
        "",
        "## Files",
        "",
        "fig4.png-fig7.png as in the paper; funnel.png (x_i(t) against ±1 and ±ς2) and potential.png (V, |h|, D0) are extra. "
        "Each figure's curves are the columns of the CSV of the same name (fig7.csv at 1 ms spacing; "
        "peak forces in the table are from the full-rate runs). All numbers: summary.json.",
        "",
    ]
    return "\n".join(lines)


def readme_section(s: Summary, prefix: str = "docs/") -> str:
    """The README's short section of the figure set: the command, the four figures and the claims' verdict; the claim
    table itself, with its pass criteria and the force levels, is REPRODUCTION.md's."""
    n_pass, n = _passed(s)
    st = s.setup
    return "\n".join(
        [
            "## The paper's Section IV, reproduced",
            "",
            "| Fig. 4: FE = 10 N, nominal mode | Fig. 5: FE = 40 N, contact reaction and return |",
            "|---|---|",
            f"| ![Fig. 4]({prefix}fig4.png) | ![Fig. 5]({prefix}fig5.png) |",
            f"| **Fig. 6: apparent stiffness, {st.n_amplitudes} amplitudes** | **Fig. 7: interaction force, spring obstacle** |",
            f"| ![Fig. 6]({prefix}fig6.png) | ![Fig. 7]({prefix}fig7.png) |",
            "",
            f"**{n_pass} of {n} claims of the paper reproduce** under `vpp figures --out docs` (generated from "
            f"[`summary.json`]({prefix}summary.json)): each claim, the number measured here, its pass criterion, and Theorem 2's "
            f"force level proven, estimated and measured, in [`REPRODUCTION.md`]({prefix}REPRODUCTION.md).",
        ]
    )


def load_summary(path: str | Path) -> Summary:
    return Summary.from_json(json.loads(Path(path).read_text(encoding="utf-8")))


def splice_readme(readme: str, section: str) -> str:
    """``readme`` with the block between the figures markers replaced by ``section``."""
    start = readme.index(START)
    body = readme.index("\n", start) + 1
    end = readme.index(END)
    return readme[:body] + section.strip() + "\n" + readme[end:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vpp.reproduce", description="render README_SECTION.md from summary.json")
    ap.add_argument("summary")
    ap.add_argument("--readme", default=None, help="also replace this README's generated block")
    a = ap.parse_args(argv)
    section = readme_section(load_summary(a.summary))
    (Path(a.summary).parent / "README_SECTION.md").write_text(section + "\n", encoding="utf-8")
    if a.readme:
        readme = Path(a.readme)
        readme.write_text(splice_readme(readme.read_text(encoding="utf-8"), section), encoding="utf-8")
    return 0
