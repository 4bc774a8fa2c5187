"""Find the line of a key path in TOML text, so errors can say where to look.

tomllib reports lines for syntax errors only. This scanner follows table headers
(``[a.b]``, ``[[a]]``) and ``key =`` lines; a path inside an inline table maps to the line of
its longest known prefix.
"""

from __future__ import annotations

import re

__all__ = ["KeyLines"]

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_\-\.\"' ]+?)\s*=")


def _split(dotted: str) -> list[str]:
    return [p.strip().strip("\"'") for p in dotted.split(".")]


class KeyLines:
    """Map of dotted key paths to 1-based line numbers of a TOML document."""

    def __init__(self, text: str) -> None:
        self.lines: dict[tuple[str, ...], int] = {}
        counts: dict[tuple[str, ...], int] = {}
        table: list[str] = []
        for number, line in enumerate(text.splitlines(), start=1):
            header = _HEADER.match(line)
            if header:
                path = _split(header.group(2))
                if header.group(1) == "[[":
                    index = counts.get(tuple(path), 0)
                    counts[tuple(path)] = index + 1
                    path = [*path, str(index)]
                table = path
                self.lines.setdefault(tuple(table), number)
                continue
            key = _KEY.match(line)
            if key and not line.lstrip().startswith("#"):
                self.lines.setdefault((*table, *_split(key.group(1))), number)

    def line_of(self, path: str | tuple[str, ...]) -> int | None:
        """The line of ``path`` (``"a.b.c"``), or of its longest known prefix; None if none."""
        parts = tuple(_split(path)) if isinstance(path, str) else tuple(map(str, path))
        for end in range(len(parts), 0, -1):
            if parts[:end] in self.lines:
                return self.lines[parts[:end]]
        return None
