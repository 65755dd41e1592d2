"""Page benchmark: how fast the live page draws, and how soon it answers, in a software-rendered Chromium.

Starts one worker of the app (app.serve.server.App, in this process) on a loopback port and opens its page in
Debian's headless Chromium (Playwright; the test suite's flags). Chromium here renders WebGL in software, as
a laptop or a VM without GPU acceleration does. For each window size, once the run is playing, it prints:

  - frames/s: animation frames the page drew per second over --seconds (requestAnimationFrame; viser renders
    on demand, so while the arm moves every frame is a render of the scene),
  - longest frame [ms]: the longest gap between two of those frames,
  - answer [ms]: median and 90th percentile of a round trip into the page (an empty script evaluated, as every
    step of a browser test or an extension waits for): the time the page's main thread is busy drawing.

Then the same with the run paused (nothing to draw: the page's cost without the scene).

Usage: python benchmarks/page.py [--seconds 4] [--sizes 1366x768,390x844] [--scale 1] [--lean] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.append(str(Path(__file__).resolve().parents[1]))  # the checkout (after PYTHONPATH): testkit is not installed

from app.serve.server import App
from testkit.scripted import CHROMIUM, CHROMIUM_ARGS, LEAN_ARGS, free_port, lean, wait_for

FRAMES = """(ms) => new Promise(done => { const t0 = performance.now(); let n = 0, last = t0, worst = 0;
  function frame(t) { n++; worst = Math.max(worst, t - last); last = t;
    if (t - t0 < ms) requestAnimationFrame(frame); else done([n * 1000 / (t - t0), worst]); }
  requestAnimationFrame(frame); })"""


def answers(page: Any, n: int = 20) -> list[float]:
    """Round trips into the page [ms]."""
    out = []
    for _ in range(n):
        t = time.perf_counter()
        page.evaluate("1")
        out.append(1000.0 * (time.perf_counter() - t))
    return out


def measure(page: Any, seconds: float) -> dict[str, float]:
    fps, worst = page.evaluate(FRAMES, 1000.0 * seconds)
    a = sorted(answers(page))
    return {"frames_per_s": fps, "longest_frame_ms": worst, "answer_median_ms": statistics.median(a), "answer_p90_ms": a[int(0.9 * len(a))]}


def one_size(browser: Any, app: App, size: str, args: argparse.Namespace) -> list[dict[str, Any]]:
    """The page at one window size, playing then paused."""
    w, h = (int(v) for v in size.split("x"))
    phone = w < 600
    ctx = browser.new_context(viewport={"width": w, "height": h}, is_mobile=phone, has_touch=phone, device_scale_factor=args.scale)
    page = ctx.new_page()
    before = set(app.sessions)
    url = app.url + args.query
    page.goto(lean(url) if args.lean else url)
    (key,) = wait_for(lambda: list(set(app.sessions) - before), 60.0, "the tab's session")
    session = app.sessions[key]
    page.get_by_role("button", name="Pause", exact=True).first.wait_for(timeout=60_000)
    wait_for(lambda: session.t > 2.0, 30.0, "the run to play")
    rows = [{"size": size, "run": "playing", **measure(page, args.seconds)}]
    page.get_by_role("button", name="Pause", exact=True).first.click()
    wait_for(lambda: not session.playing, 10.0, "the pause")
    time.sleep(1.0)
    rows.append({"size": size, "run": "paused", **measure(page, args.seconds)})
    ctx.close()
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--sizes", default="1366x768,390x844")
    ap.add_argument("--scale", type=float, default=1.0, help="the device pixel ratio of the window (a phone's is 2-3)")
    ap.add_argument("--query", default="", help="appended to the page's address, e.g. '?fixedDpr=1' (viser's client options)")
    ap.add_argument("--lean", action="store_true", help="the test suite's canvas: testkit.scripted's LEAN_ARGS and lean()")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if not os.path.exists(CHROMIUM):
        print(f"{CHROMIUM} is missing (apt-get install chromium)", file=sys.stderr)
        return 2
    from playwright.sync_api import sync_playwright

    app = App(port=free_port()).start()
    rows: list[dict[str, Any]] = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS + (LEAN_ARGS if args.lean else []))
            for size in args.sizes.split(","):
                rows += one_size(browser, app, size, args)
            browser.close()
    finally:
        app.stop()
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f"{'size':>9} {'run':>8} {'frames/s':>9} {'longest [ms]':>13} {'answer median [ms]':>19} {'p90 [ms]':>9}")
        for r in rows:
            print(
                f"{r['size']:>9} {r['run']:>8} {r['frames_per_s']:9.1f} {r['longest_frame_ms']:13.0f}"
                f" {r['answer_median_ms']:19.1f} {r['answer_p90_ms']:9.1f}"
            )
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (2 cores: other work inflates these figures)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
