"""Finding things on the site: the glossary's terms (an anchor on each row, a link from each term's first use in a
lesson page), and the index's search box: an inline script over every page's sections (heading and text), the
glossary's terms, matching whole words, prefixes, stems, symbols by their names and phrases, headings first."""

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


SECTION_CHARS = 6000
"""A section's text kept for the search (its first characters: snippets and matches; the lessons' sections are shorter)."""


def plain_text(fragment: str) -> str:
    """The words of an HTML fragment as a reader sees them (tags dropped, math's symbols kept, entities decoded)."""
    text = re.sub(r"<(script|style)[^>]*>.*?</\1>", " ", fragment, flags=re.S)
    text = re.sub(r"</?(?:p|li|h\d|tr|td|th|div|section|br|figcaption|blockquote|pre)\b[^>]*>", " ", text)
    text = re.sub(r"<[^>]+>", "", text)
    return " ".join(html.unescape(text).split())


def sections(body: str) -> list[tuple[str, str, str]]:
    """(heading, anchor, text) of each section of a page body: the text before the first heading (heading and anchor
    ""), then each h1-h3 with an id and the text up to the next one."""
    return [(h, a, t) for h, a, t, _ in _sections(body)]


def run_in_headings(fragment: str) -> str:
    """The bold run-in headings of a section ("**1. Lyapunov functions and ...**" opening a paragraph), one a line."""
    found = re.findall(r"<p>\s*<(?:strong|b)>(.*?)</(?:strong|b)>", fragment, re.S)
    return "\n".join(plain_text(f) for f in found)


def _sections(body: str) -> list[tuple[str, str, str, str]]:
    marks = list(re.finditer(r'<h([1-3])[^>]*\bid="([^"]+)"[^>]*>(.*?)</h\1>', body, re.S))
    lead = body[: marks[0].start() if marks else len(body)]
    out = [("", "", plain_text(lead), run_in_headings(lead))]
    for i, m in enumerate(marks):
        end = marks[i + 1].start() if i + 1 < len(marks) else len(body)
        part = body[m.end() : end]
        out.append((plain_text(m.group(3)), m.group(2), plain_text(part), run_in_headings(part)))
    return [(h, a, t[:SECTION_CHARS], b) for h, a, t, b in out if h or t]


def entries(name: str, title: str, body: str) -> list[dict[str, str]]:
    """The search index's entries of one page: its title with its lead text (unless an h1 heads it), then one per section
    ({t: heading, u: link, p: page title, x: the section's text, b: its bold run-in headings if any})."""
    out = []
    found = _sections(body)
    if "<h1" in body:  # the page's h1 stands for it (the lead before it is the "live version" note)
        found = [f for f in found if f[0]]
    for heading, anchor, text, bold in found:
        entry = {"t": heading or title, "u": f"{name}#{anchor}" if anchor else name, "p": title if heading else "page", "x": text}
        if bold:
            entry["b"] = bold
        out.append(entry)
    return out


def search_box() -> str:
    return (
        '<section class="search" role="search"><label for="q"><b>Search</b> the lessons\' text, their sections and the glossary</label><br>'
        '<input id="q" type="search" placeholder="e.g. funnel, Theorem 1, Remark 2, (16), ρ∞, apparent mass" autocomplete="off">'
        '<p class="small" data-search-count aria-live="polite"></p><ol data-search-results></ol></section>'
    )


SEARCH_JS = r"""
(function(){
  // lessons.site.search: whole words, prefixes and stems ("sampling" finds "sampled"), symbols and their names
  // ("rho" finds ρ, "ς2" finds varsigma2), phrases ("Remark 2", "Theorem 1", "(16)"); headings rank first.
  var NAMES = {"ρ":"rho","ς":"varsigma","σ":"sigma","Δ":"delta","δ":"delta","π":"pi","λ":"lambda","Λ":"lambda",
    "ℓ":"ell","ε":"epsilon","∞":"inf","θ":"theta","τ":"tau","ω":"omega","Ω":"omega","μ":"mu","η":"eta","ξ":"xi","φ":"phi"};
  var SYM = new RegExp("[" + Object.keys(NAMES).join("") + "]", "g");
  function named(s){ return s.replace(SYM, function(c){ return " " + NAMES[c]; }); }  // "ς2" -> " varsigma2"
  function stem(w){
    if(/^\d/.test(w) || w.length <= 3) return w;
    var ends = ["ational","ations","ation","ings","ing","edly","ed","ances","ance","ants","ant","ies","es","s","e","ly"];
    for(var i = 0; i < ends.length; i++){
      var e = ends[i];
      if(w.length - e.length >= 3 && w.slice(-e.length) === e) return w.slice(0, -e.length);
    }
    return w;
  }
  function tokens(s){
    var out = [], re = /\(\d+[a-z]?\)|[\p{L}\p{N}]+/gu, m;
    s = named(s.toLowerCase());
    while((m = re.exec(s)) !== null){
      var w = m[0];
      if(w.charAt(0) === "("){ out.push(w); out.push(w.slice(1, -1)); } else out.push(w);
    }
    return out;
  }
  function matches(q, w){  // a query word q (a token) against a text token w
    if(q.charAt(0) === "(" || /^\d+$/.test(q)) return w === q;
    return w === q || (q.length >= 3 && w.indexOf(q) === 0) || (q.length >= 4 && stem(w) === stem(q));
  }
  function find(qs, ws){  // [all words found, phrase found (in order, adjacent), count]
    var all = qs.every(function(q){ return ws.some(function(w){ return matches(q, w); }); });
    if(!all) return [false, false, 0];
    var phrase = false, count = 0;
    for(var i = 0; i < ws.length; i++){
      if(matches(qs[0], ws[i])){
        count++;
        if(!phrase && i + qs.length <= ws.length) phrase = qs.every(function(q, j){ return matches(q, ws[i + j]); });
      }
    }
    return [true, phrase, count];
  }
  INDEX.forEach(function(e){ e.tw = tokens(e.t); e.xw = tokens(e.x || ""); e.bw = (e.b || "").split("\n").map(tokens); });
  var input = document.querySelector('.search input[type=search]'), list = document.querySelector('[data-search-results]');
  var count = document.querySelector('[data-search-count]');
  function snippet(e, qs){  // the words around the first word of the section that the query's first word matches
    var parts = (e.x || "").split(/\s+/), at = -1;
    for(var i = 0; i < parts.length && at < 0; i++){ if(tokens(parts[i]).some(function(w){ return matches(qs[0], w); })) at = i; }
    if(at < 0) at = 0;
    var lo = Math.max(0, at - 10), hi = Math.min(parts.length, at + 16), n = Math.max(1, Math.min(qs.length, hi - at));
    return [(lo > 0 ? "… " : "") + parts.slice(lo, at).join(" ") + " ", parts.slice(at, at + n).join(" "),
            " " + parts.slice(at + n, hi).join(" ") + (hi < parts.length ? " …" : "")];
  }
  function show(){
    var qs = tokens(input.value).filter(function(w, i, a){  // "(16)" is one word (tokens adds its bare number)
      return !(w.charAt(0) !== "(" && /^\d+$/.test(w) && a[i - 1] === "(" + w + ")");
    });
    var numbered = qs.some(function(q){ return /^\(?\d/.test(q); });  // "Remark 2", "(16)": the phrase or nothing
    list.textContent = ""; count.textContent = "";
    if(!qs.length) return;
    var hits = [];
    INDEX.forEach(function(e){
      var h = find(qs, e.tw), x = find(qs, e.xw), score = 0;
      var b = e.bw.some(function(ws){ return find(qs, ws)[1]; });  // a bold run-in heading of the section
      if(h[1]) score += 1000; else if(h[0]) score += 600; else if(b) score += 500;
      if(x[1]) score += 300 + Math.min(x[2], 20);
      else if(x[0] && qs.length > 1 && !numbered) score += 50 + Math.min(x[2], 20);
      if(score > 0) hits.push([score, e, h[0]]);
    });
    hits.sort(function(a, b){ return b[0] - a[0]; });
    count.textContent = hits.length ? hits.length + " found" + (hits.length > 40 ? ", the first 40 shown" : "") : "nothing found";
    hits.slice(0, 40).forEach(function(hit){
      var e = hit[1], li = document.createElement("li"), a = document.createElement("a"), where = document.createElement("span");
      a.href = e.u; a.textContent = e.t;  // the section (its heading), then the page it is on
      where.className = "small"; where.textContent = e.p === "page" ? " (page)" : " — in " + e.p;
      li.appendChild(a); li.appendChild(where);
      if(!hit[2] && e.x){
        var s = snippet(e, qs), p = document.createElement("div"), mark = document.createElement("mark");
        p.className = "small snippet"; p.appendChild(document.createTextNode(s[0])); mark.textContent = s[1];
        p.appendChild(mark); p.appendChild(document.createTextNode(s[2])); li.appendChild(p);
      }
      list.appendChild(li);
    });
  }
  input.addEventListener("input", show);
  show();
})();
"""


def search_script(entries: list[dict[str, str]]) -> str:
    """The index's script: INDEX (entries {t: heading or title, u: link, p: the page it is on, x: its text}) and the
    search over it."""
    return f"var INDEX = {data_json(entries)};\n{SEARCH_JS}"
