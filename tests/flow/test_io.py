"""Flow/image file formats: exact round trips and one-line DataErrors for every bad input."""

import struct
import zlib

import cv2
import numpy as np
import pytest

from miburi.errors import DataError, MiburiError
from miburi.flow import io


def _rng():
    return np.random.default_rng(0)


def _expect_data_error(fn, path, *args):
    with pytest.raises(DataError) as ei:
        fn(path, *args)
    msg = str(ei.value)
    assert str(path) in msg and "\n" not in msg
    return msg


def _no_temp_files(d):
    return [p.name for p in d.iterdir() if ".tmp" in p.name] == []


# ---------------------------------------------------------------- round trips
def test_flo_round_trip_exact(tmp_path):
    flow = (_rng().standard_normal((7, 11, 2)) * 50).astype(np.float32)
    flow[0, 0] = [np.nan, 1e10]
    io.write_flo(tmp_path / "a.flo", flow)
    assert (tmp_path / "a.flo").stat().st_size == 12 + 7 * 11 * 8
    back = io.read_flo(tmp_path / "a.flo")
    assert back.dtype == np.float32 and back.shape == (7, 11, 2)
    np.testing.assert_array_equal(back, flow)  # NaN compares equal here: stored as-is
    assert _no_temp_files(tmp_path)


def test_read_flow_marks_unknown_invalid(tmp_path):
    flow = np.ones((3, 4, 2), np.float32)
    flow[1, 2] = [np.nan, 0]
    flow[2, 3] = [0, 1e9]  # Middlebury's unknown marker
    io.write_flo(tmp_path / "a.flo", flow)
    f, valid = io.read_flow(tmp_path / "a.flo")
    assert valid.dtype == bool and valid.sum() == 10 and not valid[1, 2] and not valid[2, 3]
    assert np.isfinite(f).all() and f[1, 2].tolist() == [0, 0]


def test_kitti_round_trip_exact_on_grid(tmp_path):
    rng = _rng()
    flow = (rng.integers(-512 * 64, 512 * 64, size=(9, 13, 2)) / 64.0).astype(np.float32)
    valid = rng.random((9, 13)) > 0.3
    io.write_kitti_flow(tmp_path / "k.png", flow, valid)
    f, v = io.read_kitti_flow(tmp_path / "k.png")
    assert f.dtype == np.float32 and v.dtype == bool
    np.testing.assert_array_equal(v, valid)
    np.testing.assert_array_equal(f[valid], flow[valid])
    assert (f[~valid] == 0).all()
    f2, v2 = io.read_flow(tmp_path / "k.png")
    np.testing.assert_array_equal(f2, f)
    np.testing.assert_array_equal(v2, v)


def test_kitti_nan_invalid_and_clipping(tmp_path):
    flow = np.array([[[np.nan, 0.0], [600.0, -600.0], [0.01, 0.005]]], np.float32)
    io.write_kitti_flow(tmp_path / "k.png", flow)
    f, v = io.read_kitti_flow(tmp_path / "k.png")
    assert v.tolist() == [[False, True, True]]
    assert f[0, 1].tolist() == [(65535 - 32768) / 64, -512.0]
    assert f[0, 2].tolist() == [1 / 64, 0.0]  # rounded to the 1/64 grid


def test_pfm_round_trip_and_orientation(tmp_path):
    rng = _rng()
    grey = rng.standard_normal((5, 7)).astype(np.float32)
    rgb = rng.standard_normal((5, 7, 3)).astype(np.float32)
    io.write_pfm(tmp_path / "g.pfm", grey)
    io.write_pfm(tmp_path / "c.pfm", rgb)
    np.testing.assert_array_equal(io.read_pfm(tmp_path / "g.pfm"), grey)
    np.testing.assert_array_equal(io.read_pfm(tmp_path / "c.pfm"), rgb)
    raw = (tmp_path / "g.pfm").read_bytes()
    assert raw.startswith(b"Pf\n7 5\n-1.0\n")
    first_stored_row = np.frombuffer(raw[len(b"Pf\n7 5\n-1.0\n"):][:28], "<f4")
    np.testing.assert_array_equal(first_stored_row, grey[-1])  # bottom row first on disk


def test_pfm_flow_two_channels(tmp_path):
    flow = _rng().standard_normal((4, 6, 2)).astype(np.float32)
    io.write_pfm(tmp_path / "f.pfm", flow)
    stored = io.read_pfm(tmp_path / "f.pfm")
    assert stored.shape == (4, 6, 3) and (stored[..., 2] == 0).all()
    f, v = io.read_flow(tmp_path / "f.pfm")
    np.testing.assert_array_equal(f, flow)
    assert v.all()


def test_pfm_big_endian_and_loose_header(tmp_path):
    arr = np.arange(6, dtype=np.float32).reshape(2, 3)
    (tmp_path / "b.pfm").write_bytes(b"Pf\n3  2\r\n1.0\n" + arr[::-1].astype(">f4").tobytes())
    np.testing.assert_array_equal(io.read_pfm(tmp_path / "b.pfm"), arr)


# ---------------------------------------------------------------- images
def test_images(tmp_path):
    rgb = _rng().integers(0, 256, (6, 8, 3), dtype=np.uint8)
    for ext in (".png", ".ppm", ".bmp"):
        io.write_image(tmp_path / f"a{ext}", rgb)
        np.testing.assert_array_equal(io.read_image(tmp_path / f"a{ext}"), rgb)
    io.write_image(tmp_path / "a.jpg", rgb)
    assert io.read_image(tmp_path / "a.jpg").shape == (6, 8, 3)
    grey = rgb[..., 0]
    io.write_image(tmp_path / "g.png", grey)
    np.testing.assert_array_equal(io.read_image(tmp_path / "g.png"), np.dstack([grey] * 3))
    # 16-bit: cv2 writes BGR order, we must return RGB, rounded to 8 bits
    deep = np.zeros((2, 2, 3), np.uint16)
    deep[..., 2] = 65535
    deep[..., 1] = 257 * 100
    cv2.imwrite(str(tmp_path / "d.png"), deep)
    img = io.read_image(tmp_path / "d.png")
    assert img.dtype == np.uint8 and img[0, 0].tolist() == [255, 100, 0]
    assert _no_temp_files(tmp_path)


# ---------------------------------------------------------------- writers validate
@pytest.mark.parametrize("writer, arr", [
    (io.write_flo, np.zeros((4, 5, 3))), (io.write_flo, np.zeros((4, 5))),
    (io.write_kitti_flow, np.zeros((4, 5, 1))), (io.write_pfm, np.zeros((4, 5, 4))),
    (io.write_image, np.zeros((4, 5, 3))), (io.write_image, np.zeros((4, 5, 2), np.uint8)),
])
def test_writers_reject_bad_shapes(tmp_path, writer, arr):
    with pytest.raises(ValueError, match=r"\(4, 5"):
        writer(tmp_path / "x.png", arr)
    assert list(tmp_path.iterdir()) == []


def test_write_image_unknown_extension(tmp_path):
    with pytest.raises(MiburiError, match="xyz"):
        io.write_image(tmp_path / "a.xyz", np.zeros((2, 2, 3), np.uint8))
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- bad inputs
READERS = [io.read_flo, io.read_kitti_flow, io.read_pfm, io.read_flow, io.read_image]


@pytest.mark.parametrize("reader", READERS)
def test_missing_empty_and_directory(tmp_path, reader):
    ext = {io.read_flo: ".flo", io.read_pfm: ".pfm"}.get(reader, ".png")
    _expect_data_error(reader, tmp_path / f"missing{ext}")
    (tmp_path / f"empty{ext}").write_bytes(b"")
    _expect_data_error(reader, tmp_path / f"empty{ext}")
    (tmp_path / f"dir{ext}").mkdir()
    _expect_data_error(reader, tmp_path / f"dir{ext}")


def test_flo_bad_files(tmp_path):
    io.write_flo(tmp_path / "ok.flo", np.zeros((4, 5, 2), np.float32))
    good = (tmp_path / "ok.flo").read_bytes()
    cases = {
        "magic": b"HEIP" + good[4:],  # big-endian magic: the real one is b"PIEH"
        "trunc": good[:-3],
        "header": good[:9],
        "extra": good + b"\0",
        "huge": struct.pack("<fii", io.FLO_MAGIC, 1 << 30, 1 << 30) + good[12:],
        "big": struct.pack("<fii", io.FLO_MAGIC, 40000, 3000) + good[12:],  # plausible, too short
        "neg": struct.pack("<fii", io.FLO_MAGIC, -5, 4) + good[12:],
        "zero": struct.pack("<fii", io.FLO_MAGIC, 0, 4),
    }
    for name, data in cases.items():
        (tmp_path / f"{name}.flo").write_bytes(data)
        _expect_data_error(io.read_flo, tmp_path / f"{name}.flo")
    assert "magic" in _expect_data_error(io.read_flo, tmp_path / "magic.flo")
    assert "absurd" in _expect_data_error(io.read_flo, tmp_path / "huge.flo")


def test_pfm_bad_files(tmp_path):
    io.write_pfm(tmp_path / "ok.pfm", np.zeros((4, 5, 3), np.float32))
    good = (tmp_path / "ok.pfm").read_bytes()
    body = good[len(b"PF\n5 4\n-1.0\n"):]
    cases = {
        "magic": b"P6" + good[2:], "trunc": good[:-1], "extra": good + b"\0\0\0\0",
        "huge": b"PF\n100000 100000\n-1.0\n" + body, "neg": b"PF\n-5 4\n-1.0\n" + body,
        "scale0": b"PF\n5 4\n0\n" + body, "scalenan": b"PF\n5 4\nnan\n" + body,
        "dims": b"PF\n5x 4\n-1.0\n" + body, "noheader": b"PF\n5 4", "bytes": b"PF\n\xff\xfe 4\n-1\n",
    }
    for name, data in cases.items():
        (tmp_path / f"{name}.pfm").write_bytes(data)
        _expect_data_error(io.read_pfm, tmp_path / f"{name}.pfm")
    io.write_pfm(tmp_path / "grey.pfm", np.zeros((4, 5), np.float32))
    assert "single-channel" in _expect_data_error(io.read_flow, tmp_path / "grey.pfm")


def _png_with_ihdr(data: bytes, w: int, h: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 2, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    return data[:8] + struct.pack(">I", 13) + chunk + struct.pack(">I", zlib.crc32(chunk)) + data[33:]


def test_kitti_bad_files(tmp_path):
    io.write_kitti_flow(tmp_path / "ok.png", np.zeros((4, 5, 2), np.float32))
    good = (tmp_path / "ok.png").read_bytes()
    cases = {
        "magic": b"\x89PNX" + good[4:], "trunc": good[: len(good) // 2], "header": good[:20],
        "huge": _png_with_ihdr(good, 60000, 60000), "zero": _png_with_ihdr(good, 0, 4),
        "wrongsize": _png_with_ihdr(good, 6, 4),  # plausible header, data does not match
    }
    for name, data in cases.items():
        (tmp_path / f"{name}.png").write_bytes(data)
        _expect_data_error(io.read_kitti_flow, tmp_path / f"{name}.png")
    _expect_data_error(io.read_image, tmp_path / "huge.png")
    io.write_image(tmp_path / "rgb8.png", np.zeros((4, 5, 3), np.uint8))
    assert "16-bit" in _expect_data_error(io.read_kitti_flow, tmp_path / "rgb8.png")


def test_read_flow_and_image_reject_other_files(tmp_path):
    (tmp_path / "a.txt").write_text("hello")
    assert "extension" in _expect_data_error(io.read_flow, tmp_path / "a.txt")
    _expect_data_error(io.read_image, tmp_path / "a.txt")
    (tmp_path / "p.ppm").write_bytes(b"P6\n30000 30000\n255\n\0\0\0")  # absurd and truncated
    _expect_data_error(io.read_image, tmp_path / "p.ppm")
