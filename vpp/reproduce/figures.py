"""``vpp figures``: run Section IV, then write the CSVs, summary.json, the figures and REPRODUCTION.md.

The claims and the report are computed from summary.json as written (read back
and decoded into a :class:`Summary`), never from numbers held only in memory.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

from vpp.controllers import STIFF
from vpp.invariant_set import max_disturbance
from vpp.reproduce import progress
from vpp.reproduce.claims import claims
from vpp.reproduce.jobs import FigureOptions, section_iv_jobs
from vpp.reproduce.measure import measure
from vpp.reproduce.report import reproduction_markdown
from vpp.reproduce.summary import Summary
from vpp.reproduce.tables import tables
from vpp.tables import Table, write_csv
from vpp.transformation import H_M

FILES = (
    "fig4.png",
    "fig5.png",
    "fig6.png",
    "fig7.png",
    "funnel.png",
    "potential.png",
    "fig4.csv",
    "fig5.csv",
    "fig6.csv",
    "fig7.csv",
    "funnel.csv",
    "potential.csv",
    "summary.json",
    "REPRODUCTION.md",
)
PLOTS = 6


def make_figures(out: str | Path, options: FigureOptions | None = None, show_progress: bool = False) -> Summary:
    """Run the Section IV set and write :data:`FILES` into ``out``; returns the summary as stored (with claims)."""
    o = options if options is not None else FigureOptions()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs, notes, _ = section_iv_jobs(o)
    with progress.bar(len(jobs) + PLOTS + 3, "vpp figures", show_progress) as bar:
        measured, raw = measure(o, progress.on_done(bar, notes))
        tabs = tables(measured, raw)
        for name, tab in tabs.items():
            write_csv(out / f"{name}.csv", tab)
        bar.update(1)
        s = dataclasses.replace(measured, claims=claims(measured))
        s = dataclasses.replace(s, total_wall_s=time.perf_counter() - t0)
        path = out / "summary.json"
        path.write_text(json.dumps(s.to_json(), indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
        bar.update(1)
        stored = Summary.from_json(json.loads(path.read_text(encoding="utf-8")))
        _plots(out, stored, tabs, bar.update)
        (out / "REPRODUCTION.md").write_text(reproduction_markdown(stored), encoding="utf-8")
        bar.update(1)
    return stored


def _plots(out: Path, s: Summary, tabs: dict[str, Table], step: Callable[[int], object]) -> None:
    from vpp.reproduce import plots as fp  # matplotlib only when figures are drawn

    g, axis = s.setup.gains, s.setup.axis
    rate = f"{s.setup.control_rate_hz:g} Hz ZOH control"
    gains = f"k={g.k:g}, ks={g.ks:g}, Kv={g.kv:g}"
    p10, p40 = s.pulse_10n.d0, s.pulse_40n.d0
    fp.save(fp.errors_figure("fig4", tabs["fig4"], f"Fig. 4: FE = 10 N pulse, nominal mode (VPP, {gains}, {rate})", axis), out / "fig4.png")
    step(1)
    back = s.pulse_40n.back_to_nominal_s
    back_txt = f"back to nominal {back:.2f} s after the pulse" if back is not None else "never back to nominal"
    title5 = f"Fig. 5: FE = 40 N pulse, contact reaction; {back_txt} ({rate})"
    fp.save(fp.errors_figure("fig5", tabs["fig5"], title5, axis), out / "fig5.png")
    step(1)
    fig6_title = f"Fig. 6: apparent stiffness over {s.setup.n_amplitudes} pulse amplitudes ({gains}, {rate})"
    fp.save(fp.stiffness_figure(tabs["fig6"], s.threshold.threshold_n, s.paper.threshold_n, fig6_title), out / "fig6.png")
    step(1)
    title7 = (
        f"Fig. 7: spring obstacle (1000 N/m, 1.0-1.5 s), all four laws at {s.wall.control_rate_hz:g} Hz control\n"
        f"(the stiff impedance Kd = {STIFF.kd:g} is discretely unstable at {s.setup.control_rate_hz:g} Hz ZOH on this arm)"
    )
    fp.save(fp.wall_figure(tabs["fig7"], title7, 1.0, 0.5), out / "fig7.png")
    step(1)
    s2 = {"10n": p10.varsigma2, "40n": p40.varsigma2}
    deltas = {"10n": p10.delta_m_per_s, "40n": p40.delta_m_per_s}
    title_f = f"Modulated errors against the funnel and Theorem 1's $D_0$ ({gains}, {rate})"
    fp.save(fp.funnel_figure(tabs["funnel"], s2, deltas, max_disturbance(g.k), title_f), out / "funnel.png")
    step(1)
    title_p = rf"Fig. 3 of the paper: $k$ = {g.k:g}, $\Delta$ = max$|s_x|$ of the 10 N run = {p10.delta_m_per_s:.3f} m/s"
    fp.save(
        fp.potential_figure(tabs["potential"], p10.delta_m_per_s / g.k, p10.varsigma1, p10.varsigma2, H_M, title_p), out / "potential.png"
    )
    step(1)
