"""Flood benchmark: what one forging tab does to a bystander tab on the same worker process.

Starts ``python -m app --workers 1`` (so both tabs share one worker), opens a bystander tab and, for each
flood, a forging tab that sends its messages as fast as the socket takes them. Both are scripted
websocket tabs (tests/tabs.py) speaking viser's protocol. The bystander's real-time factor is read from
its own page (the simulated time its status line shows, per wall-clock second) over --seconds from the
start of the flood, as a mean and as the lowest of 2 s windows; the longest wall-clock gap between two
frames it received says how long its page stood still. Measured figures, on this machine, with its load.

Floods (none: the baseline, the noise of this machine; then what the issue's attack sent, and the other buttons and widgets of the page):
  obstacle, push, reset, lesson: N forged clicks of "Spring obstacle", Push "+x", run "Reset", "Open lesson";
  speed: N slider values; robot: N robot-menu changes (paper/ur5: a rebuild each);
  camera: N camera moves; junk: N refused values (a string for a slider); forged: N updates of an
  internal property; big: N/100 messages of 60 kB.

Usage: python benchmarks/flood.py [--floods obstacle,push,...] [--count 10000] [--seconds 10] [--json]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from server import cpu_seconds, free_port, start_app  # noqa: E402
from tabs import CAMERA, ScriptedTab, click, encode, update  # noqa: E402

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
        return [update(u["speed"], value=0.5 + (i % 2)) for i in range(n)]
    if kind == "robot":
        return [update(u["robot"], value=("ur5", "paper")[i % 2]) for i in range(n)]
    if kind == "camera":
        cam = CAMERA.as_serializable_dict()
        return [encode({**cam, "position": (1.5 + 1e-3 * (i % 100), -1.1, 1.1)}) for i in range(n)]
    if kind == "junk":
        return [update(u["speed"], value="x" * 1000)] * n
    if kind == "forged":
        return [update(u["speed"], update_cb=[], sync_cb=None)] * n
    if kind == "big":
        return [update(u["speed"], value="x" * 60_000)] * max(1, n // 100)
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--floods", default=",".join(FLOODS))
    ap.add_argument("--count", type=int, default=10_000, help="messages per flood (the issue's attack: 10,000 clicks)")
    ap.add_argument("--seconds", type=float, default=10.0, help="measurement window from the flood's start [s]")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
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
