"""What a notice says, in the page's words: the symbols the panel and the lessons write (ρ∞, ρ0, ς2, Δ, Kv), not the
code's names (rho_inf, rho0, varsigma2, Delta, kv), and no exception class names.

vpp's messages name the offending parameter by its Python name (they are for a programmer). Edits the page can
word itself (the funnel, in mm) are checked before vpp sees them (app.page.panel); :func:`notice` is the net under
every other notice the page shows (app.page.view.View.notify), so a code name never reaches a class.
"""

from __future__ import annotations

import re

SYMBOLS = {
    "rho_inf": "ρ∞",
    "rho0": "ρ0",
    "rho": "ρ",
    "varsigma2": "ς2",
    "varsigma1": "ς1",
    "varsigma": "ς",
    "Delta": "Δ",
    "delta": "Δ",
    "kv": "Kv",
    "lam_m": "λm",
    "lam_M": "λM",
    "ell": "ℓ",
}
"""Code name -> the symbol the page writes."""

_NAME = re.compile(r"(?<![\w.])(" + "|".join(sorted(map(re.escape, SYMBOLS), key=len, reverse=True)) + r")(?![\w(])")
_CLASS = re.compile(r"\b([A-Z][a-z]+(?:[A-Z][a-z]+)+)\b")  # FunnelViolation, SingularConfiguration, ...


def _words(m: re.Match[str]) -> str:
    parts = re.findall(r"[A-Z][a-z]+", m.group(1))
    return " ".join(p.lower() for p in parts)


def notice(text: str) -> str:
    """``text`` with the code's names as the page's symbols, ``name=value`` as ``name = value`` and exception class
    names as words ("FunnelViolation" -> "funnel violation")."""
    out = _NAME.sub(lambda m: SYMBOLS[m.group(1)], text)
    out = re.sub(r"(?<=[^\s=<>!])=(?=[^\s=])", " = ", out)
    out = out.replace(" >= ", " ≥ ").replace(" <= ", " ≤ ")
    return _CLASS.sub(_words, out)
