"""The symbols the texts write, for what a page shows in words: one table shared by the demonstrator's notices
(app.page.words), the live lesson pages' labels and readouts (lessons._page) and the site's hints.

Code and plain-ASCII text name a symbol by a word ("rho_inf", "varsigma2", "Delta", "pi k/4"); a page shows the
symbol the lessons and the paper write (ρ∞, ς2, Δ, πk/4). :func:`symbols` rewrites whole words only, never inside
a longer name (``rho_inf_mm`` stays) or a call (``rho(t)`` becomes ``ρ(t)``, ``pi()`` would not occur).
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
    "Delta*": "Δ*",
    "Delta": "Δ",
    "kv": "Kv",
    "lam_m": "λm",
    "lam_M": "λM",
    "Lambda": "Λ",
    "ell": "ℓ",
    "pi": "π",
    "eps": "ε",
}
"""ASCII name -> the symbol the texts write."""
OPERATORS = {" <= ": " ≤ ", " >= ": " ≥ ", "+-": "±", " != ": " ≠ ", "^-1": "⁻¹", "^2": "²", "sqrt(": "√("}
"""ASCII operators -> their signs."""

_NAME = re.compile(r"(?<![\w.\\])(" + "|".join(sorted(map(re.escape, SYMBOLS), key=len, reverse=True)) + r")(?![\w])")


def symbols(text: str) -> str:
    """``text`` with each ASCII name of SYMBOLS (a whole word) and each operator of OPERATORS as the texts write it."""
    out = _NAME.sub(lambda m: SYMBOLS[m.group(1)], text)
    for a, b in OPERATORS.items():
        out = out.replace(a, b)
    return out
