"""The front's attacks of issue 33 (a class behind one address, lesson tabs): who gets a place, and who keeps it.

Each attack starts its own ``python -m app`` (and HAProxy for ``class``) on loopback; students are scripted tabs
(testkit/scripted.py) connecting from their own loopback addresses (127.0.0.x: one computer each). Printed: one
table row per figure; measured on this machine, with its load (counts are what happened in this run).

  class:   through deploy/haproxy.cfg (loopback address, one server line) in front of one instance
           ``--workers 2 --max-tabs 4*N --trusted-proxy 127.0.0.1``, N students (--students, default 16) each
           open an app tab and a lesson tab (lesson i mod 10; a refused tab connects again, as the page does,
           up to 3 times): how many app tabs run (their simulated time advances), how many lesson tabs get
           their page, what was refused, and how many clients the instance counts. ``class-untrusted``: the
           same with the file as shipped before (no send-proxy-v2) and no --trusted-proxy: the whole class is
           the proxy's one address.
  spoof:   one computer connecting directly (an address the front does not trust) opens 8 tabs, each with an
           X-Forwarded-For header naming another address (and one with a PROXY header): how many get in
           (--tabs-per-client is 4).
  lessons: ten students from ten addresses open the ten lessons at once (a GET of the page, then its tab):
           how many 503 answers, the time until the last one has its page.
  quiet:   a reader opens lesson 7 and sends nothing for --quiet seconds (default 60; 600 is issue 33's 10
           minutes) while the instance runs with --lesson-idle 5 and --max-lessons 1 (room for one page), and a
           classmate asks for lesson 3 every 5 s: whether the reader's tab and page (same process) survive, and
           what the classmate got.

Usage: python benchmarks/flood_front.py [--attacks class,class-untrusted,spoof,lessons,quiet] [--students 16]
                                        [--quiet 60] [--json]
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the checkout (after PYTHONPATH): testkit is not installed

from testkit.scripted import TabThread, free_port, get  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ATTACKS = ("class", "class-untrusted", "spoof", "lessons", "quiet")
HAPROXY = shutil.which("haproxy") or "/usr/sbin/haproxy"
LESSONS = 10


def healthz(port: int) -> dict[str, Any]:
    return dict(json.loads(get(port, "/healthz")[2]))


@contextmanager
def instance(*options: str) -> Iterator[int]:
    """``python -m app`` on a free port with ``options``; its port."""
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "app", "--port", str(port), *options], cwd=ROOT, stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None and b"vpp-app: open" in proc.stdout.readline()
        yield port
    finally:
        proc.terminate()
        proc.wait(timeout=60)


@contextmanager
def haproxy(backend: int, proxy_header: bool = True) -> Iterator[int]:
    """HAProxy with deploy/haproxy.cfg on a loopback port, one server line for ``backend``; its port (without
    ``proxy_header``: no send-proxy-v2, the file as shipped before issue 33)."""
    text = (ROOT / "deploy" / "haproxy.cfg").read_text()
    if not proxy_header:
        text = text.replace(" send-proxy-v2", "")
    text = re.sub(r"^resolvers docker\n(?:[ \t]+.*\n)+", "", text, flags=re.M)
    port = free_port()
    text = text.replace("    bind :8080", f"    bind 127.0.0.1:{port}")
    text = re.sub(r"^    server-template .*\n", f"    server app0 127.0.0.1:{backend} check cookie app0\n", text, flags=re.M)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "haproxy.cfg"
        cfg.write_text(text)
        lb = subprocess.Popen([HAPROXY, "-db", "-f", str(cfg)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                try:
                    if get(port, "/healthz")[0] == 200:
                        break
                except OSError:
                    pass
                time.sleep(0.2)
            yield port
        finally:
            lb.terminate()
            lb.wait(timeout=10)


def wait(tab: TabThread, cond: Any, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if cond(tab.tab):
            return True
        if tab.tab.closed is not None:
            return False
        time.sleep(0.1)
    return False


def attempt(url: str, source: str, cond: Any, seconds: float, tries: int = 3) -> tuple[TabThread | None, str | None]:
    """A tab from ``source`` that reaches ``cond`` within ``seconds``, connecting again after a refusal (as the page
    does) up to ``tries`` times: (the tab, or None; the first refusal's status, if any)."""
    first: str | None = None
    for _ in range(tries):
        tab = TabThread(url, None, source).start(60)
        if wait(tab, cond, seconds):
            return tab, first
        first = first or refused(tab) or "no answer"
        tab.stop()
        time.sleep(2.0)
    return None, first


def runs(t: Any) -> bool:
    return len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1]


def has_page(t: Any) -> bool:
    return bool(t.uuid) or bool(t.markdown)


def refused(tab: TabThread) -> str | None:
    closed = tab.tab.closed or ""
    found = re.search(r"HTTP (\d{3})", closed)
    return found.group(1) if found else None


def start_lesson(port: int, n: int, source: str) -> int:
    """GET /lessons/n/ (starts the page if need be), following a "starting" page's ``Refresh`` as a browser does (for
    300 s at most): the last status, negative (-200, -503...) if a "starting" page came first."""
    deadline, first = time.monotonic() + 300.0, True
    while True:
        try:
            status, headers, _ = get(port, f"/lessons/{n}/", source=source, timeout=300)
        except OSError:
            return 0
        if status != 503 or "refresh" not in headers or time.monotonic() > deadline:
            return status if first else -status
        first = False
        time.sleep(float(headers["refresh"]))


# ----------------------------------------------------------------------------- the attacks
def attack_class(students: int, trusted: bool) -> list[tuple[str, str]]:
    options = ["--workers", "2", "--max-tabs", str(4 * students)] + (["--trusted-proxy", "127.0.0.1"] if trusted else [])
    with instance(*options) as backend, haproxy(backend, proxy_header=trusted) as lb:
        sources = [f"127.0.0.{100 + i}" for i in range(students)]
        apps = [attempt(f"ws://127.0.0.1:{lb}/", s, runs, 90) for s in sources]
        t0 = time.monotonic()
        statuses = [start_lesson(lb, i % LESSONS, s) for i, s in enumerate(sources)]  # in turn (a class, not a flood)
        lessons = [attempt(f"ws://127.0.0.1:{lb}/lessons/{i % LESSONS}/", s, has_page, 120) for i, s in enumerate(sources)]
        spent = time.monotonic() - t0
        health = healthz(backend)
        for t, _ in apps + lessons:
            if t is not None:
                t.stop()
    name = "class" if trusted else "class-untrusted"
    live, got = sum(t is not None for t, _ in apps), sum(t is not None for t, _ in lessons)
    retried = f"refused at first, each tried again up to 3 times: {_codes([c for _, c in apps])}"
    pages = f"{got}/{students} lesson tabs have their page ({spent:.0f} s for all)"
    counted = f"{health['clients']} clients for {health['tabs']} tabs"
    refused = _codes([c for _, c in lessons])
    return [
        (name, f"{live}/{students} app tabs run; {retried}"),
        (name, f"{pages}; page GETs {_codes(statuses)} (negative: after a 'starting' page); tabs refused at first: {refused}"),
        (name, f"the instance counts {counted}, {len(health['lessons'])} lesson pages running"),
    ]


def _codes(codes: list[Any]) -> str:
    seen: dict[str, int] = {}
    for c in codes:
        if c is not None:
            seen[str(c)] = seen.get(str(c), 0) + 1
    return ", ".join(f"{n}x {c}" for c, n in sorted(seen.items())) or "none"


def attack_spoof() -> list[tuple[str, str]]:
    with instance("--workers", "1", "--trusted-proxy", "127.0.0.1") as port:
        tabs = [TabThread(f"ws://127.0.0.1:{port}/", {"X-Forwarded-For": f"10.0.0.{i}"}, "127.0.0.77").start(60) for i in range(8)]
        live = sum(wait(t, runs, 60) for t in tabs)
        codes = [refused(t) for t in tabs]
        health = healthz(port)
        body = socket.inet_aton("10.0.0.99") + socket.inet_aton("127.0.0.1") + struct.pack("!HH", 1, 2)
        header = b"\r\n\r\n\x00\r\nQUIT\n\x21\x11" + struct.pack("!H", len(body)) + body
        with socket.create_connection(("127.0.0.1", port), timeout=30, source_address=("127.0.0.77", 0)) as s:
            s.sendall(header + b"GET / HTTP/1.1\r\nHost: x\r\n\r\n")
            proxy_answer = s.recv(12).decode(errors="replace")
        for t in tabs:
            t.stop()
    return [
        ("spoof", f"8 tabs from 127.0.0.77, each naming another address in X-Forwarded-For: {live} run, refused {_codes(codes)}"),
        ("spoof", f"the instance counts {health['clients']} client(s); a PROXY header from that untrusted address: {proxy_answer.strip()}"),
    ]


def attack_lessons() -> list[tuple[str, str]]:
    import concurrent.futures

    with instance("--workers", "1", "--max-tabs", "30") as port:
        sources = [f"127.0.0.{130 + i}" for i in range(LESSONS)]
        t0 = time.monotonic()
        with concurrent.futures.ThreadPoolExecutor(LESSONS) as pool:
            statuses = list(pool.map(lambda i: start_lesson(port, i, sources[i]), range(LESSONS)))
        tabs = [TabThread(f"ws://127.0.0.1:{port}/lessons/{i}/", None, sources[i]).start(60) for i in range(LESSONS)]
        got = sum(wait(t, has_page, 120) for t in tabs)
        spent = time.monotonic() - t0
        codes = [refused(t) for t in tabs]
        health = healthz(port)
        for t in tabs:
            t.stop()
    return [
        ("lessons", f"10 students on 10 lessons at once: page GETs {_codes(statuses)}; {got}/10 tabs have their page after {spent:.0f} s"),
        ("lessons", f"tabs refused: {_codes(codes)}; {len(health['lessons'])} lesson pages running"),
    ]


def attack_quiet(seconds: float) -> list[tuple[str, str]]:
    with instance("--workers", "1", "--lesson-idle", "5", "--max-lessons", "1") as port:
        start_lesson(port, 7, "127.0.0.150")
        reader = TabThread(f"ws://127.0.0.1:{port}/lessons/7/", None, "127.0.0.150").start(60)
        ok = wait(reader, has_page, 120)
        pid = healthz(port)["lessons"]
        asked: list[int] = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds and reader.tab.closed is None:
            asked.append(start_lesson(port, 3, "127.0.0.151"))
            time.sleep(5.0)
        quiet = time.monotonic() - t0
        after = healthz(port)["lessons"]
        closed = reader.tab.closed
        reader.stop()
    kept = ok and closed is None and after == pid
    tab = "open" if closed is None else closed
    return [
        ("quiet", f"a reader of lesson 7 quiet for {quiet:.0f} s (--lesson-idle 5): tab {tab}, page {'kept' if kept else 'lost'}"),
        ("quiet", f"a classmate's {len(asked)} requests for lesson 3 meanwhile (room for 1 page): {_codes(asked)}"),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--attacks", default=",".join(ATTACKS))
    ap.add_argument("--students", type=int, default=16)
    ap.add_argument("--quiet", type=float, default=60.0, help="seconds the reader of the quiet attack sends nothing")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows: list[tuple[str, str]] = []
    for name in [a for a in args.attacks.split(",") if a]:
        if name not in ATTACKS:
            ap.error(f"no attack {name!r}; there are {', '.join(ATTACKS)}")
        if name.startswith("class"):
            got = attack_class(args.students, trusted=name == "class")
        elif name == "spoof":
            got = attack_spoof()
        elif name == "lessons":
            got = attack_lessons()
        else:
            got = attack_quiet(args.quiet)
        rows += got
        for a, f in got:  # as soon as measured (a run of every attack takes long on a busy machine)
            print(f"[{a}] {f}", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps([{"attack": a, "figure": f} for a, f in rows], indent=1))
        return 0
    width = max(len(a) for a, _ in rows)
    print(f"{'attack':<{width}}  figure (measured on this machine, with its load)")
    for a, f in rows:
        print(f"{a:<{width}}  {f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
