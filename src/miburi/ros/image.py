"""sensor_msgs/Image -> uint8 RGB by hand, so no cv_bridge (and no OpenCV-ROS ABI) is needed.

Rows may be padded (`step` > width * bytes per pixel), which is why the data is viewed through
`step` and cropped instead of reshaped directly. 16-bit mono is scaled to 8 bits.
"""

from __future__ import annotations

import numpy as np

from miburi.errors import DataError

# encoding -> (channels, dtype)
_LAYOUT = {
    "rgb8": (3, np.uint8), "bgr8": (3, np.uint8), "rgba8": (4, np.uint8), "bgra8": (4, np.uint8),
    "mono8": (1, np.uint8), "8UC1": (1, np.uint8), "8UC3": (3, np.uint8), "mono16": (1, np.uint16),
    "16UC1": (1, np.uint16),
}
ENCODINGS = tuple(_LAYOUT)


def decode_image(encoding: str, height: int, width: int, step: int, data: bytes,
                 is_bigendian: bool = False) -> np.ndarray:
    """(H,W,3) uint8 RGB; DataError naming the problem for unknown encodings or short data."""
    if encoding not in _LAYOUT:
        raise DataError(f"image encoding {encoding!r} not supported; expected one of {', '.join(ENCODINGS)}")
    channels, dtype = _LAYOUT[encoding]
    itemsize = np.dtype(dtype).itemsize
    row = width * channels * itemsize
    if height <= 0 or width <= 0 or step < row or len(data) < step * (height - 1) + row:
        raise DataError(f"{encoding} image {width}x{height}: step {step} / {len(data)} bytes do not fit")
    buf = np.frombuffer(data, np.uint8, count=step * (height - 1) + row)
    if len(buf) < step * height:
        buf = np.concatenate([buf, np.zeros(step * height - len(buf), np.uint8)])
    rows = buf.reshape(height, step)[:, :row]
    if itemsize == 2:
        arr = rows.copy().view(">u2" if is_bigendian else "<u2").reshape(height, width)
        return np.repeat((arr >> 8).astype(np.uint8)[..., None], 3, axis=2)
    arr = rows.reshape(height, width, channels)
    if channels == 1:
        return np.repeat(arr, 3, axis=2)
    if encoding.startswith("bgr"):
        arr = arr[..., 2::-1]
    return np.ascontiguousarray(arr[..., :3])
