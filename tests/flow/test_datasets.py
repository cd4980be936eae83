"""Loaders read tiny fixtures written in each data set's published layout."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from miburi.errors import DataError, MiburiError
from miburi.flow.data import FlowConcat, FlowPairs, FlyingChairs, Kitti2015, Sintel, motion_boundary_mask, parse_dataset_spec
from miburi.flow.io import write_flo, write_image, write_kitti_flow

H, W = 8, 12
RNG = np.random.default_rng(0)


def _img() -> np.ndarray:
    return RNG.integers(0, 256, (H, W, 3), dtype=np.uint8)


def _flow() -> np.ndarray:
    return (np.round(RNG.normal(0, 3, (H, W, 2)) * 64) / 64).astype(np.float32)  # KITTI-exact


def _mask(frac: float = 0.3) -> np.ndarray:
    return RNG.random((H, W)) < frac


def _png_mask(path: Path, mask: np.ndarray) -> None:
    write_image(path, (mask * 255).astype(np.uint8))


def make_chairs(root: Path, labels=(1, 2, 1), *, flat: bool = False) -> dict:
    data = root if flat else root / "data"
    truth = {}
    for k in range(1, len(labels) + 1):
        stem = f"{k:05d}"
        i1, i2, f = _img(), _img(), _flow()
        write_image(data / f"{stem}_img1.ppm", i1)
        write_image(data / f"{stem}_img2.ppm", i2)
        write_flo(data / f"{stem}_flow.flo", f)
        truth[stem] = (i1, i2, f)
    (root / "FlyingChairs_train_val.txt").write_text("".join(f"{v}\n" for v in labels))
    return truth


def make_sintel(root: Path, scene: str = "alley_1", frames: int = 3) -> dict:
    t = root / "training"
    truth = {}
    for n in range(1, frames + 1):
        for p in ("clean", "final"):
            write_image(t / p / scene / f"frame_{n:04d}.png", _img())
    for n in range(1, frames):
        stem = f"frame_{n:04d}"
        f, occ, inv = _flow(), _mask(), _mask(0.2)
        write_flo(t / "flow" / scene / f"{stem}.flo", f)
        _png_mask(t / "occlusions" / scene / f"{stem}.png", occ)
        _png_mask(t / "invalid" / scene / f"{stem}.png", inv)
        truth[f"{scene}/{stem}"] = (f, occ, inv)
    return truth


def make_kitti(root: Path, n: int = 2) -> dict:
    t = root / "training"
    truth = {}
    for k in range(n):
        stem = f"{k:06d}"
        write_image(t / "image_2" / f"{stem}_10.png", _img())
        write_image(t / "image_2" / f"{stem}_11.png", _img())
        f, valid_occ = _flow(), _mask(0.8)
        valid_noc = valid_occ & _mask(0.7)
        write_kitti_flow(t / "flow_occ" / f"{stem}_10.png", f, valid_occ)
        write_kitti_flow(t / "flow_noc" / f"{stem}_10.png", f, valid_noc)
        truth[stem] = (f, valid_occ, valid_noc)
    return truth


def make_pairs(root: Path) -> dict:
    truth = {}
    for name, flow_name, with_mask in (("a", "flow.flo", True), ("b", "flow.png", False)):
        f, valid = _flow(), _mask(0.9) if flow_name == "flow.png" else np.ones((H, W), bool)
        write_image(root / name / "frame1.jpg" if name == "b" else root / name / "frame1.png", _img())
        write_image(root / name / "frame2.jpg" if name == "b" else root / name / "frame2.png", _img())
        if flow_name == "flow.flo":
            write_flo(root / name / flow_name, f)
        else:
            write_kitti_flow(root / name / flow_name, f, valid)
        mask = _mask()
        if with_mask:
            _png_mask(root / name / "mask.png", mask)
        truth[name] = (f, valid, mask if with_mask else None)
    (root / "notes").mkdir()  # a folder without frame1.* is not a sample
    return truth


def _check_sample(sample, flow: np.ndarray, valid: np.ndarray | None = None) -> None:
    img1, img2, f, v = sample
    assert img1.dtype == img2.dtype == f.dtype == v.dtype == torch.float32
    assert img1.shape == img2.shape == (3, H, W) and f.shape == (2, H, W) and v.shape == (H, W)
    assert 0.0 <= float(img1.min()) and float(img1.max()) <= 1.0
    valid = np.ones((H, W), bool) if valid is None else valid
    np.testing.assert_array_equal(v.numpy(), valid.astype(np.float32))
    np.testing.assert_allclose(f.numpy().transpose(1, 2, 0)[valid], flow[valid], atol=1e-6)


def test_chairs_split_and_values(tmp_path):
    truth = make_chairs(tmp_path)
    train, test = FlyingChairs(tmp_path, split="train"), FlyingChairs(tmp_path)
    assert train.names == ["00001", "00003"] and test.names == ["00002"]
    i1, _, f = truth["00002"]
    _check_sample(test[0], f)
    np.testing.assert_array_equal((test[0][0].numpy() * 255).round().astype(np.uint8), i1.transpose(2, 0, 1))
    assert set(test.masks(0)) == {"boundary"}


def test_chairs_flat_layout_and_all(tmp_path):
    make_chairs(tmp_path, labels=(2, 1), flat=True)
    assert FlyingChairs(tmp_path).names == ["00001"]
    (tmp_path / "FlyingChairs_train_val.txt").unlink()
    assert FlyingChairs(tmp_path, split="all").names == ["00001", "00002"]
    with pytest.raises(MiburiError, match="FlyingChairs_train_val.txt"):
        FlyingChairs(tmp_path, split="train")


def test_chairs_bad_split_file_names_it(tmp_path):
    make_chairs(tmp_path, labels=(1, 2))
    (tmp_path / "FlyingChairs_train_val.txt").write_text("1\n2\n1\n")
    with pytest.raises(DataError, match=r"FlyingChairs_train_val.txt: 3 lines but 2 pairs"):
        FlyingChairs(tmp_path)


def test_sintel_occlusion_and_invalid_masks(tmp_path):
    truth = make_sintel(tmp_path)
    ds = Sintel(tmp_path, pass_name="final")
    assert ds.names == ["alley_1/frame_0001", "alley_1/frame_0002"]
    for i, name in enumerate(ds.names):
        f, occ, inv = truth[name]
        _check_sample(ds[i], f)  # every pixel counts, as in the published Sintel-training EPE
        masks = ds.masks(i)
        assert set(masks) == {"occ", "invalid", "boundary"}
        np.testing.assert_array_equal(masks["occ"], occ)
        np.testing.assert_array_equal(masks["invalid"], inv)
        np.testing.assert_array_equal(masks["boundary"], motion_boundary_mask(f))
    assert Sintel(tmp_path / "training").names == ds.names  # ROOT may be training/


def test_kitti_valid_and_occ(tmp_path):
    truth = make_kitti(tmp_path)
    for root in (tmp_path, tmp_path / "training"):
        ds = Kitti2015(root)
        assert ds.names == ["000000", "000001"]
        f, vocc, vnoc = truth["000001"]
        _check_sample(ds[1], f, vocc)
        np.testing.assert_array_equal(ds.masks(1)["occ"], vocc & ~vnoc)


def test_pairs_layout(tmp_path):
    truth = make_pairs(tmp_path)
    ds = FlowPairs(tmp_path)
    assert ds.names == ["a", "b"]
    for i, name in enumerate(ds.names):
        f, valid, mask = truth[name]
        _check_sample(ds[i], f, valid)
        masks = ds.masks(i)
        assert ("person" in masks) == (mask is not None)
        if mask is not None:
            np.testing.assert_array_equal(masks["person"], mask)


def test_spec_strings_and_sums(tmp_path):
    make_chairs(tmp_path / "ch")
    make_sintel(tmp_path / "si")
    make_kitti(tmp_path / "ki")
    make_pairs(tmp_path / "pa")
    assert parse_dataset_spec(f"chairs:{tmp_path}/ch").names == ["00002"]
    assert len(parse_dataset_spec(f"chairs:{tmp_path}/ch:train")) == 2
    ds = parse_dataset_spec(f"chairs:{tmp_path}/ch:train + sintel:{tmp_path}/si:clean"
                            f"+kitti:{tmp_path}/ki+pairs:{tmp_path}/pa")
    assert isinstance(ds, FlowConcat) and len(ds) == 2 + 2 + 2 + 2
    assert ds.names == ["00001", "00003", "alley_1/frame_0001", "alley_1/frame_0002",
                        "000000", "000001", "a", "b"]
    assert "occ" in ds.masks(2) and "occ" in ds.masks(5) and "person" in ds.masks(6)
    assert ds[7][2].shape == (2, H, W)
    for bad, needle in (("sintel:X", "clean"), ("chairs:X:val", "'val'"), ("nope:X", "KIND:ROOT"),
                        (f"chairs:{tmp_path}/ch+", "empty term")):
        with pytest.raises(MiburiError, match=needle):
            parse_dataset_spec(bad)


@pytest.mark.parametrize("spec,expected", [
    ("chairs:{r}", "{r}/data/00001_img1.ppm"),
    ("sintel:{r}:clean", "{r}/training/flow"),
    ("kitti:{r}", "{r}/training/image_2"),
    ("pairs:{r}/missing", "{r}/missing"),
])
def test_wrong_root_names_expected_path(tmp_path, spec, expected):
    with pytest.raises(MiburiError) as err:
        parse_dataset_spec(spec.format(r=tmp_path))
    assert expected.format(r=tmp_path) in str(err.value)


def test_missing_partner_file_named(tmp_path):
    make_sintel(tmp_path, frames=2)
    (tmp_path / "training" / "clean" / "alley_1" / "frame_0002.png").unlink()
    with pytest.raises(MiburiError, match=r"clean/alley_1/frame_0002.png: expected image is missing"):
        Sintel(tmp_path)


def test_corrupt_flo_names_file(tmp_path):
    make_chairs(tmp_path)
    bad = tmp_path / "data" / "00002_flow.flo"
    bad.write_bytes(bad.read_bytes()[:40])
    ds = FlyingChairs(tmp_path)
    with pytest.raises(DataError, match=str(bad)):
        ds[0]


def test_motion_boundary_mask():
    flow = np.zeros((10, 10, 2), np.float32)
    flow[:, 5:, 0] = 3.0  # a vertical motion edge between columns 4 and 5
    m = motion_boundary_mask(flow, threshold=1.0, radius=1)
    assert m[:, 3:7].all() and not m[:, :3].any() and not m[:, 7:].any()
    assert not motion_boundary_mask(flow, threshold=5.0).any()
    valid = np.ones((10, 10), bool)
    valid[:, 5] = False  # no ground truth next to the edge: nothing to call a boundary
    flow[:, 5, 0] = 0.0
    assert not motion_boundary_mask(flow, valid=valid, radius=0)[:, 4].any()
