"""`--save F.mp4`: every frame's annotated view, encoded with PyAV at the source's rate.

Each frame's view state is captured in the flow thread, so the video shows exactly what the
robot saw and decided at that moment; rendering and H.264 encoding (~15 ms a frame at 640x480)
happen in a writer thread, so recording costs the live pipeline a queue put, not a frame time.
The queue is bounded (a slow disk blocks capture rather than filling memory). The file is a
fragmented MP4 written in place, a fragment a second: a run killed outright (kill -9, power
loss) leaves a playable recording of all but its last second, and nothing hidden beside it.
"""

from __future__ import annotations

import os
import queue
import threading
from pathlib import Path
from typing import Callable

from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_file

from .view import ViewState, render

QUEUE = 256  # frames waiting to be rendered (~1 MB each at 640x480)
FRAGMENT = 1.0  # seconds of video a kill can lose


def check_save(path: str | os.PathLike) -> Path:
    """--save's path, refused before the run starts rather than at its first frame or its end."""
    path = check_out_file(path, "--save")
    if path.suffix.lower() != ".mp4":
        raise MiburiError(f"--save {path}: expected an .mp4 file name")
    return path


class Recorder:
    def __init__(self, path: str | os.PathLike, state: ViewState, *, fps: float | Callable[[], float]) -> None:
        self.path, self.state, self.fps = check_save(path), state, fps
        self.writer = None
        self.frames = 0
        self.error: BaseException | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE)
        self._thread = threading.Thread(target=self._work, name="miburi-recorder", daemon=True)
        self._thread.start()

    def on_frame(self, frame, flow) -> None:
        if self.error is not None:
            raise self.error
        self.state.on_frame(frame, flow)
        self._queue.put(self.state.snapshot())

    def _work(self) -> None:
        while True:
            snap = self._queue.get()
            if snap is None:
                return
            if self.error is None:
                try:
                    self._write(render(snap))
                except BaseException as exc:  # noqa: BLE001 - re-raised in the flow thread
                    self.error = exc

    def _write(self, image) -> None:
        from miburi.gesture.synth.video import VideoWriter

        if self.writer is None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self.writer = VideoWriter(self.path, fps=self.fps() if callable(self.fps) else self.fps,
                                          size=(image.shape[1], image.shape[0]), fragment_every=FRAGMENT)
            except OSError as exc:
                raise MiburiError(f"--save {self.path}: cannot write ({exc.strerror or exc})") from None
        self.writer.write(image)
        self.frames += 1

    def close(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        if self.error is not None:
            if self.writer is not None:
                self.writer.container.close()  # what was written stays playable
                self.writer = None
            err, self.error = self.error, None
            raise err if isinstance(err, MiburiError) else MiburiError(f"--save {self.path}: {err}")
        if self.writer is None:
            return
        self.writer.close()
        self.writer = None
