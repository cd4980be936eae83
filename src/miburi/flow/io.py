"""Flow and image file formats: Middlebury .flo, KITTI 16-bit PNG, PFM, ordinary images.

Every reader checks the header against the file size *before* allocating, so a corrupt or
hostile file gives a one-line :class:`DataError` naming it instead of a MemoryError, a hang or
a numpy traceback. Writers go through :func:`atomic_path`, so a killed job never leaves half a
file that a resumed job would trust.

Non-finite values: ``read_flo``/``read_pfm`` return values exactly as stored (NaN included).
``read_flow`` marks NaN/inf and Middlebury's "unknown" marker (|value| >= 1e9) invalid and sets
those pixels to 0, so losses never see NaN; ``read_kitti_flow`` sets invalid pixels to 0 too.
"""

from __future__ import annotations

import os
import struct
import warnings
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from miburi.errors import DataError, MiburiError
from miburi.utils.atomic import atomic_path, atomic_write_bytes

FLO_MAGIC = 202021.25
UNKNOWN_FLOW = 1e9  # Middlebury: components at or above this are "unknown"
MAX_PIXELS = 1 << 27  # ~134 Mpx: anything larger is a corrupt header, not a real frame
_DEFLATE_MAX_RATIO = 1100  # deflate cannot expand data more than ~1032x
_PNG_SIG = b"\x89PNG\r\n\x1a\n"
_WS = b" \t\r\n"


def _fail(path, problem: str) -> DataError:
    return DataError(f"{path}: {problem}")


def _size(path) -> int:
    try:
        st = os.stat(path)
    except OSError as e:
        raise _fail(path, f"cannot open ({e.strerror or e})") from None
    if not os.path.isfile(path):
        raise _fail(path, "not a regular file")
    return st.st_size


def _check_dims(path, w: int, h: int) -> None:
    if w <= 0 or h <= 0 or w * h > MAX_PIXELS:
        raise _fail(path, f"absurd dimensions {w}x{h}")


def _flow_shape(flow, what: str = "flow") -> np.ndarray:
    arr = np.asarray(flow)
    if arr.ndim != 3 or arr.shape[2] != 2 or 0 in arr.shape or not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"{what} must be a numeric (H,W,2) array, got shape {arr.shape} {arr.dtype}")
    return arr.astype(np.float32, copy=False)


# ---------------------------------------------------------------- Middlebury .flo
def read_flo(path) -> np.ndarray:
    """Read a Middlebury .flo file -> float32 (H,W,2), values as stored."""
    size = _size(path)
    with open(path, "rb") as fh:
        head = fh.read(12)
        if len(head) < 12:
            raise _fail(path, f"truncated .flo header ({size} bytes)")
        magic, w, h = struct.unpack("<fii", head)
        if magic != np.float32(FLO_MAGIC):
            raise _fail(path, f"wrong .flo magic {magic!r} (expected {FLO_MAGIC})")
        _check_dims(path, w, h)
        if size != 12 + 8 * w * h:
            raise _fail(path, f"{size} bytes does not match {w}x{h} .flo (expected {12 + 8 * w * h})")
        flow = np.empty((h, w, 2), dtype="<f4")
        if fh.readinto(memoryview(flow.view(np.uint8))) != flow.nbytes:
            raise _fail(path, "truncated .flo data")
    return flow.astype(np.float32, copy=False)


def write_flo(path, flow) -> None:
    """Write float32 (H,W,2) as Middlebury .flo (little endian)."""
    arr = _flow_shape(flow)
    h, w = arr.shape[:2]
    data = struct.pack("<fii", FLO_MAGIC, w, h) + arr.astype("<f4").tobytes()
    atomic_write_bytes(path, data)


# ---------------------------------------------------------------- PNG / KITTI
def _png_header(path, data: bytes) -> tuple[int, int, int, int]:
    """(width, height, bit depth, colour type) from IHDR, bounded by what deflate can expand."""
    if len(data) < 33 or data[:8] != _PNG_SIG or data[12:16] != b"IHDR":
        raise _fail(path, "not a PNG file (bad signature or IHDR)")
    w, h, depth, ctype = struct.unpack(">IIBB", data[16:26])
    _check_dims(path, w, h)
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}.get(ctype, 4)
    if h * (1 + (w * channels * depth + 7) // 8) > _DEFLATE_MAX_RATIO * len(data) + 4096:
        raise _fail(path, f"PNG claims {w}x{h} but is only {len(data)} bytes (truncated or corrupt)")
    return w, h, depth, ctype


def read_kitti_flow(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a KITTI flow PNG -> (flow float32 (H,W,2), valid bool (H,W)); invalid pixels are 0."""
    _size(path)
    data = Path(path).read_bytes()
    w, h, depth, ctype = _png_header(path, data)
    if depth != 16 or ctype != 2:
        raise _fail(path, f"not a KITTI flow PNG (bit depth {depth}, colour type {ctype}; need 16-bit RGB)")
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None or img.dtype != np.uint16 or img.shape != (h, w, 3):
        raise _fail(path, "corrupt PNG data")
    valid = img[..., 0] > 0  # cv2 gives BGR: B = valid, G = v, R = u
    flow = (img[..., 2:0:-1].astype(np.float32) - 32768.0) / 64.0
    flow[~valid] = 0.0
    return flow, valid


def write_kitti_flow(path, flow, valid=None) -> None:
    """Write KITTI flow PNG. Values clip to [-512, 512) like the devkit; exact on the 1/64 grid."""
    arr = _flow_shape(flow)
    ok = np.isfinite(arr).all(axis=2)
    if valid is not None:
        v = np.asarray(valid)
        if v.shape != arr.shape[:2]:
            raise ValueError(f"valid must have shape {arr.shape[:2]}, got {v.shape}")
        ok &= v.astype(bool)
    enc = np.where(ok[..., None], np.nan_to_num(arr) * 64.0 + 32768.0, 32768.0)
    enc = np.clip(np.round(enc), 0, 65535).astype(np.uint16)
    bgr = np.dstack([ok.astype(np.uint16), enc[..., 1], enc[..., 0]])
    success, buf = cv2.imencode(".png", bgr)
    if not success:
        raise ValueError(f"could not encode flow of shape {arr.shape} as PNG")
    atomic_write_bytes(path, buf.tobytes())


# ---------------------------------------------------------------- PFM
def _pfm_tokens(path, head: bytes) -> tuple[list[bytes], int]:
    """Four whitespace-separated header tokens and the data offset (one whitespace after scale)."""
    tokens, pos = [], 0
    for _ in range(4):
        while pos < len(head) and head[pos] in _WS:
            pos += 1
        start = pos
        while pos < len(head) and head[pos] not in _WS:
            pos += 1
        if start == pos or pos >= len(head):
            raise _fail(path, "truncated or malformed PFM header")
        tokens.append(head[start:pos])
    pos += 2 if head[pos:pos + 2] == b"\r\n" else 1
    return tokens, pos


def read_pfm(path) -> np.ndarray:
    """Read PFM -> float32 (H,W) for 'Pf' or (H,W,3) for 'PF', top row first; scale magnitude ignored."""
    size = _size(path)
    with open(path, "rb") as fh:
        head = fh.read(256)
        if head[:2] not in (b"PF", b"Pf") or len(head) < 3 or head[2] not in _WS:
            raise _fail(path, "wrong PFM magic (expected 'PF' or 'Pf')")
        (kind, ws, hs, ss), offset = _pfm_tokens(path, head)
        if not (ws.isdigit() and hs.isdigit() and len(ws) < 12 and len(hs) < 12):
            raise _fail(path, f"bad PFM dimensions {ws!r} {hs!r}")
        w, h = int(ws), int(hs)
        _check_dims(path, w, h)
        try:
            scale = float(ss.decode("ascii"))
        except (UnicodeDecodeError, ValueError):
            raise _fail(path, f"bad PFM scale {ss!r}") from None
        if not np.isfinite(scale) or scale == 0:
            raise _fail(path, f"bad PFM scale {scale}")
        c = 3 if kind == b"PF" else 1
        expected = offset + 4 * w * h * c
        if size != expected:
            raise _fail(path, f"{size} bytes does not match {w}x{h}x{c} PFM (expected {expected})")
        fh.seek(offset)
        arr = np.empty((h, w, c), dtype="<f4" if scale < 0 else ">f4")
        if fh.readinto(memoryview(arr.view(np.uint8))) != arr.nbytes:
            raise _fail(path, "truncated PFM data")
    arr = np.ascontiguousarray(arr[::-1]).astype(np.float32, copy=False)
    return arr[..., 0] if c == 1 else arr


def write_pfm(path, arr) -> None:
    """Write (H,W), (H,W,1), (H,W,2) or (H,W,3) as little-endian PFM; 2 channels get a zero third."""
    a = np.asarray(arr)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim == 3 and a.shape[2] == 2:
        a = np.dstack([a, np.zeros(a.shape[:2], a.dtype)])
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] != 3) or 0 in a.shape \
            or not np.issubdtype(a.dtype, np.number):
        raise ValueError(f"PFM needs a numeric (H,W) or (H,W,1|2|3) array, got shape {np.shape(arr)}")
    kind = b"PF" if a.ndim == 3 else b"Pf"
    header = kind + b"\n%d %d\n-1.0\n" % (a.shape[1], a.shape[0])
    atomic_write_bytes(path, header + np.ascontiguousarray(a[::-1], dtype="<f4").tobytes())


# ---------------------------------------------------------------- dispatch
def read_flow(path) -> tuple[np.ndarray, np.ndarray]:
    """Read any flow file by extension -> (flow float32 (H,W,2), valid bool (H,W)); invalid -> 0."""
    ext = Path(path).suffix.lower()
    if ext == ".png":
        return read_kitti_flow(path)
    if ext == ".flo":
        flow = read_flo(path)
    elif ext == ".pfm":
        flow = read_pfm(path)
        if flow.ndim != 3:
            raise _fail(path, "single-channel PFM is not a flow field")
        flow = np.ascontiguousarray(flow[..., :2])
    else:
        raise _fail(path, f"unknown flow file extension {ext!r} (expected .flo, .png or .pfm)")
    valid = (np.isfinite(flow) & (np.abs(flow) < UNKNOWN_FLOW)).all(axis=2)
    flow[~valid] = 0.0
    return flow, valid


# ---------------------------------------------------------------- images
def read_image(path) -> np.ndarray:
    """Read png/jpg/ppm/bmp/... -> uint8 RGB (H,W,3); grey expanded, alpha dropped, 16-bit rounded."""
    _size(path)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as im:  # header only: size check before any decode
                w, h = im.size
    except Exception as e:  # PIL raises many types for unreadable files
        raise _fail(path, f"not a readable image ({type(e).__name__})") from None
    _check_dims(path, w, h)
    data = Path(path).read_bytes()
    if data[:8] == _PNG_SIG:
        _png_header(path, data)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None or img.shape[:2] not in ((h, w), (w, h)):
        raise _fail(path, "corrupt image data")
    if img.dtype == np.uint16:
        img = ((img.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise _fail(path, f"unsupported pixel type {img.dtype}")
    if img.ndim == 2 or img.shape[2] <= 2:  # grey, or grey + alpha
        grey = img if img.ndim == 2 else img[..., 0]
        return np.repeat(grey[..., None], 3, axis=2)
    code = cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return cv2.cvtColor(img, code)


def write_image(path, arr) -> None:
    """Write uint8 RGB (H,W,3) or grey (H,W); the format follows the extension."""
    a = np.asarray(arr)
    if a.dtype != np.uint8 or not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (1, 3))) or 0 in a.shape:
        raise ValueError(f"image must be uint8 (H,W) or (H,W,3), got shape {a.shape} {a.dtype}")
    bgr = a if a.ndim == 2 or a.shape[2] == 1 else cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2BGR)
    ext = Path(path).suffix.lower() or ".png"
    try:
        ok, buf = cv2.imencode(ext, bgr)
    except cv2.error:
        ok = False
    if not ok:
        raise MiburiError(f"{path}: cannot write an image as {ext!r}")
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.tobytes())
