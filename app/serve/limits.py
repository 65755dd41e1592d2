"""The serving layer's limits: one token bucket, the file limit, resource exhaustion, logs bounded in time.

The guard (a tab's messages in a worker) and the front (frames, pings,
token guesses) pace with the same :class:`Bucket`; the front's warnings that
an attacker could repeat at will go through :class:`RateLog`.
"""

from __future__ import annotations

import collections
import errno
import logging
import resource
import time

EXHAUSTED = frozenset((errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM))
"""errno values that say this process (or the machine) is out of files, buffers or memory."""


class Bucket:
    """A token bucket of ``rate`` tokens a second, at most ``burst`` kept.

    ``wait()`` takes a token and says how long to wait for it [s] (0 if there was one: the caller sleeps, so a
    sender that goes too fast waits and nobody else does); ``allow()`` takes one only if there is one (the caller
    drops what it would have cost).
    """

    def __init__(self, rate: float, burst: float) -> None:
        if not (rate > 0.0 and burst >= 1.0):
            raise ValueError(f"a bucket needs rate > 0 and burst >= 1, got rate={rate!r}, burst={burst!r}")
        self.rate, self.burst, self.tokens, self.t = float(rate), float(burst), float(burst), time.monotonic()

    def _fill(self) -> None:
        now = time.monotonic()
        self.tokens = min(self.burst, self.tokens + (now - self.t) * self.rate)
        self.t = now

    def wait(self) -> float:
        self._fill()
        self.tokens -= 1.0
        return 0.0 if self.tokens >= 0.0 else -self.tokens / self.rate

    def allow(self) -> bool:
        self._fill()
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class RateLog:
    """Warnings at most once per ``every_s`` per key, each saying how many times it happened since the last one."""

    def __init__(self, log: logging.Logger, every_s: float) -> None:
        self.log, self.every_s = log, float(every_s)
        self._t: dict[str, float] = {}
        self._n: collections.Counter[str] = collections.Counter()

    def __call__(self, key: str, text: str, *args: object) -> None:
        self._n[key] += 1
        now = time.monotonic()
        if now - self._t.get(key, -self.every_s) >= self.every_s:
            self.log.warning(text + " (%d times in the last %.0f s)", *args, self._n[key], self.every_s)
            self._t[key] = now
            self._n[key] = 0


def raise_file_limit() -> tuple[int, int]:
    """Raise this process's soft limit of open files to its hard limit; (soft, hard) after."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    want = hard if hard != resource.RLIM_INFINITY else max(soft, 1 << 20)
    if soft != resource.RLIM_INFINITY and soft < want:
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (want, hard))
            soft = want
        except (ValueError, OSError):
            pass
    return soft, hard
