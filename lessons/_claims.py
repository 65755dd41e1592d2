"""What a lesson's check returns: its claims, one line each, and the numbers its text quotes (lessons._text compares
them); a claim that does not hold fails the check (:class:`CheckFailed`)."""

from __future__ import annotations


class CheckFailed(AssertionError):
    """A lesson's claim did not hold; the message says which and by how much."""


class Lines(list[str]):
    """What a check returns: its claims, one line each; ``values``: the numbers its text quotes, as formatted;
    ``raw``: the same numbers unformatted (where they are numbers), which the text must match to its own precision."""

    values: dict[str, str]
    raw: dict[str, float]


class Claims:
    """Collects the numerical claims of one lesson's check: ``claim(ok, text)``, ``value(key, v, fmt)``, then ``done()``."""

    def __init__(self, lesson: str) -> None:
        self.lesson = lesson
        self.lines: list[str] = []
        self.failures: list[str] = []
        self.values: dict[str, str] = {}
        self.raw: dict[str, float] = {}

    def value(self, key: str, v: float, fmt: str = "{:.2f}") -> str:
        """Record a number under ``key`` (the text quotes it as ``N<!--=key-->``); returns it formatted."""
        text = fmt.format(v)
        self.values[key] = text
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            self.raw[key] = float(v)
        return text

    def claim(self, ok: object, text: str) -> bool:
        ok = bool(ok)
        self.lines.append(("ok    " if ok else "FAIL  ") + text)
        if not ok:
            self.failures.append(text)
        return ok

    def note(self, text: str) -> None:
        self.lines.append("      " + text)

    def done(self) -> Lines:
        if self.failures:
            raise CheckFailed(f"{self.lesson}: {len(self.failures)} claim(s) failed:\n  " + "\n  ".join(self.failures))
        out = Lines(self.lines)
        out.values = dict(self.values)
        out.raw = dict(self.raw)
        return out
