"""What the page says in words: each scenario's caption and result quote the run's own numbers (read here off the
same run's recording), and every refusal the control panel can give speaks the page's symbols and units (ρ∞ and ρ0
in mm, as the sliders show them; never a code name such as ``rho_inf`` or a value in metres).

No browser and no server: the panel is built on a stand-in for viser's GUI that records what it is given.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import pytest

from app.live.scenarios import RAMP, caption
from app.live.session import Session
from app.page.panel import FUNNEL_SLIDERS, GAIN_SLIDERS, Panel
from app.page.words import notice
from vpp.experiments import paper_obstacle, paper_pulse
from vpp.robot import load
from vpp.scenarios import PULSE_N

CODE_NAMES = re.compile(r"rho_inf|rho0|\brho\b|varsigma|\bDelta\b|\bkv\b|\blam_[mM]\b|\w=\S|[A-Z][a-z]+[A-Z][a-z]+Error|Violation\b")
"""What a notice must not show: the code's names, ``name=value``, exception class names."""
NUMBER = re.compile(r"[−-]?\d+(?:\.\d+)?")


def _numbers(text: str) -> set[float]:
    return {float(n.replace("−", "-")) for n in NUMBER.findall(text.replace("×", " "))}


def run_to_end(s: Session, name: str) -> None:
    s.run_scenario(name)
    for _ in range(200):
        s.advance(0.1)
        if not s.playing:
            return
    raise AssertionError(f"{name} did not end")


@pytest.mark.parametrize("name", ["fig4", "fig5", "fig7", "ramp"])
def test_a_caption_quotes_only_the_scenarios_own_settings(name: str) -> None:
    """A caption is read before the run: the numbers it quotes are the experiment's settings, never a response
    (what the run reaches is quoted by its result, from the run: below)."""
    if name in PULSE_N:
        p = paper_pulse(PULSE_N[name])
        allowed = {PULSE_N[name], p.start, p.width}
    elif name == "fig7":
        o = paper_obstacle(load("paper"))
        allowed = {o.stiffness, o.t_contact, o.duration}
    else:
        allowed = {RAMP.start, RAMP.step, RAMP.period, RAMP.first}
    allowed |= {1.0, -1.0, 4.0}  # ±1, the funnel's edge in x; π·k/4
    text = caption(name)
    assert _numbers(text) <= allowed, (name, _numbers(text) - allowed, text)


@pytest.mark.parametrize("name", ["fig4", "fig5", "fig7"])
def test_a_scenarios_result_quotes_its_runs_numbers(name: str) -> None:
    s = Session()
    run_to_end(s, name)
    result = s.scenario.result if s.scenario is not None else None
    assert result is not None and "Scenario ended" in result and "(paused)" in result
    w = s.ring.run()
    e_mm = np.linalg.norm(w.e, axis=1) * 1e3
    f = np.linalg.norm(w.fc, axis=1)
    if name in PULSE_N:
        m = re.search(r"x_x reached \*\*([−\d.]+)\*\* at t = ([\d.]+) s; largest \|e\| ([\d.]+) mm, peak \|Fc\| ([\d.]+) N", result)
        assert m is not None, result
        i = int(np.argmax(np.abs(w.x[:, 0])))
        assert float(m.group(1).replace("−", "-")) == pytest.approx(w.x[i, 0], rel=5e-3)
        assert float(m.group(2)) == pytest.approx(w.t[i], abs=0.006)
        assert float(m.group(3)) == pytest.approx(e_mm.max(), abs=0.006)
        assert float(m.group(4)) == pytest.approx(f.max(), abs=0.06)
        if name == "fig5":  # the contact reaction: far beyond the ±3 the x plot clips at, and the caption never says ±3
            assert w.x[:, 0].min() < -3.0 and "3" not in caption(name)
        else:
            assert np.abs(w.x).max() < 1.0
    else:
        m = re.search(r"peak \|Fc\| \*\*([\d.]+) N\*\* at t = ([\d.]+) s; largest \|x_i\| ([\d.]+) at t = ([\d.]+) s", result)
        assert m is not None, result
        assert float(m.group(1)) == pytest.approx(f.max(), abs=0.06)
        assert float(m.group(3)) == pytest.approx(np.abs(w.x).max(), rel=5e-3)
    s.set_playing(True)  # Play after the end: the result no longer says the run is paused
    s.advance(0.1)
    after = s.scenario.result if s.scenario is not None else ""
    assert after is not None and "(paused)" not in after and "went on" in after


# ----------------------------------------------------------------------------- the panel's refusals
class Handle:
    """A widget of the stand-in GUI: its value, bounds and callbacks."""

    def __init__(self, label: Any = None, *args: Any, **kw: Any) -> None:
        self.label = label
        self.value = kw.get("initial_value", args[0] if args and not isinstance(args[0], (tuple, list)) else None)
        if self.value is None and args and isinstance(args[0], (tuple, list)):
            self.value = args[0][0]
        self.min, self.max = kw.get("min"), kw.get("max")
        self.options = kw.get("options", args[0] if args else ())
        self.updates: list[Any] = []
        self.clicks: list[Any] = []
        self.content = ""
        self.disabled = False
        self.visible = True

    def on_update(self, f: Any) -> Any:
        self.updates.append(f)
        return f

    def on_click(self, f: Any) -> Any:
        self.clicks.append(f)
        return f

    def __enter__(self) -> Handle:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def __getattr__(self, name: str) -> Any:
        return lambda *a, **k: Handle(*a, **k)


class Gui:
    """viser's GUI API as far as the panel uses it: every ``add_*`` makes a Handle and remembers it."""

    def __init__(self) -> None:
        self.main_panel = Handle()
        self.made: list[Handle] = []

    def __getattr__(self, name: str) -> Any:
        def make(*a: Any, **k: Any) -> Handle:
            h = Handle(*a, **k)
            self.made.append(h)
            return h

        return make


class Event:
    client = None


def test_every_refusal_of_the_panel_speaks_the_pages_symbols_and_units() -> None:
    """Each slider edited out of its range, the funnel edited into no funnel both ways, a forged speed and an
    unreachable target: every notice names the page's symbols, and a ρ in mm."""
    said: list[tuple[str, str]] = []
    s = Session()
    gui = Gui()
    panel = Panel(gui, s, lambda title, body, client: said.append((title, notice(body))), lambda *a: None)

    def edit(h: Handle, value: Any) -> None:
        h.value = value
        for f in h.updates:
            f(Event())

    sliders = {h.label: h for h in gui.made if h.min is not None}
    for label, *_ in (*GAIN_SLIDERS.values(), *FUNNEL_SLIDERS.values()):
        h = sliders[label]
        edit(h, h.max * 10.0)
        edit(h, -1.0)
    edit(panel.funnel_rho_inf, 9.0)  # ρ∞ above ρ0 = ... once ρ0 is lowered below it
    edit(panel.funnel_rho0, 5.0)
    edit(panel.funnel_rho_inf, 1.0)
    edit(panel.funnel_rho0, 0.5 + FUNNEL_SLIDERS["rho0"][1])  # within its slider but ...
    edit(panel.funnel_rho_inf, 9.9)  # ... ρ∞ = 9.9 mm >= ρ0 = 2.5 mm
    edit(panel.target, (3.0, 3.0, 3.0))
    edit(panel.speed, 5.0)
    refused = [(t, b) for t, b in said if "refused" in t]
    assert len(refused) >= 2 * (len(GAIN_SLIDERS) + len(FUNNEL_SLIDERS)) + 3, said
    funnel = [b for t, b in refused if "ρ" in t + b and "ρ0 =" in b]
    assert funnel and all(re.search(r"ρ∞ = [\d.]+ mm must be below ρ0 = [\d.]+ mm", b) for b in funnel), funnel
    for title, body in refused:
        assert not CODE_NAMES.search(title + " " + body), (title, body)
        if "ρ" in title + body:  # ρ is in mm on the page: no value of it in metres
            assert not re.search(r"\d(?:e-\d+)? m\b", body), (title, body)
    assert s.performance.rho_inf < s.performance.rho0


def test_notice_words_replace_code_names() -> None:
    assert notice("got rho_inf=0.01 >= rho0=0.005") == "got ρ∞ = 0.01 ≥ ρ0 = 0.005"
    said = notice("VPP: FunnelViolation at t = 1 s: |x|=1.2 (e=3 mm, rho=2 mm)")
    assert said == "VPP: funnel violation at t = 1 s: |x| = 1.2 (e = 3 mm, ρ = 2 mm)"
    assert notice("Delta > varsigma2, kv = 30") == "Δ > ς2, Kv = 30"


def test_the_readout_keeps_the_last_disturbance_once_it_left_the_recording() -> None:
    """A 40 N push, then 35 s more: the push left the ring (30 s), its peak force and largest error did not."""
    s = Session()
    s.push((1.0, 0.0, 0.0), amplitude=40.0)
    s.advance(0.5)
    (early,) = s.since_disturbance()
    for _ in range(350):
        s.advance(0.1)
    span = s.ring.span()
    assert span is not None and s.last_disturbance_t is not None and span[0] > s.last_disturbance_t + 1.0
    (late,) = s.since_disturbance()
    assert late.peak_force >= early.peak_force > 35.0 and late.max_error >= early.max_error


def test_symbols_write_what_the_texts_write() -> None:
    from viewer.words import symbols

    assert symbols("require ell = arcsin(4 Delta/(pi k))/pi <= 0.1") == "require ℓ = arcsin(4 Δ/(π k))/π ≤ 0.1"
    assert symbols("edge of D0, +varsigma2, rho_inf, rho0, rho(t), Delta*") == "edge of D0, +ς2, ρ∞, ρ0, ρ(t), Δ*"
    assert symbols("rho_inf_mm, a.rho, lam_m = 0.195 kg, kv = 30") == "rho_inf_mm, a.rho, λm = 0.195 kg, Kv = 30"
