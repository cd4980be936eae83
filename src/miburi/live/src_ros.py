"""`ros:/topic` — sensor_msgs/Image frames through a rospy child process.

The child is replaced on every reopen (stall, crash, master restart): that is the only way to
re-register with a new master, since rospy cannot re-init inside one process. `interrupt()` is
safe from another thread, so a stalled reader is unblocked by killing its child.
"""

from __future__ import annotations

import json
import struct
import time
from typing import Iterator

import numpy as np

from miburi.errors import DataError
from miburi.ros.image import decode_image
from miburi.ros.ros1 import RosChild, master_pid, master_uri, ros_missing

from .session import SourceUnavailable


class RosImageSession:
    fps = None

    def __init__(self, topic: str, *, timeout: float = 2.0, node: str = "miburi_source") -> None:
        missing = ros_missing()
        if missing:
            raise SourceUnavailable(missing)
        if not topic.startswith("/"):
            raise SourceUnavailable("a ROS topic must start with '/'")
        if master_pid(timeout=min(timeout, 1.0)) is None:
            raise SourceUnavailable(f"ROS master {master_uri()} not reachable")
        self.topic = topic
        self.child = RosChild("sub-image", topic, "--node", node, binary=True)
        self.last_corrupt: str | None = None

    def _read(self, n: int) -> bytes:
        out = self.child.proc.stdout
        chunks, left = [], n
        while left:
            chunk = out.read(left)
            if not chunk:
                raise EOFError
            chunks.append(chunk)
            left -= len(chunk)
        return b"".join(chunks)

    def frames(self) -> Iterator[tuple[float | None, np.ndarray | None, float]]:
        while True:
            try:
                (n,) = struct.unpack(">I", self._read(4))
                head = json.loads(self._read(n))
                data = self._read(int(head["n"]))
            except (EOFError, OSError, ValueError):
                if not self.child.alive() or self.child.proc.returncode not in (None, 0, -15):
                    raise SourceUnavailable(f"subscriber exited ({self.child.last_error()})")
                return
            t0 = time.perf_counter()
            try:
                image = decode_image(head["encoding"], int(head["height"]), int(head["width"]),
                                     int(head["step"]), data, bool(head["is_bigendian"]))
            except DataError as exc:
                self.last_corrupt = str(exc)
                image = None
            yield None, image, time.perf_counter() - t0

    def interrupt(self) -> None:
        self.child.stop()

    def close(self) -> None:
        self.child.stop()
