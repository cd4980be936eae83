"""Where a command's results go, checked before it starts: a run must not spend minutes and then
fail (or show a traceback) on an --out that names a file, a folder, or a path under a file."""

from __future__ import annotations

import os
from pathlib import Path

from miburi.errors import MiburiError


def _file_above(path: Path) -> Path | None:
    """The nearest existing path above `path`, when it is not a folder (nothing can be made under it)."""
    for parent in path.parents:
        if parent.exists():
            return None if parent.is_dir() else parent
    return None


def check_out_dir(path: str | os.PathLike | None, flag: str = "--out") -> Path | None:
    """`path` as a folder to write into (made later if missing); None passes."""
    if path is None:
        return None
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise MiburiError(f"{flag} {p}: is a file, not a folder")
    _check_above(p, flag)
    return p


def check_out_file(path: str | os.PathLike | None, flag: str = "--out") -> Path | None:
    """`path` as a file to write (its folder made later if missing); None passes. A device or
    FIFO is a file here (`--json /dev/stdout`)."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise MiburiError(f"{flag} {p}: is a directory, not a file to write")
    _check_above(p, flag)
    return p


def _check_above(p: Path, flag: str) -> None:
    above = _file_above(p)
    if above is not None:
        raise MiburiError(f"{flag} {p}: {above} is a file, not a folder")
