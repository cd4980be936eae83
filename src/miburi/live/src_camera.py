"""Cameras and network streams through OpenCV: `camera:N`, `/dev/videoN`, RTSP/HTTP URLs.

OpenCV's FFmpeg backend honours open/read timeouts, so a dead IP camera returns control
instead of blocking its reader thread for minutes; the FrameStream above turns a failed open,
an ended stream or a stall into a reopen with back-off.
"""

from __future__ import annotations

import time
from typing import Iterator

import cv2
import numpy as np

from miburi.errors import MiburiError

from .session import SourceUnavailable


def parse_camera(spec: str) -> int | str:
    """`camera:0` -> 0, `camera:/dev/video2` or `/dev/video2` -> the path, URLs unchanged."""
    target = spec[len("camera:"):] if spec.startswith("camera:") else spec
    if target.isdigit():
        return int(target)
    if not (target.startswith("/") or "://" in target):  # camera:abc, camera:-1: refused, not retried
        raise MiburiError(f"source {spec!r}: camera:N needs a device index (camera:0), a device path "
                          "(/dev/video2) or a URL")
    return target


class CameraSession:
    def __init__(self, target: int | str, *, timeout: float = 2.0) -> None:
        self.target = target
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # we report failures ourselves
        ms = int(max(timeout, 0.1) * 1000)
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, ms, cv2.CAP_PROP_READ_TIMEOUT_MSEC, ms]
        backend = cv2.CAP_V4L2 if isinstance(target, int) or str(target).startswith("/dev/") else cv2.CAP_FFMPEG
        self.cap = cv2.VideoCapture(target, backend, params)
        if not self.cap.isOpened():
            self.cap.release()
            raise SourceUnavailable("cannot open the device")
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = fps if 0 < fps < 1000 else None

    def frames(self) -> Iterator[tuple[float | None, np.ndarray | None, float]]:
        while True:
            if not self.cap.grab():  # waits for the device: not counted as decode time
                return
            t0 = time.perf_counter()
            ok, bgr = self.cap.retrieve()
            if not ok or bgr is None or bgr.ndim != 3:
                yield None, None, time.perf_counter() - t0
                continue
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            yield None, rgb, time.perf_counter() - t0

    def close(self) -> None:
        self.cap.release()
