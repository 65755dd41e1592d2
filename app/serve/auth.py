"""Who may use the front: the token, the teacher's secret, and how many wrong guesses an address may make.

With a token, a request without it (``?token=`` once, then the cookie the answer sets, which carries a digest
with an expiry: app.serve.web.Secret) gets a plain 403 page. With ``--shared``, the browser that opened the
teacher's address (``?teacher=``, then its cookie) is the teacher's: the front marks its websocket to the
worker with ``teacher_key``, the key the worker was started with. Wrong guesses of either from one address
past GUESS_RATE a second get 429.
"""

from __future__ import annotations

import collections
import secrets

from app.serve.limits import Bucket
from app.serve.web import COOKIE, TEACHER_COOKIE, Request, Secret, line, page

GUESS_RATE, GUESS_BURST = 10.0, 20.0
"""Wrong tokens (or teacher secrets) one address may try per second, sustained and in a burst."""
MAX_GUESSERS = 10_000
"""Addresses whose wrong guesses are counted at once (past it, the count starts again)."""


class Auth:
    """The token and the teacher's secret of one front (either may be None)."""

    def __init__(self, token: str | None, teacher: str | None, refused: collections.Counter[str]) -> None:
        self.token, self.teacher = token or None, teacher or None
        self.refused = refused  # why -> requests refused (the front's figure)
        self._token = Secret(self.token, "token", COOKIE) if self.token else None
        self._teacher = Secret(self.teacher, "teacher", TEACHER_COOKIE) if self.teacher else None
        self.teacher_key = secrets.token_hex(16)  # what the worker trusts as "this tab is the teacher's"
        self._guesses: dict[str, Bucket] = {}

    def authorise(self, req: Request, addr: str) -> bytes | tuple[bool, str]:
        """An answer that refuses the request, or (it comes from the teacher's browser, the cookies to set)."""
        cookies = ""
        checks: list[bool | None] = []
        for secret in (self._token, self._teacher):
            if secret is None:
                checks.append(None)
                continue
            given = secret.in_query(req)
            if given is None:
                given = secret.in_cookie(req)
            elif given:
                cookies += secret.set_cookie()
            checks.append(given)
        token_ok, teacher_ok = checks
        wrong = token_ok is False or teacher_ok is False
        if wrong:  # a guess: limited per address
            bucket = self._guesses.setdefault(addr, Bucket(GUESS_RATE, GUESS_BURST))
            if len(self._guesses) > MAX_GUESSERS:
                self._guesses = {addr: bucket}
            if not bucket.allow():
                self.refused["guesses"] += 1
                return line("429 Too Many Requests", "too many wrong tokens from this address; wait a few seconds", "Retry-After: 5\r\n")
        if self._token is not None and not token_ok:
            text = "This demonstrator needs its address with the token (<code>?token=...</code>); ask whoever started it."
            return page("403 Forbidden", "Forbidden", text)
        return bool(teacher_ok), cookies
