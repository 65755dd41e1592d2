"""``python -m lessons --list | --check-all | --update-numbers | --figures | --site OUT [--live-url URL] | NN [--port P] [--host H]``."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from lessons import LESSONS, load
from lessons._text import FIGURE_DIR, fill, write_figures
from lessons.kit import lesson_main, run_check


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m lessons", description="The vpp lessons.", allow_abbrev=False)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--list", action="store_true", help="list the lessons")
    group.add_argument("--check-all", action="store_true", help="run every lesson's check")
    group.add_argument("--update-numbers", action="store_true", help="run every check and rewrite the numbers its text quotes")
    group.add_argument("--figures", action="store_true", help="write every lesson's figures() as PNG into lessons/figures/")
    group.add_argument("number", nargs="?", type=int, help="open lesson NN's page (or check it with --check)")
    group.add_argument("--site", metavar="OUT", help="write the static site (lessons, 3D replays, reproduction) into folder OUT")
    parser.add_argument("--no-progress", action="store_true", help="with --site: no progress bar")
    parser.add_argument(
        "--live-url",
        metavar="URL",
        help="with --site: the live demonstrator's address (e.g. https://vpp.example.org/), linked from every page; "
        "default none: the pages say how to start it",
    )
    args, rest = parser.parse_known_args(argv)
    if args.site:
        from lessons import site

        if args.live_url and not re.match(r"^https?://[^\s/]+", args.live_url):
            parser.error(f"--live-url: expected an http(s) address, got {args.live_url!r}")
        return site.main(args.site, progress=not args.no_progress, live_url=args.live_url)
    if args.list:
        for n, name in LESSONS:
            m = load(n)
            print(f"{n:02d}  {m.TITLE:<36s} python -m lessons.{name}")
        return 0
    if args.update_numbers:
        for n, _ in LESSONS:
            m = load(n)
            path = resources.files("lessons").joinpath(m.MARKDOWN)
            text = path.read_text(encoding="utf-8")
            new = fill(text, m.check().values)
            if new != text:
                Path(str(path)).write_text(new, encoding="utf-8")
                print(f"lesson {n:02d}: numbers updated in {m.MARKDOWN}")
        return 0
    if args.figures:
        for n, _ in LESSONS:
            for path in write_figures(load(n)):
                print(f"lesson {n:02d}: {path.relative_to(FIGURE_DIR.parents[1])} ({path.stat().st_size // 1024} kB)")
        return 0
    if args.check_all:
        failed = [n for n, _ in LESSONS if run_check(load(n)) != 0]
        if failed:
            print(f"lessons failing their check: {', '.join(f'{n:02d}' for n in failed)}")
            return 1
        print(f"all {len(LESSONS)} lessons pass their checks")
        return 0
    try:
        module = load(args.number)
    except KeyError as exc:
        print(exc.args[0], file=sys.stderr)
        return 2
    return lesson_main(module, rest)


if __name__ == "__main__":
    raise SystemExit(main())
