"""A scripted client of the served page, for the tests and the benchmarks: websocket tabs that speak viser's
protocol as the page does, and the small HTTP, port and polling helpers they share.

A :class:`ScriptedTab` connects (the viser version as subprotocol, one
camera message, as the browser does), decodes every frame it receives,
remembers each widget's uuid by its label, the notifications it is shown,
and the simulated time the status line prints (``t = **1.23 s**``), and can
send what a page sends (a click, a value) or what a forged page could.
:class:`TabThread` runs one in a thread of its own for synchronous tests.

It is a client: it imports nothing of the server (viser's camera message is
named in app.serve.viser_hooks, the one home of viser's private names).

:data:`CHROMIUM` and :data:`CHROMIUM_ARGS`: the real browser the tests and benchmarks/page.py drive (Debian's
Chromium through Playwright, whose own download does not work here). :data:`LEAN_ARGS` and :func:`lean` make its
software WebGL cheaper for the tests (below).

``python -m testkit.scripted flood WS_URL LABEL N [VALUE,...]`` and ``... toggle WS_URL SECONDS RATE`` run a
forging tab in a process of its own (the tests' and benchmarks' attackers).
"""

from __future__ import annotations

import asyncio
import http.client
import re
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import msgspec.msgpack
import viser
import websockets
import websockets.asyncio.client
import zstandard

from app.serve.viser_hooks import ViewerCameraMessage

CAMERA = ViewerCameraMessage(
    wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.5, -1.1, 1.1), fov=1.0, near=0.01, far=100.0,
    image_height=720, image_width=1280, look_at=(0.25, 0.25, 0.35), up_direction=(0.0, 0.0, 1.0),
)  # fmt: skip
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
LEAN_ARGS = ["--webgl-antialiasing-mode=none"]
"""For the tests' browser: WebGL without multisampling. Chromium here draws WebGL in software (SwiftShader), and every
step Playwright takes waits for the page's main thread, busy drawing the scene while a run plays; the tests check
what the page shows and does, not how smooth its edges are. benchmarks/page.py measures the page as a person's
browser draws it, and with ``--lean`` as the tests draw it."""
LEAN_QUERY = "fixedDpr=0.5"
"""viser's client option (read from the page's address) that fixes the 3D canvas's resolution to half a CSS pixel per
pixel: a quarter of the pixels to draw. The page's layout, in CSS pixels, is the same."""
SIM_T = re.compile(r"t = \*\*(-?[0-9.]+) s\*\*")
_LOCAL = threading.local()  # a ZstdDecompressor must not be shared by threads (concurrent use corrupts its output)


def lean(url: str) -> str:
    """``url`` with :data:`LEAN_QUERY` added (for a page the tests open in Chromium)."""
    return url + ("&" if "?" in url else "?") + LEAN_QUERY


def _decompressor() -> zstandard.ZstdDecompressor:
    dz = getattr(_LOCAL, "dz", None)
    if dz is None:
        dz = _LOCAL.dz = zstandard.ZstdDecompressor()
    return dz


def decode(raw: bytes) -> list[dict[str, Any]]:
    """viser's wire format: [u64 size][u64 zsize][zstd msgpack][8-aligned raw buffers] -> its messages."""
    n = int.from_bytes(raw[:8], "little")
    m = int.from_bytes(raw[8:16], "little")
    return list(msgspec.msgpack.decode(_decompressor().decompress(raw[16 : 16 + m], max_output_size=n))["messages"])


def decode_with_buffers(raw: bytes) -> tuple[list[dict[str, Any]], list[memoryview]]:
    """:func:`decode`, and the raw buffers the messages point to (``{"__binary_index": i}``: a plot's arrays)."""
    n = int.from_bytes(raw[:8], "little")
    m = int.from_bytes(raw[8:16], "little")
    body = msgspec.msgpack.decode(_decompressor().decompress(raw[16 : 16 + m], max_output_size=n))
    buffers, off, view = [], 16 + m, memoryview(raw)
    for length in body.get("binaryBufferLengths", ()):
        off += (8 - off % 8) % 8
        buffers.append(view[off : off + length])
        off += length
    return list(body["messages"]), buffers


def encode(message: dict[str, Any]) -> bytes:
    """One client-to-server message (a dict with "type"), as the page encodes it."""
    return msgspec.msgpack.encode(message)


def click(uuid: str) -> bytes:
    return encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": True}})


def update(uuid: str, **updates: Any) -> bytes:
    return encode({"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates})


class ScriptedTab:
    def __init__(self, url: str, headers: dict[str, str] | None = None, source: str | None = None) -> None:
        """``source``: the loopback address to connect from (127.0.0.2 ... : another computer, for the front's per-client limits)."""
        self.url, self.headers, self.source = url, headers or {}, source
        self.uuid: dict[str, str] = {}  # widget label -> uuid (the first widget of that label)
        self.values: dict[str, Any] = {}  # uuid -> last value sent by the server
        self.disabled: dict[str, bool] = {}  # uuid -> whether the widget is shown disabled
        self.notifications: list[tuple[str, str]] = []
        self.markdown: list[str] = []
        self.sim: list[tuple[float, float]] = []  # (wall clock, simulated t shown)
        self.received = 0
        self.frames: list[float] = []  # wall clock of each frame received
        self.closed: str | None = None
        self.ws: Any = None

    async def run(self, stop: asyncio.Event, ready: Callable[[], None] | None = None) -> None:
        local: dict[str, Any] = {"local_addr": (self.source, 0)} if self.source else {}  # connect from that address
        try:
            async with websockets.asyncio.client.connect(
                self.url,
                subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")],
                max_size=None,
                compression=None,
                additional_headers=self.headers,
                open_timeout=30,
                **local,
            ) as ws:
                self.ws = ws
                await ws.send(encode(CAMERA.as_serializable_dict()))
                if ready is not None:
                    ready()
                while not stop.is_set():
                    try:
                        raw = await asyncio.wait_for(ws.recv(), timeout=0.2)
                    except asyncio.TimeoutError:
                        continue
                    assert isinstance(raw, bytes)
                    self.take(raw, time.monotonic())
        except websockets.exceptions.ConnectionClosed as exc:
            self.closed = f"closed {exc.rcvd.code if exc.rcvd else '?'}"
        except Exception as exc:
            self.closed = f"{type(exc).__name__}: {exc}"
        else:
            self.closed = "stopped"

    def take(self, raw: bytes, now: float) -> None:
        self.received += len(raw)
        self.frames.append(now)
        for msg in decode(raw):
            kind, props = msg.get("type", ""), msg.get("props") or {}
            if kind.startswith("Gui") and "label" in props and "uuid" in msg:
                self.uuid.setdefault(str(props["label"]), msg["uuid"])
            if "value" in msg and "uuid" in msg:
                self.values[msg["uuid"]] = msg["value"]
            if "disabled" in props and "uuid" in msg:
                self.disabled[msg["uuid"]] = bool(props["disabled"])
            if kind == "NotificationShowMessage":
                self.notifications.append((str(props.get("title", "")), str(props.get("body", ""))))
            texts = [props.get("_markdown")] if kind == "GuiMarkdownMessage" else []
            if kind == "GuiUpdateMessage":
                texts.append((msg.get("updates") or {}).get("_markdown"))
                if "value" in (msg.get("updates") or {}):
                    self.values[msg["uuid"]] = msg["updates"]["value"]
                if "disabled" in (msg.get("updates") or {}):
                    self.disabled[msg["uuid"]] = bool(msg["updates"]["disabled"])
            for text in texts:
                if isinstance(text, str) and text:
                    self.markdown.append(text)
                    found = SIM_T.search(text)
                    if found:
                        self.sim.append((now, float(found.group(1))))

    def longest_gap(self, since: float, until: float = float("inf")) -> float:
        """The longest wall-clock interval between two frames received in [since, until] [s]."""
        ts = [t for t in self.frames if since <= t <= until]
        return max((b - a for a, b in zip(ts, ts[1:], strict=False)), default=float("nan"))

    def rate(self, since: float, until: float = float("inf")) -> float:
        """Simulated seconds shown per wall second between two wall-clock instants (nan if too few samples)."""
        pts = [(w, t) for w, t in self.sim if since <= w <= until]
        if len(pts) < 2 or pts[-1][0] <= pts[0][0]:
            return float("nan")
        return (pts[-1][1] - pts[0][1]) / (pts[-1][0] - pts[0][0])


class TabThread:
    """A ScriptedTab on an event loop of its own thread; ``send`` from any thread."""

    def __init__(self, url: str, headers: dict[str, str] | None = None, source: str | None = None) -> None:
        self.tab = ScriptedTab(url, headers, source)
        self.loop = asyncio.new_event_loop()
        self._stop: asyncio.Event | None = None
        self._ready = threading.Event()
        self.thread = threading.Thread(target=self._main, daemon=True)

    def _main(self) -> None:
        asyncio.set_event_loop(self.loop)
        self._stop = asyncio.Event()
        self.loop.run_until_complete(self.tab.run(self._stop, self._ready.set))
        self._ready.set()

    def start(self, timeout: float = 30.0) -> TabThread:
        self.thread.start()
        self._ready.wait(timeout)
        return self

    def wait_for(self, cond: Callable[[ScriptedTab], Any], timeout: float = 30.0, what: str = "condition") -> Any:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            v = cond(self.tab)
            if v:
                return v
            if self.tab.closed is not None:
                raise AssertionError(f"the tab's connection ended ({self.tab.closed}) waiting for {what}")
            time.sleep(0.05)
        raise AssertionError(f"timed out after {timeout} s waiting for {what}")

    def send(self, *raws: bytes) -> None:
        async def go() -> None:
            for raw in raws:
                await self.tab.ws.send(raw)

        asyncio.run_coroutine_threadsafe(go(), self.loop).result(timeout=60)

    def stop(self) -> None:
        if self._stop is not None:
            self.loop.call_soon_threadsafe(self._stop.set)
        self.thread.join(timeout=10)

    def __enter__(self) -> TabThread:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


# ----------------------------------------------------------------------------- ports, polling, HTTP
def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def port_is_free(port: int) -> bool:
    """Whether ``port`` on 127.0.0.1 can be bound now (a bind without SO_REUSEADDR: a socket in TIME_WAIT counts as taken)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def wait_for(cond: Callable[[], Any], timeout: float = 20.0, what: str = "condition") -> Any:
    """Poll ``cond`` until it returns a true value (returned) or ``timeout`` s pass (AssertionError naming ``what``)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def get(
    port: int, path: str, headers: dict[str, str] | None = None, source: str = "127.0.0.1", timeout: float = 90.0
) -> tuple[int, dict[str, str], bytes]:
    """GET ``path`` from 127.0.0.1:``port`` from the loopback address ``source`` (127.0.0.2 ...: another computer):
    the status, the headers (lower-case names) and the body."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout, source_address=(source, 0))
    try:
        c.request("GET", path, headers=headers or {})
        r = c.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        c.close()


async def _flood(url: str, label: str, n: int, values: list[str] | None = None) -> None:
    """Connect, wait for the widget ``label``, send n forged clicks (or n values, cycling) as fast as the socket takes them."""
    tab, stop = ScriptedTab(url), asyncio.Event()
    reader = asyncio.create_task(tab.run(stop))
    while label not in tab.uuid:
        if tab.closed is not None:
            raise SystemExit(f"connection ended: {tab.closed}")
        await asyncio.sleep(0.05)
    print("flooding", flush=True)
    raws = [update(tab.uuid[label], value=v) for v in values] if values else [click(tab.uuid[label])]
    for i in range(n):
        await tab.ws.send(raws[i % len(raws)])
    print("sent", flush=True)
    await reader


async def _toggle(url: str, seconds: float, rate: float) -> None:
    """Connect, then toggle the robot (paper/ur5) and Compare, each ``rate`` times a second for ``seconds``, reading all."""
    tab, stop = ScriptedTab(url), asyncio.Event()
    reader = asyncio.create_task(tab.run(stop))
    while not ("robot" in tab.uuid and "Compare" in tab.uuid):
        if tab.closed is not None:
            raise SystemExit(f"connection ended: {tab.closed}")
        await asyncio.sleep(0.05)
    print("toggling", flush=True)
    t0, received0 = time.monotonic(), tab.received
    for i in range(int(seconds * rate)):
        await tab.ws.send(update(tab.uuid["robot"], value=("ur5", "paper")[i % 2]))
        await tab.ws.send(update(tab.uuid["Compare"], value=i % 2 == 0))
        await asyncio.sleep(max(0.0, t0 + (i + 1) / rate - time.monotonic()))
    print(f"received {(tab.received - received0) / (time.monotonic() - t0) / 1e6:.3f} MB/s", flush=True)
    stop.set()
    await reader


if __name__ == "__main__":
    import sys

    if len(sys.argv) in (5, 6) and sys.argv[1] == "flood":
        asyncio.run(_flood(sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5].split(",") if len(sys.argv) == 6 else None))
    elif len(sys.argv) == 5 and sys.argv[1] == "toggle":
        asyncio.run(_toggle(sys.argv[2], float(sys.argv[3]), float(sys.argv[4])))
    else:
        raise SystemExit("usage: python -m testkit.scripted flood WS_URL LABEL N [VALUE,VALUE...] | toggle WS_URL SECONDS RATE")
