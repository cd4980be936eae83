"""iDT + FV + SVM baseline: descriptors, tracking, pruning, camera motion, Fisher vectors, CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from miburi.cli.main import main
from miburi.gesture.idt import camera
from miburi.gesture.idt.descriptors import DIMS, EPSILON, frame_descriptors, frame_integrals
from miburi.gesture.idt.fisher import Codebook, fisher_vector, normalise
from miburi.gesture.idt.trajectories import IDTParams, extract_trajectories


def _texture(h: int, w: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur((rng.random((h, w)) * 255).astype(np.uint8), (0, 0), 1.5)


def _blob_frames(direction: int, *, n: int = 20, seed: int = 0) -> list[np.ndarray]:
    """A bright disc crossing a static textured 64x48 frame left (-1) or right (+1), with
    per-clip jitter and sensor noise. The texture pins the camera-motion estimate to the
    background, as a room does behind a person."""
    rng = np.random.default_rng(seed)
    speed, y, r = rng.uniform(1.8, 2.4), rng.integers(18, 30), rng.integers(6, 9)
    x0 = 12 + rng.integers(0, 5) if direction > 0 else 52 - rng.integers(0, 5)
    bg = (_texture(48, 64, seed=100 + seed) * 0.5 + 20).astype(np.float64)
    fg = rng.integers(180, 240)
    out = []
    for i in range(n):
        im = bg.copy()
        cv2.circle(im, (int(round(x0 + direction * speed * i)), int(y)), int(r), float(fg), -1, cv2.LINE_AA)
        out.append(np.clip(im + rng.normal(0, 1.0, im.shape), 0, 255).astype(np.uint8))
    return out


def _write(path: Path, frames: list[np.ndarray]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as out:
        s = out.add_stream("libx264", rate=25, options={"crf": "12"})
        s.width, s.height, s.pix_fmt = frames[0].shape[1], frames[0].shape[0], "yuv420p"
        for f in frames:
            out.mux(s.encode(av.VideoFrame.from_ndarray(np.repeat(f[..., None], 3, axis=2), format="rgb24")))
        out.mux(s.encode(None))
    return path


def test_descriptor_dimensions_and_cells():
    assert (DIMS["hog"], DIMS["hof"], DIMS["mbhx"], DIMS["mbhy"], DIMS["traj"]) == (96, 108, 96, 96, 30)
    feats = extract_trajectories(_blob_frames(+1))
    assert len(feats["traj"]) > 0
    for k, d in DIMS.items():
        assert feats[k].shape == (len(feats["traj"]), d) and np.isfinite(feats[k]).all()
    # a horizontal ramp: every HOG cell puts 16x16 px of gradient 4 (the [-1,0,1] Sobel of a slope 2) in bin 0;
    # zero flow puts weight 1 per pixel into HOF's zero-motion bin (the 9th)
    grey = np.tile(np.arange(64, dtype=np.uint8) * 2, (48, 1))
    d = frame_descriptors(frame_integrals(grey, np.zeros((48, 64, 2), np.float32)), np.array([[32.0, 24.0]]))
    hog, hof = d[0, :32].reshape(4, 8), d[0, 32:68].reshape(4, 9)
    np.testing.assert_allclose(hog[:, 0], 256 * 4 + EPSILON, rtol=1e-5)
    np.testing.assert_allclose(hof[:, 8], 256 + EPSILON, rtol=1e-5)
    assert np.allclose(hog[:, 1:], EPSILON) and np.allclose(hof[:, :8], EPSILON)


def test_trajectories_follow_a_translating_texture():
    big = _texture(180, 220)
    frames = [big[40 - i: 40 - i + 96, 40 - 2 * i: 40 - 2 * i + 128] for i in range(20)]  # moves (+2, +1)/frame
    feats = extract_trajectories(frames, IDTParams(stabilize=False))
    assert len(feats["traj"]) > 100
    length = feats["info"][:, 5]
    assert np.median(length) == pytest.approx(15 * math.sqrt(5), rel=0.02)
    steps = feats["traj"].reshape(-1, 15, 2) * length[:, None, None]
    np.testing.assert_allclose(np.median(steps.reshape(-1, 2), axis=0), [2.0, 1.0], atol=0.05)
    # with camera compensation the same motion is the camera's: every trajectory goes
    assert len(extract_trajectories(frames)["traj"]) == 0


@pytest.mark.parametrize("stabilize", [False, True])
def test_static_video_gives_no_trajectories(stabilize):
    rng = np.random.default_rng(1)
    tex = _texture(64, 80).astype(np.float64)
    frames = [np.clip(tex + rng.normal(0, 1.0, tex.shape), 0, 255).astype(np.uint8) for _ in range(20)]
    assert len(extract_trajectories(frames, IDTParams(stabilize=stabilize))["traj"]) == 0


def test_homography_of_a_known_warp():
    prev = _texture(120, 160, seed=3)
    a = math.radians(2.0)
    H = np.array([[math.cos(a), -math.sin(a), 3.0], [math.sin(a), math.cos(a), -2.0], [1e-5, -2e-5, 1.0]])
    cur = cv2.warpPerspective(prev, H, (160, 120))  # cur(H x) = prev(x)
    corners = np.array([[[20, 20], [140, 20], [20, 100], [140, 100]]], np.float64)
    flow = cv2.calcOpticalFlowFarneback(prev, cur, None, 0.5, 3, 15, 3, 7, 1.5, 0)
    for f in (None, flow):
        est, inliers = camera.estimate_homography(prev, cur, f)
        assert inliers > camera.MIN_INLIERS
        err = np.abs(cv2.perspectiveTransform(corners, est) - cv2.perspectiveTransform(corners, H)).max()
        assert err < 0.5
    back = camera.warp_to_previous(prev, cur, est)
    assert np.abs(back[15:-15, 15:-15].astype(int) - prev[15:-15, 15:-15]).mean() < 3


def test_fisher_vector_matches_direct_formulas():
    rng = np.random.default_rng(0)
    K, d, T = 3, 2, 7
    w = np.array([0.2, 0.3, 0.5])
    mu, var = rng.normal(size=(K, d)), rng.uniform(0.5, 2.0, (K, d))
    x = rng.normal(size=(T, d))
    g_mu, g_sig = np.zeros((K, d)), np.zeros((K, d))
    for t in range(T):
        dens = np.array([w[k] * np.prod(np.exp(-0.5 * (x[t] - mu[k]) ** 2 / var[k]) / np.sqrt(2 * np.pi * var[k]))
                         for k in range(K)])
        gamma = dens / dens.sum()
        for k in range(K):
            u = (x[t] - mu[k]) / np.sqrt(var[k])
            g_mu[k] += gamma[k] * u / (T * np.sqrt(w[k]))
            g_sig[k] += gamma[k] * (u ** 2 - 1) / (T * np.sqrt(2 * w[k]))
    direct = np.concatenate([g_mu.ravel(), g_sig.ravel()])
    fv = fisher_vector(x, w, mu, var)
    np.testing.assert_allclose(fv, direct, rtol=1e-10, atol=1e-12)
    n = normalise(fv)
    np.testing.assert_allclose(n, np.sign(direct) * np.sqrt(np.abs(direct)) / np.linalg.norm(np.sqrt(np.abs(direct))), rtol=1e-5)
    book = Codebook(np.zeros(d), np.eye(d), w, mu, var)
    np.testing.assert_allclose(book.encode(x), n, rtol=1e-6)
    assert not normalise(fisher_vector(np.zeros((0, d)), w, mu, var)).any()


@pytest.mark.slow
def test_pipeline_classifies_blob_directions(tmp_path, capsys):
    for split, seeds in (("train", range(4)), ("test", range(10, 12))):
        for name, direction in (("left", -1), ("right", 1)):
            for s in seeds:
                _write(tmp_path / split / name / f"c{s}.mp4", _blob_frames(direction, seed=s * 2 + (direction > 0)))
    out, res = tmp_path / "run", tmp_path / "res.json"
    args = ["gesture", "idt", "--train", f"folder:{tmp_path / 'train'}", "--test", f"folder:{tmp_path / 'test'}",
            "--gmm-k", "4", "--size", "64x48", "--out", str(out), "--json", str(res), "--quiet"]
    assert main(args) == 0
    r = json.loads(res.read_text())
    assert r["accuracy"] == 1.0 and r["per_class"] == {"left": 1.0, "right": 1.0}
    assert 0 < r["seconds_per_video"] < 30
    assert (out / "model" / "model.npz").is_file() and len(list((out / "features").rglob("*.npz"))) == 12
    # the saved model (no pickles) classifies new clips and re-evaluates from the cache
    clip = _write(tmp_path / "new.mp4", _blob_frames(-1, seed=99))
    capsys.readouterr()
    assert main(["gesture", "idt", "--model", str(out), str(clip), "--test", f"folder:{tmp_path / 'test'}",
                 "--out", str(out), "--quiet"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split("\t")[1] == "left"
    assert json.loads((out / "results.json").read_text())["accuracy"] == 1.0
    assert main(["gesture", "idt", "--model", str(tmp_path), "--test", f"folder:{tmp_path / 'test'}"]) == 2
