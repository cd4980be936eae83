"""Video decoding for every gesture loader: PyAV first, OpenCV when PyAV cannot open a file.

Frames come out as uint8 RGB, optionally resized on the fly, so a 640x480 clip never sits in
memory at full size when TSN wants 340x256. Decoding streams (`iter_frames`) so extraction can
start computing flow before a video is read to the end. A video that stops early is reported
as :class:`TruncatedVideo` *after* its decodable frames were delivered: callers choose whether
partial data is usable, and nothing passes off a cut recording as complete.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from miburi.errors import DataError

Size = tuple[int, int]  # (width, height)


class TruncatedVideo(DataError):
    """A video that ended (or broke) before the frame count its header promised."""

    def __init__(self, path: str | os.PathLike, decoded: int, expected: int, reason: str = ""):
        why = f" ({reason})" if reason else ""
        super().__init__(f"{path}: truncated video, decoded {decoded} of {expected} frames{why}")
        self.path, self.decoded, self.expected = Path(path), decoded, expected
        self.partial: np.ndarray | None = None  # set by read_video: the frames that did decode


@dataclass(frozen=True)
class VideoInfo:
    path: Path
    fps: float
    frames: int  # from the header when `exact`, else estimated from the duration
    width: int
    height: int
    exact: bool
    backend: str  # "pyav" or "opencv"

    @property
    def seconds(self) -> float:
        return self.frames / self.fps if self.fps > 0 else 0.0


def _check_file(path: Path) -> None:
    if not path.is_file():
        raise DataError(f"{path}: no such video file")


def _av_open(path: Path):
    """(container, stream) or raise the PyAV error (callers fall back to OpenCV)."""
    import av

    container = av.open(str(path))
    try:
        if not container.streams.video:
            raise DataError(f"{path}: no video stream")
        # no frame threading: it delays frames and drops them silently at a corrupt packet
        return container, container.streams.video[0]
    except BaseException:
        container.close()
        raise


def _av_info(path: Path, stream, container) -> VideoInfo:
    rate = stream.average_rate or stream.guessed_rate or stream.base_rate
    fps = float(rate) if rate else 0.0
    frames, exact = int(stream.frames or 0), bool(stream.frames)
    if not exact:
        if stream.duration is not None and stream.time_base is not None:
            seconds = float(stream.duration * stream.time_base)
        else:
            seconds = (container.duration or 0) / 1e6
        frames = int(round(seconds * fps))
    return VideoInfo(path, fps, frames, stream.codec_context.width, stream.codec_context.height, exact, "pyav")


def _cv_open(path: Path, av_error: BaseException | None) -> tuple[cv2.VideoCapture, VideoInfo]:
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        why = f"PyAV: {av_error}; " if av_error is not None else ""
        raise DataError(f"{path}: cannot open video ({why}OpenCV: cannot open)")
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    info = VideoInfo(path, float(cap.get(cv2.CAP_PROP_FPS) or 0.0), max(frames, 0),
                     int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                     frames > 0, "opencv")
    return cap, info


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """fps, frame count and size without decoding (header only)."""
    path = Path(path)
    _check_file(path)
    try:
        container, stream = _av_open(path)
    except DataError:
        raise
    except Exception as exc:  # noqa: BLE001 - any PyAV failure means: try OpenCV
        cap, info = _cv_open(path, exc)
        cap.release()
        return info
    try:
        return _av_info(path, stream, container)
    finally:
        container.close()


def resize_frame(frame: np.ndarray, size: Size | None) -> np.ndarray:
    """Resize to (width, height); area averaging when shrinking avoids aliasing in the flow."""
    if size is None or (frame.shape[1], frame.shape[0]) == tuple(size):
        return frame
    w, h = int(size[0]), int(size[1])
    shrink = w * h < frame.shape[0] * frame.shape[1]
    return cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def _short(info: VideoInfo, decoded: int) -> bool:
    """Did decoding stop well short of the header? Estimated counts get a looser margin."""
    if info.frames <= 0:
        return False
    slack = max(2, int(0.02 * info.frames)) if info.exact else max(2, int(0.1 * info.frames))
    return decoded + slack <= info.frames


def iter_frames(
    path: str | os.PathLike, *, size: Size | None = None, max_frames: int | None = None,
    with_times: bool = False,
) -> Iterator[np.ndarray] | Iterator[tuple[float, np.ndarray]]:
    """Yield uint8 (H,W,3) RGB frames (or (seconds, frame) with `with_times`).

    Raises DataError if nothing decodes, TruncatedVideo after the last good frame if the video
    stops early (a decode error or fewer frames than the header says)."""
    path = Path(path)
    _check_file(path)
    limit = None if max_frames is None else max(0, int(max_frames))
    try:
        container, stream = _av_open(path)
    except DataError:
        raise
    except Exception as exc:  # noqa: BLE001
        yield from _iter_cv(path, exc, size, limit, with_times)
        return
    info = _av_info(path, stream, container)
    n, errors = 0, []
    try:
        if limit == 0:
            return
        for frame in _decode_av(container, stream, errors):
            arr = resize_frame(frame.to_ndarray(format="rgb24"), size)
            t = float(frame.time) if frame.time is not None else (n / info.fps if info.fps else 0.0)
            n += 1
            yield (t, arr) if with_times else arr
            if limit is not None and n >= limit:
                return
    finally:
        container.close()
    _finish(path, info, n, errors[0] if errors else "")


def _decode_av(container, stream, errors: list[str]):
    """Decode packet by packet: a corrupt packet is noted and skipped, and the decoder is
    flushed even when demuxing dies at a cut-off end, so every decodable frame comes out."""
    demux = container.demux(stream)
    flushed = False
    while True:
        try:
            packet = next(demux)
        except StopIteration:
            break
        except Exception as exc:  # noqa: BLE001 - PyAV raises many types on corrupt data
            errors.append(f"demux: {exc}")
            break
        flushed = flushed or packet.size == 0
        try:
            frames = packet.decode()
        except Exception as exc:  # noqa: BLE001
            errors.append(f"decode: {exc}")
            continue
        yield from frames
    if not flushed:
        try:
            yield from stream.decode(None)
        except Exception as exc:  # noqa: BLE001
            errors.append(f"flush: {exc}")


def _iter_cv(path: Path, av_error, size, limit, with_times):
    cap, info = _cv_open(path, av_error)
    n = 0
    try:
        while limit is None or n < limit:
            ok, bgr = cap.read()
            if not ok:
                break
            t = n / info.fps if info.fps else 0.0
            arr = resize_frame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), size)
            n += 1
            yield (t, arr) if with_times else arr
    finally:
        cap.release()
    if limit is None or n < limit:
        _finish(path, info, n, "")


def _finish(path: Path, info: VideoInfo, decoded: int, error: str) -> None:
    if decoded == 0 and (error or info.frames > 0):
        raise DataError(f"{path}: no decodable frames" + (f" ({error})" if error else ""))
    # a decode error that cost no frame (a glitch FFmpeg concealed) is not worth refusing a video
    if _short(info, decoded) or (error and (info.frames <= 0 or decoded < info.frames)):
        raise TruncatedVideo(path, decoded, max(info.frames, decoded), error)


def read_video(path: str | os.PathLike, size: Size | None = None, max_frames: int | None = None) -> np.ndarray:
    """The whole clip as uint8 (T,H,W,3) RGB. A truncated file raises TruncatedVideo with the
    decoded frames in `.partial`."""
    frames: list[np.ndarray] = []
    try:
        for f in iter_frames(path, size=size, max_frames=max_frames):
            frames.append(f)
    except TruncatedVideo as exc:
        exc.partial = np.stack(frames) if frames else None
        raise
    if not frames:
        raise DataError(f"{path}: video has no frames")
    return np.stack(frames)
