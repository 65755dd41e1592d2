"""The little HTTP the front speaks: a request head parsed, its target rewritten, small answers, the token and its cookie.

The front reads only the head of a request (up to the blank line), decides where it goes from the
method, target and headers, and then relays it; these are its pieces. A head is parsed by the
websockets library's own HTTP/1.1 parser (the one the workers and lesson pages use, so the front
accepts what they accept: ``GET``, HTTP/1.1, at most 128 headers of at most 8 kB a line); anything
else is a 400 with one short line. One exception: a health checker's ``GET /healthz HTTP/1.0`` (HAProxy's
``option httpchk`` sends no Host header) is answered, since the front answers /healthz itself.

The token: the address ``?token=T`` sets a cookie that carries ``expiry.digest`` (an HMAC of the
expiry keyed by a hash of the token: the token itself never travels in a cookie, instances started
with the same token accept each other's cookies, and a cookie stops working after COOKIE_MAX_AGE_S).
Tokens are compared as UTF-8 bytes after percent-decoding, so any printable token works.
"""

from __future__ import annotations

import hashlib
import hmac
import html
import http.cookies
import time
import urllib.parse
from dataclasses import dataclass

from websockets import http11
from websockets.exceptions import SecurityError
from websockets.streams import StreamReader

COOKIE = "vpp_token"
"""Cookie that carries the token's digest once the address with ?token= was opened."""
TEACHER_COOKIE = "vpp_teacher"
"""Cookie that carries the teacher secret's digest (``--shared``) once the teacher's address was opened."""
COOKIE_MAX_AGE_S = 12 * 3600
"""How long a cookie set by the token's address lets a browser in [s] (a school day)."""
_PATH_SAFE = "/%:@!$&'()*+,;=-._~"


def page(status: str, title: str, text: str, headers: str = "") -> bytes:
    """A complete HTTP/1.1 answer with a small HTML page; the connection closes after it. ``text`` is HTML: escape what a client sent."""
    body = (
        f'<!doctype html><html><head><meta charset="utf-8"><title>{title}</title></head>'
        f'<body style="font-family:sans-serif;max-width:40em;margin:3em auto"><h1>{title}</h1><p>{text}</p></body></html>'
    ).encode()
    return (
        f"HTTP/1.1 {status}\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {len(body)}\r\n"
        f"Cache-Control: no-store\r\nConnection: close\r\n{headers}\r\n"
    ).encode() + body


def line(status: str, text: str, headers: str = "") -> bytes:
    """A complete HTTP/1.1 answer whose body is one short line of plain text."""
    body = (text.replace("\r", " ").replace("\n", " ")[:200] + "\n").encode()
    return (
        f"HTTP/1.1 {status}\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {len(body)}\r\n"
        f"Cache-Control: no-store\r\nConnection: close\r\n{headers}\r\n"
    ).encode() + body


@dataclass
class Request:
    method: str
    target: str  # as sent (percent-encoded; bytes beyond ASCII as surrogate escapes)
    version: str
    headers: dict[str, str]  # lower-case names
    forwarded_for: tuple[str, ...] = ()  # every X-Forwarded-For header, in order (believed from a trusted proxy only)

    @property
    def path(self) -> str:
        """The target's path, as sent (``//a/b`` stays a path: the front never reads a host from it)."""
        return self.target.split("?", 1)[0]

    @property
    def raw_query(self) -> bytes:
        return self.target.partition("?")[2].encode("ascii", "surrogateescape")

    @property
    def query(self) -> dict[bytes, list[bytes]]:
        """The query's fields, percent-decoded, as bytes (any byte a field holds, UTF-8 or not: surrogate escapes
        through the str API, since parse_qs of bytes re-encodes its results as ASCII and fails on a letter like é)."""
        text = self.raw_query.decode("ascii", "surrogateescape")
        fields = urllib.parse.parse_qs(text, keep_blank_values=True, encoding="utf-8", errors="surrogateescape")
        return {_bytes(k): [_bytes(v) for v in vs] for k, vs in fields.items()}

    @property
    def is_websocket(self) -> bool:
        return self.headers.get("upgrade", "").lower() == "websocket"

    def cookie(self, name: str) -> str | None:
        jar = http.cookies.SimpleCookie()
        try:
            jar.load(self.headers.get("cookie", ""))
        except http.cookies.CookieError:
            return None
        return jar[name].value if name in jar else None


def _bytes(text: str) -> bytes:
    return text.encode("utf-8", "surrogateescape")


HEALTH_1_0 = b"GET /healthz HTTP/1.0\r\n"
"""The request line of an HTTP/1.0 health check, the one HTTP/1.0 request the front answers."""


def parse_head(head: bytes) -> Request | str:
    """The request of a head (up to and with its blank line), or why it is not one the app serves (one short line)."""
    if head.startswith(HEALTH_1_0):  # parsed as HTTP/1.1, with the Host header HTTP/1.0 need not send
        head = b"GET /healthz HTTP/1.1\r\nHost: health-check\r\n" + head[len(HEALTH_1_0) :]
    reader = StreamReader()
    reader.feed_data(head)
    reader.feed_eof()
    parser = http11.Request.parse(reader.read_line)
    try:
        next(parser)
    except StopIteration as done:
        req: http11.Request = done.value
    except (EOFError, SecurityError, ValueError, NotImplementedError) as exc:
        return str(exc).split(":", 1)[0][:100] or type(exc).__name__
    else:
        return "incomplete request head"
    headers = {k.lower(): v for k, v in req.headers.raw_items()}
    return Request("GET", req.path, "HTTP/1.1", headers, tuple(req.headers.get_all("X-Forwarded-For")))


def with_target(head: bytes, target: str) -> bytes:
    """The request head with its request-line target replaced."""
    first, rest = head.split(b"\r\n", 1)
    method, _, version = first.split(b" ")
    return b" ".join((method, target.encode("ascii", "surrogateescape"), version)) + b"\r\n" + rest


def with_headers(head: bytes, drop: str, add: dict[str, str] | None = None) -> bytes:
    """The head without any header named ``drop`` (case-insensitive), with the ``add`` headers after the request line."""
    lines = head.split(b"\r\n")
    name = drop.lower().encode()
    kept = [lines[0]] + [f"{k}: {v}".encode() for k, v in (add or {}).items()]
    kept += [ln for ln in lines[1:] if ln.split(b":", 1)[0].strip().lower() != name]
    return b"\r\n".join(kept)


def local_location(req: Request, drop: tuple[bytes, ...]) -> str:
    """Where to send the browser after a query that set a cookie: this server's own path (never ``//host``), the
    ``drop`` fields removed from the query, every byte outside the path's safe set percent-encoded."""
    path = "/" + req.path.lstrip("/\\")
    path = urllib.parse.quote(path.encode("ascii", "surrogateescape"), safe=_PATH_SAFE)
    query = [(k, v) for k, vs in req.query.items() if k not in drop for v in vs]
    return path + ("?" + urllib.parse.urlencode(query) if query else "")


def escape(text: str) -> str:
    """Text a client sent, safe inside the answer page (HTML-escaped, surrogates shown as replacement characters)."""
    return html.escape(text.encode("utf-8", "surrogateescape").decode("utf-8", "replace"))


class Secret:
    """A secret (the token, or the teacher's): recognised in a query as bytes, vouched for by a cookie that carries
    an expiry and a digest, never the secret."""

    def __init__(self, secret: str, field: str, cookie: str, max_age_s: int = COOKIE_MAX_AGE_S) -> None:
        self.raw = secret.encode("utf-8", "surrogateescape")
        self.field, self.cookie_name, self.max_age_s = field.encode(), cookie, int(max_age_s)
        self._key = hashlib.sha256(b"vpp-app cookie key\0" + self.field + b"\0" + self.raw).digest()

    def in_query(self, req: Request) -> bool | None:
        """True if the query carries the secret, False if it carries a wrong one, None if it carries none."""
        given = req.query.get(self.field)
        if given is None:
            return None
        return any(hmac.compare_digest(g, self.raw) for g in given)

    def _digest(self, expiry: int) -> str:
        return hmac.new(self._key, str(expiry).encode(), hashlib.sha256).hexdigest()

    def set_cookie(self, now: float | None = None) -> str:
        """The Set-Cookie header line (with its CRLF)."""
        expiry = int(now if now is not None else time.time()) + self.max_age_s
        return (
            f"Set-Cookie: {self.cookie_name}={expiry}.{self._digest(expiry)}; Path=/; Max-Age={self.max_age_s}; "
            "HttpOnly; SameSite=Strict\r\n"
        )

    def in_cookie(self, req: Request, now: float | None = None) -> bool | None:
        """True if the request's cookie vouches for the secret, False if it carries a bad or expired one, None if none."""
        value = req.cookie(self.cookie_name)
        if value is None:
            return None
        expiry, _, digest = value.partition(".")
        if not expiry.isdigit() or len(expiry) > 12 or int(expiry) < (now if now is not None else time.time()):
            return False
        return hmac.compare_digest(digest.encode(), self._digest(int(expiry)).encode())
