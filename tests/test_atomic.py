"""Atomic writes replace regular files only: links are followed, devices and FIFOs written in
place (never turned into regular files), directories refused."""

from __future__ import annotations

import os
import stat
import threading

import pytest

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path, atomic_write_text


def test_a_regular_file_is_replaced_whole_or_not_at_all(tmp_path):
    f = tmp_path / "a.json"
    f.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(f) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert f.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
    atomic_write_text(f, "new")
    assert f.read_text() == "new"


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    target, link = tmp_path / "real.txt", tmp_path / "link.txt"
    target.write_text("old")
    link.symlink_to(target)
    atomic_write_text(link, "new")
    assert link.is_symlink() and target.read_text() == "new"


def test_a_device_is_written_in_place_and_a_full_one_is_a_clear_error():
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)
    with pytest.raises(MiburiError, match="/dev/full: cannot write"):
        atomic_write_text("/dev/full", "x" * 10000)
    assert stat.S_ISCHR(os.stat("/dev/full").st_mode)  # still the device, not a file on disk
    atomic_write_text("/dev/null", "gone")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_fifo_gets_the_bytes_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(open(fifo).read()))
    reader.start()
    atomic_write_text(fifo, "hello")
    reader.join(10)
    assert got == ["hello"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_directory_is_refused(tmp_path):
    with pytest.raises(MiburiError, match="is a directory"):
        atomic_write_text(tmp_path, "x")


def test_a_path_under_a_file_is_a_clear_error(tmp_path):
    """Its folder cannot be made: a FileExistsError / NotADirectoryError traceback before."""
    (tmp_path / "afile").write_text("x")
    for path in (tmp_path / "afile" / "x.json", tmp_path / "afile" / "deeper" / "x.json"):
        with pytest.raises(MiburiError, match=f"{path}: cannot make its folder"):
            atomic_write_text(path, "x")
    assert (tmp_path / "afile").read_text() == "x"


def test_a_new_file_gets_the_umask_mode_and_an_existing_one_keeps_its_own(tmp_path):
    """Issue 20 item 9: weights came out 0600 (safetensors creates its file so) beside 0644 cards."""
    import os

    import torch
    from safetensors.torch import save_file

    from miburi.utils.atomic import atomic_path

    old = os.umask(0o022)
    try:
        new = tmp_path / "w.safetensors"
        with atomic_path(new) as tmp:
            save_file({"x": torch.zeros(2)}, str(tmp))
        assert new.stat().st_mode & 0o777 == 0o644
        kept = tmp_path / "k.safetensors"
        kept.write_bytes(b"old")
        kept.chmod(0o640)
        with atomic_path(kept) as tmp:
            save_file({"x": torch.zeros(2)}, str(tmp))
        assert kept.stat().st_mode & 0o777 == 0o640
    finally:
        os.umask(old)
