"""Work that is not the simulation, done outside the worker's interpreter: child processes at a lower priority.

A stability check (vpp.sampling.zoh_stability for new slider values), a CSV and a replay are pure functions of
copied data, and each held the worker's interpreter lock for 10 ms to a second; on a busy machine that was the
ticker's time. :func:`call` runs ``fn(*args)`` in one of PROCESSES child processes (``python -m
app.live.offload``, started on first use; each lowers its own priority by NICE, so on a busy machine the ticker's
process gets the cores first) and waits for the answer in the calling thread, which holds no lock meanwhile. What
the child spent (its CPU time) is charged to the payer of the work (app.live.costs: its ``outside`` charge, the
address's budget, never the worker's own shares) and reported to :func:`app.live.costs.charged`, so an export's
cost window counts it. A child reads its jobs from its stdin: it exits when the worker does (the pipe closes). A
child that fails is replaced; until one is ready (it imports what the jobs need first, at the worker's priority),
the work is done here, in the calling thread, as before.
"""

from __future__ import annotations

import os
import pickle
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import IO, Any, TypeVar

from app.live import costs

PROCESSES = 2
"""Child processes per worker (a replay being built does not hold up a stability check)."""
NICE = 10
"""How much lower a child's priority is than the worker's (os.nice)."""

T = TypeVar("T")


class _Child:
    """One child process and its pipes."""

    def __init__(self) -> None:
        cmd = [sys.executable, "-m", "app.live.offload"]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, close_fds=True)

    def ask(self, fn: Callable[..., Any], args: tuple[object, ...]) -> tuple[bool, Any, float]:
        """(ok, result or exception, CPU seconds the child spent); OSError/EOFError if the child is gone."""
        assert self.proc.stdin is not None and self.proc.stdout is not None
        _write(self.proc.stdin, pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL))
        ok, out, used = pickle.loads(_read(self.proc.stdout))
        return bool(ok), out, float(used)

    def stop(self) -> None:
        try:
            self.proc.kill()
            self.proc.wait(timeout=5)
        except Exception:  # gone already
            pass


_idle: queue.Queue[_Child] = queue.Queue()  # children ready for a job
_lock = threading.Lock()
_started = 0  # children started or starting
_ready = 0  # children that have answered their first job (imports done)
calls = 0  # jobs done in a child (a figure for tests)


def start() -> None:
    """Start the children in the background if they are not (a worker calls it at start-up; :func:`call` too)."""
    global _started
    with _lock:
        n = PROCESSES - _started
        _started = PROCESSES
    if n > 0:
        threading.Thread(target=_start, args=(n,), name="vpp-offload-start", daemon=True).start()


def _start(n: int) -> None:
    global _started, _ready
    for _ in range(n):
        try:
            child = _Child()
            child.ask(int, ())  # its first answer: its imports are done
        except (OSError, EOFError, pickle.PickleError):
            with _lock:
                _started -= 1
            continue
        with _lock:
            _ready += 1
        _idle.put(child)


def _lost(child: _Child) -> None:
    global _started, _ready
    child.stop()
    with _lock:
        _started -= 1
        _ready -= 1


def _free() -> _Child | None:
    """A free child (waiting while every ready one is busy), None while none is ready."""
    while True:
        with _lock:
            if _ready <= 0:
                return None
        try:
            return _idle.get(timeout=1.0)
        except queue.Empty:
            continue


def call(fn: Callable[..., T], *args: object) -> T:
    """``fn(*args)`` (a module-level function and picklable arguments) in a child process; this thread waits for it
    (for a free child, if every one is busy). Its CPU time is charged to the running work's payer
    (app.live.costs.payer) as outside work. Until a child is ready (the first seconds of a process), here."""
    global calls
    start()
    for _attempt in range(2):
        child = _free()
        if child is None:
            break
        try:
            ok, out, used = child.ask(fn, args)
        except (OSError, EOFError, pickle.PickleError):
            _lost(child)
            start()
            continue
        _idle.put(child)
        calls += 1
        costs.outside(used)
        if not ok:
            raise out
        return out  # type: ignore[no-any-return]
    return fn(*args)


def _write(stream: IO[bytes], data: bytes) -> None:
    stream.write(len(data).to_bytes(8, "little") + data)
    stream.flush()


def _read(stream: IO[bytes]) -> bytes:
    head = stream.read(8)
    if len(head) < 8:
        raise EOFError("the child closed its pipe")
    n = int.from_bytes(head, "little")
    data = stream.read(n)
    if len(data) < n:
        raise EOFError("the child closed its pipe")
    return data


WARM = ("app.live.checks", "app.live.record", "viewer.replay")
"""What a child imports before it lowers its priority (at a lower one, on a busy machine, that took 20 s)."""


def serve() -> None:
    """A child's main: import what the jobs need, lower its priority, then answer jobs from stdin until it closes."""
    import importlib

    for name in WARM:
        try:
            importlib.import_module(name)
        except Exception:  # imported again, and failing with a message, by the job that needs it
            pass
    try:
        os.nice(NICE)
    except OSError:  # not allowed here: the jobs still run outside the worker's interpreter
        pass
    jobs, answers = sys.stdin.buffer, os.fdopen(os.dup(sys.stdout.fileno()), "wb")
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # what the work prints goes to stderr, never into the answers
    while True:
        try:
            job = _read(jobs)
        except EOFError:
            return
        t0 = time.process_time()
        try:
            fn, args = pickle.loads(job)
            out: tuple[bool, object] = (True, fn(*args))
        except Exception as exc:  # the job's own failure, or one that does not unpickle here
            out = (False, exc)
        used = time.process_time() - t0
        try:
            data = pickle.dumps((*out, used), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as exc:  # an exception that does not pickle
            data = pickle.dumps((False, RuntimeError(f"{type(exc).__name__}: {exc}"), used))
        try:
            _write(answers, data)
        except OSError:  # the worker went while this job ran (it stopped, or was killed): nobody to answer
            return


if __name__ == "__main__":
    serve()
