"""Flood benchmark: what one forging tab does to a bystander tab on the same worker process.

Starts ``python -m app --workers 1`` (so both tabs share one worker), opens a bystander tab and, for each
flood, a forging tab that sends its messages as fast as the socket takes them. Both are scripted
websocket tabs (testkit/scripted.py) speaking viser's protocol. The bystander's real-time factor is read from
its own page (the simulated time its status line shows, per wall-clock second) over --seconds from the
start of the flood, as a mean and as the lowest of 2 s windows; the longest wall-clock gap between two
frames it received says how long its page stood still. Measured figures, on this machine, with its load.

Floods (none: the baseline, the noise of this machine; then what the issue's attack sent, and the other buttons and widgets of the page):
  obstacle, push, reset, lesson: N forged clicks of "Spring obstacle", Push "+x", run "Reset", "Open lesson";
  speed: N slider values; robot: N robot-menu changes (paper/ur5: a rebuild each);
  camera: N camera moves; junk: N refused values (a string for a slider); forged: N updates of an
  internal property; big: N/100 messages of 60 kB.

Attacks of issue 18 (``--attacks``; each with a fresh app ``--workers 1``, a bystander tab measured as above, and
the app's processes' resident memory read from /proc):
  ping:      one websocket sends ping frames as fast as it can and reads nothing (the worker's and the front's RSS);
  toggle:    one tab toggles robot and Compare 30 times a second each (the bystander's frames/s and sim/real);
  tabs20:    one address opens 20 tabs (how many are let in; the time to admit another computer's tab);
  halfheads: 1,100 idle half-heads from 40 addresses under a 1024 file limit (time to admit a new tab, bytes logged).
Attacks of issue 27 (``--attacks``; each with a fresh app ``--workers 2``, two honest tabs from other addresses
measuring their own frames/s and sim/real in alternating attack-off / attack-on windows of --seconds, twice):
  drag:    one tab drags the k slider as a browser does (30 values a second on its step grid);
  sliders: four tabs send new values (off the step grid) to all six gain and funnel sliders at 30/s;
  csv:     four tabs click Download CSV 5 times a second;
  replay:  four tabs click Save replay once a second;
  reload:  four loops of connect -> first frame -> close, from one address;
  lessons: GETs of /lessons/4/ ... /9/ in turn, one a second, from one address.
Attacks of issue 33 (``--attacks``; the same alternating windows, the honest tabs' frames/s in each attack window
against the window just before it, a table at the end; the attacking tabs run in a process of their own, so the
honest tabs' loop measures the server, not its own load):
  class8, class30: 8 (30) addresses 127.0.1.x, one tab each, every tab dragging the six gain and funnel sliders
           at 20 values a second each (the teacher says "now move k");
  hog:     a busy core (a process spinning at the user's priority) during the attack windows;
  class8+hog, class30+hog: both at once (the teacher's laptop also projects);
  replayload: 4 addresses clicking Save replay once a second and Download CSV every 2 s, beside class8;
  camera:  --shared with a teacher (one worker): 8 watchers (127.0.4.x) moving their camera at 30 Hz; the honest
           tab is the teacher's, its frames/s and sim/real measured as above.
Run from another checkout (``cd OLD && PYTHONPATH=OLD python /path/to/benchmarks/flood.py --attacks ...``) for the
figures before a change: the app (and its labels) come from OLD, the scripted tabs from this script's checkout
(testkit/, which it appends to sys.path after PYTHONPATH).

Usage: python benchmarks/flood.py [--floods obstacle,push,...] [--count 10000] [--seconds 10] [--attacks ping,...] [--json]
       python benchmarks/flood.py --attacks class8,class30,class8+hog,class30+hog,replayload,camera --seconds 10
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the checkout (after PYTHONPATH): testkit is not installed

from server import cpu_seconds, start_app  # benchmarks/server.py (this script's folder is on sys.path)

from app.page.panel import SPEED
from testkit.scripted import CAMERA, ScriptedTab, click, encode, free_port, update

ROOT = Path(__file__).resolve().parents[1]
FLOODS = ("none", "obstacle", "push", "reset", "lesson", "speed", "robot", "camera", "junk", "forged", "big")
REQUIRED = 0.95


def messages(kind: str, tab: ScriptedTab, n: int) -> list[bytes]:
    u = tab.uuid
    if kind == "none":  # the baseline: the same two tabs, no flood
        return []
    clicks = {"obstacle": "Spring obstacle", "lesson": "Open lesson"}
    if kind in clicks:
        return [click(u[clicks[kind]])] * n
    if kind == "push":  # the "+x" button of the Push group
        return [update(u["Push"], value="+x")] * n
    if kind == "reset":  # the "Reset" button of the run group
        return [update(u["run"], value="Reset")] * n
    if kind == "speed":
        return [update(u[SPEED], value=0.5 + (i % 2)) for i in range(n)]
    if kind == "robot":
        return [update(u["robot"], value=("ur5", "paper")[i % 2]) for i in range(n)]
    if kind == "camera":
        cam = CAMERA.as_serializable_dict()
        return [encode({**cam, "position": (1.5 + 1e-3 * (i % 100), -1.1, 1.1)}) for i in range(n)]
    if kind == "junk":
        return [update(u[SPEED], value="x" * 1000)] * n
    if kind == "forged":
        return [update(u[SPEED], update_cb=[], sync_cb=None)] * n
    if kind == "big":
        return [update(u[SPEED], value="x" * 60_000)] * max(1, n // 100)
    raise ValueError(kind)


async def flood(url: str, pid: int, kind: str, n: int, seconds: float) -> dict[str, Any]:
    stop = asyncio.Event()
    bystander, forger = ScriptedTab(url), ScriptedTab(url)
    tasks = [asyncio.create_task(bystander.run(stop)), asyncio.create_task(forger.run(stop))]
    while not (bystander.sim and "Spring obstacle" in forger.uuid):
        await asyncio.sleep(0.05)
    await asyncio.sleep(2.0)  # both sessions running
    raws = messages(kind, forger, n)
    cpu0, t0 = cpu_seconds(pid), time.monotonic()

    async def send() -> float:
        for raw in raws:
            await forger.ws.send(raw)
        return time.monotonic() - t0

    sender = asyncio.create_task(send())
    await asyncio.sleep(seconds)
    cpu1, t1 = cpu_seconds(pid), time.monotonic()
    sent_in = (await asyncio.wait_for(sender, 0.01)) if sender.done() else float("nan")
    sender.cancel()
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    windows = [bystander.rate(t0 + i, t0 + i + 2.0) for i in range(0, int(seconds) - 1, 2)]
    windows = [w for w in windows if w == w]
    return {
        "flood": kind,
        "messages": len(raws),
        "sent_within_s": round(sent_in, 2),
        "bystander_rtf_mean": round(bystander.rate(t0, t1), 3),
        "bystander_rtf_min_2s": round(min(windows), 3) if windows else None,
        "bystander_rtf_median_2s": round(statistics.median(windows), 3) if windows else None,
        "bystander_longest_gap_s": round(bystander.longest_gap(t0, t1), 3),
        "forger_connection": forger.closed,
        "app_cores": round((cpu1 - cpu0) / (t1 - t0), 2),
    }


ATTACKS = ("ping", "toggle", "tabs20", "halfheads")
WINDOWED = ("drag", "sliders", "csv", "replay", "reload", "lessons")
CLASS = ("class8", "class30", "hog", "class8+hog", "class30+hog", "replayload", "camera")
SLIDERS = {"k [m/s]": (0.1, 1.5), "ks [1/s]": (1.0, 20.0), "Kv [N s/m]": (10.0, 80.0), "ρ∞ [mm]": (1.0, 8.0), "ρ0 [mm]": (20.0, 60.0)}
SIX = {**SLIDERS, "l [1/s]": (2.0, 60.0)}
"""The six gain and funnel sliders a class drags (label: the range the values are drawn from)."""
KEEP = 0.8
"""Issue 33's target: an attack window keeps this share of the honest tabs' frame rate of the window before it."""
KEEP_RTF = 0.97


def _label(tab: ScriptedTab, name: str) -> str | None:
    return next((u for label, u in tab.uuid.items() if label == name or label.startswith(name.split(" [")[0] + " [")), None)


async def _attacker(kind: str, url: str, port: int, source: str, stop: asyncio.Event, on: asyncio.Event) -> None:
    """One attacking tab (or loop) of ``kind``; it attacks while ``on`` is set."""
    import random
    import urllib.request

    if kind == "reload":
        while not stop.is_set():
            await on.wait()
            tab, done = ScriptedTab(url, source=source), asyncio.Event()
            task = asyncio.create_task(tab.run(done))
            while tab.received == 0 and tab.closed is None and not stop.is_set():
                await asyncio.sleep(0.005)
            done.set()
            await task
        return
    if kind == "lessons":
        n = 4
        while not stop.is_set():
            await on.wait()
            path = f"http://127.0.0.1:{port}/lessons/{n}/"
            await asyncio.get_running_loop().run_in_executor(None, _try_get, urllib.request, path)
            n = 4 + (n - 3) % 6
            await asyncio.sleep(1.0)
        return
    tab, done = ScriptedTab(url, source=source), asyncio.Event()
    task = asyncio.create_task(tab.run(done))
    while "Spring obstacle" not in tab.uuid and tab.closed is None:
        await asyncio.sleep(0.05)
    i = 0
    while not stop.is_set() and tab.closed is None:
        await on.wait()
        if kind == "drag":
            u = _label(tab, "k [m/s]")
            raws = [update(u, value=round(0.2 + 0.01 * (i % 80), 2))] if u else []
            every = 1 / 30
        elif kind == "sliders":
            raws = [update(u, value=lo + random.random() * (hi - lo)) for name, (lo, hi) in SLIDERS.items() if (u := _label(tab, name))]
            every = 1 / 30
        elif kind == "csv":
            raws, every = [click(tab.uuid["Download CSV"])], 0.2
        else:
            raws, every = [click(tab.uuid["Save replay"])], 1.0
        for raw in raws:
            await tab.ws.send(raw)
        i += 1
        await asyncio.sleep(every)
    done.set()
    await task


def _try_get(request: Any, url: str) -> None:
    try:
        request.urlopen(url, timeout=30).read()
    except Exception:
        pass


def windowed(kind: str, seconds: float) -> dict[str, Any]:
    """Issue 27's attack ``kind`` against a fresh two-worker app, in alternating off/on windows (see the docstring)."""
    port = free_port()
    proc = start_app(port, ["--workers", "2", "--max-tabs", "100", "--tabs-per-client", "0"])
    url = f"ws://127.0.0.1:{port}/"
    out: dict[str, Any] = {"attack": kind, "windows": []}
    try:

        async def run() -> None:
            stop, on = asyncio.Event(), asyncio.Event()
            honest = [ScriptedTab(url, source=f"127.0.0.{50 + i}") for i in range(2)]
            tasks = [asyncio.create_task(t.run(stop)) for t in honest]
            while any(len(t.sim) < 2 for t in honest):
                await asyncio.sleep(0.05)
            n = 1 if kind in ("drag", "lessons") else 4
            attackers = [asyncio.create_task(_attacker(kind, url, port, "127.0.0.90", stop, on)) for _ in range(n)]
            await asyncio.sleep(3.0)
            for w in range(4):
                attack = w % 2 == 1
                on.set() if attack else on.clear()
                t0 = time.monotonic()
                await asyncio.sleep(seconds)
                t1 = time.monotonic()
                fps = [round(len([f for f in t.frames if t0 <= f <= t1]) / (t1 - t0), 1) for t in honest]
                rtf = [round(t.rate(t0, t1), 3) for t in honest]
                out["windows"].append({"attack": attack, "honest_fps": fps, "honest_sim_real": rtf})
            stop.set()
            on.set()
            await asyncio.gather(*tasks, *attackers, return_exceptions=True)

        asyncio.run(run())
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    return out


async def _class_tab(kind: str, url: str, source: str, stop: asyncio.Event, on: asyncio.Event, ready: list[bool]) -> None:
    """One attacking tab of issue 33 (in the attacker process): ``drag`` the six sliders at 20 Hz, ``export`` (Save
    replay each second, Download CSV every 2 s) or ``camera`` (30 Hz), while ``on`` is set. Its frames are read and
    dropped once it knows its widgets (decoding them would load this process, not the server)."""
    import random

    tab, done = ScriptedTab(url, source=source), asyncio.Event()
    task = asyncio.create_task(tab.run(done))
    t0 = time.monotonic()
    while ("Spring obstacle" not in tab.uuid or not tab.sim) and tab.closed is None and not stop.is_set():
        if time.monotonic() - t0 > 300:
            break
        await asyncio.sleep(0.05)
    tab.take = lambda raw, now: None  # a pinned tab: what it receives is dropped unread
    ready.append(tab.closed is None)
    cam = CAMERA.as_serializable_dict()
    i = 0
    while not stop.is_set() and tab.closed is None:
        await on.wait()
        if kind == "drag":
            raws = [update(u, value=lo + random.random() * (hi - lo)) for name, (lo, hi) in SIX.items() if (u := _label(tab, name))]
            every = 1 / 20
        elif kind == "export":
            raws = [click(tab.uuid["Save replay"])] + ([click(tab.uuid["Download CSV"])] if i % 2 else [])
            every = 1.0
        else:
            raws = [encode({**cam, "position": (1.5 + 0.3 * math.sin(i / 10), -1.1, 1.1 + 0.2 * math.cos(i / 10))})]
            every = 1 / 30
        try:
            for raw in raws:
                await tab.ws.send(raw)
        except Exception:
            break
        i += 1
        await asyncio.sleep(every)
    done.set()
    await task


def attacker_main(kinds: list[str], url: str, sources: list[str]) -> int:
    """The attacker process: its tabs, switched on and off by the lines "on", "off", "stop" on stdin; it prints
    "ready N" once N tabs know their widgets."""
    import threading

    async def run() -> None:
        loop = asyncio.get_running_loop()
        stop, on, ready = asyncio.Event(), asyncio.Event(), []
        tasks = [asyncio.create_task(_class_tab(k, url, src, stop, on, ready)) for k, src in zip(kinds, sources, strict=True)]

        def control() -> None:
            for line in sys.stdin:
                word = line.strip()
                loop.call_soon_threadsafe({"on": on.set, "off": on.clear}.get(word, stop.set))
                if word not in ("on", "off"):
                    break
            loop.call_soon_threadsafe(stop.set)
            loop.call_soon_threadsafe(on.set)

        threading.Thread(target=control, daemon=True).start()
        t0 = time.monotonic()
        while len(ready) < len(tasks) and not stop.is_set() and time.monotonic() - t0 < 300:
            await asyncio.sleep(0.1)
        print(f"ready {sum(ready)}", flush=True)
        await stop.wait()
        on.set()
        await asyncio.gather(*tasks, return_exceptions=True)

    asyncio.run(run())
    return 0


def _start_slowly(port: int, extra: list[str], timeout: float = 300.0) -> Any:
    """``python -m app`` listening on ``port``, waiting up to ``timeout`` s (a busy machine starts slowly)."""
    import socket
    import subprocess

    cmd = [sys.executable, "-m", "app", "--port", str(port), *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return proc
        except OSError:
            if proc.poll() is not None:
                raise RuntimeError(f"the app exited with {proc.returncode}") from None
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError(f"the app did not listen within {timeout:g} s")


def class_attack(kind: str, seconds: float) -> dict[str, Any]:
    """Issue 33's attack ``kind`` (see the docstring): alternating off/on windows, twice; the honest tabs' frames/s and
    sim/real per window, and each attack window against the one before it."""
    import subprocess

    from app.serve.workers import TEACHER_HEADER, launch_worker, ready

    shared = kind == "camera"
    n = 30 if "class30" in kind else 8
    kinds = ["camera"] * 8 if shared else ["drag"] * n + (["export"] * 4 if kind == "replayload" else [])
    if kind == "hog":
        kinds = []
    sources = (
        [f"127.0.4.{i + 1}" for i in range(8)]
        if shared
        else [f"127.0.1.{i + 1}" for i in range(n)] + [f"127.0.2.{i + 1}" for i in range(4)]
    )
    key = "flood-teacher"
    if shared:
        proc: Any = launch_worker("paper", 30.0, shared=True, teacher_key=key)
        port = ready(proc).port
        honest = [ScriptedTab(f"ws://127.0.0.1:{port}/", {TEACHER_HEADER: key})]
    else:
        port = free_port()
        proc = _start_slowly(port, ["--workers", "2", "--max-tabs", "100", "--tabs-per-client", "0"])
        honest = [ScriptedTab(f"ws://127.0.0.1:{port}/", source=f"127.0.0.{50 + i}") for i in range(2)]
    url = f"ws://127.0.0.1:{port}/"
    out: dict[str, Any] = {"attack": kind, "attackers": len(kinds), "windows": []}
    attacker = None
    hog: subprocess.Popen[bytes] | None = None
    try:
        if kinds:
            cmd = [sys.executable, __file__, "--attacker", ",".join(kinds), "--url", url, "--sources", ",".join(sources[: len(kinds)])]
            attacker = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

        async def run() -> None:
            stop = asyncio.Event()
            tasks = [asyncio.create_task(t.run(stop)) for t in honest]
            t_start = time.monotonic()
            while any(len(t.sim) < 2 for t in honest):
                if time.monotonic() - t_start > 300:
                    raise RuntimeError(f"the honest tabs saw no run in 300 s: {[t.closed for t in honest]}")
                await asyncio.sleep(0.05)
            print(f"{kind}: honest tabs live after {time.monotonic() - t_start:.0f} s", file=sys.stderr, flush=True)
            if attacker is not None:
                assert attacker.stdout is not None
                out["attackers_ready"] = (await asyncio.get_running_loop().run_in_executor(None, attacker.stdout.readline)).strip()
                print(f"{kind}: attackers {out['attackers_ready']} after {time.monotonic() - t_start:.0f} s", file=sys.stderr, flush=True)
            await asyncio.sleep(3.0)
            nonlocal hog
            for w in range(4):
                on = w % 2 == 1
                if attacker is not None:
                    assert attacker.stdin is not None
                    attacker.stdin.write("on\n" if on else "off\n")
                    attacker.stdin.flush()
                if "hog" in kind and on:
                    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
                t0 = time.monotonic()
                await asyncio.sleep(seconds)
                t1 = time.monotonic()
                if hog is not None:
                    hog.kill()
                    hog.wait()
                    hog = None
                fps = [round(len([f for f in t.frames if t0 <= f <= t1]) / (t1 - t0), 1) for t in honest]
                rtf = [round(t.rate(t0, t1), 3) for t in honest]
                out["windows"].append({"attack": on, "honest_fps": fps, "honest_sim_real": rtf})
            stop.set()
            await asyncio.gather(*tasks, return_exceptions=True)

        asyncio.run(run())
    finally:
        if hog is not None:
            hog.kill()
        if attacker is not None:
            try:
                assert attacker.stdin is not None
                attacker.stdin.write("stop\n")
                attacker.stdin.close()
                attacker.wait(timeout=60)
            except Exception:
                attacker.kill()
        if shared:
            assert proc.stdin is not None
            proc.stdin.close()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
        else:
            proc.terminate()
            proc.wait(timeout=30)
    ws = out["windows"]
    keep = [
        min(on / off if off > 0 else float("nan") for on, off in zip(ws[i]["honest_fps"], ws[i - 1]["honest_fps"], strict=True))
        for i in (1, 3)
    ]
    rtfs = [min(ws[i]["honest_sim_real"]) for i in (1, 3)]
    out["kept_fps"] = [round(k, 3) for k in keep]
    out["sim_real"] = rtfs
    out["holds"] = all(k >= KEEP for k in keep) and all(r >= KEEP_RTF for r in rtfs)
    return out


def table(rows: list[dict[str, Any]]) -> str:
    """The closing table: per attack window, the honest tabs' frames/s before -> during, the share kept, sim/real."""
    head = f"{'attack':12s} {'window':>6s} {'fps before':>11s} {'fps during':>11s} {'kept':>6s} {'sim/real':>9s}"
    lines = [f"{head}  holds (>= {KEEP:.0%}, >= {KEEP_RTF})"]
    for r in rows:
        ws = r["windows"]
        for j, i in enumerate((1, 3)):
            before, during = min(ws[i - 1]["honest_fps"]), min(ws[i]["honest_fps"])
            ok = r["kept_fps"][j] >= KEEP and r["sim_real"][j] >= KEEP_RTF
            row = f"{r['attack']:12s} {j + 1:>6d} {before:>11.1f} {during:>11.1f} {r['kept_fps'][j]:>6.2f} {r['sim_real'][j]:>9.3f}"
            lines.append(f"{row}  {'yes' if ok else 'NO'}")
    return "\n".join(lines)


def rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as f:
            return next(int(ln.split()[1]) / 1024.0 for ln in f if ln.startswith("VmRSS:"))
    except (OSError, StopIteration):
        return float("nan")


def _ws_head(port: int) -> bytes:
    import base64
    import os

    import viser

    key = base64.b64encode(os.urandom(16)).decode()
    return (
        f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
        f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: viser-v{viser.__version__}\r\n\r\n"
    ).encode()


def _raw_tab(port: int, source: str, first: bool = True) -> tuple[Any, bytes]:
    import socket

    from websockets.frames import Frame, Opcode

    s = socket.create_connection(("127.0.0.1", port), timeout=10, source_address=(source, 0))
    s.sendall(_ws_head(port))
    answer = b""
    while b"\r\n\r\n" not in answer and (chunk := s.recv(4096)):
        answer += chunk
    if first and b" 101 " in answer[:20]:
        s.sendall(Frame(Opcode.BINARY, encode(CAMERA.as_serializable_dict())).serialize(mask=True))
    return s, answer.split(b"\r\n", 1)[0]


def attack(kind: str, seconds: float) -> dict[str, Any]:
    """One attack against a fresh app (``python -m app --workers 1`` of the current directory); its figures."""
    import socket
    import subprocess

    from server import descendants
    from websockets.frames import Frame, Opcode

    port = free_port()
    cmd = [sys.executable, "-m", "app", "--port", str(port), "--workers", "1", "--max-tabs", "100"]
    if kind == "halfheads":  # util-linux's prlimit sets the file limit, then execs the app
        cmd = ["prlimit", "--nofile=1024:1024", *cmd]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.readline()
    log = bytearray()
    import threading

    threading.Thread(target=lambda: [log.extend(b) for b in iter(lambda: proc.stderr.read(4096), b"")], daemon=True).start()
    url = f"ws://127.0.0.1:{port}"
    out: dict[str, Any] = {"attack": kind}
    try:
        time.sleep(1.0)
        pids = [proc.pid, *descendants(proc.pid)]
        if kind in ("ping", "toggle"):
            bystander, stop = ScriptedTab(url), asyncio.Event()

            async def measure() -> None:
                task = asyncio.create_task(bystander.run(stop))
                while len(bystander.sim) < 2:
                    await asyncio.sleep(0.05)
                await asyncio.sleep(2.0)
                before = {p: rss_mb(p) for p in pids}
                t0 = time.monotonic()
                if kind == "ping":
                    s, _ = _raw_tab(port, "127.0.0.1")
                    s.setblocking(False)
                    ping = Frame(Opcode.PING, b"p" * 125).serialize(mask=True) * 64
                    while time.monotonic() - t0 < seconds:
                        try:
                            s.send(ping)
                        except BlockingIOError:
                            await asyncio.sleep(0.001)
                        except OSError:
                            out["attacker"] = "disconnected"
                            break
                        await asyncio.sleep(0)
                    s.close()
                else:
                    toggler = subprocess.Popen(
                        [sys.executable, "-m", "testkit.scripted", "toggle", url, str(seconds), "30"],
                        cwd=ROOT,
                        stdout=subprocess.PIPE,
                        text=True,
                    )
                    assert toggler.stdout is not None
                    await asyncio.get_running_loop().run_in_executor(None, toggler.stdout.readline)
                    t0 = time.monotonic()
                    out["attacker"] = (await asyncio.get_running_loop().run_in_executor(None, toggler.stdout.readline)).strip()
                    toggler.wait()
                t1 = time.monotonic()
                out["rss_growth_mb"] = {str(p): round(rss_mb(p) - before[p], 1) for p in pids}
                out["bystander_fps"] = round(len([f for f in bystander.frames if t0 <= f <= t1]) / (t1 - t0), 1)
                out["bystander_rtf"] = round(bystander.rate(t0, t1), 3)
                out["bystander_longest_gap_s"] = round(bystander.longest_gap(t0, t1), 2)
                stop.set()
                await task

            asyncio.run(measure())
        elif kind == "tabs20":
            socks = [_raw_tab(port, "127.0.0.20") for _ in range(20)]
            out["let_in_of_20"] = sum(b" 101 " in st for _, st in socks)
            t0 = time.monotonic()
            tab, stop = ScriptedTab(url), asyncio.Event()

            async def admit() -> None:
                task = asyncio.create_task(tab.run(stop))
                while len(tab.sim) < 2 and tab.closed is None and time.monotonic() - t0 < 60:
                    await asyncio.sleep(0.05)
                stop.set()
                await task

            tab.source = "127.0.0.21"
            asyncio.run(admit())
            out["second_computer"] = f"admitted in {time.monotonic() - t0:.1f} s" if len(tab.sim) >= 2 else f"refused: {tab.closed}"
            for s, _ in socks:
                s.close()
        else:
            idle = []
            for i in range(1100):
                try:
                    c = socket.create_connection(("127.0.0.1", port), timeout=2, source_address=(f"127.0.1.{1 + i % 40}", 0))
                    c.sendall(b"GET / HTTP/1.1\r\nHost: x\r\n")
                    idle.append(c)
                except OSError:
                    pass
            log0, t0 = len(log), time.monotonic()
            tab, stop = ScriptedTab(url), asyncio.Event()
            tab.source = "127.0.0.2"

            async def admit2() -> None:
                task = asyncio.create_task(tab.run(stop))
                while len(tab.sim) < 2 and time.monotonic() - t0 < 60:
                    if tab.closed is not None:  # refused: try again, as a person reloading
                        await task
                        tab.closed = None
                        task = asyncio.create_task(tab.run(stop))
                    await asyncio.sleep(0.2)
                stop.set()
                await task

            asyncio.run(admit2())
            out["half_heads"] = len(idle)
            out["new_tab_admitted_s"] = round(time.monotonic() - t0, 1) if len(tab.sim) >= 2 else None
            time.sleep(max(0.0, 60.0 - (time.monotonic() - t0)))
            out["log_bytes_first_minute"] = len(log) - log0
            for c in idle:
                c.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floods", default=",".join(FLOODS))
    ap.add_argument("--count", type=int, default=10_000, help="messages per flood (the issue's attack: 10,000 clicks)")
    ap.add_argument("--seconds", type=float, default=10.0, help="measurement window from the flood's start [s]")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--attacks", default="", help=f"attacks instead of the floods: {','.join(ATTACKS + WINDOWED + CLASS)}")
    ap.add_argument("--attacker", help=argparse.SUPPRESS)  # internal: the attacker process of the issue 33 attacks
    ap.add_argument("--url", help=argparse.SUPPRESS)
    ap.add_argument("--sources", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.attacker:
        return attacker_main(args.attacker.split(","), args.url, args.sources.split(","))
    if args.attacks:
        rows = []
        for kind in args.attacks.split(","):
            if kind in CLASS:
                rows.append(class_attack(kind, args.seconds))
                print(json.dumps(rows[-1]), flush=True)
                continue
            print(json.dumps(windowed(kind, args.seconds) if kind in WINDOWED else attack(kind, args.seconds)), flush=True)
        if rows:
            print(table(rows), flush=True)
        return 0
    port = free_port()
    proc = start_app(port, ["--workers", "1", "--max-tabs", "100"])
    failed = False
    try:
        for kind in args.floods.split(","):
            n = 300 if kind == "lesson" and args.count > 300 else args.count  # the 300 "Open lesson" clicks
            r = asyncio.run(flood(f"ws://127.0.0.1:{port}", proc.pid, kind, n, args.seconds))
            failed |= r["bystander_rtf_mean"] < REQUIRED
            if args.json:
                print(json.dumps(r), flush=True)
            else:
                print(
                    f"{kind:9s} {r['messages']:6d} msgs | bystander x real time: mean {r['bystander_rtf_mean']}, "
                    f"lowest 2 s {r['bystander_rtf_min_2s']} | its longest frame gap {r['bystander_longest_gap_s']} s"
                    f" | app {r['app_cores']} cores",
                    flush=True,
                )
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
