"""What ``tests/test_docs.py`` reads in the README and the docs: fenced blocks with the marker
before each, links, and headings' anchors as GitHub makes them.

A block's marker is an HTML comment on the last non-blank line before its fence:
``<!-- not run: REASON -->`` skips it, ``<!-- run: exit N -->`` expects exit status N,
``<!-- needs: PROGRAM -->`` runs it only where PROGRAM is on PATH, and the README's
``<!-- test command: ... -->`` (the line ``.ci/run`` runs) is never run here.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

RUN_LANGUAGES = ("sh", "console", "python")
# Fences that are shown, never run: USD layers, JSON, usage synopses and pseudo-code.
SHOWN_LANGUAGES = ("usda", "json", "text")

_FENCE = re.compile(r"^( *)(```+)(.*)$")
_MARKER = re.compile(r"^\s*<!--\s*(not run|run|needs|test command)\s*:?\s*(.*?)\s*-->\s*$")


def pages() -> list[Path]:
    """The README and every Markdown page of the docs (the built site left out)."""
    found = sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.relative_to(DOCS).parts)
    return [ROOT / "README.md", *found]


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # of the opening fence, 1-based
    language: str
    text: str
    marker: str | None  # "not run", "run", "needs", "test command" or None
    argument: str  # what follows the marker: a reason, "exit N", a program

    @property
    def where(self) -> str:
        path = self.path.relative_to(ROOT) if self.path.is_relative_to(ROOT) else self.path
        return f"{path}:{self.line}"

    @property
    def directive(self) -> bool:
        """A MyST directive (```{toctree}, ```{eval-rst}): the site's, neither shown nor run."""
        return self.language.startswith("{")

    @property
    def runs(self) -> bool:
        return self.language in RUN_LANGUAGES and self.marker not in ("not run", "test command")

    @property
    def exit_status(self) -> int:
        if self.marker == "run":
            match = re.fullmatch(r"exit (\d+)", self.argument)
            if not match:
                raise ValueError(f"{self.where}: '<!-- run: {self.argument} -->' should say 'exit N'")
            return int(match.group(1))
        return 0


def blocks(path: Path) -> list[Block]:
    """Every fenced block of ``path``, in order."""
    lines = path.read_text(encoding="utf-8").split("\n")
    found: list[Block] = []
    i = 0
    while i < len(lines):
        opening = _FENCE.match(lines[i])
        if not opening:
            i += 1
            continue
        indent, fence, info = opening.groups()
        language = info.strip().split(" ")[0] if info.strip() else ""
        body = []
        j = i + 1
        while j < len(lines) and not re.match(rf"^ *{fence}\s*$", lines[j]):
            body.append(lines[j][len(indent):] if lines[j].startswith(indent) else lines[j].lstrip())
            j += 1
        if j == len(lines):
            raise ValueError(f"{path.relative_to(ROOT)}:{i + 1}: a fence that is never closed")
        previous = next((lines[k] for k in range(i - 1, -1, -1) if lines[k].strip()), "")
        marker = _MARKER.match(previous)
        found.append(Block(path, i + 1, language, "\n".join(body) + "\n",
                           marker.group(1) if marker else None, marker.group(2) if marker else ""))
        i = j + 1
    return found


# -- links and anchors --------------------------------------------------------------------------

_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_CODE_SPAN = re.compile(r"(`+)(?:(?!\1).)+?\1")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def prose_lines(path: Path, blank_code: bool = True) -> list[tuple[int, str]]:
    """``(line number, text)`` of every line outside fenced blocks, code spans blanked
    unless not ``blank_code``."""
    out = []
    inside = None
    for number, line in enumerate(path.read_text(encoding="utf-8").split("\n"), 1):
        opening = _FENCE.match(line)
        if inside is None and opening:
            inside = opening.group(2)
            continue
        if inside is not None:
            if re.match(rf"^ *{inside}\s*$", line):
                inside = None
            continue
        out.append((number, _CODE_SPAN.sub(lambda m: " " * len(m.group(0)), line) if blank_code else line))
    return out


def links(path: Path) -> list[tuple[int, str]]:
    """``(line, target)`` of every Markdown link and image outside code."""
    return [(number, m.group(1)) for number, line in prose_lines(path) for m in _LINK.finditer(line)]


def github_slug(heading: str) -> str:
    """The anchor GitHub (and MyST's ``myst_heading_anchors``) gives a heading: its text
    lower-cased, punctuation dropped, spaces made hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links: their text
    text = text.replace("`", "").replace("*", "")
    text = re.sub(r"(?<!\w)_+|_+(?!\w)", "", text)  # _emphasis_, not snake_case
    text = text.strip().lower()
    kept = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return kept.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of ``path``, duplicates numbered as GitHub numbers them."""
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(path, blank_code=False):
        heading = _HEADING.match(line)
        if not heading:
            continue
        slug = github_slug(heading.group(2))
        if slug in seen:
            seen[slug] += 1
            out.add(f"{slug}-{seen[slug]}")
        else:
            seen[slug] = 0
            out.add(slug)
    return out
