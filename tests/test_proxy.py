"""Whose address a connection counts as (app.serve.clients): the socket's, or from a trusted proxy the client it names.

The parsers and the trust rule are checked on bytes (PROXY v2 headers built here, as HAProxy sends them); the
slow tests run a front with ``trusted_proxies=["127.0.0.1"]`` and connect from other loopback addresses
(127.0.0.x: other computers), directly and as the proxy, and read the address each open tab was given.
"""

from __future__ import annotations

import base64
import os
import socket
import struct
from collections.abc import Iterator

import pytest
import viser

from app.main import build_parser, main
from app.serve.clients import (
    MAX_V2_PAYLOAD,
    PROXY_V2_SIGNATURE,
    ProxyHeaderError,
    Trusted,
    forwarded_client,
    network,
    parse_proxy,
)
from app.serve.front import Front
from testkit.scripted import TabThread, free_port, wait_for


def v2(src: str, dst: str = "127.0.0.1", command: int = 0x21, family: int = 0x11, tlv: bytes = b"") -> bytes:
    """A PROXY protocol v2 header (command 0x21: version 2, PROXY; family 0x11: TCP over IPv4)."""
    body = socket.inet_aton(src) + socket.inet_aton(dst) + struct.pack("!HH", 40000, 8080) + tlv
    return PROXY_V2_SIGNATURE + bytes((command, family)) + struct.pack("!H", len(body)) + body


def v2_ipv6(src: str, dst: str = "::1") -> bytes:
    body = socket.inet_pton(socket.AF_INET6, src) + socket.inet_pton(socket.AF_INET6, dst) + struct.pack("!HH", 40000, 8080)
    return PROXY_V2_SIGNATURE + bytes((0x21, 0x21)) + struct.pack("!H", len(body)) + body


LOCAL = PROXY_V2_SIGNATURE + bytes((0x20, 0x00)) + b"\x00\x00"
"""What HAProxy's health check sends: LOCAL, no address (the connection is the proxy's own)."""


# ----------------------------------------------------------------------------- the header, the trust
def test_a_proxy_v2_header_names_the_client() -> None:
    assert parse_proxy(v2("127.0.0.12")) == "127.0.0.12"
    assert parse_proxy(v2("10.1.2.3", tlv=b"\x04\x00\x03abc")) == "10.1.2.3"  # a TLV (here a NOOP) is skipped
    assert parse_proxy(v2_ipv6("2001:db8::7")) == "2001:db8::7"
    assert parse_proxy(v2_ipv6("::ffff:10.0.0.9")) == "10.0.0.9"  # an IPv4-mapped address counts as the IPv4 one
    assert parse_proxy(LOCAL) is None
    assert parse_proxy(b"PROXY TCP4 10.1.2.3 127.0.0.1 4444 80\r\n") == "10.1.2.3"  # version 1's text line
    assert parse_proxy(b"PROXY UNKNOWN\r\n") is None


@pytest.mark.parametrize(
    "bad",
    [
        v2("1.2.3.4", command=0x31),  # version 3
        v2("1.2.3.4", command=0x2F),  # no such command
        v2("1.2.3.4")[:20],  # cut
        v2("1.2.3.4") + b"GET",  # longer than it says
        b"PROXY TCP4 a b c d\r\n",
        b"PROXY TCP4 1.2.3.4\r\n",
        b"PROXY TCP4 1.2.3.4 5.6.7.8 1 99999\r\n",
        b"PROXY " + b"1" * 200 + b"\r\n",
        b"GET / HTTP/1.1\r\n",
    ],
    ids=["v3", "command", "cut", "longer", "v1-words", "v1-short", "v1-port", "v1-long", "http"],
)
def test_anything_else_is_refused_as_a_bad_header(bad: bytes) -> None:
    with pytest.raises(ProxyHeaderError):
        parse_proxy(bad)


def test_only_named_peers_are_trusted() -> None:
    t = Trusted(["127.0.0.1", "10.0.0.0/8", "::1"])
    assert "127.0.0.1" in t and "::ffff:127.0.0.1" in t and "10.200.3.4" in t and "::1" in t
    assert "127.0.0.2" not in t and "192.168.1.1" not in t and "not an address" not in t
    assert "127.0.0.1" not in Trusted()  # nobody by default
    for entry, why in (("*", "every client"), ("0.0.0.0/0", "every client"), ("10.0.0.300", "not an IP"), ("", "empty")):
        with pytest.raises(ValueError, match=why):
            network(entry)


def test_x_forwarded_for_gives_the_rightmost_address_no_trusted_proxy_wrote() -> None:
    t = Trusted(["127.0.0.1", "10.0.0.0/8"])
    assert forwarded_client(["127.0.0.12"], "127.0.0.1", t) == "127.0.0.12"
    # a client's own header stands to the left of what the proxy appended: never taken
    assert forwarded_client(["6.6.6.6, 127.0.0.12"], "127.0.0.1", t) == "127.0.0.12"
    assert forwarded_client(["6.6.6.6", "127.0.0.12"], "127.0.0.1", t) == "127.0.0.12"  # two headers, in order
    assert forwarded_client(["203.0.113.5, 10.0.0.3"], "127.0.0.1", t) == "203.0.113.5"  # through two proxies
    assert forwarded_client(["127.0.0.12, junk"], "127.0.0.1", t) == "127.0.0.1"  # not a proxy's: nothing believed
    assert forwarded_client([], "127.0.0.1", t) == "127.0.0.1"


# ----------------------------------------------------------------------------- the options
def test_every_per_address_limit_is_an_option_and_bad_values_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    args = build_parser().parse_args(
        "--trusted-proxy 127.0.0.1,10.0.0.0/8 --trusted-proxy ::1 --tabs-per-client 0 --handshake-rate 0 "
        "--handshake-burst 90 --lesson-start-rate 1 --lesson-start-burst 30 --cpu-per-client 0 --cpu-burst 20".split()
    )
    assert args.trusted_proxy == [["127.0.0.1", "10.0.0.0/8"], ["::1"]]
    assert (args.tabs_per_client, args.handshake_rate, args.handshake_burst) == (0, 0.0, 90)
    assert (args.lesson_start_rate, args.lesson_start_burst, args.cpu_per_client, args.cpu_burst) == (1.0, 30, 0.0, 20.0)
    for bad, said in (
        ("--trusted-proxy *", "every client"),
        ("--trusted-proxy 10.0.0.1,example.org", "not an IP"),
        ("--handshake-rate -1", "between"),
        ("--handshake-rate nan", "finite"),
        ("--handshake-burst 0", "between 1 and"),
        ("--lesson-start-rate inf", "finite"),
        ("--lesson-start-burst 1.5", "integer"),
        ("--cpu-per-client 2", "between 0 and 1"),
        ("--cpu-burst 0", "> 0"),
        ("--tabs-per-client -3", ">= 0"),
    ):
        assert main(bad.split()) == 2
        err = capsys.readouterr().err
        assert err.startswith("vpp-app: error: ") and said in err and err.count("\n") == 1, (bad, err)


def test_the_cpu_budget_options_set_the_workers_budget() -> None:
    from app.main import Unlimited, set_budget
    from app.serve.budget import CPU_BURST, CPU_RATE, Budgets
    from app.serve.guard import Options
    from app.serve.supervision import budget_args

    assert budget_args(None, None) == []
    assert budget_args(0.5, 4.0) == ["--cpu-per-client", "0.5", "--cpu-burst", "4.0"]
    args = build_parser().parse_args(["--worker", *budget_args(0.5, 4.0)])  # what a worker is started with

    def base(b: Budgets) -> tuple[float, float]:  # the rate and burst set (before any scaling by what the worker gets)
        return vars(b).get("_rate", b.rate), vars(b).get("_burst", b.burst)

    budgets = set_budget(Options(), args.cpu_per_client, args.cpu_burst)
    assert base(budgets) == (0.5, 4.0)
    assert base(set_budget(Options(), None, None)) == (CPU_RATE, CPU_BURST)
    free = set_budget(Options(), 0.0, None)
    assert isinstance(free, Unlimited)
    free.charge("10.0.0.1", 100.0)
    assert free.wait("10.0.0.1") == 0.0 and free.charged["10.0.0.1"] == 100.0  # counted, never waits


# ----------------------------------------------------------------------------- a front behind a trusted proxy
@pytest.fixture(scope="module")
def proxied() -> Iterator[Front]:
    f = Front("127.0.0.1", free_port(), 1, max_tabs=20, tabs_per_client=1, trusted_proxies=["127.0.0.1"]).start()
    try:
        yield f
    finally:
        f.stop()


def handshake(port: int, prefix: bytes = b"", headers: str = "", source: str = "127.0.0.1") -> tuple[socket.socket, bytes]:
    """A raw websocket handshake to the front from ``source`` (``prefix``: a PROXY header before it); the socket,
    left open, and the answer's first bytes."""
    s = socket.create_connection(("127.0.0.1", port), timeout=30, source_address=(source, 0))
    key = base64.b64encode(os.urandom(16)).decode()
    head = (
        f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: viser-v{viser.__version__}\r\n"
        f"{headers}\r\n"
    )
    s.sendall(prefix + head.encode())
    return s, s.recv(12)


def addresses(front: Front) -> list[str]:
    return sorted(p.addr for p in front.places.values())


@pytest.mark.slow
def test_from_the_trusted_proxy_the_proxy_v2_header_names_each_client(proxied: Front) -> None:
    socks = []
    try:
        for i in (21, 22, 23):  # three students behind the proxy: one tab each (tabs_per_client=1), not one between them
            s, first = handshake(proxied.port, v2(f"10.0.0.{i}"), "X-Forwarded-For: 6.6.6.6\r\n")  # the header names, not XFF
            socks.append(s)
            assert first.startswith(b"HTTP/1.1 101"), first
        assert addresses(proxied) == ["10.0.0.21", "10.0.0.22", "10.0.0.23"]
        s, first = handshake(proxied.port, v2("10.0.0.21"))  # the first student's second tab: their own limit
        socks.append(s)
        assert first.startswith(b"HTTP/1.1 429"), first
        s, first = handshake(proxied.port, LOCAL)  # the proxy's own connection (no client named): the proxy's address
        socks.append(s)
        assert first.startswith(b"HTTP/1.1 101") and "127.0.0.1" in addresses(proxied)
    finally:
        for s in socks:
            s.close()


@pytest.mark.slow
def test_from_the_trusted_proxy_x_forwarded_for_names_the_client(proxied: Front) -> None:
    wait_for(lambda: not proxied.places, 30, "the earlier tests' tabs to close")
    s, first = handshake(proxied.port, headers="X-Forwarded-For: 6.6.6.6, 10.0.0.31\r\n")
    try:
        assert first.startswith(b"HTTP/1.1 101") and addresses(proxied) == ["10.0.0.31"]
    finally:
        s.close()


@pytest.mark.slow
def test_a_direct_client_cannot_choose_its_address(proxied: Front) -> None:
    """From an address that is not a trusted proxy, a PROXY header is no request, and X-Forwarded-For is ignored."""
    wait_for(lambda: not proxied.places, 30, "the earlier tests' tabs to close")
    s, first = handshake(proxied.port, v2("10.0.0.41"), source="127.0.0.5")
    s.close()
    assert first.startswith(b"HTTP/1.1 400"), first
    tab = TabThread(f"ws://127.0.0.1:{proxied.port}/", {"X-Forwarded-For": "10.0.0.42"}, "127.0.0.5").start()
    try:
        tab.wait_for(lambda t: t.received > 0, 60, "the tab's first messages")
        assert addresses(proxied) == ["127.0.0.5"]
        s, first = handshake(proxied.port, headers="X-Forwarded-For: 10.0.0.43\r\n", source="127.0.0.5")
        s.close()
        assert first.startswith(b"HTTP/1.1 429"), first  # a second tab of 127.0.0.5: a spoof escapes no limit
    finally:
        tab.stop()


@pytest.mark.slow
def test_a_bad_proxy_header_from_the_trusted_proxy_closes_that_connection_only(proxied: Front) -> None:
    before = proxied.refused["proxy-header"]
    for bad in (v2("1.2.3.4", command=0x31), PROXY_V2_SIGNATURE + b"\x21\x11" + struct.pack("!H", MAX_V2_PAYLOAD + 1)):
        with socket.create_connection(("127.0.0.1", proxied.port), timeout=30) as s:
            s.sendall(bad)
            try:
                got = s.recv(100)
            except ConnectionResetError:
                got = b""
            assert got == b""  # closed, nothing answered
    assert proxied.refused["proxy-header"] == before + 2
    s, first = handshake(proxied.port, v2("10.0.0.51"))
    s.close()
    assert first.startswith(b"HTTP/1.1 101")
