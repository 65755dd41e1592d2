"""What a lesson module uses: the one public kit of the lessons package.

A lesson module (lessons/lNN_*.py) defines NUMBER, TITLE, MARKDOWN, ``check() -> list[str]`` and ``build(page)``
(see lessons._page) and ends with ``lesson_main(module, argv)``; it imports what it needs for that from here:

- :class:`Claims`, :class:`Lines`, :class:`CheckFailed`: what a check collects and returns, and how it fails
  (lessons._claims);
- :class:`Page` and what it hands out (:class:`LivePlot`, :class:`Worker`, :class:`ArmView`): one tab's live page;
  :class:`LessonServer`, :func:`start_page` and :data:`ServerFactory`: the page's server (a caller that needs its
  own kind of ``viser.ViserServer``, such as the app's guarded one, passes a factory); :func:`markdown_text`,
  :func:`downsample` (lessons._page);
- :func:`lesson_main`, :func:`run_check`: the lesson's command line (lessons._cli).

The underscored modules behind it (lessons._page, lessons._cli, lessons._claims) are the kit's implementation; a lesson
module imports none of them, only this one.
"""

from __future__ import annotations

from lessons._claims import CheckFailed, Claims, Lines
from lessons._cli import lesson_main, run_check
from lessons._page import (
    HOME,
    ArmView,
    LessonServer,
    LivePlot,
    Page,
    ServerFactory,
    Worker,
    downsample,
    markdown_text,
    plain_server,
    start_page,
)

__all__ = [
    "HOME",
    "ArmView",
    "CheckFailed",
    "Claims",
    "LessonServer",
    "Lines",
    "LivePlot",
    "Page",
    "ServerFactory",
    "Worker",
    "downsample",
    "lesson_main",
    "markdown_text",
    "plain_server",
    "run_check",
    "start_page",
]
