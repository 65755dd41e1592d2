"""Soak benchmark: N scripted tabs on the app for M minutes; memory, file descriptors and real time over time.

Starts ``python -m app`` (the front and its workers; extra app arguments after ``--``), opens --tabs
scripted websocket tabs (testkit/scripted.py, viser's protocol as the page speaks it) and keeps them busy as
people would: each clicks the push "+x" every --push seconds (staggered) and one tab in turn moves its
pulse amplitude slider. Every --every seconds it prints, for every process of the app (front, workers, lesson
pages), the resident memory (VmRSS) and the open file descriptors, and the slowest tab's real-time factor
over the interval (simulated seconds its status line advanced per wall second). At the end: each
process's growth between the first sample after --warmup and the last. Measured figures.

--churn S: besides them, every S seconds another tab connects, clicks Push "+x" and closes at once (mid-update, a
pulse in flight): the steady tabs' real-time factor beside tabs that close mid-run (what
tests/test_app_browser.py's closing test once asserted, > 0.8x, and now only checks the other run goes on).

Usage: python benchmarks/soak.py [--tabs 10] [--minutes 15] [--every 30] [--warmup 60] [--churn S] [--json] [-- APP ARGS]
       python benchmarks/soak.py --url ws://HOST:PORT/ [--pid PID]   (an app already running: through a
       load balancer, or another version; --pid: its front, for the memory figures)
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the checkout (after PYTHONPATH): testkit is not installed

from server import descendants, start_app  # benchmarks/server.py (this script's folder is on sys.path)

from testkit.scripted import ScriptedTab, free_port, update


def kind(pid: int, front: int) -> str:
    if pid == front:
        return "front"
    try:
        with open(f"/proc/{pid}/cmdline") as f:
            cmd = f.read().split("\0")
    except OSError:
        return "gone"
    if "--worker" in cmd:
        return "worker"
    lesson = [c for c in cmd if c.startswith("lessons.")]
    return lesson[0] if lesson else "other"


def sample(front: int) -> dict[str, dict[str, float]]:
    """{"front:pid" | "worker:pid" | ...: {"rss_mb", "fds"}} for every live process of the app."""
    out: dict[str, dict[str, float]] = {}
    if not front:
        return out
    for pid in descendants(front):
        try:
            with open(f"/proc/{pid}/status") as f:
                status = dict(line.split(":", 1) for line in f if ":" in line)
            if status.get("State", "").strip().startswith("Z"):
                continue
            rss = float(status["VmRSS"].split()[0]) / 1024.0
            fds = len(os.listdir(f"/proc/{pid}/fd"))
        except (OSError, KeyError):
            continue
        out[f"{kind(pid, front)}:{pid}"] = {"rss_mb": round(rss, 1), "fds": fds}
    return out


async def churn(url: str, every: float, stop: asyncio.Event, closed: list[int]) -> None:
    """Every ``every`` s a tab connects, clicks Push "+x" and closes at once (a pulse in flight); ``closed[0]`` counts them."""
    while not stop.is_set():
        tab, leave = ScriptedTab(url), asyncio.Event()
        task = asyncio.create_task(tab.run(leave))
        while "Push" not in tab.uuid and tab.closed is None and not stop.is_set():
            await asyncio.sleep(0.05)
        if tab.closed is None and tab.ws is not None and "Push" in tab.uuid:
            await tab.ws.send(update(tab.uuid["Push"], value="+x"))
        leave.set()
        await task
        closed[0] += 1
        try:
            await asyncio.wait_for(stop.wait(), timeout=every)
        except asyncio.TimeoutError:
            pass


async def soak(url: str, front: int, args: argparse.Namespace) -> int:
    stop = asyncio.Event()
    tabs = [ScriptedTab(url) for _ in range(args.tabs)]
    tasks = [asyncio.create_task(t.run(stop)) for t in tabs]
    while not all(t.sim and "Push" in t.uuid for t in tabs):
        if any(t.closed for t in tabs):
            raise SystemExit(f"a tab could not connect: {[t.closed for t in tabs if t.closed]}")
        await asyncio.sleep(0.1)
    churned = [0]
    if args.churn:
        tasks.append(asyncio.create_task(churn(url, args.churn, stop, churned)))
    t_start = time.monotonic()
    end = t_start + 60.0 * args.minutes
    first: dict[str, dict[str, float]] | None = None
    last: dict[str, dict[str, float]] = {}
    slowest: list[float] = []
    next_sample, i = t_start + args.every, 0
    while time.monotonic() < end:
        await asyncio.sleep(args.push / max(1, len(tabs)))
        tab = tabs[i % len(tabs)]
        i += 1
        if tab.closed is None and tab.ws is not None:
            await tab.ws.send(update(tab.uuid["Push"], value="+x"))
            if i % len(tabs) == 0:
                amplitude = (40.0, 35.0)[(i // len(tabs)) % 2]  # a slider that does not change the clock
                await tab.ws.send(update(tab.uuid["pulse amplitude [N]"], value=amplitude))
        now = time.monotonic()
        if now < next_sample:
            continue
        rates = [t.rate(next_sample - args.every, now) for t in tabs]
        worst = min((r for r in rates if r == r), default=float("nan"))
        procs = sample(front)
        if now - t_start >= args.warmup and first is None:
            first = procs
        last = procs
        if now - t_start >= args.warmup:
            slowest.append(worst)
        row: dict[str, Any] = {
            "minute": round((now - t_start) / 60.0, 2),
            "slowest_tab_rtf": round(worst, 3),
            "closed_tabs": sum(1 for t in tabs if t.closed),
            "churned_tabs": churned[0],
            "machine_load_1min": round(os.getloadavg()[0], 2),  # other work on this machine slows every tab
            "processes": procs,
        }
        if args.json:
            print(json.dumps(row), flush=True)
        else:
            mem = "  ".join(f"{k.split(':')[0]} {v['rss_mb']:.0f} MB/{v['fds']:.0f} fds" for k, v in sorted(procs.items()))
            print(
                f"{row['minute']:6.2f} min | slowest tab {worst:.3f}x real time | closed {row['closed_tabs']} | "
                f"load {row['machine_load_1min']:.1f} | {mem}",
                flush=True,
            )
        next_sample = now + args.every
    stop.set()
    await asyncio.gather(*tasks, return_exceptions=True)
    growth = {
        k: {
            "rss_mb": round(last[k]["rss_mb"] - v["rss_mb"], 1),
            "rss_pct": round(100 * (last[k]["rss_mb"] / v["rss_mb"] - 1), 2),
            "fds": last[k]["fds"] - v["fds"],
        }  # fmt: skip
        for k, v in (first or {}).items()
        if k in last
    }
    summary = {
        "tabs": args.tabs,
        "minutes": args.minutes,
        "slowest_tab_rtf_min": round(min(slowest), 3) if slowest else None,
        "slowest_tab_rtf_mean": round(sum(slowest) / len(slowest), 3) if slowest else None,
        "growth_after_warmup": growth,
        "closed_tabs": sum(1 for t in tabs if t.closed not in (None, "stopped")),
        "churned_tabs": churned[0],
    }
    print(json.dumps(summary) if args.json else f"summary: {json.dumps(summary)}", flush=True)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tabs", type=int, default=10)
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--every", type=float, default=30.0, help="seconds between samples")
    ap.add_argument("--warmup", type=float, default=60.0, help="seconds before the growth baseline")
    ap.add_argument("--push", type=float, default=10.0, help="seconds between two pushes of one tab")
    ap.add_argument("--churn", type=float, default=0.0, help="seconds between two tabs that connect, push and close at once (0: none)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--url", default=None, help="soak an app already running at this websocket address")
    ap.add_argument("--pid", type=int, default=0, help="with --url: the pid of its front (memory and fds figures)")
    ap.add_argument("app_args", nargs="*", help="extra arguments for the app (after --)")
    args = ap.parse_args()
    if args.url:
        return asyncio.run(soak(args.url, args.pid, args))
    port = free_port()
    proc = start_app(port, ["--max-tabs", str(max(100, 2 * args.tabs)), *args.app_args])
    try:
        return asyncio.run(soak(f"ws://127.0.0.1:{port}", proc.pid, args))
    finally:
        proc.terminate()
        proc.wait(timeout=30)


if __name__ == "__main__":
    raise SystemExit(main())
