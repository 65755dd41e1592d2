"""Whose connection this is: the socket's peer, or, from a proxy the operator trusts, the client the proxy names.

Every per-address limit of the front and of its workers (tabs, new tabs a second, lesson starts, wrong tokens,
the CPU budget) counts by one address. Behind a proxy every socket has the proxy's address, so the front takes
the client's address from the proxy, but only from the peers the operator names with ``--trusted-proxy``
(addresses or networks: :class:`Trusted`, as uvicorn's ``--forwarded-allow-ips`` or nginx's ``set_real_ip_from``):

- the PROXY protocol (HAProxy's ``send-proxy-v2``; version 1's text line too): a header before the request, read
  with the proxy-protocol library's parsers (:func:`read_proxy`). A ``LOCAL`` header (the proxy's own health
  check) names nobody: the connection is the proxy's own;
- else ``X-Forwarded-For`` (:func:`forwarded_client`): the rightmost address that is not a trusted proxy (each
  proxy appends the address it saw, so what a client wrote itself stands to the left of it and is never taken).

From any other peer the socket's address is the client's, and what it says in headers is ignored: a client
connecting directly cannot choose the address its limits count by.
"""

from __future__ import annotations

import asyncio
import ipaddress
from collections.abc import Iterable, Sequence

from proxyprotocol import ProxyProtocolSyntaxError
from proxyprotocol.result import ProxyResult
from proxyprotocol.v1 import ProxyProtocolV1
from proxyprotocol.v2 import ProxyProtocolV2

PROXY_V2_SIGNATURE = b"\r\n\r\n\x00\r\nQUIT\n"
"""The 12 bytes a PROXY protocol v2 header starts with (no HTTP request can)."""
PROXY_V1_PREFIX = b"PROXY "
MAX_V1_LINE = 107
"""Longest PROXY v1 line, with its CRLF (the protocol's own bound) [B]."""
MAX_V2_PAYLOAD = 2048
"""Longest v2 address block with its TLVs accepted [B] (HAProxy sends a few dozen bytes)."""
Network = ipaddress.IPv4Network | ipaddress.IPv6Network


class ProxyHeaderError(ValueError):
    """A trusted peer sent a PROXY header that is not one."""


def normal(host: str) -> str:
    """An address as the limits count it: IPv4-mapped IPv6 (``::ffff:10.0.0.7``) as IPv4, others as given."""
    try:
        ip = ipaddress.ip_address(host)
    except ValueError:
        return host
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        return str(ip.ipv4_mapped)
    return str(ip)


def network(text: str) -> Network:
    """One ``--trusted-proxy`` entry: an address (``10.0.0.5``, ``::1``) or a network (``10.0.0.0/8``); ValueError
    with a message a person reads otherwise."""
    text = text.strip()
    if not text:
        raise ValueError("an empty address")
    if text in ("*", "0.0.0.0/0", "::/0"):
        raise ValueError(f"{text!r} would trust every client to name its own address: name the proxy's addresses")
    try:
        return ipaddress.ip_network(text, strict=False)
    except ValueError:
        raise ValueError(f"{text!r} is not an IP address or network (e.g. 127.0.0.1, 10.0.0.0/8, ::1)") from None


class Trusted:
    """The peers whose word on a client's address is taken (none by default)."""

    def __init__(self, networks: Iterable[str | Network] = ()) -> None:
        self.networks: tuple[Network, ...] = tuple(n if not isinstance(n, str) else network(n) for n in networks)

    def __bool__(self) -> bool:
        return bool(self.networks)

    def __contains__(self, host: object) -> bool:
        if not self.networks or not isinstance(host, str):
            return False
        try:
            ip = ipaddress.ip_address(normal(host))
        except ValueError:
            return False
        return any(ip.version == n.version and ip in n for n in self.networks)

    def __str__(self) -> str:
        return ", ".join(str(n) for n in self.networks) or "none"


def _address(result: ProxyResult) -> str | None:
    """The client's address a parsed PROXY header names (None: LOCAL, UNKNOWN or a UNIX socket: nobody's)."""
    if not result.proxied:
        return None
    source = result.source
    if isinstance(source, tuple) and isinstance(source[0], ipaddress.IPv4Address | ipaddress.IPv6Address):
        return normal(str(source[0]))
    return None


def parse_proxy(data: bytes) -> str | None:
    """The client's address in a complete PROXY header (v2 binary or v1 text), None if it names nobody;
    ProxyHeaderError if ``data`` is not a valid header."""
    try:
        if data.startswith(PROXY_V2_SIGNATURE):
            result = ProxyProtocolV2().unpack(data)
            payload = int.from_bytes(data[14:16], "big")
            if len(data) != 16 + payload:
                raise ProxyHeaderError(f"a PROXY v2 header of {16 + payload} bytes followed by {len(data) - 16 - payload} more")
        elif data.startswith(PROXY_V1_PREFIX):
            if len(data) > MAX_V1_LINE:
                raise ProxyHeaderError(f"a PROXY v1 line longer than {MAX_V1_LINE} bytes")
            result = ProxyProtocolV1().unpack(data)
        else:
            raise ProxyHeaderError("not a PROXY header")
    except ProxyHeaderError:
        raise
    except (ProxyProtocolSyntaxError, ValueError, IndexError, UnicodeDecodeError) as exc:
        raise ProxyHeaderError(f"a malformed PROXY header ({type(exc).__name__}: {str(exc)[:80]})") from None
    except Exception as exc:  # the library's "incomplete" (a caller that passed a cut header) and anything else
        raise ProxyHeaderError(f"an incomplete PROXY header ({type(exc).__name__})") from None
    return _address(result)


async def read_proxy(reader: asyncio.StreamReader) -> tuple[str | None, bytes]:
    """From a trusted peer: (the client's address its PROXY header names, or None if it sent none or one naming
    nobody; the bytes read that are the request's own, to be put before the rest of its head).

    Raises ProxyHeaderError (a bad header) and asyncio.IncompleteReadError (the peer closed first)."""
    first = await reader.readexactly(len(PROXY_V2_SIGNATURE))  # an HTTP request line is longer than this
    if first == PROXY_V2_SIGNATURE:
        fixed = first + await reader.readexactly(4)
        payload = int.from_bytes(fixed[14:16], "big")
        if payload > MAX_V2_PAYLOAD:
            raise ProxyHeaderError(f"a PROXY v2 address block of {payload} bytes (at most {MAX_V2_PAYLOAD})")
        return parse_proxy(fixed + await reader.readexactly(payload)), b""
    if first.startswith(PROXY_V1_PREFIX):
        try:
            rest = await reader.readuntil(b"\r\n")
        except asyncio.LimitOverrunError:
            raise ProxyHeaderError(f"a PROXY v1 line longer than {MAX_V1_LINE} bytes") from None
        return parse_proxy(first + rest), b""
    return None, first


def forwarded_client(values: Sequence[str], peer: str, trusted: Trusted) -> str:
    """The client's address in the ``X-Forwarded-For`` values a trusted ``peer`` relayed (every such header, in
    order): the rightmost entry that is not itself a trusted proxy. ``peer`` if there is none, or if an entry on the
    way is not an address (a header that was not written by a proxy: nothing in it is believed)."""
    hops = [h.strip() for v in values for h in v.split(",")]
    for hop in reversed(hops):
        try:
            ip = normal(str(ipaddress.ip_address(hop)))
        except ValueError:
            return peer
        if ip not in trusted:
            return ip
    return peer
