"""H.264 (yuv420p) mp4 writing with PyAV; mpeg4 when libx264 is missing (reading lives in
miburi.gesture.data.video).

Encoding is single-threaded with fixed options so a seed always yields the same bytes, and so
that several worker processes do not fight over the two cores."""

from __future__ import annotations

import os
from fractions import Fraction

import av
import numpy as np

from miburi.errors import DataError


def pick_codec() -> str:
    return "libx264" if "libx264" in av.codecs_available else "mpeg4"


class VideoWriter:
    """Write RGB uint8 frames to `path` (an .mp4, written by the caller atomically)."""

    def __init__(self, path: str | os.PathLike, *, fps: float, size: tuple[int, int], crf: int = 20,
                 fragment_every: float | None = None):
        """`fragment_every` S: a fragmented MP4 with a keyframe and a fragment every S seconds,
        playable up to its last fragment however the writer dies (a recording, not a data set)."""
        W, H = size
        if W % 2 or H % 2:
            raise DataError(f"video size {W}x{H}: yuv420p needs even width and height")
        frag = {"movflags": "frag_keyframe+empty_moov+default_base_moof"} if fragment_every else {}
        self.container = av.open(str(path), mode="w", format="mp4", options=frag)
        self.codec = pick_codec()
        rate = Fraction(fps).limit_denominator(1001)
        self.stream = self.container.add_stream(self.codec, rate=rate)
        self.stream.width, self.stream.height, self.stream.pix_fmt = W, H, "yuv420p"
        self.stream.codec_context.thread_count = 1
        if self.codec == "libx264":
            self.stream.options = {"crf": str(crf), "preset": "superfast", "threads": "1"}
        else:
            self.stream.bit_rate = int(12 * W * H * float(rate))  # ~0.4 bit/pixel/frame
            self.stream.codec_context.gop_size = 12
        if fragment_every:
            self.stream.codec_context.gop_size = max(1, round(fragment_every * float(rate)))

    def write(self, rgb: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for packet in self.stream.encode(frame):
            self.container.mux(packet)

    def close(self) -> None:
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.container.close()
