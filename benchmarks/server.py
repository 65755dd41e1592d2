"""Server benchmark: N concurrent sessions of the live app, measured from the clients' side.

Starts ``python -m app`` in a subprocess, then, for each N, connects N
websocket clients that speak viser's protocol (as the browser does: the
viser version as subprotocol, one camera message, then read every frame).
Each client decodes what it receives and counts, over the measurement window:

  - scene Hz: websocket frames carrying a scene pose update (SetPosition / SetOrientation),
  - plot Hz:  frames carrying new data for the x_i(t) plot,
  - sim/real: simulated time advanced (the last time of the x_i(t) plot data)
              per wall-clock second,
  - kB/s:     wire bytes: each websocket frame's payload plus its frame header
              (viser's server sends uncompressed frames, so this is what a browser gets).

Also prints the app's CPU use (cores, from /proc: the process and its worker
processes) and the scripted clients' own (this process: on the same machine,
they take cores that a class's own laptops would not). Browsers are not used
here: on this machine each Chromium renders WebGL in software and would
measure itself.

Required (issue 9, a class on one laptop): 30 sessions, every one >= 0.99x real time
with >= 25 scene frames/s, and the median client <= 100 kB/s.

With ``--repeat K`` the whole sweep runs K times, each with a fresh app, and the
last lines tally, for each N, in how many of the K runs every target was met:
on a shared (virtual) machine one run says little.

The app is started with ``--max-tabs`` as large as all the counts together and ``--tabs-per-client 0``
(unless the app arguments give them), so that no limit of the app turns a scripted tab away (they all come
from this one address).

Usage: python benchmarks/server.py [--sessions 10,20,30,40] [--seconds 8] [--warmup 3] [--repeat 1] [--json] [-- app args]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the checkout (after PYTHONPATH): testkit is not installed

import msgspec.msgpack
import numpy as np
import viser
import websockets.asyncio.client

from testkit.scripted import CAMERA, free_port
from testkit.scripted import decode_with_buffers as decode

REQUIRED_SESSIONS, REQUIRED_RATIO, REQUIRED_HZ, REQUIRED_KB = 30, 0.99, 25.0, 100.0
X_PLOT_TITLE = "modulated error"  # start of the x_i(t) plot's title (app/page/plots.py)


def wire_bytes(payload: int) -> int:
    """Bytes of one unmasked (server to client) websocket frame of this payload (RFC 6455 §5.2)."""
    return payload + 2 + (2 if payload > 125 else 0) + (6 if payload > 65535 else 0)


@dataclass
class Client:
    """What one client saw between ``start`` and ``stop`` (wall clock, perf_counter)."""

    start: float = 0.0
    stop: float = float("inf")
    x_plot: str | None = None
    scene_frames: int = 0
    plot_frames: int = 0
    received: int = 0  # bytes
    sim: list[tuple[float, float]] = field(default_factory=list)  # (wall, simulated t)
    error: str | None = None

    def take(self, raw: bytes, now: float) -> None:
        msgs, buffers = decode(raw)
        measuring = self.start <= now <= self.stop
        scene = plot = False
        for msg in msgs:
            kind = msg.get("type")
            if kind == "GuiUplotMessage" and str(msg["props"].get("title") or "").startswith(X_PLOT_TITLE):
                self.x_plot = msg["uuid"]
            elif kind in ("SetPositionMessage", "SetOrientationMessage"):
                scene = True
            elif kind == "GuiUpdateMessage" and msg.get("uuid") == self.x_plot and "data" in msg.get("updates", {}):
                plot = True
                t_arr = msg["updates"]["data"][0]
                tt = np.frombuffer(buffers[t_arr["__binary_index"]], dtype=t_arr["dtype"])
                if tt.size and measuring:
                    self.sim.append((now, float(tt[-1])))
        if measuring:
            self.scene_frames += scene
            self.plot_frames += plot
            self.received += wire_bytes(len(raw))

    def figures(self) -> dict[str, float]:
        span = self.stop - self.start
        ratio = float("nan")
        if len(self.sim) >= 2:
            (w0, s0), (w1, s1) = self.sim[0], self.sim[-1]
            ratio = (s1 - s0) / (w1 - w0) if w1 > w0 else float("nan")
        return {
            "sim_per_real": ratio,
            "scene_hz": self.scene_frames / span,
            "plot_hz": self.plot_frames / span,
            "kB_per_s": self.received / span / 1e3,
        }


async def run_client(url: str, c: Client, done: asyncio.Event) -> None:
    try:
        async with websockets.asyncio.client.connect(
            url, subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")], max_size=None, compression=None
        ) as ws:
            await ws.send(msgspec.msgpack.encode(CAMERA.as_serializable_dict()))
            while not done.is_set():
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except asyncio.TimeoutError:
                    continue
                c.take(raw, time.perf_counter())  # type: ignore[arg-type]
    except Exception as exc:  # reported, not raised: one bad client must not hide the others' figures
        c.error = f"{type(exc).__name__}: {exc}"


def descendants(pid: int) -> list[int]:
    """pid and its child processes, recursively (the app's front and its workers)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as f:
                    todo.extend(int(c) for c in f.read().split())
        except OSError:
            pass
    return out


def cpu_seconds(pid: int) -> float:
    """CPU time (user + system) of the app: the process and all its descendants [s]."""
    total = 0
    for p in descendants(pid):
        try:
            with open(f"/proc/{p}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


async def measure(url: str, pid: int, n: int, warmup: float, seconds: float) -> dict[str, Any]:
    clients = [Client() for _ in range(n)]
    done = asyncio.Event()
    t0 = time.perf_counter()
    for c in clients:
        c.start, c.stop = t0 + warmup, t0 + warmup + seconds
    tasks = [asyncio.create_task(run_client(url, c, done)) for c in clients]
    await asyncio.sleep(warmup)
    cpu0, own0 = cpu_seconds(pid), time.process_time()
    await asyncio.sleep(seconds)
    cpu1, own1 = cpu_seconds(pid), time.process_time()
    done.set()
    await asyncio.gather(*tasks)
    await asyncio.sleep(1.0)  # let the server free the sessions before the next N
    figs = [c.figures() for c in clients]
    errors = [c.error for c in clients if c.error]
    kbs = [f["kB_per_s"] for f in figs]
    ok = (
        not errors
        and all(f["sim_per_real"] >= REQUIRED_RATIO and f["scene_hz"] >= REQUIRED_HZ for f in figs)
        and statistics.median(kbs) <= REQUIRED_KB
    )
    return {
        "sessions": n,
        "load_average_1min": round(os.getloadavg()[0], 2),
        "server_cores": round((cpu1 - cpu0) / seconds, 3),
        "client_cores": round((own1 - own0) / seconds, 3),
        "sim_per_real": [round(f["sim_per_real"], 3) for f in figs],
        "scene_hz": [round(f["scene_hz"], 1) for f in figs],
        "plot_hz": [round(f["plot_hz"], 1) for f in figs],
        "kB_per_s_per_client": round(statistics.mean(kbs), 1),
        "kB_per_s_median": round(statistics.median(kbs), 1),
        "kB_per_s_max": round(max(kbs), 1),
        "errors": errors,
        "meets_requirement": ok,
    }


def step_us() -> float:
    """This machine's speed now: us per control step of the default simulation (best of 3 x 1000 steps, one core).

    The figures above scale with it; a shared (virtual) machine can be twice as slow one minute as the next."""
    from vpp.simulation import Simulation

    sim, best = Simulation(), float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        sim.step(1000)
        best = min(best, (time.perf_counter() - t0) / 1000 * 1e6)
    return best


def start_app(port: int, extra: list[str]) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen([sys.executable, "-m", "app", "--port", str(port), *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return proc
        except OSError:
            if proc.poll() is not None:
                raise RuntimeError(f"the app exited: {proc.stdout.read().decode() if proc.stdout else ''}") from None
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the app did not listen within 60 s")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sessions", default="10,20,30,40", help="comma-separated session counts")
    ap.add_argument("--seconds", type=float, default=8.0, help="measurement window per count [s]")
    ap.add_argument("--warmup", type=float, default=3.0, help="time after connecting before measuring [s]")
    ap.add_argument("--repeat", type=int, default=1, help="run the sweep this many times, each with a fresh app, and tally")
    ap.add_argument("--json", action="store_true", help="one JSON object per count (with its run's number under --repeat)")
    ap.add_argument("app_args", nargs="*", help="extra arguments for the app (after --)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    counts = [int(x) for x in args.sessions.split(",")]
    if not any(a == "--max-tabs" or a.startswith("--max-tabs=") for a in args.app_args):
        args.app_args += ["--max-tabs", str(sum(counts))]  # the app's own limit is not what is measured: it turns no tab away
    if not any(a.startswith("--tabs-per-client") for a in args.app_args):
        args.app_args += ["--tabs-per-client", "0"]  # every scripted tab comes from this one address
    met = dict.fromkeys(counts, 0)
    failed = False
    for run in range(args.repeat):
        results = sweep(counts, args, run)
        for r in results:
            met[r["sessions"]] += bool(r["meets_requirement"])
            failed |= r["sessions"] == REQUIRED_SESSIONS and not r["meets_requirement"]
    if args.repeat > 1 and not args.json:
        for n in counts:
            print(f"{n:3d} sessions met every target in {met[n]} of {args.repeat} runs", flush=True)
    return 1 if failed else 0


def sweep(counts: list[int], args: argparse.Namespace, run: int) -> list[dict[str, Any]]:
    """One sweep over the session counts, with an app of its own; prints and returns each count's figures."""
    port = free_port()
    load = os.getloadavg()
    if not args.json:  # the figures depend on what else runs on the machine: say it
        print(
            f"{'' if args.repeat == 1 else f'run {run + 1} of {args.repeat}: '}"
            f"machine: {os.cpu_count()} cores, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} before the app starts, "
            f"{step_us():.1f} us per simulation step",
            flush=True,
        )
    proc = start_app(port, args.app_args)
    url = f"ws://127.0.0.1:{port}"
    results = []
    try:
        for n in counts:
            r = asyncio.run(measure(url, proc.pid, n, args.warmup, args.seconds))
            results.append(r)
            if args.json:
                print(json.dumps(r | ({"run": run + 1} if args.repeat > 1 else {})), flush=True)
                continue
            sr, sh, ph = r["sim_per_real"], r["scene_hz"], r["plot_hz"]
            print(
                f"{n:3d} sessions: sim/real min {min(sr):.3f} median {statistics.median(sr):.3f} | "
                f"scene Hz min {min(sh):.1f} median {statistics.median(sh):.1f} | "
                f"plot Hz min {min(ph):.1f} median {statistics.median(ph):.1f} | "
                f"app {r['server_cores']:.2f} cores (clients {r['client_cores']:.2f}) | "
                f"kB/s per client median {r['kB_per_s_median']:.0f} max {r['kB_per_s_max']:.0f}"
                + (f" | {len(r['errors'])} client errors: {r['errors'][0]}" if r["errors"] else "")
                + (f"  [meets >={REQUIRED_RATIO}x, >={REQUIRED_HZ:g} Hz, <={REQUIRED_KB:g} kB/s]" if r["meets_requirement"] else ""),
                flush=True,
            )
    finally:
        if not args.json:
            print(f"machine after the runs: {step_us():.1f} us per simulation step", flush=True)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
    return results


if __name__ == "__main__":
    raise SystemExit(main())
