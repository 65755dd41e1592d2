"""Child processes that die with the process that started them (the front's workers and lesson pages).

Each child gets the read end of one *lifeline* pipe whose write end only this process holds and never writes. When
this process ends, however it ends (``kill -9`` included), the kernel closes that write end and the child's read
returns end-of-file: :func:`watch_lifeline`, which every child calls first, then exits at once. Nothing runs in
the child between fork and exec (no ``preexec_fn``, which Python documents as unsafe while threads run): the pipe is
passed with ``pass_fds`` and its number in the environment, both plain ``subprocess.Popen`` arguments.

Children also start in a session of their own (``start_new_session``), so a Ctrl-C in the front's terminal reaches
the front alone, which stops them in order (app.serve.supervision).
"""

from __future__ import annotations

import os
import subprocess
import threading
from typing import Any

LIFELINE_ENV = "VPP_LIFELINE_FD"
"""Environment variable that tells a child the number of its lifeline's read end."""

_lock = threading.Lock()
_lifeline: tuple[int, int] | None = None  # (read end, write end), made at the first spawn, kept open for good


def _read_end() -> int:
    global _lifeline
    with _lock:
        if _lifeline is None:
            _lifeline = os.pipe()  # both ends non-inheritable (PEP 446): only pass_fds hands the read end over
        return _lifeline[0]


def spawn(cmd: list[str], **kw: Any) -> subprocess.Popen[Any]:
    """``subprocess.Popen(cmd, **kw)``, the child holding the read end of this process's lifeline (in its
    environment as LIFELINE_ENV) in a session of its own. ``cmd`` must call :func:`watch_lifeline` to die with us."""
    fd = _read_end()
    env = dict(kw.pop("env", None) or os.environ)
    env[LIFELINE_ENV] = str(fd)
    pass_fds = tuple(kw.pop("pass_fds", ())) + (fd,)
    return subprocess.Popen(cmd, env=env, pass_fds=pass_fds, start_new_session=True, **kw)


def watch_lifeline(exit_code: int = 1) -> bool:
    """In a child of :func:`spawn`: a daemon thread that ends this process (``os._exit``) once its parent has ended.
    False (and nothing started) in a process that was not started by :func:`spawn`."""
    value = os.environ.pop(LIFELINE_ENV, None)
    if value is None:
        return False
    try:
        fd = int(value)
        os.fstat(fd)
    except (ValueError, OSError):
        return False

    def wait() -> None:
        while True:
            try:
                if not os.read(fd, 1):  # end-of-file: the parent's write end is closed, the parent is gone
                    break
            except InterruptedError:
                continue
            except OSError:
                break
        os._exit(exit_code)

    threading.Thread(target=wait, name="vpp-lifeline", daemon=True).start()
    return True
