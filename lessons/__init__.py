"""Lessons: a tutorial through the paper's theorems, each lesson a text, a live viser page and a headless check.

Run one: ``python -m lessons.l01_funnel`` (page) or ``... --check`` (assert its claims);
all: ``python -m lessons --list | --check-all | NN``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

LESSONS: tuple[tuple[int, str], ...] = (
    (0, "l00_toolkit"),
    (1, "l01_funnel"),
    (2, "l02_barrier"),
    (3, "l03_potential"),
    (4, "l04_theorem1"),
    (5, "l05_after_push"),
    (6, "l06_operational_space"),
    (7, "l07_theorem2"),
    (8, "l08_stiff_and_soft"),
    (9, "l09_sampled_data"),
    (10, "l10_real_arm"),
)
"""(number, module name) of every lesson, in order."""


def load(number: int) -> ModuleType:
    """The module of lesson ``number`` (0: the toolkit, then 1-10)."""
    for n, name in LESSONS:
        if n == number:
            return importlib.import_module(f"lessons.{name}")
    raise KeyError(f"no lesson {number}; there are {len(LESSONS)} ({LESSONS[0][0]}-{LESSONS[-1][0]})")


def modules() -> list[ModuleType]:
    return [importlib.import_module(f"lessons.{name}") for _, name in LESSONS]


def catalog() -> list[dict[str, object]]:
    """One entry per lesson, for linking them (e.g. from the app): number, title, module, markdown file, commands."""
    out: list[dict[str, object]] = []
    for (n, name), m in zip(LESSONS, modules(), strict=True):
        out.append(
            {
                "number": n,
                "title": m.TITLE,
                "module": f"lessons.{name}",
                "markdown": f"lessons/{m.MARKDOWN}",
                "page": f"python -m lessons.{name} --port PORT",
                "check": f"python -m lessons.{name} --check",
            }
        )
    return out
