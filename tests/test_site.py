"""The static site (``python -m lessons --site OUT``), built once for this module into a temporary folder and opened
in Chromium from ``file://`` with every request outside the folder blocked and counted.

Every page renders its math (MathML, no raw ``$``), logs no console error and loads nothing from outside; every
local link (anchors included) resolves in the folder; the replays of lesson 2 and of Fig. 5 play and show the arm
displaced at the pulse (pixels compared at the same instant with a replay of the same run without the push:
tests/helpers.py's check_replay, as for tests/test_replay.py); an answer box grades what is typed by lessons.exercises'
rule; the index's search finds pages, sections and glossary terms.
"""

from __future__ import annotations

import html
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest
from helpers import Opened, check_replay

from lessons import site as S
from lessons.exercises import Exercise, accepted, grading_data, right
from lessons.site import search, templates

LIVE = "https://vpp.example.org/"


@pytest.fixture(scope="module")
def collected() -> S.Collected:
    return S.collect()


@pytest.fixture(scope="module")
def built(tmp_path_factory: Any, collected: S.Collected) -> S.Built:
    return S.build(tmp_path_factory.mktemp("site"), progress=False, live_url=LIVE, collected=collected)


def pages(built: S.Built) -> list[Path]:
    return sorted(built.out.glob("*.html"))


@pytest.mark.slow  # builds the whole site (every lesson's replays and plots), about 10 s
def test_the_site_has_every_page_within_its_budgets(built: S.Built, collected: S.Collected) -> None:
    names = {p.name for p in pages(built)}
    assert {"index.html", "reproduction.html", "model.html", "glossary.html", "tutorial.html"} <= names
    assert {f"lesson-{n:02d}.html" for n in collected.lessons} <= names
    assert set(built.replay_bytes) == set(collected.replays)
    for name, size in built.replay_bytes.items():
        assert (built.out / "replays" / f"{name}.html").stat().st_size == size <= S.REPLAY_MB * 1e6, name
    assert built.total_bytes <= S.SITE_MB * 1e6
    for n, lesson in collected.lessons.items():
        text = (built.out / f"lesson-{n:02d}.html").read_text(encoding="utf-8")
        for r in lesson.replays:
            assert f'<iframe src="replays/{r.name}.html"' in text, (n, r.name)
            for plot in re.findall(rf'src="(plots/{r.name}-[\w-]+\.svg)"', text):
                assert (built.out / plot).read_bytes().startswith(b"<?xml"), plot
        assert f'href="{LIVE}lessons/{n}/"' in text, "the live page at the address the build was given"
        assert "localhost" not in text


def test_each_lesson_declares_its_replays_and_the_paper_runs_are_declared_once(collected: S.Collected) -> None:
    """The replays come from the lessons' own replays() and lessons.reproduction (one declaration per run)."""
    from lessons import reproduction

    assert [r.name for r in collected.reproduction] == ["fig4", "fig5", "fig7"]
    assert collected.lessons[1].replays == (reproduction.FIG4, reproduction.FIG5)
    assert collected.lessons[2].replays[0].name == "l02" and collected.lessons[9].replays[0].name == "l09"
    assert not collected.lessons[3].replays and not collected.lessons[4].replays  # the scalar lessons: no arm


def test_without_a_live_address_the_pages_say_how_to_start_it() -> None:
    note = templates.live_note(4, None)
    assert "vpp-app" in note and "/lessons/4/" in note and "http" not in note
    assert "href" not in templates.live_app(None) and "vpp-app" in templates.live_app(None)
    assert 'href="http://h:9/lessons/4/"' in templates.live_note(4, "http://h:9")


@pytest.mark.slow  # builds the whole site (every lesson's replays and plots), about 10 s
def test_every_local_link_and_source_is_in_the_folder(built: S.Built) -> None:
    ids = {p.name: set(re.findall(r'\bid="([^"]+)"', p.read_text(encoding="utf-8"))) for p in pages(built)}
    for page in pages(built):
        text = page.read_text(encoding="utf-8")
        for attr, target, anchor in re.findall(r'\b(src|href)="([^"#]*)#?([^"]*)"', text):
            if re.match(r"^[a-z]+:", target):
                assert attr == "href" and not target.startswith("file:"), f"{page.name} loads {target}"  # a link, never a load
                continue
            if target:
                assert (built.out / target).is_file(), f"{page.name}: {target} is not in the site"
            if anchor and (target or page.name).endswith(".html"):
                assert html.unescape(anchor) in ids[target or page.name], f"{page.name}: {target}#{anchor} has no such anchor"


@pytest.mark.slow  # builds the whole site (every lesson's replays and plots), about 10 s
def test_the_reproduction_links_its_data_files(built: S.Built) -> None:
    text = (built.out / "reproduction.html").read_text(encoding="utf-8")
    for name in ("fig4.csv", "fig7.csv", "summary.json"):
        assert f'href="files/{name}"' in text, name
        assert (built.out / "files" / name).stat().st_size > 1000


@pytest.mark.slow  # builds the whole site (every lesson's replays and plots), about 10 s
def test_sections_equations_and_glossary_terms_have_anchors(built: S.Built) -> None:
    l04 = (built.out / "lesson-04.html").read_text(encoding="utf-8")
    assert 'id="eq-16"' in l04 and 'id="the-derivation"' in l04
    linked = 0
    for page in built.out.glob("lesson-*.html"):
        terms = re.findall(r'<a class="term" href="glossary\.html#(g-[\w-]+)"[^>]*>([^<]+)</a>', page.read_text(encoding="utf-8"))
        words = [w.lower() for _, w in terms]
        assert len(words) == len(set(words)), f"{page.name}: a term linked twice (only its first use is)"
        linked += len(terms)
    assert linked >= 20


def test_glossary_links_only_a_first_use_outside_code_and_headings() -> None:
    terms = [search.Term("apparent stiffness", "g-k"), search.Term("stiffness", "g-s")]
    body = "<h2>apparent stiffness</h2><p>the <code>apparent stiffness</code> and Apparent stiffness, apparent stiffness; stiffness</p>"
    out = search.link_first_uses(body, terms)
    assert out.count('href="glossary.html#g-k"') == 1 and out.count('href="glossary.html#g-s"') == 1
    assert "<h2>apparent stiffness</h2>" in out and "<code>apparent stiffness</code>" in out
    assert '<a class="term" href="glossary.html#g-k" title="glossary">Apparent stiffness</a>' in out


@pytest.mark.slow  # builds the whole site (every lesson's replays and plots), about 10 s
def test_lesson_exercises_become_answer_boxes(built: S.Built, collected: S.Collected) -> None:
    for n, lesson in collected.lessons.items():
        text = (built.out / f"lesson-{n:02d}.html").read_text(encoding="utf-8")
        for key, ex in lesson.exercises.items():
            if f"<!--exercise:{key}-->" in lesson.text.markdown:
                box = re.search(rf'<div class="answer" id="exercise-{key}" data-answer-box[^>]*>', text)
                assert box is not None, (n, key)
                grading = json.loads(html.unescape(re.search(r'data-grading="([^"]+)"', box.group(0)).group(1)))  # type: ignore[union-attr]
                assert grading == json.loads(grading_data(ex)), (n, key)
                assert accepted(key, [tuple(c) for c in grading["cells"]], grading["tol"], ex.value), (n, key)


def answers_in_clear(ex: Exercise) -> set[str]:
    """How a page could spell the graded answer: its repr, and at every precision from the tolerance's to 6 digits."""
    decimals = max(0, -math.floor(math.log10(ex.tol)))
    spelled = {repr(ex.value)} | {f"{ex.value:.{d}f}" for d in range(decimals, 7)}
    return {t for t in spelled if sum(ch.isdigit() for ch in t) >= 3}  # "0.25" and "1.00": too common to mean the answer


@pytest.mark.slow  # builds the whole site
def test_the_site_holds_no_graded_answer_in_clear(built: S.Built, collected: S.Collected) -> None:
    """Outside the folded answers and worked solutions (the answer key a learner opens on purpose), no page of the site
    spells a graded answer: not in an attribute, not in the script, not in the text."""
    found: list[str] = []
    for n, lesson in collected.lessons.items():
        text = (built.out / f"lesson-{n:02d}.html").read_text(encoding="utf-8")
        unfolded = re.sub(r"<[^>]*>", " ", re.sub(r"<details>.*?</details>", " ", text, flags=re.S))  # the text and the script
        assert "data-answer=" not in text, n
        for key, ex in lesson.exercises.items():
            for spelled in answers_in_clear(ex):
                at = re.search(rf"(?<![\d.]){re.escape(spelled)}(?!\d)", unfolded)
                if at is not None:
                    found.append(f"lesson {n}: {key}'s answer {spelled}: ...{unfolded[max(0, at.start() - 60) : at.end() + 20]}...")
    assert not found, "\n".join(found)


def test_the_header_lines_of_a_lesson_are_read_robustly() -> None:
    text = (
        "Some preamble\n\n# Lesson 9 — A new one\n\n*What it is about (paper §V). About 35 minutes.*\n\n**You will:** learn.\n\n"
        "**Prerequisites.** Lesson 8 and $x = e/\\rho$.\nA second line.\n\n## The picture\n"
    )
    t = S.lesson_text(9, text)
    assert (t.title, t.minutes) == ("A new one", 35)
    assert t.summary == "What it is about (paper §V). About 35 minutes."
    assert t.prerequisites == "Lesson 8 and $x = e/\\rho$.\nA second line."
    bare = S.lesson_text(3, "no header at all")
    assert (bare.title, bare.minutes, bare.prerequisites) == ("Lesson 3", None, "")


@pytest.mark.slow
def test_every_page_renders_offline(browser: Any, built: S.Built) -> None:
    """Each page, its replays' iframes given an empty page (the replays are opened on their own below)."""
    for page_path in pages(built):
        with Opened(browser, page_path, built.out, width=1366, height=768, stub="replays/") as o:
            o.page.wait_for_load_state("load")
            text = o.page.evaluate(
                "(() => { const m = document.querySelector('main').cloneNode(true);"
                " m.querySelectorAll('code, pre, math, iframe').forEach(e => e.remove()); return m.innerText; })()"
            )
            maths = o.page.locator("math").count()
            assert not o.outside, f"{page_path.name} requested outside the folder: {o.outside[:5]}"
            assert not o.errors, f"{page_path.name} logged console errors: {o.errors[:5]}"
        assert "$" not in text, f"{page_path.name} shows a raw $: ...{text[max(0, text.find('$') - 60) : text.find('$') + 60]}..."
        if page_path.name.startswith(("lesson-", "glossary", "index")):
            assert maths > 0, f"{page_path.name} has math in its text but no <math>"


EXERCISES = (
    Exercise("t_plain", "What is $\\pi k/4$ for $k = 0.4$ (in m/s)?", lambda: 0.1 * 3.141592653589793, 0.002, "m/s", "πk/4 with k = 0.4"),
    Exercise("t_big", "How many newtons?", lambda: 9.47, 0.05, "N"),
    Exercise("t_neg", "A negative answer?", lambda: -1.0, 0.005, "kg m^2/s"),
)


@pytest.mark.slow
@pytest.mark.parametrize("width,height", [(1366, 768), (390, 844)])
def test_an_answer_box_grades_what_is_typed_as_the_terminal_does(browser: Any, tmp_path: Path, width: int, height: int) -> None:
    (tmp_path / "style.css").write_text(templates.CSS, encoding="utf-8")
    body = "".join(templates.answer_box(ex) for ex in EXERCISES)
    (tmp_path / "ex.html").write_text(templates.page("exercises", body, [("ex.html", "vpp")], templates.ANSWER_JS), encoding="utf-8")
    cases = [("0.314", 0, "click"), ("0,3142", 0, "enter"), ("0.32", 0, "enter"), ("−0.314", 0, "click"), ("x", 0, "enter")]
    cases += [("9.5 N", 1, "enter"), ("9.52", 1, "click"), ("9.53", 1, "click"), ("9.42", 1, "enter"), ("", 1, "click")]
    cases += [("-1", 2, "enter"), ("−0.995", 2, "click"), ("-1.005", 2, "click"), ("-1.0051", 2, "enter"), ("-0.99", 2, "enter")]
    with Opened(browser, tmp_path / "ex.html", width=width, height=height) as o:
        boxes = o.page.locator("[data-answer-box]")
        assert boxes.count() == len(EXERCISES)
        assert "data-answer=" not in o.page.content()
        for typed, i, how in cases:
            box = boxes.nth(i)
            box.locator("input").fill(typed)
            if how == "enter":
                box.locator("input").press("Enter")
            else:
                box.locator("button").click()
            expected = "right" if right(EXERCISES[i], typed) else "wrong"
            assert box.get_attribute("data-verdict") == expected, (typed, EXERCISES[i].key)
            assert box.locator(".verdict").inner_text().startswith("right" if expected == "right" else ("not yet", "'"))
        button = boxes.nth(0).locator("button").bounding_box()
        assert button is not None and button["height"] >= 40, "a touch target at least 40 px tall"
        if width == 390:
            o.page.screenshot(path=str(tmp_path / "answers-phone.png"))
        assert not o.errors, o.errors


@pytest.mark.slow
def test_the_index_search_finds_pages_sections_and_glossary_terms(browser: Any, built: S.Built) -> None:
    with Opened(browser, built.out / "index.html", built.out, width=1366, height=768) as o:
        box = o.page.locator('input[type="search"]')
        results = o.page.locator("[data-search-results] a")
        box.fill("theorem 1")
        pages = [(results.nth(i).get_attribute("href") or "").split("#")[0] for i in range(results.count())]
        assert results.count() >= 1 and "lesson-04.html" in pages  # its h1 (the page itself) or a section of it
        box.fill("apparent stiffness")
        hrefs = [results.nth(i).get_attribute("href") or "" for i in range(results.count())]
        assert any(h.startswith("glossary.html#g-apparent-stiffness") for h in hrefs), hrefs
        box.fill("derivation")
        hrefs = [results.nth(i).get_attribute("href") or "" for i in range(results.count())]
        assert any(re.fullmatch(r"lesson-\d\d\.html#the-derivation", h) for h in hrefs), hrefs
        first = results.first.get_attribute("href") or ""
        results.first.click()
        o.page.wait_for_load_state("load")
        assert o.page.url.endswith(first)
        box = None
        assert not o.outside and not o.errors, (o.outside, o.errors)


@pytest.mark.slow
def test_the_lesson_2_replay_plays_and_the_arm_yields_to_the_pulse(browser: Any, built: S.Built, tmp_path: Path) -> None:
    from lessons.l02_barrier import attempt
    from lessons.shown import paper_robot
    from viewer.replay import replay_html
    from vpp.laws import law
    from vpp.records import Recording

    # lesson 2's run without the pulse: both laws (the barrier does not fail without it)
    vpp, _ = attempt("vpp", 0.0, 1000.0, paper_robot())
    ppc, _ = attempt("ppc", 0.0, 1000.0, paper_robot())
    labels = law("vpp").label, law("ppc").label  # as the site labels them (the funnel's label is drawn)
    rec = Recording("paper", vpp, labels[0], 1e-3, twin=ppc, twin_label=labels[1])
    reference = built.out / "replays" / "_test_l02_without_pulse.html"
    reference.write_text(replay_html(rec), encoding="utf-8")
    try:
        check_replay(browser, built.out / "replays" / "l02.html", reference, before=0.6, pulse=1.05, folder=built.out)
    finally:
        reference.unlink()


@pytest.mark.slow
def test_the_fig5_replay_plays_and_the_arm_yields_to_the_pulse(browser: Any, built: S.Built) -> None:
    """Against Fig. 4's replay: the same run with a 10 N pulse (the two are the same motion until the pulse)."""
    replays = built.out / "replays"
    check_replay(browser, replays / "fig5.html", replays / "fig4.html", before=0.6, pulse=1.05, folder=built.out)
