"""'WxH' frame sizes as every layer reads them from users (flags, module entry points)."""

from __future__ import annotations

from miburi.errors import MiburiError


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (W, H)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise MiburiError(f"size must be WxH, e.g. 512x384, got {text!r}") from None
    if w < 32 or h < 32:
        raise MiburiError(f"size must be at least 32x32, got {text}")
    if w * h > 4096 * 4096:  # refused before a buffer of that size is allocated
        raise MiburiError(f"size {text} is {w * h / 1e6:.0f} megapixels; at most 4096x4096 (16.8 MP)")
    return w, h
