"""Atomic file writes: a reader (or a resumed job) never sees a half-written file.

Only a regular file is replaced (a temporary beside it, renamed over it). A symlink is followed,
so its target is what gets written and the link stays; a device or FIFO (``--out /dev/stdout``,
a pipe to another program) is written in place, never replaced by a regular file, which as root
would turn /dev/full into a file on disk; a directory is refused.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator

from miburi.errors import MiburiError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path for `path`'s content; it becomes `path` only if the block succeeds."""
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))
    if path.is_dir():
        raise MiburiError(f"{path}: is a directory, not a file to write")
    special = path.exists() and not path.is_file()
    if special:  # keep the suffix last: writers such as cv2.imwrite pick the format from it
        fd, name = tempfile.mkstemp(prefix=".miburi.", suffix=path.suffix)
        os.close(fd)
        tmp = Path(name)
    else:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:  # a path under a file (FileExistsError, NotADirectoryError), a read-only disk
            raise MiburiError(f"{path}: cannot make its folder ({exc.strerror or exc})") from None
        tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        yield tmp
        if special:
            try:
                with open(tmp, "rb") as src, open(path, "wb") as dst:
                    shutil.copyfileobj(src, dst)
            except OSError as exc:
                raise MiburiError(f"{path}: cannot write ({exc.strerror or exc})") from None
        else:
            with open(tmp, "rb+") as fh:  # flush to disk before the rename makes it visible
                os.fsync(fh.fileno())
            # the mode a plain open() would give (writers such as safetensors create 0600 files): an
            # existing file keeps its own
            os.chmod(tmp, path.stat().st_mode & 0o7777 if path.exists() else 0o666 & ~_umask())
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def _umask() -> int:
    """The process's umask, read without setting it where Linux allows (threads write files too)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))
