"""The build: collect what the lessons and the reproduction declare, render each replay once (viewer.replay), its plots
(svg), every page (templates), and write the folder; its budgets and report."""

from __future__ import annotations

import contextlib
import html
import io
import re
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from lessons._text import source
from lessons.shown import Shown
from lessons.site import search, templates
from lessons.site.collect import Collected, collect
from lessons.site.links import Links
from lessons.site.svg import svg

REPLAY_MB = 3.0
"""Budget of one replay file [MB]."""
SITE_MB = 30.0
"""Budget of the whole site [MB]."""
REPRODUCTION_FIGURES = (
    ("fig4", "Fig. 4: the 10 N pulse"),
    ("fig5", "Fig. 5: the 40 N pulse"),
    ("fig6", "Fig. 6: apparent stiffness"),
    ("fig7", "Fig. 7: the spring obstacle"),
    ("funnel", "x_i(t) against ±1 and ±ς2"),
    ("potential", "V, |h| and D0"),
)
"""The reproduction's figures (docs/NAME.png, written by ``vpp figures --out docs``) and their captions."""
DATA_FILES = tuple(f"docs/{name}.csv" for name, _ in REPRODUCTION_FIGURES) + ("docs/summary.json",)
"""The data the reproduction's Files section names, copied into the site's files/."""
DOCUMENTS = (
    ("docs/app.md", "app.html", "The live demonstrator", "what the page shows and does with what you do, shared mode"),
    ("docs/deploy.md", "deploy.html", "Serving a class", "workers, what one client may cost, a token, Docker, HAProxy"),
    ("docs/proxy.md", "proxy.html", "A class behind one address", "a trusted proxy, a school's NAT, every per-address limit"),
    ("docs/cli.md", "cli.html", "The command line", "every `vpp` subcommand, its `--json` keys, what the paper does not say"),
    ("docs/library.md", "library.html", "The library", "the modules of `vpp`, one per idea of the paper, and its numerics"),
    ("CONTRIBUTING.md", "contributing.html", "Contributing", "the tests and their tiers, the generated files, benchmarks, layout"),
    ("CHANGELOG.md", "changelog.html", "Changelog", "what changed, release by release"),
)
"""The reference documents the site carries beside the lessons (repository path, page, title, one line), each listed
in the index's Reference section; one that is not shipped is left out."""


@dataclass
class Built:
    """What a build wrote: the folder, its size, each replay's size [bytes], and how long it took [s]."""

    out: Path
    total_bytes: int = 0
    replay_bytes: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    pages: list[str] = field(default_factory=list)

    def report(self) -> str:
        largest = max(self.replay_bytes.values(), default=0)
        replays = ", ".join(f"{k} {v / 1e6:.2f}" for k, v in self.replay_bytes.items())
        return (
            f"site: {self.out} ({len(self.pages)} pages, {self.total_bytes / 1e6:.1f} MB of {SITE_MB:g}); "
            f"replays [MB]: {replays} (largest {largest / 1e6:.2f} of {REPLAY_MB:g}); built in {self.seconds:.1f} s"
        )


def _progress(items: list[Any], enabled: bool) -> Iterator[Any]:
    from tqdm import tqdm

    bar = tqdm(items, desc="site", unit="step", disable=not enabled, file=sys.stderr)
    for item in bar:
        bar.set_postfix_str(str(item[0]))
        yield item


def _read(path: str) -> str:
    found = source(path)
    if found is None:
        raise FileNotFoundError(f"{path} is not shipped with the lessons (package data)")
    return found.read_text(encoding="utf-8")


def _linked_files(md: str) -> str:
    """The reproduction's Files section with the data files it names made links (docs/NAME.csv, summary.json)."""
    head = re.search(r"^## Files\s*$", md, re.M)
    if head is None:
        return md
    end = re.search(r"^## ", md[head.end() :], re.M)
    stop = head.end() + (end.start() if end else len(md) - head.end())
    names = [p.rsplit("/", 1)[-1] for p in DATA_FILES if source(p) is not None]
    section = re.sub(r"(?<![\w/\[(])((?:" + "|".join(re.escape(n) for n in names) + r"))(?![\w\])])", r"[\1](\1)", md[head.end() : stop])
    listing = "\n\nThe data files: " + " · ".join(f"[{n}]({n})" for n in names) + ".\n\n"
    return md[: head.end()] + section.rstrip() + listing + md[stop:]


def build(out: Path, progress: bool = True, live_url: str | None = None, collected: Collected | None = None) -> Built:
    """Write the site into ``out`` (created; files of a previous build are replaced) and return what it wrote.

    live_url: the live demonstrator's address (its lesson pages under /lessons/N/); None: the pages say how to start it."""
    from viewer.replay import replay_html

    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for sub in ("replays", "plots", "figures", "files"):
        shutil.rmtree(out / sub, ignore_errors=True)
        (out / sub).mkdir()
    built = Built(out)
    site = collected if collected is not None else collect()
    lessons = site.lessons
    pages = {lesson.path: f"lesson-{n:02d}.html" for n, lesson in lessons.items()}
    pages |= {
        "docs/REPRODUCTION.md": "reproduction.html",
        "docs/model.md": "model.html",
        "lessons/GLOSSARY.md": "glossary.html",
        "README.md": "index.html",
        "lessons/README.md": "tutorial.html",
    }
    documents = [d for d in DOCUMENTS if source(d[0]) is not None]
    pages |= {path: page for path, page, _, _ in documents}
    links = Links(out, pages)
    nav = [("index.html", "vpp"), *((f"lesson-{n:02d}.html", f"{n}") for n in lessons)]
    nav += [("reproduction.html", "Reproduction"), ("model.html", "Model"), ("glossary.html", "Glossary")]
    glossary_md, terms = search.glossary_terms(_read("lessons/GLOSSARY.md"))
    index: list[dict[str, str]] = []
    blocks: dict[str, str] = {}

    def write(name: str, title: str, body: str, script: str = "") -> None:
        (out / name).write_text(templates.page(title, body, nav, script), encoding="utf-8")
        built.pages.append(name)
        index.extend(search.entries(name, title.removesuffix(" — vpp"), body))

    def replay(name: str) -> None:
        r = site.replays[name]
        shown: Shown = r.make()
        with contextlib.redirect_stdout(io.StringIO()):  # viser prints its server's banner whatever its verbose says
            data = replay_html(shown.recording).encode("utf-8")
        (out / "replays" / f"{name}.html").write_bytes(data)
        built.replay_bytes[name] = len(data)
        for p in shown.plots:
            (out / "plots" / p.name).write_bytes(svg(p))
        blocks[name] = templates.replay_block(r, shown)

    def lesson_page(n: int) -> None:
        lesson = lessons[n]
        body = templates.fragment(links(lesson.text.markdown, lesson.path), boxes=lesson.exercises)
        body = search.link_first_uses(body, terms)
        replays = "".join(blocks[r.name] for r in lesson.replays)
        if replays:
            body = templates.insert_replays(body, '<h2 id="replays">The live experiment, replayed</h2>' + replays)
        prev = f'<a href="lesson-{n - 1:02d}.html">← Lesson {n - 1}</a>' if n - 1 in lessons else '<a href="index.html">← Index</a>'
        nxt = (
            f'<a href="lesson-{n + 1:02d}.html">Lesson {n + 1} →</a>'
            if n + 1 in lessons
            else '<a href="reproduction.html">Reproduction →</a>'
        )
        pager = f'<nav class="pager" aria-label="previous and next">{prev}{nxt}</nav>'
        body = f'{templates.live_note(n, live_url)}<div class="lesson">{body}</div>{pager}'
        write(f"lesson-{n:02d}.html", f"Lesson {n}: {lesson.text.title} — vpp", body, templates.ANSWER_JS if lesson.exercises else "")

    def reproduction() -> None:
        body = templates.fragment(links(_linked_files(_read("docs/REPRODUCTION.md")), "docs/REPRODUCTION.md"))
        parts = ['<h2 id="figures">The figures, and replays of the runs</h2>']
        for name, caption in REPRODUCTION_FIGURES:
            if source(f"docs/{name}.png") is not None:
                src = links.copy(f"docs/{name}.png", "figures")
                parts.append(
                    f'<figure><img src="{src}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}</figcaption></figure>'
                )
            if any(r.name == name for r in site.reproduction):
                parts.append(blocks[name])
        at = body.find("<h2")  # after the claim table, before the first section
        at = len(body) if at < 0 else at
        body = body[:at] + "".join(parts) + body[at:]
        note = (
            '<aside class="live">Every number here is read from the runs of <code>vpp figures --out docs</code>; '
            f"{templates.live_app(live_url)} runs Fig. 4, 5 and 7 from its scenario menu.</aside>"
        )
        write("reproduction.html", "Reproduction of the paper's Section IV — vpp", note + f'<div class="lesson">{body}</div>')

    def plain(name: str, path: str, title: str, markdown: str | None = None) -> None:
        body = templates.fragment(links(markdown if markdown is not None else _read(path), path))
        write(name, f"{title} — vpp", f'<div class="lesson">{body}</div>')

    def index_page() -> None:
        readme = _read("README.md")
        m = re.search(r"^# (.+?)\n(.*?)(?=^## )", readme, re.S | re.M)
        head, intro = (m.group(1), m.group(2)) if m else ("vpp", "")
        rows = []
        for n, lesson in lessons.items():
            t = lesson.text
            when = f"about {t.minutes} min" if t.minutes else ""
            pre = (
                f"<br><span class=small><b>Prerequisites.</b> {templates.inline(links(t.prerequisites, lesson.path))}</span>"
                if t.prerequisites
                else ""
            )
            replay = " · 3D replay" if lesson.replays else ""
            rows.append(
                f'<li><a href="lesson-{n:02d}.html"><b>Lesson {n}: {html.escape(t.title)}</b></a> <span class=small>({when}{replay})</span>'
                f"<br>{templates.inline(links(t.summary, lesson.path))}{pre}</li>"
            )
        total = sum(lesson.text.minutes or 0 for lesson in lessons.values())
        index.extend({"t": t.words, "u": f"glossary.html#{t.anchor}", "p": "Glossary", "x": ""} for t in terms)
        body = (
            f"<h1>{html.escape(head)}</h1>{templates.fragment(links(intro, 'README.md'))}{search.search_box()}"
            '<aside class="live">This site is the tutorial and the reproduction without a server: the texts, their figures, and 3D '
            "replays of the runs, recorded from the simulation. Every slider, pushes, the comparison and the lesson pages run in "
            f"{templates.live_app(live_url)}.</aside>"
            f"<h2>The lessons, in order</h2><p class=small>{len(lessons)} lessons, about {total} minutes in all.</p>"
            f'<ul class="lessons">{"".join(rows)}</ul>'
            "<h2>Reference</h2><ul>"
            '<li><a href="reproduction.html">Reproduction of the paper\'s Section IV</a>: the claim table, the figures, '
            "replays of Fig. 4, 5 and 7</li>"
            '<li><a href="model.html">The model</a>: the control law, the arm and the experiments, in the paper\'s equation numbers</li>'
            '<li><a href="glossary.html">Glossary</a>: terms, symbols, units and their names in the code</li>'
            '<li><a href="tutorial.html">About the tutorial</a>: the lessons at a glance, how their times were estimated, '
            "what to read next</li>"
            + "".join(f'<li><a href="{page}">{html.escape(title)}</a>: {templates.inline(line)}</li>' for _, page, title, line in documents)
            + "</ul>"
        )
        write("index.html", head, body, search.search_script(index))

    steps: list[tuple[str, Callable[[], None]]] = [(name, partial(replay, name)) for name in site.replays]
    steps += [(f"lesson {n}", partial(lesson_page, n)) for n in lessons]
    steps += [("reproduction", reproduction), ("model", partial(plain, "model.html", "docs/model.md", "The model"))]
    steps += [("glossary", partial(plain, "glossary.html", "lessons/GLOSSARY.md", "Glossary", glossary_md))]
    steps += [("tutorial", partial(plain, "tutorial.html", "lessons/README.md", "About the tutorial"))]
    steps += [(page, partial(plain, page, path, title)) for path, page, title, _ in documents]
    steps += [("index", index_page)]
    (out / "style.css").write_text(templates.CSS, encoding="utf-8")
    for path in DATA_FILES:
        if source(path) is not None:
            links.copy(path, "files")
    for _, step in _progress(steps, progress):
        step()
    built.total_bytes = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    built.seconds = time.perf_counter() - t0
    return built


def main(out: str, progress: bool = True, live_url: str | None = None) -> int:
    """The CLI: build, print what was written; 1 if a budget is exceeded."""
    built = build(Path(out), progress, live_url)
    print(built.report())
    over = [k for k, v in built.replay_bytes.items() if v > REPLAY_MB * 1e6]
    if over or built.total_bytes > SITE_MB * 1e6:
        print(f"over budget: {', '.join(over) or 'the whole site'}", file=sys.stderr)
        return 1
    print(f"open {Path(out).resolve() / 'index.html'} in a browser")
    return 0
