"""Exercises a learner answers with a number, graded the same way on the live page, on the static site and in
the terminal.

A lesson module declares ``EXERCISES: tuple[Exercise, ...]``; its text places each one with a marker line
``<!--exercise:KEY-->`` where the answer box goes (GitHub shows nothing there; the live page and the site
show the question, a box and a button). The answer is computed by the lesson's own code (``answer``, a
function called once), never typed into the text, so it cannot go stale; ``tol`` is how far a typed answer
may be from it (absolute, in ``unit``). A derivation's worked solution is folded under it in the text
(``<details><summary>Worked solution</summary> ... </details>``).

Grading without publishing the answer (the static site has no server to ask): the number line is cut into **cells**
of width ``tol``; a value ``v`` lies in cell ``floor(v/tol)`` at the fraction ``v/tol - floor(v/tol)`` of it. The
answer ``A`` lies in cell ``c`` at fraction ``f``, so the accepted interval ``[A - tol, A + tol]`` is the end of cell
``c - 1`` (fractions from ``f``), the whole cell ``c`` and the start of cell ``c + 1`` (fractions up to ``f``):
:func:`cells` lists these three as (salted SHA-256 of the cell's index, lowest fraction, highest fraction). The site
writes only that list into the page (:func:`grading_data`) and its script hashes the typed value's cell; the terminal
and the live page grade by the same three cells (:func:`right`), so all three agree to the last bit (both languages
divide and floor IEEE doubles the same way). The page reveals the answer's fraction of a cell (the answer modulo
``tol``: the digits below the tolerance, which grading exactly needs), not the cell; an answer must therefore be many
tolerances away from 0. A hash only hides the number from reading: a learner who writes code can hash candidate cells.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property

MARKER = re.compile(r"^<!--exercise:(\w+)-->\s*$", re.MULTILINE)
"""Where an exercise's answer box goes in a lesson's text."""


@dataclass(frozen=True)
class Exercise:
    """One question whose answer is a number.

    key: its name (unique across the tutorial, e.g. ``l04_smallest_k``); question: what is asked (Markdown,
    one or two sentences, the unit named); answer: computes the answer from the lesson's code; tol: the
    accepted distance from it, in ``unit`` (> 0); unit: the answer's unit as the learner types it ("" if
    none); hint: shown after a wrong answer ("" for none).
    """

    key: str
    question: str
    answer: Callable[[], float] = field(compare=False)
    tol: float
    unit: str = ""
    hint: str = ""

    def __post_init__(self) -> None:
        if not re.fullmatch(r"\w+", self.key):
            raise ValueError(f"an exercise key is letters, digits and _, got {self.key!r}")
        if not (math.isfinite(self.tol) and self.tol > 0.0):
            raise ValueError(f"{self.key}: tol must be a positive number, got {self.tol}")

    @cached_property
    def value(self) -> float:
        """The answer, computed once."""
        v = float(self.answer())
        if not math.isfinite(v):
            raise ValueError(f"{self.key}: the answer computed by the lesson is not finite ({v})")
        return v


def parse(typed: str) -> float | None:
    """A number as a learner types it ("0.25", "−3", "1e-3", "2,5", "12 N"), or None if it is not one."""
    s = typed.strip().replace("\u2212", "-").replace(",", ".")
    m = re.match(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", s)
    if not m:
        return None
    v = float(m.group(0))
    return v if math.isfinite(v) else None


SALT = "vpp-lessons-1"
"""Prefix of every hashed cell (with the exercise's key): the same cell of two exercises hashes differently."""


def cell(v: float, tol: float) -> tuple[int, float]:
    """(the index of the cell of width ``tol`` that holds ``v``, the fraction of the cell below ``v``, in [0, 1))."""
    q = v / tol
    c = math.floor(q)
    return int(c), q - c


def cell_hash(key: str, index: int) -> str:
    """The salted SHA-256 (hex, first 32 digits) of cell ``index`` of exercise ``key``: what the page compares."""
    return hashlib.sha256(f"{SALT}:{key}:{index}".encode("ascii")).hexdigest()[:32]


def cells(ex: Exercise) -> list[tuple[str, float, float]]:
    """The accepted interval [answer - tol, answer + tol] as three (cell hash, lowest fraction, highest fraction)."""
    c, f = cell(ex.value, ex.tol)
    return [(cell_hash(ex.key, c - 1), f, 1.0), (cell_hash(ex.key, c), 0.0, 1.0), (cell_hash(ex.key, c + 1), 0.0, f)]


def grading_data(ex: Exercise) -> str:
    """The JSON the site's answer box carries instead of the answer: {"tol", "cells"} (see the module's docstring)."""
    return json.dumps({"tol": ex.tol, "cells": [[h, lo, hi] for h, lo, hi in cells(ex)]}, separators=(",", ":"))


def accepted(key: str, grading: list[tuple[str, float, float]], tol: float, v: float) -> bool:
    """True if ``v`` falls in one of the listed cells between its fractions: the rule the site's script applies."""
    c, f = cell(v, tol)
    h = cell_hash(key, c)
    return any(h == hh and lo <= f <= hi for hh, lo, hi in grading)


def right(ex: Exercise, typed: str) -> bool | None:
    """True if ``typed`` is within ``tol`` of the answer (graded by the answer's three cells, as the site does), False if
    not, None if it is not a number."""
    v = parse(typed)
    return None if v is None else accepted(ex.key, cells(ex), ex.tol, v)


def verdict(ex: Exercise, typed: str) -> str:
    """What the learner is told."""
    ok = right(ex, typed)
    if ok is None:
        return f"'{typed}' is not a number" + (f" (type it in {ex.unit})" if ex.unit else "")
    if ok:
        return f"right: {ex.value:.4g}{' ' + ex.unit if ex.unit else ''} (within {ex.tol:g})"
    return "not yet" + (f": {ex.hint}" if ex.hint else "")


def placed(text: str) -> list[str]:
    """The keys of the exercises a text places, in order."""
    return MARKER.findall(text)


def by_key(exercises: Sequence[Exercise]) -> dict[str, Exercise]:
    out: dict[str, Exercise] = {}
    for ex in exercises:
        if ex.key in out:
            raise ValueError(f"two exercises are called {ex.key!r}")
        out[ex.key] = ex
    return out
