"""Exercises a learner answers with a number, graded the same way on the live page, on the static site and in
the terminal.

A lesson module declares ``EXERCISES: tuple[Exercise, ...]``; its text places each one with a marker line
``<!--exercise:KEY-->`` where the answer box goes (GitHub shows nothing there; the live page and the site
show the question, a box and a button). The answer is computed by the lesson's own code (``answer``, a
function called once), never typed into the text, so it cannot go stale; ``tol`` is how far a typed answer
may be from it (absolute, in ``unit``). On the static site the answer and its tolerance are written into
the page (there is no server to ask). A derivation's worked solution is folded under it in the text
(``<details><summary>Worked solution</summary> ... </details>``).
"""

from __future__ import annotations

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


def right(ex: Exercise, typed: str) -> bool | None:
    """True if ``typed`` is within ``tol`` of the answer, False if not, None if it is not a number."""
    v = parse(typed)
    return None if v is None else abs(v - ex.value) <= ex.tol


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
