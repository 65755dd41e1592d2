"""Read-only pages the front serves beside the app, so that the lesson pages' links resolve live.

``/lessons/glossary/`` is lessons/GLOSSARY.md and ``/docs/model/`` is docs/model.md, read through the lessons
package's data reader (lessons._text.source: what an installed package ships) and rendered to HTML by
lessons._text.render_html (math as MathML), once per process, each with a link back to the demonstrator ("/").
A link between them goes to the other's route; a link to a lesson's text to its live page (/lessons/N/).
"""

from __future__ import annotations

import re
import threading

from app.serve.web import escape

ROUTES = {"/lessons/glossary/": ("lessons/GLOSSARY.md", "Glossary"), "/docs/model/": ("docs/model.md", "The model")}
"""Route -> (the repository file it shows, its title)."""
BY_FILE = {file: route for route, (file, _title) in ROUTES.items()}

_rendered: dict[str, bytes] = {}
_lock = threading.Lock()


def wants(path: str) -> str | None:
    """The route ``path`` asks for (with or without its final slash), None if it is not one of ROUTES."""
    if path in ROUTES:
        return path
    return path + "/" if path + "/" in ROUTES else None


def answer_for(route: str) -> bytes:
    """The complete HTTP answer for ``route`` (one of ROUTES): 200 with the page, or 404 if the file is not shipped."""
    with _lock:
        hit = _rendered.get(route)
    if hit is None:
        hit = _render(route)
        with _lock:
            _rendered[route] = hit
    return hit


def _render(route: str) -> bytes:
    from lessons._text import LESSON_TEXT, MD_LINK, render_html, repo_path, source

    file, title = ROUTES[route]
    found = source(file)
    if found is None:
        body = f"<p>{escape(file)} is not part of this installation.</p>"
        return _http("404 Not Found", title, body)
    text = found.read_text(encoding="utf-8")

    def link(m: re.Match[str]) -> str:
        bang, label, target = m.groups()
        if bang or re.match(r"^[a-z]+:", target) or target.startswith("#"):
            return m.group(0)
        path_part, _, anchor = target.partition("#")
        path = repo_path(file, path_part) or ""
        lesson = LESSON_TEXT.match(path)
        if lesson:
            return f"[{label}](/lessons/{int(lesson.group(1))}/)"
        if path in BY_FILE:
            return f"[{label}]({BY_FILE[path]}{'#' + anchor if anchor else ''})"
        return label  # another file of the repository: no page here

    html = render_html(MD_LINK.sub(link, text))
    back = '<p><a href="/">← back to the demonstrator</a></p>'
    return _http("200 OK", title, back + html + back)


def _http(status: str, title: str, body: str) -> bytes:
    doc = (
        f'<!doctype html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width">'
        f"<title>{escape(title)} · vpp</title></head>"
        f'<body style="font-family:sans-serif;max-width:48em;margin:2em auto;padding:0 1em">{body}</body></html>'
    ).encode()
    head = (
        f"HTTP/1.1 {status}\r\nContent-Type: text/html; charset=utf-8\r\nContent-Length: {len(doc)}\r\n"
        "Cache-Control: max-age=300\r\nConnection: close\r\n\r\n"
    )
    return head.encode() + doc
