"""What a notice says, in the page's words: the symbols the panel and the lessons write (ρ∞, ρ0, ς2, Δ, Kv), not the
code's names (rho_inf, rho0, varsigma2, Delta, kv), and no exception class names.

vpp's messages name the offending parameter by its Python name (they are for a programmer). Edits the page can
word itself (the funnel, in mm) are checked before vpp sees them (app.page.panel); :func:`notice` is the net under
every other notice the page shows (app.page.view.View.notify), so a code name never reaches a class.
"""

from __future__ import annotations

import re

from viewer.words import symbols

_CLASS = re.compile(r"\b([A-Z][a-z]+(?:[A-Z][a-z]+)+)\b")  # FunnelViolation, SingularConfiguration, ...


def _words(m: re.Match[str]) -> str:
    parts = re.findall(r"[A-Z][a-z]+", m.group(1))
    return " ".join(p.lower() for p in parts)


def notice(text: str) -> str:
    """``text`` with the code's names as the page's symbols, ``name=value`` as ``name = value`` and exception class
    names as words ("FunnelViolation" -> "funnel violation")."""
    out = re.sub(r"(?<=[^\s=<>!])=(?=[^\s=])", " = ", text)
    out = symbols(out)
    return _CLASS.sub(_words, out)
