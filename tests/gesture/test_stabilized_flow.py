"""Stabilised flow from extraction to model: `extract-flow --stabilize` marks its cache, a model
trained on it records it, loads its flow with it, and is never scored on unstabilised flow."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from gesture_videos import write_clip

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.flow.methods import load_method, post_steps
from miburi.flow.stabilize import StabilizedFlow
from miburi.gesture.data.spec import parse_gesture_spec
from miburi.gesture.flowcache import read_flow_cache, read_marker
from miburi.gesture.train import TSNTrainConfig, train
from miburi.gesture.train.evaluate import check_cache
from miburi.gesture.tsn.modeldir import load_flow
from miburi.gesture.tsn.recognizer import Recognizer


@pytest.fixture(autouse=True)
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _extract(root, out, *extra):
    return main(["gesture", "extract-flow", "--dataset", f"folder:{root}", "--flow", "farneback", "--size", "64x48",
                 "--format", "npy", "--out", str(out), "--quiet", *extra])


def test_a_camera_pan_is_taken_out_and_the_cache_says_so(tmp_path, capsys):
    for cls in ("left", "right"):  # the whole frame pans 2 px per frame: all camera, no scene motion
        for i in range(2):
            write_clip(tmp_path / "v" / cls / f"c{i}.mp4", n=8, seed=i + (cls == "left") * 10)
    assert _extract(tmp_path / "v", tmp_path / "plain") == 0
    assert _extract(tmp_path / "v", tmp_path / "stab", "--stabilize", "--pool", "2") == 0
    plain, stab = read_flow_cache(tmp_path / "plain/left/c0"), read_flow_cache(tmp_path / "stab/left/c0")
    assert stab.shape == (7, 2, 24, 32)
    assert np.abs(plain[:, 0].mean()) > 1.5 and np.abs(stab.astype(np.float32)).mean() < 0.2
    assert read_marker(tmp_path / "stab/left/c0")["stabilize"] is True
    assert not read_marker(tmp_path / "plain/left/c0").get("stabilize")
    capsys.readouterr()
    assert _extract(tmp_path / "v", tmp_path / "stab", "--pool", "2") == 2  # resuming without it: refused
    assert "stabilize" in capsys.readouterr().err

    cfg = TSNTrainConfig(dataset=f"folder:{tmp_path / 'v'}", flow=f"cache:{tmp_path / 'stab'}", out=str(tmp_path / "m"),
                         backbone="small", input_size=16, batch=2, optimizer="adam", steps=2, progress=False)
    card = train(cfg)
    assert card["flow"]["stabilize"] is True and card["flow"]["pool"] == 2
    flow = load_flow(tmp_path / "m")
    assert isinstance(flow, StabilizedFlow) and post_steps(flow) == {"pool": 2, "stabilize": True}
    assert json.loads((tmp_path / "m" / "card.json").read_text())["flow"]["stabilize"] is True

    rec = Recognizer.from_dir(tmp_path / "m", with_flow=False)
    ds = parse_gesture_spec(f"folder:{tmp_path / 'v'}")
    check_cache(rec, ds, tmp_path / "stab")
    assert main(["gesture", "extract-flow", "--dataset", f"folder:{tmp_path / 'v'}", "--flow", "farneback", "--size",
                 "64x48", "--pool", "2", "--format", "npy", "--out", str(tmp_path / "plain2"), "--quiet"]) == 0
    with pytest.raises(MiburiError, match="'stabilize': False"):
        check_cache(rec, ds, tmp_path / "plain2")


def test_another_method_gets_the_same_post_steps():
    m = load_method("dis-fast", pool=2, stabilize=True)
    assert post_steps(m) == {"pool": 2, "stabilize": True}
    assert post_steps(load_method("dis-fast")) == {"pool": 1, "stabilize": False}
    assert isinstance(load_method("farneback", **post_steps(m)), StabilizedFlow)
