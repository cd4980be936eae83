"""The Chairs generator: exact ground truth, reproducible bytes, resumable writes, the CLI."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.flow.data import FlyingChairs, parse_dataset_spec
from miburi.flow.data.synth_chairs import generate_chairs, pair_done, pair_paths, split_labels
from miburi.flow.data.synth_render import pair_rng, render_pair
from miburi.flow.warp import backward_warp


def _single_layer_support(layers1: np.ndarray, layers2: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """Non-occluded pixels whose whole interpolation support lies in one layer: the 3x3 around
    x in frame 1 and the 2x2 bilinear neighbours of x + flow in frame 2 all carry x's layer."""
    h, w = layers1.shape
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    x0, y0 = np.floor(x + flow[..., 0]).astype(int), np.floor(y + flow[..., 1]).astype(int)
    ok = (x0 >= 0) & (y0 >= 0) & (x0 + 1 < w) & (y0 + 1 < h)
    xc, yc = np.clip(x0, 0, w - 2), np.clip(y0, 0, h - 2)
    for dy in (0, 1):
        for dx in (0, 1):
            ok &= layers2[yc + dy, xc + dx] == layers1
    k = np.ones((3, 3), np.uint8)
    return ok & (cv2.dilate(layers1, k) == layers1) & (cv2.erode(layers1, k) == layers1)


def test_ground_truth_is_exact(tmp_path):
    """Frame 2 warped back by the written GT reproduces frame 1 where the layer is visible."""
    seed = 5
    generate_chairs(tmp_path, pairs=3, width=128, height=96, seed=seed, workers=1, progress=False)
    ds = FlyingChairs(tmp_path, split="all")
    for i in range(len(ds)):
        img1, img2, flow, valid = ds[i]
        assert img1.shape == (3, 96, 128) and bool(valid.all())
        pair = render_pair(pair_rng(seed, i), width=128, height=96)  # same draw: layer ids
        np.testing.assert_array_equal(flow.numpy().transpose(1, 2, 0), pair.flow)
        mask = torch.from_numpy(_single_layer_support(pair.layers1, pair.layers2, pair.flow))
        assert mask.float().mean() > 0.5
        warped, inside = backward_warp(img2[None], flow[None])
        assert bool(inside[0].reshape(-1)[mask.reshape(-1)].all())
        err = (warped[0] - img1).abs().mean(0)[mask].mean().item()
        zero = (img2 - img1).abs().mean(0)[mask].mean().item()
        assert err < 2 / 255, (i, err * 255)
        assert err < 0.5 * zero, (i, err * 255, zero * 255)
        for shift in ((0.3, 0), (-0.3, 0), (0, 0.3), (0, -0.3)):  # no sub-pixel bias either
            off = backward_warp(img2[None], flow[None] + torch.tensor(shift).view(1, 2, 1, 1))[0]
            assert err < (off[0] - img1).abs().mean(0)[mask].mean().item(), (i, shift)


def test_photometric_changes_frame2_only():
    plain = render_pair(pair_rng(1, 0), width=64, height=48)
    photo = render_pair(pair_rng(1, 0), width=64, height=48, photometric=True)
    np.testing.assert_array_equal(plain.img1, photo.img1)
    np.testing.assert_array_equal(plain.flow, photo.flow)
    diff = np.abs(plain.img2.astype(int) - photo.img2.astype(int))
    assert 0 < diff.mean() < 20


def test_motion_statistics_like_chairs():
    """Mostly moderate motion with a heavy tail (512x384, the real Chairs size)."""
    mags = [np.hypot(*render_pair(pair_rng(0, i)).flow.transpose(2, 0, 1)) for i in range(6)]
    medians, maxima = [float(np.median(m)) for m in mags], [float(m.max()) for m in mags]
    assert 1.0 < np.median(medians) < 25.0 and max(maxima) > 25.0


def _read_all(root) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_any_workers(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    generate_chairs(a, pairs=4, width=48, height=32, seed=11, workers=1, progress=False)
    generate_chairs(b, pairs=4, width=48, height=32, seed=11, workers=2, progress=False)
    generate_chairs(c, pairs=4, width=48, height=32, seed=12, workers=1, progress=False)
    files = _read_all(a)
    assert len(files) == 14 and files == _read_all(b)
    assert files["data/00001_img1.ppm"] != _read_all(c)["data/00001_img1.ppm"]


def test_resume_regenerates_only_missing_pairs(tmp_path):
    kw = dict(pairs=4, width=48, height=32, seed=3, workers=1, progress=False)
    generate_chairs(tmp_path, **kw)
    before = _read_all(tmp_path)
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*.p*m")}
    pair_paths(tmp_path, 1)[0].unlink()  # pair 2 lost a frame
    flo = pair_paths(tmp_path, 2)[2]
    flo.write_bytes(flo.read_bytes()[:100])  # pair 3's flow was cut short
    stale = tmp_path / "data" / ".00004_img1.tmp999.ppm"
    stale.write_bytes(b"junk")  # left by a killed run
    assert not pair_done(tmp_path, 1, width=48, height=32) and not pair_done(tmp_path, 2, width=48, height=32)
    stats = generate_chairs(tmp_path, **kw)
    assert (stats["generated"], stats["skipped"]) == (2, 2)
    assert _read_all(tmp_path) == before and not stale.exists()
    for i in (0, 3):  # untouched pairs were not rewritten
        for p in pair_paths(tmp_path, i)[:2]:
            assert p.stat().st_mtime_ns == stamps[p]
    assert generate_chairs(tmp_path, **kw)["generated"] == 0
    with pytest.raises(MiburiError, match="seed 3 .now 4."):  # no silent mixing of two sets
        generate_chairs(tmp_path, **{**kw, "seed": 4})


def test_split_file_is_deterministic():
    labels = split_labels(22872, test_fraction=640 / 22872, seed=0)
    assert labels.count(2) == 640 and labels == split_labels(22872, test_fraction=640 / 22872, seed=0)
    assert split_labels(5, test_fraction=0.01, seed=0).count(2) == 1


def test_cli_writes_readable_chairs(tmp_path, capsys):
    out = tmp_path / "set"
    rc = main(["data", "chairs", "--out", str(out), "--pairs", "3", "--size", "40x24", "--seed", "2",
               "--workers", "1", "--test-fraction", "0.34", "--clean", "--quiet"])
    assert rc == 0 and "3 pairs written" in capsys.readouterr().out
    assert len(parse_dataset_spec(f"chairs:{out}")) == 1
    assert len(parse_dataset_spec(f"chairs:{out}:train")) == 2
    assert parse_dataset_spec(f"chairs:{out}:all")[0][0].shape == (3, 24, 40)
    with pytest.raises(SystemExit):
        main(["data", "chairs", "--out", str(out), "--pairs", "1", "--clean", "--photometric"])
    with pytest.raises(SystemExit):
        main(["data", "chairs", "--out", str(out), "--pairs", "1", "--size", "40by24"])


def test_cli_images_folder(tmp_path, capsys):
    photos = tmp_path / "photos"
    rng = np.random.default_rng(0)
    photos.mkdir()
    for k in range(2):
        cv2.imwrite(str(photos / f"p{k}.png"), rng.integers(0, 256, (50, 70, 3), dtype=np.uint8))
    out = tmp_path / "set"
    assert main(["data", "chairs", "--out", str(out), "--pairs", "2", "--size", "40x24",
                 "--workers", "1", "--images", str(photos), "--quiet"]) == 0
    assert len(FlyingChairs(out, split="all")) == 2
    assert main(["data", "chairs", "--out", str(out), "--pairs", "1", "--images",
                 str(tmp_path / "none")]) == 2
    assert "none" in capsys.readouterr().err
