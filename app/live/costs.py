"""Who pays for work done on a tab's behalf: the payer of the callback running in this thread (no viser here).

The server (app.serve.guard) runs each callback a tab's message causes as :func:`paying` its tab's
:class:`Payer` (the address the costs are charged to, and how to charge it); work handed on to another thread
(a bounded pool's check, a replay's build, a lesson being opened) takes :func:`payer` with it and charges what it
measured there (:func:`charged`), so what a tab causes is paid by its address wherever it runs. A thread that does
not is charged to nobody: no thread is charged for having started while somebody's callback ran. Outside a callback
(tests, the ticker) nobody pays.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass


@dataclass(frozen=True)
class Payer:
    """``key``: who pays (the address of the tab that caused the work); ``charge(cpu_seconds)`` charges it."""

    key: str
    charge: Callable[[float], None]
    outside: Callable[[float], None] | None = None
    """Charges CPU seconds spent for it outside this interpreter (app.live.offload); None: ``charge`` does."""


_current = threading.local()


def payer() -> Payer | None:
    """The payer of the callback running in this thread (None outside one)."""
    return getattr(_current, "payer", None)


@contextlib.contextmanager
def paying(p: Payer | None) -> Iterator[None]:
    """Run the block as ``p``'s work (restored after)."""
    before = payer()
    _current.payer = p
    try:
        yield
    finally:
        _current.payer = before


def outside(seconds: float) -> None:
    """``seconds`` of CPU spent outside this interpreter for the running work (app.live.offload): charged to its
    payer (its ``outside`` charge), and counted by the :func:`charged` around it."""
    _current.outside = getattr(_current, "outside", 0.0) + seconds
    p = payer()
    if p is not None:
        try:
            (p.outside or p.charge)(seconds)
        except Exception:  # a charge must never break the work
            pass


def charged(p: Payer | None, work: Callable[[], object]) -> float:
    """Run ``work`` in this thread, charge its CPU time (this thread's clock) to ``p``, and return that time plus what
    it spent outside this interpreter (:func:`outside`, charged there) [s]."""
    t0, away = time.thread_time(), getattr(_current, "outside", 0.0)
    try:
        with paying(p):
            work()
    finally:
        used = time.thread_time() - t0
        if p is not None:
            try:
                p.charge(used)
            except Exception:  # a charge must never break the work
                pass
    return used + getattr(_current, "outside", 0.0) - away
