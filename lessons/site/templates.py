"""The site's HTML: the style sheet, the page frame, a replay's block, the "open it live" note, and the answer box
of an exercise with the script that grades it in the browser (no server: the page holds the tolerance and the salted
hashes of the cells the accepted interval touches, never the answer; lessons.exercises' rule)."""

from __future__ import annotations

import html
import json
import re

from lessons._text import STYLE, render_html, render_inline
from lessons.exercises import SALT, Exercise, grading_data
from lessons.shown import Replay, Shown
from viewer.words import symbols

CSS = """
:root{--fg:#1c1e21;--muted:#5b6270;--line:#d8dde5;--accent:#1f5eea;--bg:#fff;--tint:#f4f7ff}
*{box-sizing:border-box}
body{margin:0;font:16px/1.55 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;color:var(--fg);background:var(--bg)}
header{border-bottom:1px solid var(--line);background:#f7f8fa}
header nav{max-width:60rem;margin:0 auto;padding:.6rem 1rem;display:flex;flex-wrap:wrap;gap:.2rem 1.1rem}
header a{color:var(--fg);text-decoration:none;font-weight:500}header a.home{font-weight:700}
main{max-width:60rem;margin:0 auto;padding:.5rem 1rem 3rem}
a{color:var(--accent)}a.term{text-decoration:underline dotted}
h1{font-size:1.9rem;line-height:1.25;margin:1.2rem 0 .6rem}h2{margin-top:2rem}
.live{border:1px solid var(--line);border-left:4px solid var(--accent);background:var(--tint);padding:.5rem .9rem;margin:1rem 0}
.live{font-size:.93rem}
.replay{border:1px solid var(--line);border-radius:6px;padding:.6rem .9rem 1rem;margin:1.5rem 0;background:#fbfbfc}
.replay h3{margin:.3rem 0}
.replay iframe{width:100%;aspect-ratio:16/10;max-height:75vh;border:1px solid var(--line);border-radius:4px;background:#fff}
.replay .plots{display:grid;grid-template-columns:repeat(auto-fit,minmax(18rem,1fr));gap:.6rem}
figure{margin:.6rem 0}figure img{width:100%;height:auto}figcaption{font-size:.88rem;color:var(--muted)}
.small{font-size:.88rem;color:var(--muted)}
table{border-collapse:collapse;display:block;overflow-x:auto;max-width:100%}
td,th{border:1px solid var(--line);padding:3px 7px;vertical-align:top}
.lesson{font-size:1rem}
.lesson img{max-width:100%}
pre{overflow-x:auto;background:#f5f6f8;padding:.5rem}
ul.lessons{list-style:none;padding-left:0}ul.lessons li{margin:.5rem 0}
.pager{display:flex;justify-content:space-between;margin-top:2.5rem;border-top:1px solid var(--line);padding-top:.8rem}
math[display=block]{overflow-x:auto;max-width:100%}
.math.tagged{display:flex;align-items:center}.math.tagged>math{flex:1 1 auto;min-width:0}.eqno{flex:none;padding-left:1em}
.answer{border:1px solid var(--line);border-left:4px solid #7a5af8;border-radius:4px;padding:.5rem .8rem;margin:1rem 0;background:#faf8ff}
.answer .ask{display:flex;flex-wrap:wrap;gap:.4rem;align-items:center;margin-top:.3rem}
.answer input{font:inherit;padding:.35rem .5rem;min-height:2.5rem;width:10rem;border:1px solid #aab;border-radius:4px}
.answer button{font:inherit;min-height:2.5rem;padding:.3rem .9rem;border-radius:4px;border:1px solid var(--accent)}
.answer button{background:var(--accent);color:#fff}
.answer[data-verdict=right]{border-left-color:#1a7f37;background:#f1faf3}.answer[data-verdict=right] .verdict{color:#1a7f37}
.answer[data-verdict=wrong]{border-left-color:#c62828;background:#fff5f5}.answer[data-verdict=wrong] .verdict{color:#c62828}
.search input{font:inherit;width:100%;max-width:30rem;padding:.45rem .6rem;min-height:2.6rem;border:1px solid #aab;border-radius:4px}
.search ol{margin:.4rem 0;padding-left:1.6rem}.search li{margin:.35rem 0}
.snippet{margin:.1rem 0 .2rem}mark{background:#fff0a0;color:inherit}
@media (max-width:40rem){.replay{padding:.5rem}.replay iframe{aspect-ratio:1/1}main{padding:.5rem .7rem 2rem}}
"""


def page(title: str, body: str, nav: list[tuple[str, str]], script: str = "") -> str:
    """One page of the site: the navigation bar (its first link the home), the body, and an inline script if any."""
    links = " ".join(
        f'<a href="{href}"{" class=home" if i == 0 else ""}{_nav_name(text)}>{html.escape(text)}</a>' for i, (href, text) in enumerate(nav)
    )
    tail = f"<script>{script}</script>" if script else ""
    return (
        '<!doctype html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<title>{html.escape(title)}</title><link rel="stylesheet" href="style.css"></head>\n'
        f'<body><header><nav aria-label="site">{links}</nav></header>\n<main>\n{body}\n</main>{tail}</body></html>\n'
    )


def _nav_name(text: str) -> str:
    """A lesson's link in the bar reads "Lesson n" to a screen reader (its text is the bare number)."""
    return f' aria-label="Lesson {text}"' if text.isdigit() else ""


def fragment(markdown: str, boxes: dict[str, Exercise] | None = None) -> str:
    """Markdown as an HTML fragment through the live pages' pipeline (without its style and wrapper); ``boxes``: the
    exercises whose markers become answer boxes (a marker of an unknown key: a visible note, never a silent gap)."""

    def box(key: str) -> str:
        ex = (boxes or {}).get(key)
        return answer_box(ex) if ex is not None else f'<p class="small">(exercise {html.escape(key)}: not declared by the lesson)</p>'

    out = render_html(markdown, exercise=box if boxes is not None else None, inline_images=False)
    out = out[len(STYLE) :] if out.startswith(STYLE) else out
    return scrollable(re.sub(r'^<div class="lesson">|</div>$', "", out.strip()))


def scrollable(body: str) -> str:
    """Block math, tables and code blocks scroll sideways when wider than the page (CSS: overflow-x auto): each is a tab stop
    with a name, so a keyboard can scroll it too (WCAG 2.1.1; axe-core's scrollable-region-focusable)."""
    body = re.sub(r'<math(?![^>]*tabindex)([^>]*display="block")', r'<math tabindex="0"\1', body)
    return re.sub(r"<(table|pre)(?![^>]*tabindex)", r'<\1 tabindex="0"', body)


def inline(markdown: str) -> str:
    """One paragraph of Markdown as inline HTML (its <p> dropped)."""
    return re.sub(r"^<p>|</p>$", "", fragment(markdown).strip())


def answer_box(ex: Exercise) -> str:
    """The exercise's question, an input and a button; what grades it (its tolerance and the salted hashes of the three
    cells the accepted interval touches, lessons.exercises.grading_data) as data attributes read by ANSWER_JS: the page
    never holds the answer itself."""
    unit = f' <span class="unit">{html.escape(ex.unit)}</span>' if ex.unit else ""
    label = "your answer" + (f" in {ex.unit}" if ex.unit else "")
    return (
        f'<div class="answer" id="exercise-{ex.key}" data-answer-box data-key="{ex.key}" '
        f'data-grading="{html.escape(grading_data(ex))}" data-unit="{html.escape(ex.unit)}" data-hint="{html.escape(symbols(ex.hint))}">'
        f'<div class="question"><b>Exercise.</b> {render_inline(ex.question)}</div>'
        f'<div class="ask"><input type="text" inputmode="decimal" autocomplete="off" aria-label="{html.escape(label)}">{unit}'
        '<button type="button">Check</button><span class="verdict" role="status" aria-live="polite"></span></div></div>'
    )


ANSWER_JS = r"""
(function(){
  // lessons.exercises.parse: a number as typed ("−3", "1e-3", "2,5", "12 N")
  function parse(typed){
    var s = typed.trim().replace(/\u2212/g, "-").replace(/,/g, ".");
    var m = /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?/.exec(s);
    if(!m) return null;
    var v = parseFloat(m[0]);
    return isFinite(v) ? v : null;
  }
  // SHA-256 of an ASCII string, hex (FIPS 180-4): lessons.exercises.cell_hash without crypto.subtle (plain http has none)
  var K = [];
  (function(){
    var n = 2, found = 0;
    function frac(x){ return ((x - Math.floor(x)) * 4294967296) | 0; }
    while(found < 64){
      var prime = true;
      for(var d = 2; d * d <= n; d++){ if(n % d === 0){ prime = false; break; } }
      if(prime){ K[found++] = frac(Math.pow(n, 1 / 3)); }
      n++;
    }
  })();
  function sha256(text){
    var H = [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];
    var bytes = [], i;
    for(i = 0; i < text.length; i++){ bytes.push(text.charCodeAt(i) & 0xff); }
    var bits = bytes.length * 8;
    bytes.push(0x80);
    while(bytes.length % 64 !== 56){ bytes.push(0); }
    for(i = 7; i >= 0; i--){ bytes.push(i >= 4 ? 0 : (bits >>> (8 * i)) & 0xff); }
    function rotr(x, r){ return (x >>> r) | (x << (32 - r)); }
    var w = new Array(64);
    for(var off = 0; off < bytes.length; off += 64){
      for(i = 0; i < 16; i++){
        w[i] = (bytes[off + 4 * i] << 24) | (bytes[off + 4 * i + 1] << 16) | (bytes[off + 4 * i + 2] << 8) | bytes[off + 4 * i + 3];
      }
      for(i = 16; i < 64; i++){
        var s0 = rotr(w[i - 15], 7) ^ rotr(w[i - 15], 18) ^ (w[i - 15] >>> 3);
        var s1 = rotr(w[i - 2], 17) ^ rotr(w[i - 2], 19) ^ (w[i - 2] >>> 10);
        w[i] = (w[i - 16] + s0 + w[i - 7] + s1) | 0;
      }
      var a = H[0], b = H[1], c = H[2], d = H[3], e = H[4], f = H[5], g = H[6], h = H[7];
      for(i = 0; i < 64; i++){
        var t1 = (h + (rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25)) + ((e & f) ^ (~e & g)) + K[i] + w[i]) | 0;
        var t2 = ((rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22)) + ((a & b) ^ (a & c) ^ (b & c))) | 0;
        h = g; g = f; f = e; e = (d + t1) | 0; d = c; c = b; b = a; a = (t1 + t2) | 0;
      }
      H[0] = (H[0] + a) | 0; H[1] = (H[1] + b) | 0; H[2] = (H[2] + c) | 0; H[3] = (H[3] + d) | 0;
      H[4] = (H[4] + e) | 0; H[5] = (H[5] + f) | 0; H[6] = (H[6] + g) | 0; H[7] = (H[7] + h) | 0;
    }
    return H.map(function(x){ return ("00000000" + (x >>> 0).toString(16)).slice(-8); }).join("");
  }
  // lessons.exercises.accepted: v's cell of width tol, hashed with the key, and v's fraction of that cell
  function accepted(key, grading, v){
    var q = v / grading.tol, c = Math.floor(q), f = q - c;
    var h = sha256(SALT + ":" + key + ":" + String(c)).slice(0, 32);
    return grading.cells.some(function(cell){ return cell[0] === h && cell[1] <= f && f <= cell[2]; });
  }
  function grade(box){
    var input = box.querySelector("input"), out = box.querySelector(".verdict");
    var grading = JSON.parse(box.dataset.grading), unit = box.dataset.unit;
    var v = parse(input.value);
    if(v === null){
      box.setAttribute("data-verdict", "wrong");
      out.textContent = "'" + input.value + "' is not a number" + (unit ? " (type it in " + unit + ")" : "");
    } else if(accepted(box.dataset.key, grading, v)){
      box.setAttribute("data-verdict", "right");
      out.textContent = "right: " + v + (unit ? " " + unit : "") + " (within " + grading.tol + ")";
    } else {
      box.setAttribute("data-verdict", "wrong");
      out.textContent = "not yet" + (box.dataset.hint ? ": " + box.dataset.hint : "");
    }
  }
  document.querySelectorAll("[data-answer-box]").forEach(function(box){
    box.querySelector("button").addEventListener("click", function(){ grade(box); });
    box.querySelector("input").addEventListener("keydown", function(e){ if(e.key === "Enter"){ e.preventDefault(); grade(box); } });
  });
})();
""".replace("SALT", json.dumps(SALT))


def replay_block(r: Replay, shown: Shown) -> str:
    """A replay's section: the 3D replay (an iframe of replays/NAME.html) and the same run's plots (plots/*.svg)."""
    figs = "".join(
        f'<figure><img src="plots/{p.name}" alt="{html.escape(p.caption)}"><figcaption>{html.escape(p.caption)}</figcaption></figure>'
        for p in shown.plots
    )
    return (
        f'<section class="replay" id="replay-{r.name}"><h3>Replay: {html.escape(r.title)}</h3>'
        f'<p class="small">{html.escape(r.caption)} Recorded from the simulation (poses: the forward kinematics of the recorded q), '
        "30 frames per simulated second; drag to turn the view, the bar below plays, pauses and scrubs. "
        f'<a href="replays/{r.name}.html">Open it on its own</a>.</p>'
        f'<iframe src="replays/{r.name}.html" title="{html.escape(r.title)}" loading="lazy"></iframe>'
        f'<div class="plots">{figs}</div></section>'
    )


HOW_TO_START = (
    "<code>python3 -m pip install .</code> in the repository (or <code>pip install -e .</code> in a clone), then "
    "<code>vpp-app</code> and open the address it prints"
)
"""How to start the live demonstrator, for a site built without --live-url."""


def live_root(live_url: str | None) -> str | None:
    """The demonstrator's address with one trailing slash (None: the site was built without one)."""
    return None if not live_url else live_url.rstrip("/") + "/"


def live_note(n: int, live_url: str | None) -> str:
    """Where lesson n runs live: its page on the demonstrator at ``live_url``, or how to start one."""
    root = live_root(live_url)
    if root is not None:
        url = f"{root}lessons/{n}/"
        link = f'<a href="{html.escape(url)}">{html.escape(url)}</a>'
        return f'<aside class="live">Live version, with its sliders and experiments: {link}.</aside>'
    return (
        f'<aside class="live">Live version, with its sliders and experiments: start the demonstrator ({HOW_TO_START}) and open '
        f"<code>/lessons/{n}/</code> there; or this lesson alone: <code>python -m lessons {n}</code> (port 8080).</aside>"
    )


def live_app(live_url: str | None) -> str:
    """The demonstrator, for the index and the reproduction: a link to it, or how to start it."""
    root = live_root(live_url)
    if root is not None:
        return f'the live demonstrator: <a href="{html.escape(root)}">{html.escape(root)}</a>'
    return f"the live demonstrator, on your machine: {HOW_TO_START}"


def insert_replays(body: str, blocks: str) -> str:
    """The replays at the end of the section about the live experiment (before the next h2), else before the exercises,
    else at the end."""
    heads = list(re.finditer(r"<h2[^>]*>(.*?)</h2>", body, re.S))
    for k, h in enumerate(heads):
        if "experiment" in h.group(1).lower():
            at = heads[k + 1].start() if k + 1 < len(heads) else len(body)
            return body[:at] + blocks + body[at:]
    for h in heads:
        if "exercise" in h.group(1).lower():
            return body[: h.start()] + blocks + body[h.start() :]
    return body + blocks


def data_json(value: object) -> str:
    """JSON safe inside a <script> element."""
    return json.dumps(value, ensure_ascii=False).replace("</", "<\\/")
