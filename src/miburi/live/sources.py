"""Frame sources for the live pipeline: video files, cameras / stream URLs, image folders, ROS.

Every source is reduced to an *opener*: a callable returning a session whose ``frames()``
yields ``(t, image, decode_s)`` — `t` the source's timestamp (None: use the capture time),
`image` uint8 RGB (None for a corrupt frame, which is counted and skipped). `FrameStream`
turns an opener into an iterator of :class:`Frame` with the guarantees a robot needs:

* the device is read in its own thread, so a slow consumer never blocks capture (bounded
  queue, oldest frame dropped and counted) and a blocked device never blocks the consumer;
* a live source that stalls (no frame within `timeout`), ends or fails to open is reopened with
  exponential back-off, forever or up to `max_reopens`; it never hangs;
* `realtime` paces a file at its own timestamps, so a recording behaves like a camera.
"""

from __future__ import annotations

import re
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

from miburi.errors import MiburiError

from .dropqueue import Closed, DropQueue
from .session import Frame, Session, SourceUnavailable
from .stats import Stats


@dataclass
class _End:
    generation: int
    error: BaseException | None


class FrameStream:
    """Iterate frames from `opener` with stall detection, reopening and drop-oldest hand-over."""

    def __init__(
        self, opener: Callable[[], Session], *, name: str, live: bool, drop: bool | None = None,
        pace: bool = False, timeout: float = 2.0, open_timeout: float | None = None,
        backoff: tuple[float, float] = (0.25, 5.0),
        max_reopens: int | None = None, queue: int = 4, stats: Stats | None = None,
    ) -> None:
        self.opener, self.name, self.live, self.pace = opener, name, live, pace
        self.timeout, self.backoff, self.max_reopens = timeout, backoff, max_reopens
        # a device (or a ROS subscriber process) may take longer to deliver its first frame
        self.open_timeout = max(timeout, 5.0) if open_timeout is None else open_timeout
        self.stats = stats or Stats()
        self._q: DropQueue = DropQueue(queue, drop_oldest=live or pace if drop is None else drop)
        self._stop = threading.Event()
        self._generation = 0
        self._session_stop: threading.Event | None = None
        self._session: Session | None = None
        self._reasons: set[str] = set()
        self.fps: float | None = None
        self.reopens = 0
        self.last_error: str = ""

    # -- reader side ------------------------------------------------------------------------
    def _start(self) -> None:
        self._generation += 1
        if self._session_stop is not None:
            self._session_stop.set()  # an abandoned reader stops at its next frame
        self._interrupt()
        stop = self._session_stop = threading.Event()
        threading.Thread(target=self._read, args=(self._generation, stop), daemon=True,
                         name=f"source-{self._generation}").start()

    def _read(self, generation: int, stop: threading.Event) -> None:
        error: BaseException | None = None
        session = None
        try:
            session = self.opener()
            if generation == self._generation:
                self._session = session
            self.fps = session.fps or self.fps
            t_start, first_t = time.monotonic(), None
            for t, image, decode_s in session.frames():
                if stop.is_set() or self._stop.is_set():
                    return
                if image is None:
                    self.stats.count("corrupt_frames")
                    reason = getattr(session, "last_corrupt", None)
                    if reason and reason not in self._reasons:
                        self._reasons.add(reason)
                        self.stats.event(f"{self.name}: corrupt frame skipped: {reason}")
                    continue
                if self.pace and t is not None:
                    first_t = t if first_t is None else first_t
                    delay = t_start + (t - first_t) - time.monotonic()
                    if delay > 0 and stop.wait(delay):
                        return
                wall = time.monotonic()
                self.stats.add_time("decode", decode_s)
                if not self._q.put((generation, t, image, wall)):
                    return
        except BaseException as exc:  # noqa: BLE001 - reported to the consumer, which decides
            error = exc
        finally:
            if session is not None:
                try:
                    session.close()  # closed by the thread that used it: cv2/PyAV are not thread-safe
                except Exception:  # noqa: BLE001
                    pass
        if not stop.is_set():
            self._q.put(_End(generation, error))

    # -- consumer side ----------------------------------------------------------------------
    def __iter__(self) -> Iterator[Frame]:
        index, t0, failures = 0, None, 0
        self._start()
        fresh = True  # no frame yet from the current session
        try:
            while not self._stop.is_set():
                wait = self.open_timeout if fresh else self.timeout
                try:
                    item = self._q.get(timeout=wait if self.live else max(wait, 30.0))
                except Closed:
                    return
                self.stats.set_count("dropped_capture", self._q.dropped)
                if item is None:  # stalled
                    why = f"no frame for {wait:g}s"
                    if not self.live:
                        raise MiburiError(f"{self.name}: source stalled ({why})")
                    failures = self._reopen(why, failures)
                    fresh = True
                    continue
                if isinstance(item, _End):
                    if item.generation != self._generation:
                        continue
                    if not self.live:
                        self._finish(item.error)
                        return
                    why = ("ended" if item.error is None else _describe(item.error)
                           if isinstance(item.error, SourceUnavailable) else f"ended ({_describe(item.error)})")
                    failures = self._reopen(why, failures)
                    fresh = True
                    continue
                generation, t, image, wall = item
                if generation != self._generation:
                    continue
                failures, fresh = 0, False
                if t is None:
                    t0 = wall if t0 is None else t0
                    t = wall - t0
                yield Frame(t=float(t), index=index, image=image, wall=wall)
                index += 1
        finally:
            self.close()

    def _reopen(self, why: str, failures: int) -> int:
        self.last_error = why
        if self.max_reopens is not None and self.reopens >= self.max_reopens:
            raise MiburiError(f"{self.name}: source {why}; gave up after {self.reopens} reopen attempts")
        delay = min(self.backoff[1], self.backoff[0] * (2 ** failures))
        self.stats.event(f"{self.name}: {why}; reopening in {delay:.2f}s")
        self.stats.count("source_reopens")
        self.reopens += 1
        if self._stop.wait(delay):
            return failures + 1
        self._start()
        return failures + 1

    def _finish(self, error: BaseException | None) -> None:
        if error is None:
            return
        from miburi.gesture.data.video import TruncatedVideo

        if isinstance(error, TruncatedVideo):  # the good frames were delivered: report, don't fail
            self.stats.count("truncated")
            self.stats.event(str(error))
            return
        if isinstance(error, MiburiError):
            raise error
        raise MiburiError(f"{self.name}: {_describe(error)}") from error

    def _interrupt(self) -> None:
        """Unblock a reader stuck in its device, where the session allows it from another thread."""
        session, self._session = self._session, None
        interrupt = getattr(session, "interrupt", None)
        if interrupt is not None:
            try:
                interrupt()
            except Exception:  # noqa: BLE001
                pass

    def close(self) -> None:
        self._stop.set()
        if self._session_stop is not None:
            self._session_stop.set()
        self._interrupt()
        self._q.close()


def _describe(error: BaseException) -> str:
    return str(error) or type(error).__name__


def open_source(
    spec: str, *, realtime: bool = False, timeout: float = 2.0, open_timeout: float | None = None, fps: float = 30.0,
    max_reopens: int | None = None, queue: int = 4, stats: Stats | None = None,
) -> FrameStream:
    """`camera:N`, `/dev/videoN`, `rtsp://`/`http(s)://` URLs, `ros:/topic`, `bag:FILE[:TOPIC]`
    (a ROS 1 or 2 bag), a folder of images or a video file. Live sources reopen on stalls; files
    and bags end at their last frame."""
    from . import src_camera, src_file

    kw = dict(timeout=timeout, open_timeout=open_timeout, max_reopens=max_reopens, queue=queue, stats=stats)
    if spec.startswith("bag:"):
        from miburi.ros.bag import parse_bag_spec

        from .src_bag import BagSession

        path, topic = parse_bag_spec(spec[4:])
        first = [BagSession(path, topic)]  # a foreign or damaged bag, or no image topic: the error now, not in a thread
        return FrameStream(lambda: first.pop() if first else BagSession(path, topic), name=spec, live=False,
                           pace=realtime, **kw)
    if spec.startswith("ros:"):
        from .src_ros import RosImageSession

        topic = spec[4:]
        if not re.fullmatch(r"/[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*", topic):
            raise MiburiError(f"source {spec!r}: not a ROS topic name (like ros:/camera/image_raw)")
        return FrameStream(lambda: RosImageSession(topic, timeout=timeout), name=spec, live=True, **kw)
    if spec.startswith("camera:") or spec.startswith("/dev/video") or "://" in spec:
        target = src_camera.parse_camera(spec)
        return FrameStream(lambda: src_camera.CameraSession(target, timeout=timeout), name=spec, live=True, **kw)
    path = Path(spec)
    if path.is_dir():
        return FrameStream(lambda: src_file.ImageFolderSession(path, fps=fps), name=spec, live=False,
                           pace=realtime, **kw)
    if path.is_file():
        src_file.check_video(path)
        return FrameStream(lambda: src_file.VideoFileSession(path), name=spec, live=False, pace=realtime, **kw)
    raise MiburiError(f"source {spec!r}: no such file or folder, and not camera:N, /dev/videoN, a URL, ros:/topic "
                      "or bag:FILE")
