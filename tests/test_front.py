"""The app's one port (app.serve.front): token, health, lesson pages routed, the tab limit, supervised workers,
and nothing left behind after any process of the app is killed.

A Front starts real worker processes (``python -m app --worker``); scripted tabs (testkit/scripted.py) speak
viser's protocol through it.
"""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.serve.front import Front
from testkit.scripted import TabThread, click, free_port, get, lean, port_is_free, update, wait_for

pytestmark = pytest.mark.slow  # every test here starts the front (python -m app: worker and lesson processes)

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "s3cret-classroom"
COOKIE: dict[str, str] = {}  # the cookie the token's address sets (a digest with an expiry), filled by the fixture


def cookie_of(port: int, query: str) -> str:
    """The Cookie header a browser sends after opening ``/?{query}`` (the 303's Set-Cookie lines)."""
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        c.request("GET", f"/?{query}")
        r = c.getresponse()
        r.read()
        return "; ".join(v.split(";", 1)[0] for k, v in r.getheaders() if k.lower() == "set-cookie")
    finally:
        c.close()


@pytest.fixture(scope="module")
def front() -> Iterator[Front]:
    f = Front("127.0.0.1", free_port(), 2, token=TOKEN, max_tabs=3).start()
    try:
        COOKIE["Cookie"] = cookie_of(f.port, f"token={TOKEN}")
        yield f
    finally:
        f.stop()


def live_tab(port: int, path: str = "/", headers: dict[str, str] | None = None, source: str | None = None) -> TabThread:
    """A scripted tab whose session is seen to run (its status line's simulated time advances); ``source``: from that
    loopback address (another computer)."""
    tab = TabThread(f"ws://127.0.0.1:{port}{path}", headers if headers is not None else COOKIE, source).start()
    tab.wait_for(lambda t: len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1], 60, "the session's time to advance")
    return tab


wait_until = wait_for  # the suite's one poller (testkit.scripted)


# ----------------------------------------------------------------------------- token and health
def test_health_answers_without_the_token(front: Front) -> None:
    status, _, body = get(front.port, "/healthz")
    assert status == 200
    assert json.loads(body)["workers"] == 2
    # a health checker's HTTP/1.0 request without a Host header (HAProxy's option httpchk) is answered too
    with socket.create_connection(("127.0.0.1", front.port), timeout=10) as s:
        s.sendall(b"GET /healthz HTTP/1.0\r\n\r\n")
        answer = b"".join(iter(lambda: s.recv(65536), b""))
    assert answer.startswith(b"HTTP/1.1 200") and b'"workers": 2' in answer


def test_without_the_token_a_plain_403_page(front: Front) -> None:
    for path in ("/", "/index.html", "/lessons/3/", "/?token=wrong"):
        status, headers, body = get(front.port, path)
        assert status == 403, path
        assert b"token" in body and "set-cookie" not in headers
    tab = TabThread(f"ws://127.0.0.1:{front.port}/", {}).start()
    tab.wait_for(lambda t: t.closed, 20, "the refused websocket")
    assert "403" in str(tab.tab.closed)
    tab.stop()


def test_the_token_once_in_the_query_then_the_cookie(front: Front) -> None:
    status, headers, _ = get(front.port, f"/?token={TOKEN}")
    assert status == 303 and headers["location"] == "/"
    assert headers["set-cookie"].startswith("vpp_token=") and "HttpOnly" in headers["set-cookie"]
    assert TOKEN not in headers["set-cookie"] and "Max-Age=" in headers["set-cookie"]  # a digest with an expiry, not the token
    status, _, body = get(front.port, "/", COOKIE)
    assert status == 200 and b"<html" in body[:500].lower()
    assert front.url.endswith(f"/?token={TOKEN}")
    tab = live_tab(front.port)
    tab.stop()


def test_the_printed_address_carries_the_token() -> None:
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "--port", str(port), "--workers", "1", "--token", "abc"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert f"http://127.0.0.1:{port}/?token=abc" in line
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    assert port_is_free(port)


# ----------------------------------------------------------------------------- lessons through the one port
def test_a_lesson_page_and_its_websocket_are_served_under_lessons_n(front: Front) -> None:
    assert get(front.port, "/lessons/99/", COOKIE)[0] == 404
    status, headers, _ = get(front.port, "/lessons/2", COOKIE)
    assert status == 301 and headers["location"] == "/lessons/2/"
    status, _, body = get(front.port, "/lessons/2/", COOKIE)  # starts the page (once)
    assert status == 200 and b"<html" in body[:500].lower()
    with TabThread(f"ws://127.0.0.1:{front.port}/lessons/2/", COOKIE).start() as tab:
        tab.wait_for(lambda t: any("barrier" in m.lower() for m in t.markdown), 60, "the lesson's text")
    assert sum(1 for p in front.lessons._procs if p.poll() is None) == 1


def test_a_lesson_page_is_guarded_like_the_app(front: Front) -> None:
    """A lesson page is shared by the whole class: a forged value there is refused (app.serve.guard), with a notification."""
    with TabThread(f"ws://127.0.0.1:{front.port}/lessons/2/", COOKIE).start() as tab:
        tab.wait_for(lambda t: "pulse FE [N]" in t.uuid, 90, "the lesson's widgets")
        tab.send(update(tab.tab.uuid["pulse FE [N]"], value="a lot"))
        tab.wait_for(lambda t: any("takes a number" in b for _, b in t.notifications), 20, "the refusal")


def test_the_lessons_menu_links_to_the_one_port(front: Front) -> None:
    tab = live_tab(front.port)
    try:
        tab.send(click(tab.tab.uuid["Open lesson"]))
        link = tab.wait_for(lambda t: [m for m in t.markdown if "/lessons/1/" in m], 20, "the lesson link")
        assert "http" not in link[0]  # a path on the page's own address, not another port
    finally:
        tab.stop()


# ----------------------------------------------------------------------------- the tab limit
def test_past_max_tabs_a_server_is_full_page_and_the_others_run_on(front: Front) -> None:
    tabs = [live_tab(front.port) for _ in range(3)]
    try:
        status, _, body = get(front.port, "/", COOKIE)
        assert status == 503 and b"full" in body
        extra = TabThread(f"ws://127.0.0.1:{front.port}/", COOKIE).start()
        extra.wait_for(lambda t: t.closed, 20, "the refused websocket")
        assert "503" in str(extra.tab.closed)
        extra.stop()
        t = tabs[0].tab.sim[-1][1]
        tabs[0].wait_for(lambda tab: tab.sim[-1][1] > t + 0.5, 10, "the first tab to run on")
    finally:
        for tab in tabs:
            tab.stop()
    wait_until(lambda: get(front.port, "/", COOKIE)[0] == 200, 10, "a place to free")


# ----------------------------------------------------------------------------- supervision
def test_a_killed_worker_is_restarted_within_seconds(front: Front) -> None:
    old = front.workers[0].proc.pid
    n = len(front.restarts)
    os.kill(old, signal.SIGKILL)
    wait_until(lambda: len(front.restarts) > n, 60, "the restart")
    seconds = front.restarts[-1][0]
    assert front.workers[0].proc.pid != old and front.workers[0].alive
    assert seconds < 30.0, f"restart took {seconds:.1f} s"
    print(f"worker restarted {seconds:.2f} s after its death was seen")
    tabs = [live_tab(front.port) for _ in range(2)]  # both workers serve tabs again
    try:
        assert sorted(front.tabs()) == [1, 1]
    finally:
        for tab in tabs:
            tab.stop()


# ----------------------------------------------------------------------------- nothing left behind
def children(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    kids = [int(c) for c in f.read().split()]
                out.update(kids)
                todo.extend(kids)
        except OSError:
            pass
    return out


def running(pid: int) -> bool:
    """True iff pid is a live process (a zombie waiting for its parent to collect it is not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def listening_ports(pids: set[int]) -> set[int]:
    """TCP ports in LISTEN state owned by these processes (from /proc/net/tcp and their fds)."""
    inodes: set[str] = set()
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
                if target.startswith("socket:["):
                    inodes.add(target[8:-1])
        except OSError:
            pass
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:
                    ports.add(int(cols[1].rsplit(":", 1)[1], 16))
    return ports


def listening_ports_of_anyone(ports: set[int]) -> set[int]:
    """Those of ``ports`` on which some socket of this machine listens (a connection in TIME_WAIT does not count)."""
    return set(_listeners(ports))


def _listeners(ports: set[int]) -> dict[int, str]:
    """port -> socket inode, for the listening sockets of this machine on ``ports``."""
    found = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                port = int(cols[1].rsplit(":", 1)[1], 16)
                if cols[3] == "0A" and port in ports:
                    found[port] = cols[9]
    return found


def owners(ports: set[int]) -> str:
    """Who listens on ``ports``: 'port: pid (command line)' for each, to tell a leak from a stranger reusing the number."""
    inodes = {ino: port for port, ino in _listeners(ports).items()}
    out = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")[:120]
        except OSError:
            continue
        links = set()
        for fd in fds:
            try:
                links.add(os.readlink(f"/proc/{pid}/fd/{fd}"))
            except OSError:  # closed meanwhile
                pass
        for ino, port in inodes.items():
            if f"socket:[{ino}]" in links:
                out.append(f"{port}: pid {pid} ({cmd})")
    return "; ".join(out) or "owner not found"


@pytest.fixture()
def running_app() -> Iterator[tuple[subprocess.Popen[str], int]]:
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "--port", str(port), "--workers", "2"], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    assert "vpp-app: open" in proc.stdout.readline()
    assert get(port, "/lessons/1/")[0] == 200  # a lesson page runs too
    try:
        yield proc, port
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


def kinds(front_pid: int) -> dict[str, set[int]]:
    """The live processes under the front, by kind (from their command lines)."""
    out: dict[str, set[int]] = {"worker": set(), "lesson": set(), "offload": set(), "other": set()}
    for pid in children(front_pid):
        if not running(pid):
            continue
        with open(f"/proc/{pid}/cmdline") as f:
            cmd = f.read().split("\0")
        kind = (
            "worker"
            if "--worker" in cmd
            else "offload"  # a worker's child for checks and exports (app/live/offload.py)
            if "app.live.offload" in cmd
            else "lesson"
            if any(c.startswith("lessons.") for c in cmd)
            else "other"
        )
        out[kind].add(pid)
    return out


@pytest.mark.parametrize("victim", ["lesson", "worker", "front", "front-sigterm"])
def test_killing_any_process_of_the_app_leaves_nothing_behind(running_app: tuple[subprocess.Popen[str], int], victim: str) -> None:
    """kill -9 of a lesson page or a worker: the front runs on (a worker is replaced, a lesson restarts on its next
    request); kill -9 (or SIGTERM) of the front: no process it started and no port it listened on is left."""
    proc, port = running_app
    before = kinds(proc.pid)
    assert len(before["worker"]) == 2 and len(before["lesson"]) == 1, before
    everything = {proc.pid} | before["worker"] | before["lesson"] | before["offload"]
    ports = listening_ports(everything)
    assert port in ports and len(ports) >= 4  # the front, two workers, one lesson page
    if victim in ("lesson", "worker"):
        (pid,) = sorted(before[victim])[:1]
        its_own = children(pid)  # a worker's offload children: they go with it (their job pipe closes)
        os.kill(pid, signal.SIGKILL)
        wait_until(lambda: not running(pid), 10, "the victim to die")
        wait_until(lambda: not any(running(p) for p in its_own), 15, f"the victim's children {sorted(its_own)} to end")
        if victim == "worker":
            wait_until(lambda: len(kinds(proc.pid)["worker"]) == 2 and get(port, "/healthz")[0] == 200, 60, "a new worker")
        else:
            wait_until(lambda: not kinds(proc.pid)["lesson"], 10, "the dead page to be collected")
            assert get(port, "/lessons/1/")[0] == 200  # started again
        after = kinds(proc.pid)
        assert len(after["worker"]) == 2 and len(after["lesson"]) == 1 and not after["other"]
        assert pid not in after[victim]
        print(f"kill -9 {victim}: {len(after['worker'])} workers, {len(after['lesson'])} lesson page, front alive")
        return
    proc.send_signal(signal.SIGTERM if victim == "front-sigterm" else signal.SIGKILL)
    proc.wait(timeout=30)
    wait_until(lambda: not any(running(p) for p in everything), 15, "every process of the app to end")
    # a socket outlives its last process by the kernel's teardown; a process that survived would hold it for good
    try:
        wait_until(lambda: not listening_ports_of_anyone(ports), 10.0, "the ports to close")
    except AssertionError:
        left = listening_ports_of_anyone(ports)
        raise AssertionError(f"ports still listening 10 s after every process ended: {left}, by {owners(left)}") from None
    print(f"{victim}: 0 of {len(everything)} processes and 0 of {len(ports)} listening ports left")


# ----------------------------------------------------------------------------- in a real browser
def test_chromium_opens_the_printed_address_then_a_lesson_page_on_the_same_port(browser: object, front: Front) -> None:
    """The token once in the address, then the cookie: the app's page, then /lessons/2/ (text and live widgets)."""
    ctx = browser.new_context(viewport={"width": 1366, "height": 768})  # type: ignore[attr-defined]
    try:
        page = ctx.new_page()
        page.goto(front.url)  # the printed address, exactly
        assert page.url.rstrip("/").endswith(str(front.port))  # the token left the address bar
        page.get_by_role("button", name="+x", exact=True).wait_for(timeout=90_000)
        page.goto(lean(f"http://127.0.0.1:{front.port}/lessons/2/"))
        page.get_by_text("barrier", exact=False).first.wait_for(timeout=90_000)
        page.wait_for_selector("canvas", timeout=90_000)
        shut_out = browser.new_context()  # type: ignore[attr-defined]
        try:
            p2 = shut_out.new_page()
            answer = p2.goto(f"http://127.0.0.1:{front.port}/lessons/2/")
            assert answer is not None and answer.status == 403
        finally:
            shut_out.close()
    finally:
        ctx.close()


def test_idle_sockets_on_the_front_do_not_block_a_real_tab(front: Front) -> None:
    import socket

    idle = [socket.create_connection(("127.0.0.1", front.port), timeout=5) for _ in range(200)]
    try:  # from another computer (the idle ones' address has used its half-open connections)
        tab = live_tab(front.port, source="127.0.0.2")
        tab.stop()
    finally:
        for c in idle:
            c.close()


def test_a_stopped_prober_ends_its_probes_in_flight() -> None:
    """The front's prober, stopped (cancelled) while a probe waits on a port that accepts and never answers, has ended
    that probe when it returns: none is left for the closing loop to drop half-run (which printed "Exception ignored
    in: <coroutine object Probes.probe_one>" at a front's stop)."""
    import asyncio
    import concurrent.futures

    from app.serve.supervision import Probes, WorkerTarget

    silent = socket.socket()
    silent.bind(("127.0.0.1", 0))
    silent.listen()
    port = silent.getsockname()[1]

    async def stop_mid_probe() -> list[asyncio.Task[object]]:
        probes = Probes()
        prober = asyncio.create_task(probes.forever(lambda: [(WorkerTarget(1), port, lambda: None)]))
        for _ in range(600):  # polled, up to 30 s: the probe connects, then waits for an answer
            if WorkerTarget(1) in probes.probed and probes.probed[WorkerTarget(1)].waiting:
                break
            await asyncio.sleep(0.05)
        assert probes.probed[WorkerTarget(1)].waiting  # connected, waiting for an answer
        prober.cancel()
        await asyncio.gather(prober, return_exceptions=True)
        return [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]

    try:  # a loop of its own in a thread of its own (Playwright's sync API may be running one in this thread)
        with concurrent.futures.ThreadPoolExecutor(1) as one:
            assert one.submit(asyncio.run, stop_mid_probe()).result(timeout=30) == []
    finally:
        silent.close()
