"""Tiny test videos written with PyAV, shared by the gesture tests (not a test module)."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np


def write_clip(path: Path, n: int = 10, w: int = 64, h: int = 48, *, codec: str = "libx264", fps: int = 25,
               opts: dict | None = None, seed: int = 0, fresh: bool = False) -> Path:
    """A noise texture moving 2 px/frame to the right (or new noise every frame, so that every
    frame costs about the same bytes), written by PyAV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    tex = rng.integers(0, 256, (h, w + 2 * n, 3), dtype=np.uint8)
    with av.open(str(path), "w", options=opts or {}) as out:
        s = out.add_stream(codec, rate=fps)
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        for i in range(n):
            frame = np.ascontiguousarray(tex[:, 2 * n - 2 * i: 2 * n - 2 * i + w])
            if fresh:
                frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
            out.mux(s.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")))
        out.mux(s.encode(None))
    return path


def truncated_copy(src: Path, dst: Path, frac: float = 0.6) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * frac)])
    return dst


def generate_mirror_pair(root: Path, w: int = 64, h: int = 48) -> Path:
    """Two mirror-image gestures from `miburi data gestures` (2 users, 1 rep), with exact flow."""
    from miburi.cli.main import main

    assert main(["data", "gestures", "--out", str(root), "--users", "2", "--reps", "1", "--size", f"{w}x{h}",
                 "--fps", "8", "--seed", "0", "--clean", "--quiet", "--gestures", "on-the-left,on-the-right"]) == 0
    return root
