"""What a frame source is made of, apart from the stream that drives it (sources.py): the
frame, the session protocol every source implements (src_*.py), and the error of a device that
is away for now. Its own module so that sources and their implementations import it, not each other."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator, Protocol

import numpy as np

from miburi.errors import MiburiError


@dataclass(frozen=True)
class Frame:
    t: float  # seconds on the source's timeline (file pts, or capture time since the stream began)
    index: int  # running number of delivered frames, across reopens
    image: np.ndarray = field(repr=False)  # uint8 (H,W,3) RGB
    wall: float = 0.0  # time.monotonic() when the frame was captured: what latency is measured from


class Session(Protocol):
    fps: float | None

    def frames(self) -> Iterator[tuple[float | None, np.ndarray | None, float]]: ...

    def close(self) -> None: ...


class SourceUnavailable(MiburiError):
    """A live device that cannot be opened right now (it may come back)."""
