"""``python -m lessons --site OUT [--no-progress]``: the tutorial and the paper's reproduction as a static site.

One folder that works opened from disk (``file://``) or from any static host; nothing it loads leaves it:

* ``index.html``: what the project is, the lessons in order (time and prerequisites read from each text's
  header lines), links to the reproduction, the model and the glossary;
* ``lesson-NN.html``: each lesson's Markdown rendered by the live pages' pipeline (lessons._text.render_html:
  MathML, folded answers as ``<details>``), its figures copied into ``figures/``, and, for a lesson whose page
  runs the arm, a 3D replay of that run (an ``<iframe>`` of ``replays/NAME.html``) with the same run's plots
  as SVG (``plots/``); a link to the live page (the app's ``/lessons/N/``);
* ``reproduction.html`` (docs/REPRODUCTION.md with the figures and replays of Fig. 4, 5 and 7),
  ``model.html`` (docs/model.md), ``glossary.html`` (lessons/GLOSSARY.md).

Every replay is app.page.replay's (viser's client playing the app's own scene, poses from Pinocchio's forward
kinematics of the recorded q, 30 frames per simulated second). Each experiment below is the run a lesson's page
performs at its default settings (or the paper's run a figure shows), made with vpp.
"""

from __future__ import annotations

import contextlib
import html
import io
import math
import re
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import cache, partial
from pathlib import Path
from typing import Any

import numpy as np

from lessons._text import ROOT, STYLE, render_html
from vpp.records import Recording

LIVE_URL = "http://localhost:8080/lessons/{n}/"
"""A lesson's live page when the app runs on this machine with its defaults (``vpp-app``)."""
REPLAY_MB = 3.0
"""Budget of one replay file [MB]."""
SITE_MB = 30.0
"""Budget of the whole site [MB]."""
PLOT_POINTS = 600
"""Points of a curve in an SVG plot (the run's rows thinned evenly)."""
X_CLIP = 3.0
"""x(t) is drawn within ±X_CLIP (as the app clips its error dot and plot)."""


# ---------------------------------------------------------------------- the experiments


@dataclass(frozen=True)
class Plot:
    """One SVG plot of an experiment: its file name, caption and the matplotlib figure's drawing function."""

    name: str
    caption: str
    draw: Callable[[Any], None]  # draws on one Axes


@dataclass(frozen=True)
class Shown:
    """What an experiment shows: the replay's recording and the same run's plots."""

    recording: Recording
    plots: tuple[Plot, ...]


@dataclass(frozen=True)
class Experiment:
    """A run replayed on the site: its file name, title, what it is (one sentence), and how to make it."""

    name: str
    title: str
    caption: str
    make: Callable[[], Shown] = field(repr=False)


@cache
def _robot() -> Any:
    from vpp.robot import load

    return load("paper")


@cache
def _pulse(fe: float) -> Any:
    """The paper's pulse run (0.1 s tanh pulse along x at t = 0.95 s), VPP at 1 kHz."""
    from vpp.experiments import pulse_experiment

    return pulse_experiment(fe, robot=_robot())[1]


def _thin(n: int) -> slice:
    return slice(None, None, max(1, -(-n // PLOT_POINTS)))


def _x_plot(name: str, runs: list[tuple[str, Any]], axes: str = "xyz", note: str = "") -> Plot:
    """x_i(t) = e_i / rho against ±1 (the funnel), clipped at ±X_CLIP."""

    def draw(ax: Any) -> None:
        styles = ("-", "--")
        for k, (label, res) in enumerate(runs):
            sl = _thin(res.t.size)
            for i, a in enumerate("xyz"):
                if a in axes:
                    ax.plot(res.t[sl], np.clip(res.x[sl, i], -X_CLIP, X_CLIP), styles[k % 2], lw=1.3, label=f"x_{a} {label}".strip())
        for y in (-1.0, 1.0):
            ax.axhline(y, color="k", lw=0.8, ls=":")
        ax.set_ylim(-X_CLIP * 1.05, X_CLIP * 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("x = e/ρ")

    return Plot(name, f"The modulated error x(t) = e/ρ against ±1, the funnel (clipped at ±{X_CLIP:g}){note}.", draw)


def _u_plot(name: str, runs: list[tuple[str, Any]], caption: str, log: bool = False) -> Plot:
    """|u(t)| [N m] of two runs (solid, dashed), on a log scale if ``log`` (a law that blows up)."""

    def draw(ax: Any) -> None:
        for k, (label, res) in enumerate(runs):
            sl = _thin(res.t.size)
            u = np.linalg.norm(res.u[sl], axis=1)
            if log:
                ax.semilogy(res.t[sl], np.maximum(u, 1e-3), ("-", "--")[k], lw=1.3, label=label)
            else:
                ax.plot(res.t[sl], u, ("-", "--")[k], lw=1.3, label=label)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|u| [N m] (log scale)" if log else "|u| [N m]")

    return Plot(name, caption, draw)


def _pair(runs: list[tuple[str, Any]], stopped: float | None, title: str) -> Any:
    """The replay of two runs of the paper's arm (its funnel, rho_inf = 1 mm), the second translucent, stopped where it failed."""
    from vpp.records import Recording

    (label, main), (twin_label, twin) = runs
    return Recording(
        "paper",
        main,
        label,
        1e-3,
        twin=twin,
        twin_label=twin_label,
        twin_stopped_at=stopped,
        title=title,
    )


def _fig4() -> Shown:
    from vpp.records import Recording

    res = _pulse(10.0)

    def e_plot(ax: Any) -> None:
        sl = _thin(res.t.size)
        ax.plot(res.t[sl], 1e3 * res.e[sl, 0], lw=1.3, label="e_x")
        ax.plot(res.t[sl], 1e3 * res.rho[sl], "k:", lw=0.9, label="±ρ")
        ax.plot(res.t[sl], -1e3 * res.rho[sl], "k:", lw=0.9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("[mm]")

    return Shown(
        Recording("paper", res, "VPP (proposed)", 1e-3, title="vpp replay: the 10 N pulse (Fig. 4)"),
        (_x_plot("fig4-x.svg", [("", res)]), Plot("fig4-e.svg", "The error e_x and the funnel ±ρ(t) [mm] (measured).", e_plot)),
    )


def _fig5() -> Shown:
    from vpp.controllers import VPPGains
    from vpp.records import Recording

    res = _pulse(40.0)
    ks = VPPGains().ks
    f = np.linalg.norm(res.fc, axis=1)
    peak = int(np.argmax(f))
    off = peak + int(np.argmax(f[peak:] < 0.01 * f[peak]))  # the push has ended: below 1 % of its peak
    t_off, x_off = float(res.t[off]), float(abs(res.x[off, 0]))

    def ln_plot(ax: Any) -> None:
        sl = _thin(res.t.size)
        ax.plot(res.t[sl], np.log(np.maximum(np.abs(res.x[sl, 0]), 1e-6)), lw=1.3, label="ln|x_x| (measured)")
        t = res.t[res.t >= t_off]
        line = math.log(x_off) - ks * (t - t_off)
        keep = line >= -1.0
        ax.plot(t[keep], line[keep], "r--", lw=1.0, label=f"ln|x_x(t_off)| − k_s (t − t_off), k_s = {ks:g} 1/s")
        ax.axhline(0.0, color="k", lw=0.8, ls=":")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("ln|x_x|")

    return Shown(
        Recording("paper", res, "VPP (proposed)", 1e-3, title="vpp replay: the 40 N pulse (Fig. 5)"),
        (
            _x_plot("fig5-x.svg", [("", res)]),
            Plot(
                "fig5-ln.svg",
                f"ln|x_x| after the pulse, and Remark 2's line from t_off = {t_off:.3f} s, when the push has ended "
                "(below 1 % of its peak): the way back to the funnel's edge, ln 1 = 0.",
                ln_plot,
            ),
        ),
    )


def _fig7() -> Shown:
    from vpp.experiments import wall_experiment
    from vpp.laws import law
    from vpp.records import Recording
    from vpp.sampling import control_rate
    from vpp.simulation import SimConfig

    runs = []
    for name in ("vpp", "impedance"):  # at the rates the app runs them (vpp.sampling.control_rate)
        config = SimConfig(control_dt=1.0 / control_rate(name, _robot()))
        runs.append((law(name).label, wall_experiment(name, robot=_robot(), config=config)[1]))
    (main_label, vpp), (twin_label, imp) = runs

    def f_plot(ax: Any) -> None:
        for k, (label, res) in enumerate(runs):
            sl = _thin(res.t.size)
            ax.plot(res.t[sl], np.linalg.norm(res.fc[sl], axis=1), ("-", "--")[k], lw=1.3, label=label)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("|Fc| [N]")

    return Shown(
        Recording(
            "paper",
            vpp,
            main_label,
            1e-3,
            twin=imp,
            twin_label=twin_label,
            title="vpp replay: the spring obstacle (Fig. 7), VPP and the stiff impedance",
        ),
        (
            _x_plot("fig7-x.svg", runs, note="; solid VPP, dashed the stiff impedance"),
            Plot("fig7-f.svg", "The interaction force |Fc| against the spring obstacle (1000 N/m from t = 1 s for 0.5 s) [N].", f_plot),
        ),
    )


def _barrier_run(controller: str, fe: float) -> tuple[Any, float | None]:
    """Lesson 2's run: the paper's pulse at 1 kHz; a law that fails (FunnelViolation, divergence) stops there."""
    from vpp.experiments import paper_pulse
    from vpp.simulation import SimConfig

    return _stepped(SimConfig(), controller, [paper_pulse(fe)])


def _l02() -> Shown:
    from vpp.laws import law

    vpp, _ = _barrier_run("vpp", 40.0)
    ppc, stopped = _barrier_run("ppc", 40.0)
    runs = [(law("vpp").label, vpp), (law("ppc").label, ppc)]
    end = "" if stopped is None else f"; the log barrier stopped at t = {stopped:.3f} s, where its law failed"
    return Shown(
        _pair(runs, stopped, "vpp replay: VPP and the log barrier under the 40 N pulse"),
        (
            _x_plot("l02-x.svg", runs, axes="x", note="; solid VPP, dashed the log barrier" + end),
            _u_plot("l02-u.svg", runs, "The joint torques |u| [N m] of the two laws" + end + "."),
        ),
    )


def _l06() -> Shown:
    from vpp.records import Recording
    from vpp.simulation import run

    robot = _robot()
    res = run(3.0, robot)
    sl = _thin(res.t.size)
    lam = np.array([np.linalg.eigvalsh(robot.Mp(q)) for q in res.q[sl]])

    def mp_plot(ax: Any) -> None:
        for i, name in enumerate(("λ_min", "λ_mid", "λ_max")):
            ax.semilogy(res.t[sl], lam[:, i], lw=1.3, label=name)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("eigenvalues of Mp [kg]")

    return Shown(
        Recording("paper", res, "VPP (proposed)", 1e-3, title="vpp replay: the paper's motion, undisturbed"),
        (
            _x_plot("l06-x.svg", [("", res)]),
            Plot("l06-mp.svg", "The apparent masses: the eigenvalues of Mp(q) along the run (log scale) [kg] (computed).", mp_plot),
        ),
    )


def _l07() -> Shown:
    from vpp.controllers import VPPGains
    from vpp.experiments import paper_pulse
    from vpp.invariant_set import max_disturbance
    from vpp.records import Recording
    from vpp.simulation import SimConfig, run

    g = VPPGains()
    config = SimConfig(control_dt=5e-4, substeps=1, integrator="rk4", continuous=True)  # lesson 7's page
    res = run(3.0, _robot(), "vpp", gains=g, disturbances=[paper_pulse(10.0)], config=config)
    limit = max_disturbance(g.k)

    def s_plot(ax: Any) -> None:
        sl = _thin(res.t.size)
        ax.plot(res.t[sl], np.max(np.abs(res.s[sl]), axis=1), lw=1.3, label="max_i |s_i| (measured)")
        ax.axhline(limit, color="r", ls="--", lw=1.0, label=f"πk/4 = {limit:.3f} m/s")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("[m/s]")

    return Shown(
        Recording("paper", res, "VPP (proposed)", 1e-3, title="vpp replay: the 10 N pulse, lesson 7"),
        (
            _x_plot("l07-x.svg", [("", res)]),
            Plot("l07-s.svg", "The sliding variable: max_i |s_i(t)| against πk/4, Theorem 1's bound on the disturbance of (43).", s_plot),
        ),
    )


def _stepped(config: Any, controller: str = "vpp", disturbances: Any = (), seconds: float = 3.0) -> tuple[Any, float | None]:
    """A law with the paper's gains run for ``seconds`` at ``config``'s control rate; a run that fails (FunnelViolation,
    divergence) stops there: (its run, the time it stopped or None)."""
    from vpp.controllers import VPPGains
    from vpp.errors import VppError
    from vpp.laws import make_controller
    from vpp.records import RunResult
    from vpp.simulation import Simulation

    sim = Simulation(_robot(), make_controller(controller, VPPGains()), disturbances=disturbances, config=config, record=True)
    try:
        sim.step(int(round(seconds / config.control_dt)))
        return RunResult.from_records([*sim.drain(), sim.probe()], wall_s=math.nan), None
    except VppError:
        records = sim.drain()
        return RunResult.from_records(records, wall_s=math.nan), float(records[-1].t)


def _l09() -> Shown:
    from vpp.simulation import SimConfig

    # both with a 0.5 ms plant step (lesson 9 quotes its 500 Hz figures at converged plant steps)
    fast, _ = _stepped(SimConfig(control_dt=1e-3, substeps=2))
    slow, stopped = _stepped(SimConfig(control_dt=2e-3, substeps=4))
    runs = [("VPP at 1 kHz", fast), ("VPP at 500 Hz", slow)]
    end = "" if stopped is None else f"; the 500 Hz run stopped at t = {stopped:.3f} s, where it failed"
    return Shown(
        _pair(runs, stopped, "vpp replay: the same law at 1 kHz and at 500 Hz, no push"),
        (
            _x_plot("l09-x.svg", runs, note="; solid 1 kHz, dashed 500 Hz" + end),
            _u_plot("l09-u.svg", runs, "The joint torques |u| [N m] of the law at the two control rates" + end + ".", log=True),
        ),
    )


EXPERIMENTS = {
    e.name: e
    for e in (
        Experiment(
            "fig4", "Fig. 4: a 10 N pulse", "The paper's 10 N tanh pulse along x at t = 0.95 s (0.1 s): the arm stays in its funnel.", _fig4
        ),
        Experiment(
            "fig5", "Fig. 5: a 40 N pulse", "The paper's 40 N pulse: the arm yields (contact reaction) and returns to its funnel.", _fig5
        ),
        Experiment(
            "fig7",
            "Fig. 7: the spring obstacle",
            "A 1000 N/m spring obstacle across the motion from t = 1 s for 0.5 s: VPP (solid, 1 kHz) and the stiff impedance "
            "(translucent, 2 kHz), side by side as the app's Compare draws them.",
            _fig7,
        ),
        Experiment(
            "l02",
            "VPP and the log barrier under a 40 N pulse",
            "Lesson 2's page at its defaults: the 40 N pulse at 1 kHz, VPP (solid) and the log-barrier version of the law (translucent).",
            _l02,
        ),
        Experiment("l06", "The paper's motion", "The paper's 3 s quintic without a disturbance: the poses along which Mp is read.", _l06),
        Experiment(
            "l09",
            "The paper's gains at 1 kHz and at 500 Hz",
            "No push: the same law and gains sampled at 1 kHz (solid) and at 500 Hz (translucent), below the critical rate lesson 9 "
            "computes; the slow loop shakes the arm out of its funnel by itself.",
            _l09,
        ),
        Experiment(
            "l07",
            "A 10 N pulse, 2 kHz RK4",
            "Lesson 7's page at its defaults: the 10 N pulse, 2 kHz control with an RK4 plant step (its energy plots need them).",
            _l07,
        ),
    )
}
"""Every replayed run, by file name."""

LESSON_REPLAYS: dict[int, tuple[str, ...]] = {
    1: ("fig4", "fig5"),
    2: ("l02",),
    5: ("fig5",),
    6: ("l06",),
    7: ("l07",),
    8: ("fig7",),
    9: ("l09",),
}
"""The replays of each lesson whose page runs the arm (lessons 3 and 4 study the scalar system: no arm)."""
REPRODUCTION_REPLAYS = ("fig4", "fig5", "fig7")


# ---------------------------------------------------------------------- reading the texts


@dataclass(frozen=True)
class LessonText:
    """A lesson's text and what the index shows of it (read from its header lines, robust to edits)."""

    number: int
    markdown: str
    title: str
    summary: str  # the italic header line, without its stars
    minutes: int | None
    prerequisites: str  # Markdown of the "**Prerequisites.**" paragraph, without its label ("" if none)


def lesson_text(number: int, markdown: str) -> LessonText:
    """Title: the first '# ' line; summary: the first line in single stars after it; time: 'About N minutes' in it;
    prerequisites: the paragraph that starts with '**Prerequisites.**'."""
    lines = markdown.splitlines()
    title = next((ln[2:].strip() for ln in lines if ln.startswith("# ")), f"Lesson {number}")
    title = re.sub(r"^Lesson\s+\d+\s*[—–-]\s*", "", title)
    summary = next((ln.strip()[1:-1] for ln in lines if re.fullmatch(r"\s*\*[^*].*[^*]\*\s*", ln)), "")
    m = re.search(r"About\s+(\d+)\s+minutes", summary)
    pre = ""
    for para in re.split(r"\n\s*\n", markdown):
        p = para.strip()
        if p.startswith("**Prerequisites"):
            pre = re.sub(r"^\*\*Prerequisites\.?\*\*\.?\s*", "", p)
            break
    return LessonText(number, markdown, title, summary, int(m.group(1)) if m else None, pre)


def _fragment(markdown: str) -> str:
    """Markdown as an HTML fragment through the live pages' pipeline (without its style and wrapper)."""
    out = render_html(markdown)
    out = out[len(STYLE) :] if out.startswith(STYLE) else out
    return re.sub(r'^<div class="lesson">|</div>$', "", out.strip())


def _inline(markdown: str) -> str:
    """One paragraph of Markdown as inline HTML (its <p> dropped)."""
    return re.sub(r"^<p>|</p>$", "", _fragment(markdown).strip())


# ---------------------------------------------------------------------- links and figures

MD_LINK = re.compile(r"(!?)\[((?:[^\]\\]|\\.)*)\]\(([^)\s]+)\)")


class Links:
    """Rewrites a text's relative links for the site: texts to their pages, images copied into figures/, data files
    into files/, anything else not in the site dropped (its words kept)."""

    def __init__(self, out: Path, pages: dict[Path, str]) -> None:
        self.out = out
        self.pages = pages  # source file (resolved) -> its page

    def __call__(self, markdown: str, base: Path) -> str:
        def sub(m: re.Match[str]) -> str:
            bang, text, target = m.groups()
            if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                return m.group(0)
            path_part, _, anchor = target.partition("#")
            src = (base / path_part).resolve()
            if bang:
                return f"![{text}]({self.copy(src, 'figures')})" if src.is_file() else text
            if src in self.pages:
                return f"[{text}]({self.pages[src]}{'#' + anchor if anchor else ''})"
            if src.is_file() and src.suffix in (".csv", ".json", ".png", ".svg") and ROOT in src.parents:
                return f"[{text}]({self.copy(src, 'files')})"
            return text

        return MD_LINK.sub(sub, markdown)

    def copy(self, src: Path, folder: str) -> str:
        (self.out / folder).mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, self.out / folder / src.name)
        return f"{folder}/{src.name}"


# ---------------------------------------------------------------------- pages

CSS = """
:root{--fg:#1c1e21;--muted:#5b6270;--line:#d8dde5;--accent:#1f5eea;--bg:#fff;--tint:#f4f7ff}
*{box-sizing:border-box}
body{margin:0;font:16px/1.55 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;color:var(--fg);background:var(--bg)}
header{border-bottom:1px solid var(--line);background:#f7f8fa}
header nav{max-width:60rem;margin:0 auto;padding:.6rem 1rem;display:flex;flex-wrap:wrap;gap:.2rem 1.1rem}
header a{color:var(--fg);text-decoration:none;font-weight:500}header a.home{font-weight:700}
main{max-width:60rem;margin:0 auto;padding:.5rem 1rem 3rem}
a{color:var(--accent)}
h1{font-size:1.9rem;line-height:1.25;margin:1.2rem 0 .6rem}h2{margin-top:2rem}
.live{border:1px solid var(--line);border-left:4px solid var(--accent);background:var(--tint);padding:.5rem .9rem;margin:1rem 0}
.live{font-size:.93rem}
.replay{border:1px solid var(--line);border-radius:6px;padding:.6rem .9rem 1rem;margin:1.5rem 0;background:#fbfbfc}
.replay h3{margin:.3rem 0}
.replay iframe{width:100%;aspect-ratio:16/10;max-height:75vh;border:1px solid var(--line);border-radius:4px;background:#fff}
.replay .plots{display:grid;grid-template-columns:repeat(auto-fit,minmax(18rem,1fr));gap:.6rem}
figure{margin:.6rem 0}figure img{width:100%;height:auto}figcaption{font-size:.88rem;color:var(--muted)}
.small{font-size:.88rem;color:var(--muted)}
table{border-collapse:collapse;display:block;overflow-x:auto;max-width:100%}
td,th{border:1px solid var(--line);padding:3px 7px;vertical-align:top}
.lesson{font-size:1rem}
.lesson img{max-width:100%}
pre{overflow-x:auto;background:#f5f6f8;padding:.5rem}
ol.lessons li{margin:.5rem 0}
.pager{display:flex;justify-content:space-between;margin-top:2.5rem;border-top:1px solid var(--line);padding-top:.8rem}
math[display=block]{overflow-x:auto;max-width:100%}
@media (max-width:40rem){.replay{padding:.5rem}.replay iframe{aspect-ratio:1/1}main{padding:.5rem .7rem 2rem}}
"""


def _page(title: str, body: str, nav: list[tuple[str, str]]) -> str:
    links = " ".join(f'<a href="{href}"{" class=home" if i == 0 else ""}>{html.escape(text)}</a>' for i, (href, text) in enumerate(nav))
    return (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<title>{html.escape(title)}</title><link rel="stylesheet" href="style.css"></head>\n'
        f"<body><header><nav>{links}</nav></header>\n<main>\n{body}\n</main></body></html>\n"
    )


def _replay_block(e: Experiment, shown: Shown) -> str:
    figs = "".join(
        f'<figure><img src="plots/{p.name}" alt="{html.escape(p.caption)}"><figcaption>{html.escape(p.caption)}</figcaption></figure>'
        for p in shown.plots
    )
    return (
        f'<section class="replay" id="replay-{e.name}"><h3>Replay: {html.escape(e.title)}</h3>'
        f'<p class="small">{html.escape(e.caption)} Recorded from the simulation (poses: the forward kinematics of the recorded q), '
        "30 frames per simulated second; drag to turn the view, the bar below plays, pauses and scrubs. "
        f'<a href="replays/{e.name}.html">Open it on its own</a>.</p>'
        f'<iframe src="replays/{e.name}.html" title="{html.escape(e.title)}" loading="lazy"></iframe>'
        f'<div class="plots">{figs}</div></section>'
    )


def _live_note(n: int) -> str:
    url = LIVE_URL.format(n=n)
    return (
        f'<aside class="live">Live version, with its sliders and experiments: <a href="{url}">{url}</a>, once the app runs on '
        "this machine: <code>python3 -m pip install -e .</code> then <code>vpp-app</code> in the repository "
        f"(or this lesson alone: <code>python -m lessons {n}</code>, on port 8080).</aside>"
    )


def _insert_replays(body: str, blocks: str) -> str:
    """The replays at the end of the section about the live experiment (before the next h2), else before the exercises,
    else at the end."""
    heads = list(re.finditer(r"<h2[^>]*>(.*?)</h2>", body, re.S))
    for k, h in enumerate(heads):
        if "experiment" in h.group(1).lower():
            at = heads[k + 1].start() if k + 1 < len(heads) else len(body)
            return body[:at] + blocks + body[at:]
    for h in heads:
        if "exercise" in h.group(1).lower():
            return body[: h.start()] + blocks + body[h.start() :]
    return body + blocks


def _svg(plot: Plot) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with plt.rc_context({"svg.fonttype": "none", "font.size": 9, "svg.hashsalt": "vpp"}):
        fig, ax = plt.subplots(figsize=(5.4, 2.7), layout="constrained")
        plot.draw(ax)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
        buf = io.BytesIO()
        fig.savefig(buf, format="svg", metadata={"Date": None})
        plt.close(fig)
    return buf.getvalue()


# ---------------------------------------------------------------------- the build


@dataclass
class Built:
    """What a build wrote: the folder, its size, each replay's size [bytes], and how long it took [s]."""

    out: Path
    total_bytes: int = 0
    replay_bytes: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    pages: list[str] = field(default_factory=list)

    def report(self) -> str:
        largest = max(self.replay_bytes.values(), default=0)
        replays = ", ".join(f"{k} {v / 1e6:.2f}" for k, v in self.replay_bytes.items())
        return (
            f"site: {self.out} ({len(self.pages)} pages, {self.total_bytes / 1e6:.1f} MB of {SITE_MB:g}); "
            f"replays [MB]: {replays} (largest {largest / 1e6:.2f} of {REPLAY_MB:g}); built in {self.seconds:.1f} s"
        )


def _progress(items: list[Any], enabled: bool) -> Iterator[Any]:
    from tqdm import tqdm

    bar = tqdm(items, desc="site", unit="step", disable=not enabled, file=sys.stderr)
    for item in bar:
        bar.set_postfix_str(str(item[0]))
        yield item


def build(out: Path, progress: bool = True) -> Built:
    """Write the site into ``out`` (created; files of a previous build are replaced) and return what it wrote."""
    from lessons import LESSONS, load
    from lessons._page import markdown_text
    from viewer.replay import replay_html

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for sub in ("replays", "plots", "figures", "files"):
        shutil.rmtree(out / sub, ignore_errors=True)
        (out / sub).mkdir()
    built = Built(out)
    texts = {n: lesson_text(n, markdown_text(load(n))) for n, _ in LESSONS}
    lesson_dir, docs = ROOT / "lessons", ROOT / "docs"
    pages: dict[Path, str] = {(lesson_dir / load(n).MARKDOWN).resolve(): f"lesson-{n:02d}.html" for n in texts}
    pages |= {
        (docs / "REPRODUCTION.md").resolve(): "reproduction.html",
        (docs / "model.md").resolve(): "model.html",
        (lesson_dir / "GLOSSARY.md").resolve(): "glossary.html",
        (ROOT / "README.md").resolve(): "index.html",
        (lesson_dir / "README.md").resolve(): "index.html",
    }
    links = Links(out, pages)
    nav = [("index.html", "vpp"), *((f"lesson-{n:02d}.html", f"{n}") for n in texts)]
    nav += [("reproduction.html", "Reproduction"), ("model.html", "Model"), ("glossary.html", "Glossary")]

    shown: dict[str, Shown] = {}
    blocks: dict[str, str] = {}

    def experiment(name: str) -> None:
        e = EXPERIMENTS[name]
        s = shown[name] = e.make()
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its server's banner whatever its verbose says
            data = replay_html(s.recording).encode("utf-8")
        (out / "replays" / f"{name}.html").write_bytes(data)
        built.replay_bytes[name] = len(data)
        for p in s.plots:
            (out / "plots" / p.name).write_bytes(_svg(p))
        blocks[name] = _replay_block(e, s)

    def lesson_page(n: int) -> None:
        t = texts[n]
        body = _fragment(links(t.markdown, lesson_dir))
        replays = "".join(blocks[name] for name in LESSON_REPLAYS.get(n, ()))
        if replays:
            body = _insert_replays(body, '<h2 id="replays">The live experiment, replayed</h2>' + replays)
        prev = f'<a href="lesson-{n - 1:02d}.html">← Lesson {n - 1}</a>' if n - 1 in texts else '<a href="index.html">← Index</a>'
        nxt = (
            f'<a href="lesson-{n + 1:02d}.html">Lesson {n + 1} →</a>'
            if n + 1 in texts
            else '<a href="reproduction.html">Reproduction →</a>'
        )
        page = _page(
            f"Lesson {n}: {t.title} — vpp", f'{_live_note(n)}<div class="lesson">{body}</div><nav class="pager">{prev}{nxt}</nav>', nav
        )
        _write(f"lesson-{n:02d}.html", page)

    def reproduction() -> None:
        md = (docs / "REPRODUCTION.md").read_text(encoding="utf-8")
        body = _fragment(links(md, docs))
        figures = (
            ("fig4", "Fig. 4: the 10 N pulse"),
            ("fig5", "Fig. 5: the 40 N pulse"),
            ("fig6", "Fig. 6: apparent stiffness"),
            ("fig7", "Fig. 7: the spring obstacle"),
            ("funnel", "x_i(t) against ±1 and ±ς2"),
            ("potential", "V, |h| and D0"),
        )
        parts = ['<h2 id="figures">The figures, and replays of the runs</h2>']
        for name, caption in figures:
            if (docs / f"{name}.png").is_file():
                src = links.copy(docs / f"{name}.png", "figures")
                parts.append(
                    f'<figure><img src="{src}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}</figcaption></figure>'
                )
            if name in blocks:
                parts.append(blocks[name])
        at = body.find("<h2")  # after the claim table, before the first section
        at = len(body) if at < 0 else at
        body = body[:at] + "".join(parts) + body[at:]
        note = (
            '<aside class="live">Every number here is read from the runs of <code>vpp figures --out docs</code>; the live app '
            '(<code>vpp-app</code>, then <a href="http://localhost:8080/">http://localhost:8080/</a>) runs Fig. 4, 5 and 7 '
            "from its scenario menu.</aside>"
        )
        _write("reproduction.html", _page("Reproduction of the paper's Section IV — vpp", note + f'<div class="lesson">{body}</div>', nav))

    def plain(name: str, src: Path, title: str) -> None:
        body = _fragment(links(src.read_text(encoding="utf-8"), src.parent))
        _write(name, _page(f"{title} — vpp", f'<div class="lesson">{body}</div>', nav))

    def index() -> None:
        readme = (ROOT / "README.md").read_text(encoding="utf-8")
        m = re.search(r"^# (.+?)\n(.*?)(?=^## )", readme, re.S | re.M)
        head, intro = (m.group(1), m.group(2)) if m else ("vpp", "")
        rows = []
        for n, t in texts.items():
            when = f"about {t.minutes} min" if t.minutes else ""
            pre = (
                f"<br><span class=small><b>Prerequisites.</b> {_inline(links(t.prerequisites, lesson_dir))}</span>"
                if t.prerequisites
                else ""
            )
            replay = " · 3D replay" if n in LESSON_REPLAYS else ""
            rows.append(
                f'<li><a href="lesson-{n:02d}.html"><b>{html.escape(t.title)}</b></a> <span class=small>({when}{replay})</span>'
                f"<br>{_inline(t.summary)}{pre}</li>"
            )
        total = sum(t.minutes or 0 for t in texts.values())
        body = (
            f"<h1>{html.escape(head)}</h1>{_fragment(links(intro, ROOT))}"
            '<aside class="live">This site is the tutorial and the reproduction without a server: the texts, their figures, and 3D '
            "replays of the runs, recorded from the simulation. The live demonstrator (every slider, pushes, the comparison, "
            "the lesson pages) runs on your machine: <code>python3 -m pip install -e .</code> then <code>vpp-app</code>, and open "
            '<a href="http://localhost:8080/">http://localhost:8080/</a>.</aside>'
            f"<h2>The lessons, in order</h2><p class=small>{len(texts)} lessons, about {total} minutes in all.</p>"
            f'<ol class="lessons">{"".join(rows)}</ol>'
            "<h2>Reference</h2><ul>"
            '<li><a href="reproduction.html">Reproduction of the paper\'s Section IV</a>: the claim table, the figures, '
            "replays of Fig. 4, 5 and 7</li>"
            '<li><a href="model.html">The model</a>: the control law, the arm and the experiments, in the paper\'s equation numbers</li>'
            '<li><a href="glossary.html">Glossary</a>: terms, symbols, units and their names in the code</li></ul>'
        )
        _write("index.html", _page(f"{head}", body, nav))

    def _write(name: str, page: str) -> None:
        (out / name).write_text(page, encoding="utf-8")
        built.pages.append(name)

    steps: list[tuple[str, Callable[[], None]]] = [(name, partial(experiment, name)) for name in EXPERIMENTS]
    steps += [(f"lesson {n}", partial(lesson_page, n)) for n in texts]
    steps += [("reproduction", reproduction), ("model", partial(plain, "model.html", docs / "model.md", "The model"))]
    steps += [("glossary", partial(plain, "glossary.html", lesson_dir / "GLOSSARY.md", "Glossary")), ("index", index)]
    (out / "style.css").write_text(CSS, encoding="utf-8")
    for _, step in _progress(steps, progress):
        step()
    built.total_bytes = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    built.seconds = time.perf_counter() - t0
    return built


def main(out: str, progress: bool = True) -> int:
    """The CLI: build, print what was written; 1 if a budget is exceeded."""
    built = build(Path(out), progress)
    print(built.report())
    over = [k for k, v in built.replay_bytes.items() if v > REPLAY_MB * 1e6]
    if over or built.total_bytes > SITE_MB * 1e6:
        print(f"over budget: {', '.join(over) or 'the whole site'}", file=sys.stderr)
        return 1
    print(f"open {Path(out).resolve() / 'index.html'} in a browser")
    return 0
