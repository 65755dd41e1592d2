"""Finding things on the site: the glossary's terms (an anchor on each row, a link from each term's first use in a
lesson page), and the index's search box (an inline script over the titles, section headings and glossary terms)."""

from __future__ import annotations

import html
import re
from dataclasses import dataclass

from lessons.site.templates import data_json

SKIP = {"a", "code", "pre", "math", "h1", "h2", "h3", "h4", "h5", "h6", "summary", "script", "style", "figcaption", "button", "label"}
"""Elements whose text is never linked to the glossary (links, code, math, headings, controls)."""
MIN_LETTERS = 4


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


@dataclass(frozen=True)
class Term:
    """A glossary term: the words a text uses for it, and the anchor of its row on glossary.html."""

    words: str
    anchor: str


def _cell_terms(cell: str) -> list[str]:
    """The plain-word names in a glossary row's first cell ("error $e$, modulated error $x$ (L1)" -> error, modulated error)."""
    plain = re.sub(r"\$[^$]*\$", " ", cell)
    plain = re.sub(r"\((?:L\d[^)]*)\)", " ", plain)
    out = []
    for piece in re.split(r"[,/;]| or ", plain):
        words = " ".join(piece.split())
        generic = re.match(r"^(the|a|an)\b", words, re.I)  # "the paper's" (a qualifier of the row before it), not a term
        if sum(c.isalpha() for c in words) >= MIN_LETTERS and not re.search(r"[\\`|*{}]", words) and not generic:
            out.append(words)
    return out


def glossary_terms(markdown: str) -> tuple[str, list[Term]]:
    """The glossary's Markdown with an anchor (``<span id="g-...">``) opening each table row, and its terms."""
    terms: list[Term] = []
    lines = []
    firsts: set[str] = set()
    for line in markdown.splitlines():
        m = re.match(r"^\|\s*([^|]+?)\s*\|", line)
        if m and not re.fullmatch(r"[\s|:-]+", line) and m.group(1).lower() != "term":
            names = _cell_terms(m.group(1))
            if names and names[0].lower() in firsts:  # "proven force level, invariance" after "proven force level, ...":
                variant = names[0]  # a variant of that term (its anchor its own): "invariance" qualifies it, no term
                names = []
            else:
                variant = ""
                firsts.update(n.lower() for n in names[:1])
            anchor = "g-" + (slug(names[0]) if names else slug(variant or m.group(1)) or "term")
            while any(t.anchor == anchor for t in terms):
                anchor += "-2"
            terms += [Term(n, anchor) for n in names]
            # the noun of a term's adjective ("positively invariant" -> "invariance") reaches the same row
            terms += [Term(w[:-3] + "ance", anchor) for n in names if len(n.split()) > 1 and (w := n.split()[-1]).endswith("ant")]
            if not names:
                terms.append(Term("", anchor))
            line = f'| <span id="{anchor}"></span>{line[m.start(1) :]}'
        lines.append(line)
    return "\n".join(lines) + "\n", [t for t in terms if t.words]


def link_first_uses(body: str, terms: list[Term], page: str = "glossary.html") -> str:
    """``body`` (HTML) with each term's first use in running text linked to its glossary row (longer terms first)."""
    todo = sorted({t.words.lower(): t for t in terms}.values(), key=lambda t: -len(t.words))
    patterns = [(t, re.compile(rf"(?<![\w-]){re.escape(t.words)}(?![\w-])", re.I)) for t in todo]
    done: set[str] = set()
    out: list[str] = []
    depth = 0
    for chunk in re.split(r"(<[^>]+>)", body):
        if chunk.startswith("<"):
            m = re.match(r"<(/?)([a-zA-Z0-9]+)", chunk)
            if m and m.group(2).lower() in SKIP and not chunk.endswith("/>"):
                depth += -1 if m.group(1) else 1
            out.append(chunk)
            continue
        while depth == 0 and chunk:
            hits: list[tuple[re.Match[str], Term]] = []
            for t, p in patterns:
                if t.words.lower() not in done and (found := p.search(chunk)) is not None:
                    hits.append((found, t))
            if not hits:
                break
            h, t = min(hits, key=lambda ht: (ht[0].start(), -len(ht[1].words)))
            done.add(t.words.lower())
            out.append(chunk[: h.start()] + f'<a class="term" href="{page}#{t.anchor}" title="glossary">{h.group(0)}</a>')
            chunk = chunk[h.end() :]
        out.append(chunk)
    return "".join(out)


def headings(body: str) -> list[tuple[str, str]]:
    """(text, id) of every h1-h3 with an id in an HTML body."""
    out = []
    for m in re.finditer(r'<h([1-3])[^>]*\bid="([^"]+)"[^>]*>(.*?)</h\1>', body, re.S):
        text = html.unescape(re.sub(r"<[^>]+>", "", re.sub(r"<annotation[^>]*>.*?</annotation>", "", m.group(3), flags=re.S)))
        out.append((" ".join(text.split()), m.group(2)))
    return out


def search_box() -> str:
    return (
        '<section class="search"><label for="q"><b>Search</b> the lessons, their sections and the glossary</label><br>'
        '<input id="q" type="search" placeholder="e.g. funnel, Theorem 1, apparent mass" autocomplete="off">'
        '<ul data-search-results aria-live="polite"></ul></section>'
    )


SEARCH_JS = r"""
(function(){
  var input = document.querySelector('.search input[type=search]'), list = document.querySelector('[data-search-results]');
  function show(){
    var words = input.value.toLowerCase().split(/\s+/).filter(Boolean);
    list.textContent = "";
    if(!words.length) return;
    var hits = INDEX.filter(function(e){
      var t = (e.t + " " + e.p).toLowerCase();
      return words.every(function(w){ return t.indexOf(w) >= 0; });
    });
    hits.slice(0, 30).forEach(function(e){
      var li = document.createElement("li"), a = document.createElement("a"), s = document.createElement("span");
      a.href = e.u; a.textContent = e.t; s.className = "small"; s.textContent = " — " + e.p;
      li.appendChild(a); li.appendChild(s); list.appendChild(li);
    });
    if(!hits.length){ var li = document.createElement("li"); li.textContent = "nothing found"; list.appendChild(li); }
  }
  input.addEventListener("input", show);
  show();
})();
"""


def search_script(entries: list[dict[str, str]]) -> str:
    """The index's script: INDEX (entries {t: text, u: link, p: the page it is on}) and the search over it."""
    return f"var INDEX = {data_json(entries)};\n{SEARCH_JS}"
