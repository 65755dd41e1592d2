"""A tiny progress bar for the terminal, on stderr only (stdout stays clean for --json).

It draws only when enabled; ``enabled=None`` means "iff the stream is a TTY",
so pipes, CI logs and captured test output never see carriage returns.
No dependency (tqdm is not a declared dependency of this project).
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """``label [#####.....] done/total  elapsed``, redrawn at most every ``min_interval`` s."""

    def __init__(
        self,
        total: int,
        label: str,
        enabled: bool | None = None,
        stream: TextIO | None = None,
        width: int = 28,
        min_interval: float = 0.05,
    ) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.enabled = bool(isatty()) if enabled is None and callable(isatty) else bool(enabled)
        self.width = width
        self.min_interval = min_interval
        self.done = 0
        self.note = ""
        self._t0 = time.perf_counter()
        self._last_draw = -1.0

    def advance(self, n: int = 1, note: str = "") -> None:
        """Count ``n`` more units of work done; ``note`` names the last one."""
        self.done = min(self.done + n, self.total)
        if note:
            self.note = note
        now = time.perf_counter()
        if self.done >= self.total or now - self._last_draw >= self.min_interval:
            self._draw(now)

    def _draw(self, now: float) -> None:
        if not self.enabled:
            return
        self._last_draw = now
        filled = int(self.width * self.done / self.total)
        bar = "#" * filled + "." * (self.width - filled)
        line = f"\r{self.label} [{bar}] {self.done}/{self.total} {now - self._t0:5.1f}s {self.note[:30]:<30}"
        self.stream.write(line)
        self.stream.flush()

    def close(self) -> None:
        """Finish the line (only if anything was drawn)."""
        if self.enabled:
            self._draw(time.perf_counter())
            self.stream.write("\n")
            self.stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
