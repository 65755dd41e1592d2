"""Child processes that die with the process that started them (the front's workers and lesson pages).

On Linux the kernel kills a child when the thread that forked it dies (PR_SET_PDEATHSIG), even by
``kill -9``; so every child is started from one long-lived thread of this process. Elsewhere the
children are only stopped by their parent's own shutdown.
"""

from __future__ import annotations

import concurrent.futures
import ctypes
import os
import queue
import signal
import subprocess
import threading
from collections.abc import Callable
from typing import Any

_PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """In a child before exec: be killed (SIGKILL) when the thread that started it dies (Linux; elsewhere nothing)."""
    parent = os.getppid()
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL))
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(1)


_spawn_queue: queue.Queue[tuple[Callable[[], Any], concurrent.futures.Future[Any]]] = queue.Queue()
_spawner_lock = threading.Lock()
_spawner: threading.Thread | None = None


def _spawn_loop() -> None:
    while True:
        fn, fut = _spawn_queue.get()
        try:
            fut.set_result(fn())
        except BaseException as exc:
            fut.set_exception(exc)


def spawn(cmd: list[str], **kw: Any) -> subprocess.Popen[Any]:
    """``subprocess.Popen(cmd, **kw)`` from one thread that lives as long as this process, the child dying with it."""
    global _spawner
    with _spawner_lock:
        if _spawner is None or not _spawner.is_alive():
            _spawner = threading.Thread(target=_spawn_loop, name="vpp-spawner", daemon=True)
            _spawner.start()
    fut: concurrent.futures.Future[subprocess.Popen[Any]] = concurrent.futures.Future()
    _spawn_queue.put((lambda: subprocess.Popen(cmd, preexec_fn=die_with_parent, **kw), fut))
    return fut.result()
