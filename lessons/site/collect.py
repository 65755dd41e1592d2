"""What the site shows, collected from the lessons and the reproduction: each lesson's text (with what the index reads
of its header lines), the replays it declares (``replays()``), its exercises (``EXERCISES``), and the reproduction's
replays. Nothing here makes a run: a replay is made when the build renders it, once however many pages show it."""

from __future__ import annotations

import re
from dataclasses import dataclass
from types import ModuleType

from lessons.exercises import Exercise, by_key
from lessons.shown import Replay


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


@dataclass(frozen=True)
class Lesson:
    """One lesson as the site shows it."""

    text: LessonText
    path: str  # its text's path in the repository ("lessons/01_funnel.md")
    replays: tuple[Replay, ...]
    exercises: dict[str, Exercise]


@dataclass(frozen=True)
class Collected:
    """Everything the site shows: the lessons in order, the reproduction's replays, and every replay once by name."""

    lessons: dict[int, Lesson]
    reproduction: tuple[Replay, ...]

    @property
    def replays(self) -> dict[str, Replay]:
        """Every replay by its file name, each once (a lesson may show one the reproduction declares)."""
        out: dict[str, Replay] = {}
        for r in (*self.reproduction, *(r for lesson in self.lessons.values() for r in lesson.replays)):
            if out.setdefault(r.name, r) is not r:
                raise ValueError(f"two replays are called {r.name!r}")
        return out


def lesson(number: int, module: ModuleType) -> Lesson:
    """The site's view of one lesson module."""
    from lessons._page import markdown_text

    declared = getattr(module, "replays", None)
    return Lesson(
        lesson_text(number, markdown_text(module)),
        f"lessons/{module.MARKDOWN}",
        tuple(declared()) if declared is not None else (),
        by_key(getattr(module, "EXERCISES", ())),
    )


def collect() -> Collected:
    """The lessons (lessons.LESSONS) and the reproduction (lessons.reproduction), as declared."""
    from lessons import LESSONS, load, reproduction

    return Collected({n: lesson(n, load(n)) for n, _ in LESSONS}, reproduction.replays())
