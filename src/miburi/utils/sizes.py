"""'WxH' frame sizes as every layer reads them from users (flags, module entry points)."""

from __future__ import annotations

from miburi.errors import MiburiError

MAX_PIXELS = 4096 * 4096  # a frame beyond this cannot be a camera's, and its buffers would not fit memory


def parse_size(text: str, *, min_side: int = 32, even: bool = False) -> tuple[int, int]:
    """'WxH' -> (W, H), refused before anything is allocated when too large."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise MiburiError(f"size must be WxH, e.g. 512x384, got {text!r}") from None
    if w < min_side or h < min_side or (even and (w % 2 or h % 2)):
        need = f"{'even sizes of ' if even else ''}at least {min_side}x{min_side}"
        raise MiburiError(f"size must be {need}, got {text}")
    if w * h > MAX_PIXELS:
        raise MiburiError(f"size {text} is {w * h / 1e6:.0f} megapixels; at most 4096x4096 (16.8 MP)")
    return w, h
