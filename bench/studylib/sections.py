"""A study owns one marked section of a Markdown file and rewrites only that."""

from __future__ import annotations

from pathlib import Path


def replace_section(path: Path, body: str, *, begin: str, end: str, heading: str | None = None) -> None:
    """Put `body` (from `begin` to `end`, both included) where the marks are, or append it (under
    `heading`) to a file that has none yet."""
    from miburi.utils.atomic import atomic_write_text

    old = path.read_text() if path.exists() else "# Results\n"
    if begin in old and end in old:
        new = old[: old.index(begin)] + body + old[old.index(end) + len(end):]
    else:
        new = old.rstrip() + "\n\n" + (f"{heading}\n\n" if heading else "") + body + "\n"
    atomic_write_text(path, new)
