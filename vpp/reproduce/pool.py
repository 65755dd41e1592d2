"""One process pool for every batch of independent runs (the Fig. 6 sweep, the whole figure set).

Jobs are ``(function, args)`` pairs of plain picklable values (a robot *name*,
gains and config dataclasses): every worker process builds its own robot once
(:func:`cached_robot`), because Pinocchio models and data are not shared
between processes. Results come back in submission order whatever the order
of completion, so a parallel batch gives exactly the numbers of a serial one.

This module knows nothing about how progress is shown: :func:`run_jobs` calls
``on_done(i)`` after job ``i`` finishes, and the caller decides what to draw
(:mod:`vpp.reproduce.progress`).
"""

from __future__ import annotations

import multiprocessing
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from vpp.errors import InvalidParameter
from vpp.robot import Robot, load

DEFAULT_WORKERS = 2
"""Two workers: the machine the figures are made on has two cores."""

Job = tuple[Callable[..., Any], tuple[Any, ...]]
"""A module-level function and its (picklable) arguments."""

_ROBOTS: dict[str, Robot] = {}


def cached_robot(name: str) -> Robot:
    """The named robot, built once per process."""
    rob = _ROBOTS.get(name)
    if rob is None:
        rob = _ROBOTS[name] = load(name)
    return rob


def _context() -> Any:
    """'fork' (cheapest: ~0.1 s for two workers) when this process has a single thread; otherwise
    'forkserver' (forking a multi-threaded process can deadlock the child), else 'spawn'."""
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def run_jobs(jobs: Sequence[Job], workers: int = DEFAULT_WORKERS, on_done: Callable[[int], None] | None = None) -> list[Any]:
    """Call ``fn(*args)`` for every job on ``workers`` processes (1 = serially, in this process).

    Returns the results in the order of ``jobs``; ``on_done(i)`` is called in
    this process as soon as job ``i`` has finished.
    """
    if not isinstance(workers, int) or workers < 1:
        raise InvalidParameter(f"workers must be an integer >= 1, got {workers!r}")
    results: list[Any] = [None] * len(jobs)
    if workers == 1 or len(jobs) <= 1:
        for i, (fn, args) in enumerate(jobs):
            results[i] = fn(*args)
            if on_done is not None:
                on_done(i)
        return results
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=_context()) as pool:
        futures = {pool.submit(fn, *args): i for i, (fn, args) in enumerate(jobs)}
        for fut in as_completed(futures):
            i = futures[fut]
            results[i] = fut.result()
            if on_done is not None:
                on_done(i)
    return results
