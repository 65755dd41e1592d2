"""Progress of a batch of runs: a tqdm bar on stderr (stdout stays clean for ``--json``).

The bar is drawn only when asked for *and* stderr is a terminal, so pipes, CI
logs and captured test output never see carriage returns.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import TextIO

from tqdm import tqdm


def wanted(json_output: bool = False, no_progress: bool = False, stream: TextIO | None = None) -> bool:
    """Whether to draw: not under ``--json`` or ``--no-progress``, and only onto a terminal."""
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    return not json_output and not no_progress and callable(isatty) and bool(isatty())


class Bar(tqdm):  # type: ignore[type-arg]
    """tqdm without its monitor thread: a second thread would make the pool fall back from 'fork' to a slower
    start method (:func:`vpp.reproduce.pool._context`), and the bar is updated often enough not to need it."""

    monitor_interval = 0


def bar(total: int, label: str, enabled: bool, stream: TextIO | None = None) -> tqdm:
    """A tqdm bar of ``total`` units labelled ``label``; a disabled bar writes nothing."""
    return Bar(total=total, desc=label, file=sys.stderr if stream is None else stream, disable=not enabled, leave=True, unit="run")


def on_done(progress: tqdm, notes: Sequence[str]) -> Callable[[int], None]:
    """The ``on_done`` callback of :func:`vpp.reproduce.pool.run_jobs`: one unit per job, named ``notes[i]``."""

    def done(i: int) -> None:
        if i < len(notes):
            progress.set_postfix_str(notes[i], refresh=False)
        progress.update(1)

    return done
