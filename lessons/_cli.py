"""``python -m lessons.lNN_name [--check | --exercises | --answer KEY VALUE] [--port N] [--host H] [--site-url URL]``.

``--check`` runs the lesson's experiment headless and asserts its claims; ``--exercises`` asks each of the lesson's
exercises in the terminal and grades the answers (lessons.exercises, the same rule as the page and the site);
``--answer KEY VALUE`` grades one answer, prints the verdict and exits 0 if it is right, 1 if not (2: no such
exercise); without these it serves the lesson's page.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from types import ModuleType

from lessons._claims import CheckFailed
from lessons._page import ServerFactory, plain_server, start_page
from lessons.exercises import Exercise, by_key, right, verdict

SITE_URL_ENV = "VPP_SITE_URL"
"""The static site's address, if one is published: the live page's links to the glossary and the model go there."""


def run_check(module: ModuleType) -> int:
    """Run the lesson's check, print its claims; 0 if all hold, 1 otherwise."""
    name = f"lesson {module.NUMBER:02d} ({module.TITLE})"
    t0 = time.perf_counter()
    try:
        lines = module.check()
    except CheckFailed as exc:
        print(f"{name}: FAILED\n{exc}")
        return 1
    for line in lines:
        print(line)
    print(f"{name}: all claims hold ({time.perf_counter() - t0:.1f} s)")
    return 0


def _plain(question: str) -> str:
    """A question's Markdown as terminal text ($...$ kept: it reads as TeX)."""
    return question.replace("**", "")


def ask(exercises: Sequence[Exercise], read: Callable[[str], str] = input) -> int:
    """Ask every exercise in turn (an empty answer skips it); how many were answered right."""
    score = 0
    for i, ex in enumerate(exercises, 1):
        print(f"\n[{i}/{len(exercises)}] {_plain(ex.question)}")
        while True:
            try:
                typed = read(f"  your answer{' [' + ex.unit + ']' if ex.unit else ''} (empty: skip): ")
            except EOFError:
                print()
                return score
            if not typed.strip():
                break
            print("  " + verdict(ex, typed))
            if right(ex, typed):
                score += 1
                break
            if right(ex, typed) is None:
                continue
            break
    print(f"\n{score} of {len(exercises)} right")
    return score


def answer(exercises: Sequence[Exercise], key: str, typed: str) -> int:
    """Grade one answer: print the verdict; 0 right, 1 wrong or not a number, 2 no such exercise."""
    known = by_key(exercises)
    if key not in known:
        names = ", ".join(known) or "none"
        print(f"no exercise {key!r} in this lesson (its exercises: {names})", file=sys.stderr)
        return 2
    print(verdict(known[key], typed))
    return 0 if right(known[key], typed) else 1


def lesson_main(module: ModuleType, argv: Sequence[str] | None = None, server_factory: ServerFactory = plain_server) -> int:
    """The command line of one lesson (see the module's docstring); its page is served on ``server_factory``'s server."""
    parser = argparse.ArgumentParser(prog=f"python -m {module.__name__}", description=f"Lesson {module.NUMBER}: {module.TITLE}")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="run the lesson's experiment headless and assert its claims")
    mode.add_argument("--exercises", action="store_true", help="answer the lesson's exercises in the terminal")
    mode.add_argument("--answer", nargs=2, metavar=("KEY", "VALUE"), help="grade one answer; exit 0 if right, 1 if not")
    parser.add_argument("--port", type=int, default=8080, help="port of the lesson page (default 8080)")
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument(
        "--site-url",
        default=os.environ.get(SITE_URL_ENV) or None,
        help=f"the static site's address: the text's links to the glossary and the model open there (default ${SITE_URL_ENV}; "
        "none: they open as tabs of the text panel)",
    )
    args = parser.parse_args(argv)
    exercises: Sequence[Exercise] = getattr(module, "EXERCISES", ())
    if args.check:
        return run_check(module)
    if args.exercises:
        if not exercises:
            print(f"lesson {module.NUMBER} has no exercises to answer here")
            return 0
        ask(exercises)
        return 0
    if args.answer:
        return answer(exercises, *args.answer)
    page = start_page(module, args.host, args.port, args.site_url, server_factory)
    print(f"Lesson {module.NUMBER}: {module.TITLE} -> http://{args.host}:{page.port}  (Ctrl-C to stop)", flush=True)

    def _terminate(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)  # stop cleanly under a process manager too
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        page.stop()
    return 0
