"""``python -m lessons --site OUT [--live-url URL] [--no-progress]``: the tutorial and the paper's reproduction as a static site.

One folder that works opened from disk (``file://``) or from any static host; nothing it loads leaves it:

* ``index.html``: what the project is, a search box (titles, sections, glossary terms), the lessons in order
  (time and prerequisites read from each text's header lines), links to the reproduction, the model and the glossary;
* ``lesson-NN.html``: each lesson's Markdown rendered by the live pages' pipeline (lessons._text.render_html:
  MathML, folded answers as ``<details>``, ids on sections and numbered equations), its exercises as answer boxes
  graded in the page, glossary terms linked from their first use, its figures copied into ``figures/``, the
  replays the lesson declares (``replays()`` in its module: a 3D replay, ``replays/NAME.html``, with the same
  run's plots as SVG, ``plots/``), and where it runs live;
* ``reproduction.html`` (docs/REPRODUCTION.md with the figures and the replays lessons.reproduction declares, its
  data files in ``files/``), ``model.html`` (docs/model.md), ``glossary.html`` (lessons/GLOSSARY.md).

Every file is read as package data (lessons._text.source), so an installed package builds it from any folder.
The parts: collect (what the lessons declare), links (a text's links made the site's), templates (the HTML and its
scripts), search (glossary links and the index's search), svg (the plots), build (the folder and its budgets).
"""

from lessons.site.build import REPLAY_MB, SITE_MB, Built, build, main
from lessons.site.collect import Collected, LessonText, collect, lesson_text

__all__ = ["REPLAY_MB", "SITE_MB", "Built", "Collected", "LessonText", "build", "collect", "lesson_text", "main"]
