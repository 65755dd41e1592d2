"""The site's search (lessons.site.search): it finds what the lessons teach in their text, not only their headings and
the glossary's terms: whole words, prefixes and stems, symbols and their names, "Remark 2", "Theorem 1", "(16)";
headings rank first, and every hit says which page it is on and shows where in the page the words are.

QUERIES is the list a reader would try, each with the pages it must find (among the first TOP hits), run in Chromium
on the built site's index.html (the search is the page's own script).
"""

from __future__ import annotations

from typing import Any

import pytest
from helpers import Opened, site_build

from lessons import site as S
from lessons.site import search

TOP = 10
"""A page must be among this many first hits."""
QUERIES = {
    "ISS": ["lesson-00.html", "lesson-05.html"],
    "Lyapunov": ["lesson-00.html"],
    "Remark 2": ["lesson-05.html"],
    "Remark 1": ["lesson-05.html"],
    "sampling": ["lesson-09.html"],
    "sampled": ["lesson-09.html"],
    "invariant set": ["lesson-04.html", "glossary.html"],
    "Theorem 1": ["lesson-04.html"],
    "Theorem 2": ["lesson-07.html"],
    "(16)": ["lesson-04.html"],
    "ρ∞": ["lesson-01.html"],
    "rho_inf": ["lesson-01.html"],
    "varsigma2": ["lesson-04.html"],
    "ς2": ["lesson-04.html"],
    "barrier": ["lesson-02.html"],
    "operational space": ["lesson-06.html"],
    "zero-order hold": ["lesson-09.html"],
    "apparent stiffness": ["glossary.html", "lesson-08.html"],
    "funnel": ["lesson-01.html"],
    "spectral radius": ["lesson-09.html"],
}


@pytest.fixture(scope="module")
def built() -> S.Built:
    return site_build()


def hits(o: Opened, query: str) -> list[dict[str, Any]]:
    o.page.fill('input[type="search"]', query)
    return list(
        o.page.eval_on_selector_all(
            "[data-search-results] > li",
            "els => els.map(e => ({href: e.querySelector('a').getAttribute('href'), head: e.querySelector('a').textContent,"
            " where: e.querySelector('.small').textContent, mark: (e.querySelector('mark') || {}).textContent || null}))",
        )
    )


@pytest.mark.slow  # builds the whole site, then searches it in Chromium
def test_the_search_finds_what_the_lessons_teach(browser: Any, built: S.Built) -> None:
    found: dict[str, list[str]] = {}
    with Opened(browser, built.out / "index.html", built.out, width=1366, height=768) as o:
        for query, want in QUERIES.items():
            got = hits(o, query)
            pages = [h["href"].split("#")[0] for h in got[:TOP]]
            found[query] = pages
            missing = [p for p in want if p not in pages]
            assert not missing, (query, missing, got[:TOP])
            for h in got:
                assert h["where"], (query, h)  # the page it is on
                if h["mark"] is not None:  # a hit in the text: the snippet marks the words
                    assert h["mark"].strip(), (query, h)
        # headings first: "Theorem 1" and "sampling" open with a section headed by them, then the text's hits
        first = hits(o, "Theorem 1")[0]
        assert first["href"].startswith("lesson-04.html") and "Theorem 1" in first["head"] and first["mark"] is None, first
        tail = hits(o, "Remark 2")
        assert any(h["mark"] and "Remark" in h["mark"] for h in tail), tail
        assert hits(o, "no-such-word-anywhere") == [] and o.page.inner_text("[data-search-count]") == "nothing found"
        assert not o.outside and not o.errors, (o.outside, o.errors)


def test_a_pages_sections_carry_their_text() -> None:
    body = (
        '<aside>live</aside><h1 id="top">Lesson 5 — After</h1><p>Remark 2: ISS.</p>'
        '<h2 id="x">The <em>derivation</em></h2><p>By (16), ρ<sub>∞</sub> &amp; more.</p>'
    )
    assert search.sections(body) == [
        ("", "", "live"),
        ("Lesson 5 — After", "top", "Remark 2: ISS."),
        ("The derivation", "x", "By (16), ρ∞ & more."),
    ]
    e = search.entries("lesson-05.html", "Lesson 5: After", body)
    assert [x["u"] for x in e] == ["lesson-05.html#top", "lesson-05.html#x"]  # the h1 stands for the page (the lead is dropped)
    assert e[1] == {"t": "The derivation", "u": "lesson-05.html#x", "p": "Lesson 5: After", "x": "By (16), ρ∞ & more."}
