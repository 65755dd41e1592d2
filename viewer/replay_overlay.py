"""What a saved replay shows beside its scene: the run's title, and x(t) against ±1 with a cursor in step with the
player's timeline (an HTML overlay inside the one offline file).

viser's player has no GUI in a recording, so the overlay is plain HTML, SVG and a few lines of script put into the
file: it draws x_i(t) of the whole run once, and moves a cursor (and writes the time) to where the player's
timeline is, read from the timeline's slider (``role="slider"``, ``aria-valuenow``: seconds since the first frame)
on every change of its value (a MutationObserver: in step with the player, even on a slow software renderer).
If the player's markup changes, the plot stays, without its cursor. It also widens the player's speed box
(viser's 3.25em cuts "1x" to "1›").
"""

from __future__ import annotations

import html
import json

import numpy as np
from numpy.typing import NDArray

X_CLIP = 3.0
"""The plot's y range is ±X_CLIP (as the page's x plot)."""
W, H = 320, 150
"""The plot's size [px]."""
AXIS_RGB = ("#d62728", "#2ca02c", "#1f77b4")

_CSS = """
#vpp-overlay { position: fixed; top: 8px; right: 8px; z-index: 20; background: rgba(255,255,255,0.92);
  border: 1px solid #ddd; border-radius: 4px; padding: 6px 8px; font: 12px sans-serif; color: #222;
  max-width: min(340px, calc(100vw - 32px)); pointer-events: none; }
#vpp-overlay h1 { font-size: 13px; margin: 0 0 2px 0; }
#vpp-overlay .gains { color: #555; margin-bottom: 4px; }
#vpp-overlay .clock { font: bold 14px monospace; }
#vpp-overlay svg { width: 100%; height: auto; display: block; }
[style*="width: 3.25em"] { width: 4.5em !important; }
"""

_SCRIPT = """
(function () {
  var t0 = %(t0)s, span = %(span)s, clock = document.getElementById("vpp-clock"),
      cursor = document.getElementById("vpp-cursor"), left = %(left)s, width = %(width)s, watched = null;
  function show(s) {
    var p = parseFloat(s.getAttribute("aria-valuenow"));
    if (!isFinite(p)) return;
    var t = Math.min(t0 + p, t0 + span);
    clock.textContent = "t = " + t.toFixed(2) + " s";
    var x = left + width * (span > 0 ? (t - t0) / span : 0);
    cursor.setAttribute("x1", x.toFixed(1)); cursor.setAttribute("x2", x.toFixed(1));
  }
  function find() {  // the player's timeline: followed on every change of its value
    var s = document.querySelector('[role="slider"][aria-valuemax="%(end)s"]') || document.querySelector('[role="slider"]');
    if (!s || s === watched) return;
    watched = s;
    new MutationObserver(function () { show(s); }).observe(s, {attributes: true, attributeFilter: ["aria-valuenow"]});
    show(s);
  }
  setInterval(find, 500);
})();
"""


def _polyline(t: NDArray[np.float64], y: NDArray[np.float64], sx: float, sy: float, left: float, top: float) -> str:
    pts = " ".join(f"{left + (ti - t[0]) * sx:.1f},{top + (X_CLIP - yi) * sy:.1f}" for ti, yi in zip(t, y, strict=True))
    return pts


def overlay_html(title: str, gains: str, t: NDArray[np.float64], x: NDArray[np.float64]) -> str:
    """The overlay for a run of frame times ``t`` (n,) [s] and modulated errors ``x`` (n, 3)."""
    left, top, right, bottom = 28.0, 6.0, 6.0, 18.0
    pw, ph = W - left - right, H - top - bottom
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    sx = pw / span if span > 0 else 0.0
    sy = ph / (2 * X_CLIP)
    xc = np.clip(np.asarray(x, dtype=float), -X_CLIP, X_CLIP)
    lines = [
        f'<polyline fill="none" stroke="{c}" stroke-width="1.3" points="{_polyline(t, xc[:, i], sx, sy, left, top)}"/>'
        for i, c in enumerate(AXIS_RGB)
    ]
    grid = []
    for v, dash in ((1.0, "3,3"), (-1.0, "3,3"), (0.0, "")):
        yy = top + (X_CLIP - v) * sy
        grid.append(
            f'<line x1="{left}" x2="{left + pw}" y1="{yy:.1f}" y2="{yy:.1f}" stroke="#888" stroke-width="0.8" stroke-dasharray="{dash}"/>'
        )
        grid.append(f'<text x="{left - 4}" y="{yy + 3:.1f}" text-anchor="end" font-size="9">{v:+g}</text>')
    axis = (
        f'<text x="{left}" y="{H - 4}" font-size="9">t = {t[0]:.2f} s</text>'
        f'<text x="{left + pw}" y="{H - 4}" font-size="9" text-anchor="end">{t[-1]:.2f} s</text>'
        f'<line id="vpp-cursor" x1="{left}" x2="{left}" y1="{top}" y2="{top + ph}" stroke="#000" stroke-width="1"/>'
    )
    legend = " ".join(f'<span style="color:{c}">━ x_{a}</span>' for a, c in zip("xyz", AXIS_RGB, strict=True))
    svg = f'<svg viewBox="0 0 {W} {H}" xmlns="http://www.w3.org/2000/svg">{"".join(grid)}{"".join(lines)}{axis}</svg>'
    script = _SCRIPT % {
        "t0": json.dumps(float(t[0])),
        "span": json.dumps(span),
        "left": json.dumps(left),
        "width": json.dumps(pw),
        "end": f"{span:g}",
    }
    return (
        f"<style>{_CSS}</style>"
        f'<div id="vpp-overlay"><h1>{html.escape(title)}</h1><div class="gains">{html.escape(gains)}</div>'
        f'<div class="clock" id="vpp-clock">t = {t[0]:.2f} s</div>'
        f"<div>x = e/ρ against ±1: {legend} (beyond ±1: contact reaction)</div>{svg}</div>"
        f"<script>{script}</script>"
    )
