"""The "Save replay" button's file: a session's recording as one offline HTML replay (viewer.replay), built
off the ticker, and its download name.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from viewer.replay import replay_html
from vpp.records import Recording


def replay_filename(recorded: Recording, stamp: str) -> str:
    """The download's name: the law, the robot and the time, e.g. ``vpp-replay_VPP-proposed_paper_2024-05-01_14-03-22.html``."""
    law = "".join(c if c.isalnum() else "-" for c in recorded.label).strip("-")
    while "--" in law:
        law = law.replace("--", "-")
    vs = ""
    if recorded.twin_label:
        vs = "_vs_" + "".join(c if c.isalnum() else "-" for c in recorded.twin_label).strip("-").replace("--", "-")
    return f"vpp-replay_{law}{vs}_{recorded.robot}_{stamp}.html"


def save_in_background(
    recorded: Recording,
    send: Callable[[str, bytes], None],
    failed: Callable[[str], None],
    done: Callable[[], None] = lambda: None,
) -> threading.Thread:
    """Build the replay of ``recorded`` (Session.recording()) in a thread of its own (never on the ticker), then
    ``send(filename, html bytes)``; ``failed(message)`` if it cannot be built; ``done()`` in every case."""

    def work() -> None:
        try:
            stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
            html = replay_html(recorded)
            send(replay_filename(recorded, stamp), html.encode("utf-8"))
        except Exception as exc:  # a replay that cannot be built must not break the tab
            failed(f"{type(exc).__name__}: {exc}")
        finally:
            done()

    thread = threading.Thread(target=work, name="vpp-replay", daemon=True)
    thread.start()
    return thread
