"""A text's relative links rewritten for the site: texts to their pages, images copied into ``figures/``, data files
into ``files/``, anything else the site does not hold dropped (its words kept). Paths are repository paths
("docs/model.md"), read through lessons._text.source (package data), so an installed package builds the same site."""

from __future__ import annotations

import re
from pathlib import Path

from lessons._text import MD_LINK, repo_path, source

DATA = (".csv", ".json", ".png", ".svg")
"""Files a link may point at that the site copies into files/."""
PARTIAL = {"README.md"}
"""Texts the site shows only in part (the README's opening on the index): a link to one of their sections goes to the page."""


class Links:
    """``links(markdown, base)``: the text at repository path ``base`` with its links made the site's."""

    def __init__(self, out: Path, pages: dict[str, str]) -> None:
        self.out = out
        self.pages = pages  # repository path of a text -> its page

    def target(self, base: str, target: str) -> str | None:
        """Where a link of the text at ``base`` points on the site (None: not in the site)."""
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            return target
        path_part, _, anchor = target.partition("#")
        path = repo_path(base, path_part)
        if path is None:
            return None
        if path in self.pages:
            keep = anchor and path not in PARTIAL
            return self.pages[path] + (f"#{anchor}" if keep else "")
        if path.endswith(DATA) and source(path) is not None:
            return self.copy(path, "files")
        return None

    def __call__(self, markdown: str, base: str) -> str:
        def sub(m: re.Match[str]) -> str:
            bang, text, target = m.groups()
            if bang:
                path = repo_path(base, target)
                return f"![{text}]({self.copy(path, 'figures')})" if path is not None and source(path) is not None else text
            where = self.target(base, target)
            return text if where is None else f"[{text}]({where})"

        return MD_LINK.sub(sub, markdown)

    def copy(self, path: str, folder: str) -> str:
        """Copy the repository file ``path`` into ``folder`` of the site; its link there."""
        found = source(path)
        if found is None:
            raise FileNotFoundError(f"{path} is not shipped with the lessons (package data)")
        (self.out / folder).mkdir(parents=True, exist_ok=True)
        name = path.rsplit("/", 1)[-1]
        (self.out / folder / name).write_bytes(found.read_bytes())
        return f"{folder}/{name}"
