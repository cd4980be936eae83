"""`--save F.mp4`: every frame's annotated view, encoded with PyAV at the source's rate.

Rendered in the flow thread, frame by frame, so the video shows exactly what the robot saw
and decided at each moment (the cost is paid only when asked for). The file appears, whole,
when the run ends (written beside it, then renamed).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from miburi.errors import MiburiError

from .view import ViewState, render


class Recorder:
    def __init__(self, path: str | os.PathLike, state: ViewState, *, fps: float | Callable[[], float]) -> None:
        self.path, self.state, self.fps = Path(path), state, fps
        if self.path.suffix.lower() != ".mp4":
            raise MiburiError(f"--save {self.path}: expected an .mp4 file name")
        self.tmp = self.path.with_name(f".{self.path.stem}.tmp{os.getpid()}{self.path.suffix}")
        self.writer = None
        self.frames = 0

    def on_frame(self, frame, flow) -> None:
        from miburi.gesture.synth.video import VideoWriter

        self.state.on_frame(frame, flow)
        image = render(self.state.snapshot())
        if self.writer is None:
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self.writer = VideoWriter(self.tmp, fps=self.fps() if callable(self.fps) else self.fps, size=(image.shape[1], image.shape[0]))
            except OSError as exc:
                raise MiburiError(f"--save {self.path}: cannot write ({exc.strerror or exc})") from None
        self.writer.write(image)
        self.frames += 1

    def close(self) -> None:
        if self.writer is None:
            return
        self.writer.close()
        self.writer = None
        os.replace(self.tmp, self.path)
