"""The live pipeline end to end: real video, real DIS flow, a real (hand-weighted) classifier."""

import time

import numpy as np
import pytest
from live_clips import CLASSES, DOWN, FLOW_SIZE, RIGHT, STILL, HorizontalMotion, render, write_video

from miburi.errors import MiburiError
from miburi.flow.methods import load_method
from miburi.live.decisions import DecisionConfig, Spotter
from miburi.live.pipeline import Pipeline, motion_energy
from miburi.live.recognizer import SnippetRecognizer, load_recognizer, save_window_model
from miburi.live.sources import open_source

BOTH = RIGHT[:2] + [(22, (0, 0)), (21, (-3, 0)), (24, (0, 0))]  # right, pause 1.5 s, left


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    return {name: write_video(d / f"{name}.mp4", render(moves))
            for name, moves in [("right", RIGHT), ("still", STILL[:30]), ("down", DOWN), ("both", BOTH)]}


@pytest.fixture(scope="module")
def recognizer():
    return SnippetRecognizer(HorizontalMotion(), CLASSES, flow_size=FLOW_SIZE, snippets=5)


def run(path, recognizer, **kw):
    realtime = kw.pop("realtime", False)
    stream = open_source(str(path), realtime=realtime)
    pipe = Pipeline(stream, load_method("dis-fast"), recognizer, Spotter(CLASSES, DecisionConfig(**kw)))
    return pipe.run(), pipe


def test_one_gesture_gives_one_command(clips, recognizer):
    ds, pipe = run(clips["right"], recognizer)
    assert [(d.kind, d.gesture) for d in ds] == [("command", "on-the-right")]
    assert 0.9 < ds[0].start < 1.3 and 2.2 < ds[0].end < 2.7  # the block moves from 1.0 s to 2.4 s
    snap = pipe.stats.snapshot()
    assert snap["counts"]["frames"] == 60 and set(snap["stages"]) >= {"decode", "flow", "recognise", "decision"}


def test_still_clip_sends_nothing_and_costs_no_recognition(clips, recognizer):
    ds, pipe = run(clips["still"], recognizer)
    assert ds == [] and pipe.stats.counts["windows"] == 0


def test_motion_that_is_no_gesture_is_rejected(clips, recognizer):
    ds, _ = run(clips["down"], recognizer)
    assert [(d.kind, d.gesture) for d in ds] == [("rejected", "none")]


def test_two_gestures_two_commands_each_from_its_own_window(clips, recognizer):
    # the left gesture's windows start at its own onset: the earlier right motion must not cancel it
    ds, _ = run(clips["both"], recognizer)
    assert [(d.kind, d.gesture) for d in ds] == [("command", "on-the-right"), ("command", "on-the-left")]


@pytest.mark.slow
def test_realtime_is_camera_like_and_stale_commands_are_dropped(clips, recognizer):
    ds, pipe = run(clips["right"], recognizer, realtime=True, max_latency=0.05)
    assert [(d.kind, d.gesture) for d in ds] == [("stale", "on-the-right")]
    assert ds[0].latency >= 0.4  # at least the stillness that ends a gesture
    assert not pipe.sync and "dropped_capture" in pipe.stats.counts


class _Slow(SnippetRecognizer):
    """The same classifier on a machine 0.2 s slower per window (a loaded robot CPU)."""

    def predict(self, flows):
        time.sleep(0.2)
        return super().predict(flows)


@pytest.mark.slow
def test_a_file_gives_the_same_commands_however_slow_the_machine(clips, recognizer):
    slow = _Slow(HorizontalMotion(), CLASSES, flow_size=FLOW_SIZE, snippets=5)
    fast_ds, _ = run(clips["both"], recognizer, max_latency=0.7)
    slow_ds, _ = run(clips["both"], slow, max_latency=0.7)  # minutes late in wall time, on time in the video's
    key = [(d.kind, d.gesture, round(d.start, 3), round(d.end, 3), round(d.latency, 3)) for d in fast_ds]
    assert key == [(d.kind, d.gesture, round(d.start, 3), round(d.end, 3), round(d.latency, 3)) for d in slow_ds]
    assert [d.kind for d in slow_ds] == ["command", "command"]


def test_exported_window_model_round_trip(tmp_path, recognizer):
    save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                      snippets=5, flow_method="dis-fast")
    loaded = load_recognizer(tmp_path / "m")
    flows = np.random.default_rng(0).normal(size=(30, 2, 48, 64)).astype(np.float32)
    assert loaded.classes == CLASSES and loaded.flow is not None
    assert np.allclose(loaded.predict(flows), recognizer.predict(flows), atol=1e-5)


def test_motion_energy_scale():
    flow = np.zeros((2, 48, 64), np.float32)
    flow[0, :, :8] = 2.0  # 12.5% of the pixels move 2 px per frame
    assert motion_energy(flow, 1 / 15) == pytest.approx(2.0 * 160 / 64 * 15)
    assert motion_energy(np.zeros_like(flow), 1 / 15) == 0.0
    assert motion_energy(flow + 1.5, 1 / 15) == pytest.approx(2.0 * 160 / 64 * 15)  # the camera pans


def test_a_torch_export_window_model_is_refused_unopened(tmp_path):
    """Issue 20 item 1: model.pt2 unpickles on load, so a folder holding one could run code from
    it; it is refused before anything in it is read (a pickle that would write a file proves it)."""
    import json
    import pickle

    class Payload:
        def __reduce__(self):
            return (open, (str(tmp_path / "ran"), "w"))

    d = tmp_path / "old"
    d.mkdir()
    (d / "model.pt2").write_bytes(pickle.dumps(Payload()))
    for fmt in ("miburi-window/1", "miburi-window/2"):
        (d / "recognizer.json").write_text(json.dumps({"format": fmt, "classes": list(CLASSES), "flow_size": [64, 48],
                                                        "length": 5, "snippets": 5}))
        with pytest.raises(MiburiError, match="unpickles"):
            load_recognizer(d)
    assert not (tmp_path / "ran").exists()
    (d / "model.pt2").unlink()
    (d / "model.onnx").write_bytes(b"not a graph")
    with pytest.raises(MiburiError, match="model.onnx: not a loadable ONNX model"):
        load_recognizer(d)


def test_an_unfamiliar_window_names_no_gesture_and_is_counted(clips, recognizer):
    """Issue 20 item 10: a window whose feature is far from every training class (familiarity)
    gives `none`, however sure the softmax is; a familiar one is left as the classifier says."""
    import torch

    from miburi.gesture.tsn.familiar import Familiarity

    net = HorizontalMotion()

    def score(x):  # the classifier's logits and a one-number "feature": the window's mean x-flow
        return net(x), np.array([float(x[:, 0::2].mean())])

    near = Familiarity(np.array([[0.0], [1.0]]), np.eye(1), threshold=1e6)
    far = Familiarity(np.array([[100.0], [200.0]]), np.eye(1), threshold=1.0)
    with torch.no_grad():
        ds, pipe = run(clips["right"], SnippetRecognizer(score, CLASSES, flow_size=FLOW_SIZE, snippets=5, familiarity=near))
        assert [(d.kind, d.gesture) for d in ds] == [("command", "on-the-right")]
        assert "unfamiliar_windows" not in pipe.stats.counts
        ds, pipe = run(clips["right"], SnippetRecognizer(score, CLASSES, flow_size=FLOW_SIZE, snippets=5, familiarity=far))
    assert [d.kind for d in ds if d.kind == "command"] == []
    assert pipe.stats.counts["unfamiliar_windows"] == pipe.stats.counts["windows"] > 0
