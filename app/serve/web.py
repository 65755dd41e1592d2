"""The little HTTP the front speaks: a request head parsed, its target rewritten, a small answer page, the token.

The front reads only the head of a request (up to the blank line), decides where it goes from the
method, target and headers, and then copies bytes; these are its pieces.
"""

from __future__ import annotations

import hmac
import http.cookies
import urllib.parse
from dataclasses import dataclass

COOKIE = "vpp_token"
"""Cookie that carries the token once the address with ?token= was opened."""


def page(status: str, title: str, text: str, headers: str = "") -> bytes:
    """A complete HTTP/1.1 answer with a small HTML page; the connection closes after it."""
    body = (
        f'<!doctype html><html><head><meta charset="utf-8"><title>{title}</title></head>'
        f'<body style="font-family:sans-serif;max-width:40em;margin:3em auto"><h1>{title}</h1><p>{text}</p></body></html>'
    ).encode()
    return (
        f"HTTP/1.1 {status}\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {len(body)}\r\n"
        f"Cache-Control: no-store\r\nConnection: close\r\n{headers}\r\n"
    ).encode() + body


@dataclass
class Request:
    method: str
    target: str
    version: str
    headers: dict[str, str]

    @property
    def path(self) -> str:
        return urllib.parse.urlsplit(self.target).path

    @property
    def query(self) -> dict[str, list[str]]:
        return urllib.parse.parse_qs(urllib.parse.urlsplit(self.target).query)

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


def parse_head(head: bytes) -> Request | None:
    try:
        lines = head.decode("latin-1").split("\r\n")
        method, target, version = lines[0].split(" ")
    except (UnicodeDecodeError, ValueError):
        return None
    headers: dict[str, str] = {}
    for line in lines[1:]:
        if ":" in line:
            k, v = line.split(":", 1)
            headers[k.strip().lower()] = v.strip()
    return Request(method, target, version, headers)


def with_target(head: bytes, target: str) -> bytes:
    """The request head with its request-line target replaced."""
    first, rest = head.split(b"\r\n", 1)
    method, _, version = first.split(b" ")
    return b" ".join((method, target.encode("latin-1"), version)) + b"\r\n" + rest


def authorised(req: Request, token: str | None) -> tuple[bool, bool]:
    """(the request may pass, it came with the token in its query: answer with the cookie)."""
    if token is None:
        return True, False
    expected = token.encode()
    for given in req.query.get("token", []):
        if hmac.compare_digest(given.encode(), expected):
            return True, True
    cookie = req.cookie(COOKIE)
    return cookie is not None and hmac.compare_digest(cookie.encode(), expected), False
