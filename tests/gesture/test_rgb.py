"""TSN's RGB stream: frames cached and read like flow, their own transform, a model that learns
what flow cannot see (the colour of a still object), and the late fusion of saved scores."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from miburi.cli.main import main
from miburi.gesture.tsn.rgb import FrameField
from miburi.gesture.tsn.transforms import center_crop, flip, train_transform

pytestmark = pytest.mark.usefixtures("one_thread")
W, H = 64, 48
COLOURS = {"red-cup": (230, 40, 40), "blue-cup": (40, 60, 230)}


def _videos(root: Path, clips: int = 4) -> Path:
    """Still scenes holding a red or a blue square: no motion at all, only colour tells them apart."""
    from miburi.gesture.synth.video import VideoWriter

    rng = np.random.default_rng(3)
    for cls, colour in COLOURS.items():
        (root / cls).mkdir(parents=True, exist_ok=True)
        for i in range(clips):
            img = rng.integers(90, 160, (H, W, 3)).astype(np.uint8)
            x, y = rng.integers(8, W - 24), rng.integers(8, H - 24)
            img[y:y + 16, x:x + 16] = colour
            with VideoWriter(root / cls / f"v{i}.mp4", fps=10, size=(W, H)) as vw:
                for _ in range(10):
                    vw.write(img)
    return root


def test_frame_field_and_the_rgb_transform():
    img = torch.rand(2, 3, 8, 12)
    out = FrameField(pool=2)(img, torch.zeros_like(img))["flow"]
    assert out.shape == (2, 3, 4, 6) and torch.allclose(out[0, :, 0, 0], 255 * img[0, :, :2, :2].mean(dim=(1, 2)))
    x = torch.rand(1, 3, 8, 12) * 255
    assert torch.equal(flip(x, rgb=True), torch.flip(x, dims=[-1]))  # a mirrored frame changes no sign
    assert torch.equal(flip(x)[:, 0], -torch.flip(x, dims=[-1])[:, 0])  # a mirrored flow does
    ramp = torch.linspace(0, 255, 32).expand(1, 3, 32, 32).clone()  # would look like camera motion to flow
    kept = center_crop(ramp, 32, rgb=True)[0, 0, 0]  # a frame keeps its ramp, centred at 0
    assert (kept.diff() > 0).all() and kept[0] < -100 and kept[-1] > 100 and abs(float(kept.mean())) < 5
    assert center_crop(ramp[:, :2], 32).abs().max() < 1e-2  # the same ramp as flow is camera motion, removed
    y, _ = train_transform(ramp, 16, np.random.default_rng(0), rgb=True)
    assert y.shape == (1, 3, 16, 16) and y.min() >= -127.5 and y.max() <= 127.5


@pytest.mark.slow
def test_rgb_stream_trains_evaluates_and_fuses_with_saved_scores(tmp_path, capsys):
    videos = _videos(tmp_path / "videos")
    spec = f"folder:{videos}"
    cache, model = tmp_path / "rgb", tmp_path / "model"
    assert main(["gesture", "extract-flow", "--dataset", spec, "--flow", "rgb", "--size", f"{W}x{H}",
                 "--out", str(tmp_path / "jpg"), "--quiet"]) == 2
    assert "only --format npy" in capsys.readouterr().err
    assert main(["gesture", "extract-flow", "--dataset", spec, "--flow", "rgb", "--size", f"{W}x{H}", "--format", "npy",
                 "--out", str(cache), "--quiet"]) == 0
    arr = np.load(next(cache.rglob("flow.npy")))
    assert arr.shape == (9, 3, H, W) and arr.dtype == np.uint8  # one frame per pair, three channels, as bytes
    assert main(["gesture", "train", "--dataset", spec, "--flow", f"cache:{cache}", "--length", "1", "--segments", "3",
                 "--input-size", "32", "--dropout", "0", "--optimizer", "adam", "--lr", "0.003", "--batch", "4",
                 "--steps", "40", "--out", str(model), "--quiet"]) == 0
    card = json.loads((model / "card.json").read_text())
    assert card["modality"] == "rgb" and card["flow"]["method"] == "rgb" and card["input"]["camera"] is None
    cached, frames = tmp_path / "cached.json", tmp_path / "frames.json"
    assert main(["gesture", "eval", "--dataset", spec, "--checkpoint", str(model), "--flow-cache", str(cache),
                 "--json", str(cached), "--quiet"]) == 0
    assert main(["gesture", "eval", "--dataset", spec, "--checkpoint", str(model), "--json", str(frames), "--quiet"]) == 0
    a, b = json.loads(cached.read_text()), json.loads(frames.read_text())
    assert a["accuracy"] == 1.0  # colour, which no flow sees
    assert [v["predicted"] for v in a["per_video"]] == [v["predicted"] for v in b["per_video"]]  # frames as cached
    clip = str(next(videos.rglob("*.mp4")))
    assert main(["run", "--source", clip, "--model", str(model)]) == 2  # live spotting reads flow
    assert "RGB-stream model scores clips" in capsys.readouterr().err
    fused = tmp_path / "fused.json"
    capsys.readouterr()
    assert main(["gesture", "fuse-scores", str(cached), str(frames), "--weights", "1,1.5", "--json", str(fused)]) == 0
    f = json.loads(fused.read_text())
    assert f["videos"] == 8 and f["weights"] == [1.0, 1.5] and "accuracy 100.0 %" in capsys.readouterr().out
    va, vb, vf = a["per_video"][0]["probs"], b["per_video"][0]["probs"], f["per_video"][0]["probs"]
    assert np.allclose(vf, (np.asarray(va) + 1.5 * np.asarray(vb)) / 2.5, atol=1e-4)
    assert main(["gesture", "compare", str(fused), str(cached)]) == 0
    other = dict(a, classes=["x", "y"])
    (tmp_path / "other.json").write_text(json.dumps(other))
    assert main(["gesture", "fuse-scores", str(cached), str(tmp_path / "other.json")]) == 2
    assert "classes ['x', 'y'] differ" in capsys.readouterr().err
