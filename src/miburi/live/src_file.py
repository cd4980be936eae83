"""File sources: a video (decoded by the gesture loaders' PyAV/OpenCV reader) or an image folder.

They share the loaders' decoder so a clip behaves the same offline and live; a truncated video
delivers its good frames and is then reported (not an error), and unreadable images in a folder
are skipped and counted as corrupt frames rather than stopping a run.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterator

import numpy as np

from miburi.errors import MiburiError

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".ppm", ".bmp", ".tif", ".tiff", ".webp")


def check_video(path: Path) -> None:
    """Fail early, in the caller's thread, with the loader's one-line message."""
    from miburi.gesture.data.video import probe_video

    probe_video(path)


class VideoFileSession:
    def __init__(self, path: Path) -> None:
        from miburi.gesture.data.video import iter_frames, probe_video

        self.path = path
        self.fps = probe_video(path).fps or None
        self._it = iter_frames(path, with_times=True)

    def frames(self) -> Iterator[tuple[float | None, np.ndarray | None, float]]:
        while True:
            t0 = time.perf_counter()
            try:
                t, image = next(self._it)
            except StopIteration:
                return
            yield t, image, time.perf_counter() - t0

    def close(self) -> None:
        self._it.close()


class ImageFolderSession:
    """Images in name order at a nominal `fps` (folders carry no timestamps)."""

    def __init__(self, path: Path, *, fps: float = 30.0) -> None:
        if fps <= 0:
            raise MiburiError(f"{path}: image-folder fps must be > 0, got {fps}")
        self.files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_EXTS)
        if not self.files:
            raise MiburiError(f"{path}: no images ({', '.join(IMAGE_EXTS)}) in folder")
        self.fps = fps

    def frames(self) -> Iterator[tuple[float | None, np.ndarray | None, float]]:
        from miburi.flow.io import read_image

        shape = None
        for i, f in enumerate(self.files):
            t0 = time.perf_counter()
            try:
                image = read_image(f)
            except MiburiError:
                image = None
            if image is not None and shape is not None and image.shape != shape:
                image = None  # a frame of another size cannot pair with its neighbours for flow
            if image is not None:
                shape = image.shape
            yield i / self.fps, image, time.perf_counter() - t0

    def close(self) -> None:
        pass
