"""One student cannot spoil the class: each attack of a mischievous student on the front (app.serve.front), replayed.

Clients come from loopback addresses of their own (127.0.0.x: other computers, for the per-client limits).
Memory is the resident set of each process, read from /proc. Every loop is bounded in count and time.
"""

from __future__ import annotations

import base64
import concurrent.futures
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import viser
from playwright.sync_api import Error as PlaywrightError
from websockets.frames import Frame, Opcode

from app.page.panel import SPEED
from app.serve.front import Front
from app.serve.relay import FIRST_MESSAGE_S
from testkit.scripted import CAMERA, TabThread, click, encode, free_port, get, update, wait_for

pytestmark = pytest.mark.slow  # every test here starts the app (a front and its workers, or a worker) and attacks it

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent


# ----------------------------------------------------------------------------- helpers
def rss_mb(pid: int) -> float:
    """Resident memory of a process [MB] (from /proc)."""
    with open(f"/proc/{pid}/status") as f:
        for ln in f:
            if ln.startswith("VmRSS:"):
                return int(ln.split()[1]) / 1024.0
    return float("nan")


def request(port: int, raw: bytes, source: str = "127.0.0.1", timeout: float = 30.0) -> bytes:
    """Send raw bytes, return everything the server answers until it closes."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout, source_address=(source, 0)) as c:
        c.sendall(raw)
        out = b""
        while chunk := c.recv(65536):
            out += chunk
        return out


def health(port: int) -> dict[str, Any]:
    return dict(json.loads(get(port, "/healthz", source="127.0.0.250")[2]))


def upgrade(port: int, path: str = "/", source: str = "127.0.0.1", cookie: str = "", first: bool = True) -> tuple[socket.socket, bytes]:
    """A raw websocket: the handshake (viser's subprotocol), then (``first``) one camera message, as the page sends.
    Returns the socket and the answer's status line."""
    key = base64.b64encode(os.urandom(16)).decode()
    head = (
        f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: viser-v{viser.__version__}\r\n"
        + (f"Cookie: {cookie}\r\n" if cookie else "")
        + "\r\n"
    )
    s = socket.create_connection(("127.0.0.1", port), timeout=30, source_address=(source, 0))
    s.sendall(head.encode())
    answer = b""
    while b"\r\n\r\n" not in answer:
        chunk = s.recv(4096)
        if not chunk:
            break
        answer += chunk
    status = answer.split(b"\r\n", 1)[0]
    if first and b" 101 " in status:
        s.sendall(Frame(Opcode.BINARY, encode(CAMERA.as_serializable_dict())).serialize(mask=True))
    return s, status


def closed_by_peer(s: socket.socket, within: float) -> bool:
    """True iff the peer closes ``s`` within ``within`` seconds (what it sends meanwhile is read and dropped)."""
    deadline = time.monotonic() + within
    s.settimeout(0.5)
    while time.monotonic() < deadline:
        try:
            if not s.recv(1 << 16):
                return True
        except TimeoutError:
            continue
        except OSError:
            return True
    return False


@pytest.fixture(scope="module")
def front() -> Iterator[Front]:
    """Two workers, at most 6 tabs, 4 per client, 2 lesson pages at once, stopped after 4 s without a tab."""
    f = Front("127.0.0.1", free_port(), 2, max_tabs=6, tabs_per_client=4, max_lessons=2, lesson_idle_s=4.0, silent_restart_s=6.0)
    f.start()
    try:
        yield f
    finally:
        f.stop()


def no_tabs(f: Front) -> None:
    wait_for(lambda: health(f.port)["tabs"] == 0, 20, "every tab of the last test to close")


# ----------------------------------------------------------------------------- clear answers
def test_a_malformed_request_gets_400_with_one_short_line(front: Front, caplog: pytest.LogCaptureFixture) -> None:
    many = "".join(f"X-{i}: y\r\n" for i in range(200))
    for raw in (
        b"POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n",
        f"GET / HTTP/1.1\r\n{many}\r\n".encode(),
        b"GET / HTTP/1.0\r\n\r\n",
        b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03\r\n\r\n",  # a TLS hello
    ):
        answer = request(front.port, raw)
        status, _, body = answer.partition(b"\r\n")
        assert status == b"HTTP/1.1 400 Bad Request", (raw[:20], answer[:80])
        text = answer.split(b"\r\n\r\n", 1)[1]
        assert text.count(b"\n") == 1 and len(text) < 200 and b"restarting" not in text.lower(), text
    for path in ("/lessons/" + "9" * 5000 + "/", "/lessons/99/", "/lessons/x/"):
        assert get(front.port, path)[0] == 404, path[:20]
    assert "Traceback" not in caplog.text


# ----------------------------------------------------------------------------- 1. ping flood
def test_a_ping_flood_that_never_reads_costs_no_process_memory(front: Front) -> None:
    """The issue's attack: a websocket that sends pings as fast as it can and reads nothing grew its worker by 15 MB/s.
    Now pings past CONTROL_RATE a second are dropped by the front: over 8 s neither worker nor the front grows by more
    than a few MB, and the flooder is disconnected once its unread frames fill its buffers."""
    s, status = upgrade(front.port, source="127.0.0.10")
    assert b" 101 " in status
    time.sleep(2.0)  # its session is built
    pids = [w.proc.pid for w in front.workers] + [os.getpid()]
    before = {pid: rss_mb(pid) for pid in pids}
    ping = Frame(Opcode.PING, b"p" * 125).serialize(mask=True) * 64
    s.settimeout(0.2)
    sent, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < 8.0:
        try:
            s.sendall(ping)
            sent += 64
        except TimeoutError:  # the front reads this socket at FRAME_RATE frames a second at most
            continue
        except OSError:  # disconnected: its outgoing buffer stayed full
            break
    grown = {pid: rss_mb(pid) - before[pid] for pid in pids}
    s.close()
    print(f"{sent} pings in {time.monotonic() - t0:.1f} s; RSS growth [MB]: " + ", ".join(f"{g:+.1f}" for g in grown.values()))
    assert sent > 1000
    assert all(g < 25.0 for g in grown.values()), grown
    no_tabs(front)


# ----------------------------------------------------------------------------- 2. lesson tabs are counted
def test_lesson_websockets_take_places_like_app_tabs(front: Front) -> None:
    """With --max-tabs 6, websockets on /lessons/1/ from several computers: 6 are let in, the rest get 503, /healthz counts them."""
    assert get(front.port, "/lessons/1/")[0] == 200  # starts the page
    socks, statuses = [], []
    for i in range(10):
        s, status = upgrade(front.port, "/lessons/1/", source=f"127.0.0.{11 + i // 2}")
        socks.append(s)
        statuses.append(status)
    try:
        admitted = sum(b" 101 " in st for st in statuses)
        assert admitted == 6 and sum(b" 503 " in st for st in statuses) == 4, statuses
        h = health(front.port)
        assert h["tabs"] == 6 and h["lesson_tabs"] == 6, h
        live = [s for s, st in zip(socks, statuses, strict=True) if b" 101 " in st]
        assert not any(closed_by_peer(s, 0.1) for s in live)
    finally:
        for s in socks:
            s.close()
    no_tabs(front)


# ----------------------------------------------------------------------------- 3. one client takes every place
def test_one_computer_gets_its_share_and_a_second_is_still_admitted(front: Front) -> None:
    """One address opens 20 tabs: 4 (--tabs-per-client) are let in, 16 get 429; another computer's tab still runs. Upgrades
    that never send a message hold no place after FIRST_MESSAGE_S."""
    socks, statuses = [], []
    for _ in range(20):
        s, status = upgrade(front.port, source="127.0.0.20")
        socks.append(s)
        statuses.append(status)
    try:
        assert sum(b" 101 " in st for st in statuses) == 4 and sum(b" 429 " in st for st in statuses) == 16, statuses
        t0 = time.monotonic()
        with TabThread(f"ws://127.0.0.1:{front.port}/", source="127.0.0.21").start() as tab:
            tab.wait_for(lambda t: len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1], 30, "the second computer's session")
            print(f"a second computer's tab ran {time.monotonic() - t0:.1f} s after it connected")
    finally:
        for s in socks:
            s.close()
    no_tabs(front)
    silent = [upgrade(front.port, source="127.0.0.22", first=False) for _ in range(4)]
    try:
        assert all(b" 101 " in st for _, st in silent)
        assert health(front.port)["tabs"] == 4
        assert all(closed_by_peer(s, FIRST_MESSAGE_S + 5.0) for s, _ in silent)
        wait_for(lambda: health(front.port)["tabs"] == 0, 5, "the silent upgrades' places to be freed")
    finally:
        for s, _ in silent:
            s.close()


# ----------------------------------------------------------------------------- 6. costly actions
def test_robot_and_compare_toggling_beside_an_honest_tab(app: Any) -> None:
    """A tab (another process) toggles robot and Compare 30 times a second each for 8 s (within the message rate): at
    most one costly change a second is dispatched (so about one rebuild a second), and the honest tab on the same
    worker sees its run go on meanwhile (its status line's simulated time advances). Its real-time factor and frame
    rate beside the toggler are benchmarks/flood.py's figures (--attacks toggle), not a test's."""
    url = f"ws://127.0.0.1:{app.server.get_port()}"
    before = set(app.views)
    with TabThread(url).start() as honest:
        honest.wait_for(lambda t: len(t.sim) >= 2, 30, "the honest tab's session")
        wait_for(lambda: set(app.views) - before, 30, "the honest tab's view")
        mine = set(app.views) - before
        toggle = [sys.executable, "-m", "testkit.scripted", "toggle", url, "8", "30"]
        toggler = subprocess.Popen(toggle, cwd=ROOT, stdout=subprocess.PIPE, text=True)
        try:
            assert toggler.stdout is not None and toggler.stdout.readline().startswith("toggling")
            t1 = time.monotonic()
            (key,) = wait_for(lambda: set(app.views) - before - mine, 10, "the toggler's view")  # registered after its widgets
            view = app.views[key]
            rebuilds0 = view.rebuilds
            out = toggler.stdout.readline()
            t2 = time.monotonic()
            rebuilds = view.rebuilds - rebuilds0
        finally:
            toggler.kill()
            toggler.wait()
        shown = [t for w, t in honest.tab.sim if t1 <= w <= t2]
        print(f"toggler: {rebuilds} rebuilds in {t2 - t1:.1f} s, {out.strip()}")
        assert rebuilds <= (t2 - t1) + 3, rebuilds
        assert len(shown) >= 2 and shown[-1] > shown[0], "the honest tab's run did not go on beside the toggler"


# ----------------------------------------------------------------------------- 9. lesson processes
def test_eight_lessons_opened_at_once_start_at_most_two_pages(front: Front) -> None:
    """Eight GETs of eight lessons at once: at most --max-lessons (2) pages run, the others get a 503 that says so;
    a new lesson later stops the least recently used idle page; pages without a tab stop after --lesson-idle."""
    no_tabs(front)
    wait_for(lambda: not front.lessons.running(), 20, "the pages of earlier tests to stop when idle")
    with concurrent.futures.ThreadPoolExecutor(8) as pool:
        answers = list(pool.map(lambda n: get(front.port, f"/lessons/{n}/", source=f"127.0.0.{30 + n}"), range(1, 9)))
    statuses = [a[0] for a in answers]
    assert 1 <= statuses.count(200) <= 2 and statuses.count(503) == 8 - statuses.count(200), [a[2][-160:] for a in answers]
    assert all(b"lesson pages are open" in a[2] for a in answers if a[0] == 503)
    running = front.lessons.running()
    assert len(running) <= 2
    print(f"8 lessons asked at once: {statuses.count(200)} pages started, RSS {sum(rss_mb(p) for p in running.values()):.0f} MB")
    started = set(running)
    other = next(n for n in range(1, 9) if n not in started)
    assert get(front.port, f"/lessons/{other}/")[0] == 200  # the least recently used idle page makes room
    assert len(front.lessons.running()) <= 2 and other in front.lessons.running()
    wait_for(lambda: not front.lessons.running(), 20, "idle pages to stop")


# ----------------------------------------------------------------------------- 5. a hung worker (last: it replaces a worker)
def test_a_stopped_worker_gets_no_new_tabs_and_is_replaced(front: Front) -> None:
    """SIGSTOP of a worker: within seconds /healthz says 1 of 2 answer, new tabs all go to the other and run, and after
    --silent-restart (6 s here) the stopped one is killed and replaced."""
    no_tabs(front)
    victim = front.workers[0].proc.pid
    os.kill(victim, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        wait_for(lambda: health(front.port)["answering"] == 1, 6, "the probes to see the stopped worker")
        seen = time.monotonic() - t0
        tabs = [TabThread(f"ws://127.0.0.1:{front.port}/", source=f"127.0.0.{40 + i}").start() for i in range(2)]
        try:
            for tab in tabs:
                tab.wait_for(lambda t: len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1], 30, "a new tab's session")
        finally:
            for tab in tabs:
                tab.stop()
        wait_for(lambda: front.workers[0].proc.pid != victim and health(front.port)["answering"] == 2, 30, "the replacement")
        print(f"stopped worker seen in {seen:.1f} s, replaced {time.monotonic() - t0:.1f} s after SIGSTOP")
    finally:
        try:
            os.kill(victim, signal.SIGCONT)
        except ProcessLookupError:
            pass


# ----------------------------------------------------------------------------- 4. slowloris at the file limit
def test_idle_half_heads_under_a_1024_file_limit(tmp_path: Path) -> None:
    """1,100 idle half-heads from 40 computers against an app under ``ulimit -n 1024`` (soft and hard): the heads time
    out in HEAD_TIMEOUT_S, a new tab is admitted within seconds, /healthz answers, and running out of files is logged in
    a line per interval (not a traceback per accept)."""
    port = free_port()
    log_path = tmp_path / "stderr.txt"
    with open(log_path, "wb") as err:
        proc = subprocess.Popen(
            # util-linux's prlimit sets the limit and execs the app: no code of ours runs between fork and exec
            ["prlimit", "--nofile=1024:1024", sys.executable, "-m", "app", "--port", str(port), "--workers", "1", "--max-tabs", "10"],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=err,
            text=True,
        )
    idle: list[socket.socket] = []
    try:
        assert proc.stdout is not None and "vpp-app: open" in proc.stdout.readline()
        for i in range(1100):
            try:
                c = socket.create_connection(("127.0.0.1", port), timeout=2, source_address=(f"127.0.1.{1 + i % 40}", 0))
                c.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")
                idle.append(c)
            except OSError:
                pass
        t0 = time.monotonic()
        with TabThread(f"ws://127.0.0.1:{port}/", source="127.0.0.2").start(timeout=40) as tab:
            tab.wait_for(lambda t: len(t.sim) >= 2, 40, "a new tab during the flood")
            admitted = time.monotonic() - t0
        assert get(port, "/healthz", source="127.0.0.3")[0] == 200
        logged = log_path.stat().st_size
        print(f"{len(idle)} half-heads held; a new tab admitted in {admitted:.1f} s; {logged} bytes logged")
        assert admitted < 30.0
        text = log_path.read_text(errors="replace")
        assert "Traceback" not in text and logged < 20_000, text[-2000:]
    finally:
        for c in idle:
            c.close()
        proc.terminate()
        proc.wait(timeout=30)


# ----------------------------------------------------------------------------- 7. a student in shared mode
def test_in_shared_mode_the_teacher_drives_and_a_student_only_watches() -> None:
    f = Front("127.0.0.1", free_port(), 1, shared=True, teacher="the-teacher", max_tabs=6).start()
    try:
        assert f.teacher_url is not None and "teacher=the-teacher" in f.teacher_url
        status, headers, _ = get(f.port, "/?teacher=the-teacher")
        assert status == 303 and headers["location"] == "/"
        teacher_cookie = headers["set-cookie"].split(";", 1)[0]
        url = f"ws://127.0.0.1:{f.port}/"
        with (
            TabThread(url, {"Cookie": teacher_cookie}).start() as teacher,
            TabThread(url, {"Cookie": "vpp_teacher=1.forged"}, source="127.0.0.60").start() as student,
        ):
            for tab in (teacher, student):
                tab.wait_for(lambda t: SPEED in t.uuid and len(t.sim) >= 2, 60, "the panel and the shared run")
            su, tu = student.tab.uuid, teacher.tab.uuid
            assert student.tab.disabled.get(su[SPEED]) and student.tab.disabled.get(su["robot"])
            assert not teacher.tab.disabled.get(tu[SPEED])
            assert any("watching" in m for m in student.tab.markdown) and any("You drive" in m for m in teacher.tab.markdown)
            t_before = teacher.tab.sim[-1][1]
            for _ in range(5):  # the student: Reset five times a second, speed 0.1, a forged drag refusal flood
                student.send(update(su["run"], value="Reset"), update(su[SPEED], value=0.1), click(su["Spring obstacle"]))
                time.sleep(0.2)  # the stimulus: five times a second
            student.wait_for(lambda t: any(n[0] == "watching" for n in t.notifications), 10, "the student's refusal")
            t_sent = teacher.tab.sim[-1][1]
            teacher.wait_for(lambda t: t.sim[-1][1] > t_sent + 0.5, 30, "the shared run half a second on")
            ts = [t for _, t in teacher.tab.sim]
            assert min(ts[ts.index(t_before) :]) >= t_before, "the student's Reset reached the shared run"
            status = [m for m in teacher.tab.markdown if m.startswith("t = ")][-1]
            assert "· 1× ·" in status, status  # the student's speed 0.1 did not reach the shared run
            assert not teacher.tab.notifications, teacher.tab.notifications  # refusals go to the tab that caused them
            assert len(student.tab.notifications) <= 3  # at most one a second
            teacher.send(update(tu[SPEED], value=0.5))
            student.wait_for(lambda t: t.values.get(su[SPEED]) == 0.5, 10, "the student's slider to follow the teacher's")
            student.wait_for(lambda t: any("0.5×" in m for m in t.markdown[-10:]), 10, "the shared run at 0.5x")
    finally:
        f.stop()


# ----------------------------------------------------------------------------- 8. token handling
ODD = "a b;c=é✓%"


def test_token_redirects_stay_local_odd_tokens_work_and_guesses_are_limited(browser: Any) -> None:
    f = Front("127.0.0.1", free_port(), 1, token=ODD, max_tabs=6).start()
    try:
        q = urllib.parse.quote(ODD, safe="")
        status, headers, body = get(f.port, f"//evil.com//attacker.example/?token={q}&x=1")
        assert status == 303 and headers["location"].startswith("/") and not headers["location"].startswith("//")
        assert headers["location"] == "/evil.com//attacker.example/?x=1"
        cookie = headers["set-cookie"]
        assert "Max-Age=" in cookie and ODD not in cookie and q not in cookie
        status, _, body = get(f.port, f"/<script>alert(1)</script>?token={q}")
        assert status == 303 and b"<script>" not in body
        status, _, _ = get(f.port, "/", {"Cookie": "vpp_token=99999999999.00"})
        assert status == 403
        codes = [get(f.port, f"/?token=guess{i}", source="127.0.0.70")[0] for i in range(60)]
        assert codes.count(429) >= 30 and set(codes) <= {403, 429}, codes
        assert get(f.port, f"/?token={q}", source="127.0.0.71")[0] == 303  # another computer is not slowed
        ctx = browser.new_context(viewport={"width": 1366, "height": 768})
        try:
            page = ctx.new_page()
            page.goto(f.url)  # the printed address, exactly (its token leaves the address bar)
            assert page.url == f"http://127.0.0.1:{f.port}/"  # the token left the address bar
            page.get_by_role("button", name="+x", exact=True).wait_for(timeout=90_000)
            asked: list[str] = []
            page.on("request", lambda r: asked.append(r.url))
            try:  # the redirect's target, /attacker.example/, is a path of this server that has no page: a 404
                page.goto(f"http://127.0.0.1:{f.port}//attacker.example/?token={q}")
            except PlaywrightError:
                pass
            assert asked and all(u.startswith(f"http://127.0.0.1:{f.port}/") for u in asked), asked
            assert any(u.startswith(f"http://127.0.0.1:{f.port}/attacker.example/") for u in asked), asked  # followed, locally
        finally:
            ctx.close()
    finally:
        f.stop()


# ----------------------------------------------------------------------------- issue 27
def test_with_a_worker_stopped_every_new_tab_goes_live_on_the_other() -> None:
    """SIGSTOP one of two workers; from 1 s after, each new tab (another computer each) goes live: a handshake the
    stopped worker does not answer within REDISPATCH_S goes to the other (redispatch), or the probes have seen it
    silent and send nothing to it. /healthz shows the stopped worker's tick lag. How long a new tab takes is a
    measured figure (printed): on a quiet machine about REDISPATCH_S for the first and a few tenths after; right after
    start-up, before any probe was answered, FIRST_BYTE_S for the first (twice, on a loaded CI, it waited 9.4 s for
    the stopped worker to be killed: admission.py now gives a worker FIRST_BYTE_S while another is left)."""
    from app.serve.admission import REDISPATCH_S

    f = Front("127.0.0.1", free_port(), 2).start()
    victim = f.workers[0].proc.pid
    try:
        assert all(lag is not None and lag < 2.0 for lag in health(f.port)["tick_lag_s"])
        os.kill(victim, signal.SIGSTOP)
        # the frozen worker is visible in /healthz (its tick lag grows; read now: it is killed 10 s after its last answer)
        wait_for(lambda: max(lag or 0.0 for lag in health(f.port)["tick_lag_s"]) > 1.0, 8.0, "the frozen worker's tick lag")
        took = []
        for i in range(6):
            t0 = time.monotonic()
            with TabThread(f"ws://127.0.0.1:{f.port}/", source=f"127.0.1.{10 + i}").start(timeout=60) as tab:
                tab.wait_for(lambda t: len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1], 60.0, "a new tab's session")
                took.append(time.monotonic() - t0)
        print("new tabs live after", [round(t, 2) for t in took], "s; redispatched", f.admission.redispatched)
        assert len(took) == 6
        from app.serve.supervision import WorkerTarget

        assert (
            f.admission.redispatched >= 1 or not f.probes.answering(WorkerTarget(victim)) or victim not in {w.proc.pid for w in f.workers}
        )
        assert REDISPATCH_S <= 1.0
    finally:
        try:
            os.kill(victim, signal.SIGCONT)
        except ProcessLookupError:
            pass
        f.stop()


def test_reloads_are_paced_per_address_with_a_clear_answer(front: Front) -> None:
    """Past HANDSHAKE_BURST new websockets from one address, a 429 at once (not a hang); another address is admitted."""
    from app.serve.admission import HANDSHAKE_BURST

    no_tabs(front)
    answers = []
    for _ in range(int(HANDSHAKE_BURST) + 10):
        t0 = time.monotonic()
        s, head = upgrade(front.port, source="127.0.2.1", first=False)
        answers.append((head.split(b"\r\n", 1)[0], time.monotonic() - t0))
        s.close()
    refused = [a for a in answers if b" 429 " in a[0]]
    assert front.refused["handshakes"] >= 1 and all(took < 2.0 for _, took in refused), answers[-3:]
    no_tabs(front)
    s, head = upgrade(front.port, source="127.0.2.2", first=False)
    s.close()
    assert head.startswith(b"HTTP/1.1 101"), head[:80]


def test_the_glossary_and_the_model_are_served_read_only(front: Front) -> None:
    for path, words in (("/lessons/glossary/", b"Glossary"), ("/docs/model/", b"model")):
        status, headers, body = get(front.port, path)
        assert status == 200 and headers["content-type"].startswith("text/html")
        assert words in body and b'href="/"' in body
    assert get(front.port, "/docs/model")[0] == 301


def test_shared_watchers_churning_beside_camera_floods_never_see_a_stopped_simulation(caplog: pytest.LogCaptureFixture) -> None:
    """--shared with a teacher: 12 watcher tabs opening and closing for a minute while the teacher pushes every 2 s,
    and 8 watchers sending camera updates at 30 Hz: no tab shows a stopped simulation, no view is dropped, and a tab
    opened at the end is live."""
    import asyncio
    import threading

    from app.page.panel import PUSHES
    from app.serve.server import App
    from app.serve.workers import TEACHER_HEADER

    PUSH = next(iter(PUSHES))

    key = "teacher-key"
    a = App(port=free_port(), shared=True, teacher_key=key).start()
    assert a.server is not None
    url = f"ws://127.0.0.1:{a.server.get_port()}"
    stopped: list[str] = []
    stop = threading.Event()

    def watch(tab: TabThread) -> None:
        stopped.extend(m for m in tab.tab.markdown if "stopped" in m)
        stopped.extend(n[0] for n in tab.tab.notifications if "stopped" in n[0])

    def churn(i: int) -> None:
        while not stop.is_set():
            with TabThread(url, source=f"127.0.3.{i + 1}").start() as tab:
                try:
                    tab.wait_for(lambda t: len(t.sim) >= 2, 20, "the shared run")
                except AssertionError:
                    stopped.append(f"watcher {i} saw no run")
                time.sleep(1.0 + 0.3 * i % 2)
                watch(tab)

    def cameras(tab: TabThread) -> None:
        raw = encode(CAMERA.as_serializable_dict())

        async def go() -> None:
            while not stop.is_set():
                await tab.tab.ws.send(raw)
                await asyncio.sleep(1 / 30)

        asyncio.run_coroutine_threadsafe(go(), tab.loop)

    with caplog.at_level(logging.WARNING, logger="vpp-app"):
        teacher = TabThread(url, {TEACHER_HEADER: key}).start()
        flooders = [TabThread(url, source=f"127.0.4.{i + 1}").start() for i in range(8)]
        try:
            teacher.wait_for(lambda t: "Push" in t.uuid and len(t.sim) >= 2, 60, "the teacher's panel")
            for tab in flooders:
                tab.wait_for(lambda t: len(t.sim) >= 1, 60, "a watcher")
                cameras(tab)
            workers = [threading.Thread(target=churn, args=(i,), daemon=True) for i in range(12)]
            for w in workers:
                w.start()
            t_end = time.monotonic() + 60.0
            while time.monotonic() < t_end:
                teacher.send(update(teacher.tab.uuid["Push"], value=PUSH))
                time.sleep(2.0)
            stop.set()
            for w in workers:
                w.join(30)
            with TabThread(url, source="127.0.5.1").start() as late:
                late.wait_for(lambda t: len(t.sim) >= 2 and t.sim[-1][1] > t.sim[0][1], 20, "a tab opened afterwards")
                watch(late)
            for tab in [teacher, *flooders]:
                watch(tab)
        finally:
            stop.set()
            for tab in [teacher, *flooders]:
                tab.stop()
            a.stop()
    assert not stopped, stopped[:5]
    dropped = [r.getMessage() for r in caplog.records if "dropping its view" in r.getMessage() or "shared view failed" in r.getMessage()]
    assert not dropped, dropped[:3]
    assert a.shared_failures == 0
