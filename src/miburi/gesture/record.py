"""Recording gestures into the MIBURI layout, from a camera or by cutting a video or a ROS bag.

A robot lab grows its own MIBURI-style set one take at a time, so each take is filed under the
next free repetition of its (gesture, user), encoded with PyAV (H.264, or MPEG-4 where the
build lacks x264) into a temporary file that replaces nothing until complete, and
annotations.csv (plus the TSN lists derived from it) is rewritten atomically through layout.py.
The cut is the gesture: its annotation spans frame 1 to the last frame.
"""

from __future__ import annotations

import os
import re
import sys
import threading
import time
from fractions import Fraction
from pathlib import Path
from typing import Callable, Iterable

import cv2
import numpy as np

from miburi.errors import DataError, MiburiError
from miburi.gesture.data.video import iter_frames, probe_video
from miburi.gesture.layout import (
    ANNOTATIONS,
    VIDEO_EXTS,
    Annotation,
    ClipId,
    check_gesture,
    listed_classes,
    read_annotations,
    scan_videos,
    video_path,
    write_annotations,
    write_tsn_lists,
)
from miburi.utils.atomic import atomic_path

CODECS = (("libx264", {"crf": "18", "preset": "veryfast"}), ("mpeg4", {"qscale": "2"}))


def _existing(root: Path, gesture: str, user: int) -> list[Path]:
    d = root / "videos" / gesture
    pat = re.compile(rf"^u0*{int(user)}_r(\d+)$")
    return [p for p in d.glob("u*_r*") if p.suffix.lower() in VIDEO_EXTS and pat.match(p.stem)] if d.is_dir() else []


def next_repetition(root: str | os.PathLike, gesture: str, user: int) -> int:
    """One past the highest repetition on disk or in annotations.csv for this gesture and user."""
    root = Path(root)
    check_gesture(gesture)
    reps = [int(re.search(r"_r(\d+)$", p.stem).group(1)) for p in _existing(root, gesture, user)]
    if (root / ANNOTATIONS).is_file():
        reps += [a.repetition for a in read_annotations(root) if a.gesture == gesture and a.user == int(user)]
    return max(reps, default=0) + 1


def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, *, fps: float) -> tuple[int, int, int, str]:
    """Encode uint8 RGB frames to an mp4 (atomically); returns (frames, width, height, codec).
    Odd sizes lose their last row/column, which yuv420p cannot hold."""
    import av

    rate = Fraction(fps).limit_denominator(1001)
    n, w, h, used = 0, 0, 0, ""
    with atomic_path(path) as tmp:
        with av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"}) as out:
            stream = None
            for frame in frames:
                if stream is None:
                    h, w = frame.shape[0] // 2 * 2, frame.shape[1] // 2 * 2
                    if w < 2 or h < 2:
                        raise DataError(f"{path}: frames of {frame.shape[1]}x{frame.shape[0]} are too small")
                    stream, used = _add_stream(out, rate, w, h)
                img = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame[:h, :w]), format="rgb24")
                out.mux(stream.encode(img))
                n += 1
            if stream is None:
                raise DataError(f"{path}: no frames to write")
            out.mux(stream.encode(None))
    return n, w, h, used


def _add_stream(container, rate: Fraction, w: int, h: int):
    errors = []
    for codec, opts in CODECS:
        try:
            stream = container.add_stream(codec, rate=rate, options=dict(opts))
        except Exception as exc:  # noqa: BLE001 - codec missing from this FFmpeg build
            errors.append(f"{codec}: {exc}")
            continue
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        return stream, codec
    raise MiburiError(f"no video encoder available ({'; '.join(errors)})")


def _rows_without_csv(root: Path) -> list[Annotation]:
    """Annotations for clips already on disk when a root has no annotations.csv yet."""
    if not (root / "videos").is_dir():
        return []
    rows = []
    for clip, path in scan_videos(root):
        info = probe_video(path)
        rows.append(Annotation(path.relative_to(root).as_posix(), clip.gesture, clip.user, clip.rep, info.frames,
                               info.fps, info.width, info.height, 1, info.frames))
    return rows


def file_take(frames: Iterable[np.ndarray], *, root: str | os.PathLike, gesture: str, user: int, fps: float,
              rep: int | None = None) -> Annotation:
    """Encode a take as the next (or the given) repetition and record it in annotations.csv."""
    root = Path(root)
    check_gesture(gesture)
    if int(user) < 0:
        raise MiburiError(f"user must be >= 0, got {user}")
    if not fps > 0:
        raise MiburiError(f"frame rate must be > 0, got {fps}")
    rows = read_annotations(root) if (root / ANNOTATIONS).is_file() else _rows_without_csv(root)
    rep = next_repetition(root, gesture, user) if rep is None else int(rep)
    if rep < 1:
        raise MiburiError(f"repetition must be >= 1, got {rep}")
    clip = ClipId(gesture, int(user), rep)
    target = video_path(root, clip, ".mp4")
    n, w, h, _ = write_video(frames, target, fps=fps)
    for other in _existing(root, gesture, user):  # a re-take replaces every file of that clip
        if other.stem == clip.stem and other != target:
            other.unlink()
    ann = Annotation(target.relative_to(root).as_posix(), gesture, int(user), rep, n, float(fps), w, h, 1, n)
    rows = [r for r in rows if r.clip != clip] + [ann]
    write_annotations(root, rows)
    write_tsn_lists(root, rows, listed=listed_classes(root))  # a new class goes last: indices stay
    return ann


def _check_cut(start: float | None, end: float | None) -> None:
    if start is not None and start < 0:
        raise MiburiError(f"--start must be >= 0, got {start}")
    if end is not None and end <= (start or 0.0):
        raise MiburiError(f"--end ({end}) must be after --start ({start or 0})")


def _cut(timed, start: float | None, end: float | None):
    """The (t, frame) of `timed` (times from its first frame, in order) with start <= t < end."""
    for t, frame in timed:
        if end is not None and t >= end - 1e-6:
            return
        if start is None or t >= start - 1e-6:
            yield t, frame


def cut_frames(src: str | os.PathLike, *, start: float | None = None, end: float | None = None):
    """Frames of `src` with start <= t < end seconds (times from the first frame)."""
    _check_cut(start, end)
    it = iter_frames(src, with_times=True)
    try:
        yield from (frame for _, frame in _cut(_from_first(it), start, end))
    finally:
        it.close()


def _from_first(timed):
    """(t, frame) with t counted from the first frame."""
    first = None
    for t, frame in timed:
        first = t if first is None else first
        yield t - first, frame


def record_from_file(src: str | os.PathLike, *, root: str | os.PathLike, gesture: str, user: int,
                     start: float | None = None, end: float | None = None, rep: int | None = None,
                     fps: float | None = None) -> Annotation:
    info = probe_video(src)
    rate = fps or info.fps
    if not rate > 0:
        raise DataError(f"{src}: frame rate unknown; pass --fps")
    frames = list(cut_frames(src, start=start, end=end))
    if len(frames) < 2:
        raise MiburiError(f"{src}: {len(frames)} frame(s) in [{start or 0}, {end if end is not None else 'end'}] s; "
                          "a gesture clip needs at least 2")
    return file_take(frames, root=root, gesture=gesture, user=user, fps=rate, rep=rep)


def record_from_bag(spec: str, *, root: str | os.PathLike, gesture: str, user: int, start: float | None = None,
                    end: float | None = None, rep: int | None = None, fps: float | None = None) -> Annotation:
    """Cut [start, end) s of a bag's image topic (`FILE[:TOPIC]`, times from its first image)
    into the layout; the frame rate is the cut's own (from the message times) unless `fps`."""
    from miburi.ros.bag import BagImages, parse_bag_spec

    _check_cut(start, end)
    path, topic = parse_bag_spec(spec)
    bag = BagImages(path, topic)
    times, frames = [], []
    try:
        for t, image in _cut(bag.frames(), start, end):  # bag times count from the first image already
            if image is None:
                continue
            if frames and image.shape != frames[0].shape:
                raise DataError(f"{path}: {bag.topic} changes image size at {t:.3f} s "
                                f"({frames[0].shape[1]}x{frames[0].shape[0]} -> {image.shape[1]}x{image.shape[0]})")
            times.append(t)
            frames.append(image)
    finally:
        bag.close()
    if len(frames) < 2:
        raise MiburiError(f"{path}: {len(frames)} image(s) of {bag.topic} in [{start or 0}, "
                          f"{end if end is not None else 'end'}] s; a gesture clip needs at least 2")
    rate = fps or ((len(times) - 1) / (times[-1] - times[0]) if times[-1] > times[0] else None)
    if not rate:
        raise DataError(f"{path}: the images of {bag.topic} share one time stamp; pass --fps")
    return file_take(frames, root=root, gesture=gesture, user=user, fps=rate, rep=rep)


def capture_camera(
    source: int | str, *, seconds: float, countdown: int = 3, fps: float | None = None,
    interactive: bool | None = None, say: Callable[[str], None] = print,
) -> tuple[list[np.ndarray], float]:
    """Frames from a camera (any OpenCV source) for `seconds` after a countdown; with a TTY, Enter
    starts and stops the take. Returns (RGB frames, frame rate)."""
    cap = cv2.VideoCapture(source)
    if not cap.isOpened():
        raise MiburiError(f"camera {source}: cannot open")
    interactive = sys.stdin.isatty() if interactive is None else interactive
    stop = threading.Event()
    try:
        if interactive:
            say("press Enter to start")
            sys.stdin.readline()
            threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
        for i in range(int(countdown), 0, -1):
            say(f"{i}...")
            time.sleep(1.0)
        say(f"recording {seconds:g} s" + (" (Enter stops)" if interactive else ""))
        frames: list[np.ndarray] = []
        t0 = time.monotonic()
        while not stop.is_set() and time.monotonic() - t0 < seconds:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        elapsed = time.monotonic() - t0
        nominal = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    finally:
        cap.release()
    say(f"captured {len(frames)} frames in {elapsed:.2f} s")
    measured = len(frames) / elapsed if elapsed >= 1.0 else 0.0
    # cameras often report a nominal rate they do not deliver; trust it only when plausible
    plausible = nominal > 0 and (measured == 0 or 0.67 < measured / nominal < 1.5)
    return frames, float(fps or (nominal if plausible else measured) or 30.0)
