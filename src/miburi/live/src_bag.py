"""A ROS bag's image topic as a frame source (`bag:FILE[:TOPIC]`): a recording, so it ends at
its last image and, as for video files, `--realtime` paces it by the message times."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterator

import numpy as np

from miburi.ros.bag import BagImages


class BagSession:
    def __init__(self, path: Path, topic: str | None) -> None:
        self.bag = BagImages(path, topic)
        self.fps = self.bag.fps

    def frames(self) -> Iterator[tuple[float | None, np.ndarray | None, float]]:
        it = self.bag.frames()
        while True:
            t0 = time.perf_counter()
            try:
                t, image = next(it)
            except StopIteration:
                return
            yield t, image, time.perf_counter() - t0

    def close(self) -> None:
        self.bag.close()
