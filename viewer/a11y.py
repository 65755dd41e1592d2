"""What a screen reader and a keyboard need of viser's own client, given by a small script the page serves.

viser 1.1 renders its widgets with Mantine and leaves some of them without an accessible name: the number box of
every slider and the slider itself (its ``<label>`` points at the row, not at either input), the icon-only
buttons (the panel's title bar, a notification's close button), and scrollable panes with nothing focusable in
them. What viser lets a page set is used first (viewer.style.THEME: no logo image without ``alt``, no share
button, a brand colour dark enough for white text on it and for outline buttons); the rest is this script, which
the page's own HTML element carries (viser's public ``gui.add_html``; an ``<img>`` whose ``onerror`` runs it,
since HTML set as an element's content runs no ``<script>``). It names what has no name from what the page
shows beside it (the row's label, the button's tooltip or icon), makes such panes a tab stop, marks the
panel's title as the page's heading and the app's root as its main landmark, sends the first Tab of a fresh page
to the run buttons (viser puts the docked plots panel and the title bar's icons before them), and does so again whenever viser
adds widgets (a MutationObserver on added nodes, coalesced to one pass per 150 ms), and every 2 s (a pane that
starts to scroll when its panel is resized).

Upstream fix (viser's client, src/components/common.tsx and friends): ``aria-labelledby`` the LabeledInput's
label on the input it wraps (Slider's ``thumbProps={{'aria-label': label}}`` and the NumberInput's ``id``),
``aria-label`` on every ActionIcon (the title bar's, the notifications'), ``tabIndex=0`` on the panels'
ScrollArea viewports, a ``<main>`` around the app and the panel's title as a heading. With those in viser this
module can go: nothing else depends on it (tests/test_a11y.py measures what it is for).
"""

from __future__ import annotations

import html

A11Y_JS = r"""
(function(title, first, remember){
  if(window.__vppA11y) return; window.__vppA11y = true;
  function txt(el){ return (el && el.textContent || "").replace(/\s+/g, " ").trim(); }
  function named(el){
    return (el.getAttribute("aria-label") || "").trim() || el.getAttribute("aria-labelledby") || (el.labels && el.labels.length) || txt(el);
  }
  function rowLabel(el){  // viser's LabeledInput: a row holding one <label> and the input(s) it names
    for(var p = el.parentElement, i = 0; p && i < 10; p = p.parentElement, i++){
      var ls = p.querySelectorAll("label");
      if(ls.length === 1) return txt(ls[0]);
      if(ls.length > 1) return "";
    }
    return "";
  }
  function iconName(el){
    var svg = el.querySelector("svg[class*='tabler-icon-']");
    var m = svg && /tabler-icon-([a-z0-9-]+)/.exec(svg.getAttribute("class") || "");
    return m ? m[1].replace(/-/g, " ") : "";
  }
  function pass(){
    document.querySelectorAll("[role=slider]").forEach(function(el){
      if(!(el.getAttribute("aria-label") || "").trim()){ var l = rowLabel(el); if(l) el.setAttribute("aria-label", l); }
    });
    document.querySelectorAll("input:not([type=hidden]), textarea, select").forEach(function(el){
      if(named(el) && !(el.labels && el.labels.length === 0 && !el.getAttribute("aria-label"))) return;
      if(el.labels && el.labels.length) return;
      var l = rowLabel(el) || el.getAttribute("placeholder") || el.getAttribute("title") || (el.type === "checkbox" ? "option" : "value");
      el.setAttribute("aria-label", el.getAttribute("inputmode") === "decimal" && l ? l + " (value)" : l);
    });
    document.querySelectorAll("button, [role=button]").forEach(function(el){
      if(named(el)) return;
      var tip = el.getAttribute("title") || el.closest("[title]") && el.closest("[title]").getAttribute("title");
      var cls = el.getAttribute("class") || "";
      var l = tip || (/CloseButton/.test(cls) ? "close" : "") || iconName(el) || "button";
      el.setAttribute("aria-label", l);
    });
    document.querySelectorAll("div[aria-haspopup]:not([role])").forEach(function(el){ el.setAttribute("role", "button"); });
    document.querySelectorAll("img:not([alt])").forEach(function(el){
      var t = el.closest("[title]"); el.setAttribute("alt", t ? t.getAttribute("title") : "");
    });
    // a pane that scrolls with nothing focusable in it: a tab stop, so that a keyboard can scroll it
    var panes = ".mantine-ScrollArea-viewport, .math, pre, table";
    document.querySelectorAll(panes.split(", ").map(function(q){ return q + ":not([tabindex])"; }).join(", "))
      .forEach(function(el){
        var scrolls = el.scrollWidth > el.clientWidth || el.scrollHeight > el.clientHeight;
        if(scrolls && !el.querySelector("a[href], button, input, select, textarea, [tabindex]")){
          el.setAttribute("tabindex", "0");
          if(!el.getAttribute("role")){
            el.setAttribute("role", "region"); el.setAttribute("aria-label", "scrollable: " + txt(el).slice(0, 40));
          }
        }
      });
    var root = document.getElementById("root");
    if(root && !root.getAttribute("role")) root.setAttribute("role", "main");
    if(title && !document.querySelector("[data-vpp-title]")){
      var all = document.querySelectorAll("#root div");
      for(var i = 0; i < all.length; i++){
        var d = all[i];
        if(d.childElementCount === 0 && txt(d) === title){
          d.setAttribute("role", "heading"); d.setAttribute("aria-level", "1"); d.setAttribute("data-vpp-title", ""); break;
        }
      }
    }
  }
  // the first Tab of a fresh page goes to the row labelled ``first`` (the run buttons): the docked plots panel and the
  // title bar's icons come before it in viser's markup; Shift+Tab and later Tabs keep the document's order
  document.addEventListener("keydown", function(ev){
    if(!first || ev.key !== "Tab" || ev.shiftKey || window.__vppTabbed) return;
    var at = document.activeElement;
    if(at && at !== document.body && at !== document.documentElement) { window.__vppTabbed = true; return; }
    var labels = document.querySelectorAll("label");
    for(var i = 0; i < labels.length; i++){
      if(txt(labels[i]) !== first) continue;
      for(var p = labels[i].parentElement, k = 0; p && k < 6; p = p.parentElement, k++){
        var target = p.querySelector("button:not([disabled]), input, [role=slider]");
        if(target){ ev.preventDefault(); window.__vppTabbed = true; target.focus(); return; }
      }
    }
  }, true);
  // the checkbox labelled ``remember`` (the projector option) is remembered by the tab (sessionStorage), and
  // ?projector=1 in the address turns it on; the server hears it as a click, like any other
  var KEY = "vpp:" + remember, wanted = null;
  try {
    var q = new URLSearchParams(location.search).get("projector");
    var kept = sessionStorage.getItem(KEY);
    wanted = q !== null ? (q === "1" || q === "on" || q === "true") : (kept === null ? null : kept === "1");
  } catch(e) { wanted = null; }
  function remembered(){
    if(!remember) return;
    var labels = document.querySelectorAll("label");
    for(var i = 0; i < labels.length; i++){
      if(txt(labels[i]) !== remember) continue;
      var box = null;
      for(var p = labels[i].parentElement, k = 0; p && k < 6 && !box; p = p.parentElement, k++){
        box = p.querySelector("input[type=checkbox]");
      }
      if(!box) return;
      if(!box.__vppRemember){
        box.__vppRemember = true;
        box.addEventListener("change", function(ev){ try { sessionStorage.setItem(KEY, ev.target.checked ? "1" : "0"); } catch(e) {} });
      }
      if(wanted !== null && box.checked !== wanted){ box.click(); }
      wanted = null;
      return;
    }
  }
  var due = null;
  function soon(){ if(due === null) due = setTimeout(function(){ due = null; pass(); remembered(); }, 150); }
  new MutationObserver(soon).observe(document.body, {childList: true, subtree: true});
  window.addEventListener("resize", soon);
  setInterval(soon, 2000);  // a pane that starts to scroll when its panel is resized or its text is laid out anew
  pass();
})
"""
"""The script (a function of the page's title, which it marks as the heading)."""


def a11y_html(title: str = "", first: str = "", remember: str = "") -> str:
    """An invisible image whose error handler runs A11Y_JS once per page (for ``gui.add_html``); ``title``: the panel's
    title (marked as the page's heading), ``first``: the label of the row the first Tab goes to ("" for none),
    ``remember``: the label of a checkbox whose state the tab remembers (the projector option)."""
    code = A11Y_JS.strip() + f"({_js_string(title)}, {_js_string(first)}, {_js_string(remember)})"
    return f'<img alt="" hidden src="data:," onerror="{html.escape(code, quote=True)}">'


def _js_string(s: str) -> str:
    import json

    return json.dumps(s, ensure_ascii=False)
