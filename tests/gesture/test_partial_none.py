"""Part-gesture negatives (`gesture train --partial-none`): windows that hold only part of a
gesture, labelled none, so a live classifier does not name a gesture it has half seen."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from miburi.errors import MiburiError
from miburi.gesture.data.base import GestureDataset, VideoItem
from miburi.gesture.flowcache import ClipWriter
from miburi.gesture.train.data import CachedClips, gesture_spans, partial_window

H, W, FIELDS = 24, 32, 100
CLASSES = ["wave", "none"]


def test_a_partial_window_never_holds_the_whole_gesture():
    rng = np.random.default_rng(0)
    span = (30, 79)  # 50 fields of gesture
    heads = tails = 0
    for _ in range(400):
        start, stop = partial_window(span, FIELDS, rng)
        assert 0 <= start < stop <= FIELDS
        inside = max(0, min(stop, span[1] + 1) - max(start, span[0]))
        assert 0 < inside <= 0.6 * 50 + 1, (start, stop)  # some of the gesture, never all of it
        heads += stop <= span[1]
        tails += start > span[0]
    assert heads > 100 and tails > 100  # both kinds: before the gesture ends, after the command


def _dataset(tmp_path: Path) -> tuple[GestureDataset, Path]:
    cache = tmp_path / "cache"
    items, meta = [], {}
    for k, cls in enumerate(["wave", "wave", "none"]):
        clip = f"{cls}/u01_r{k + 1}"
        w = ClipWriter(cache / clip, "npy")
        w.write(np.zeros((FIELDS, 2, H, W), np.float32))
        w.finish({"clip_id": clip, "method": "farneback", "size": f"{W}x{H}", "width": W, "height": H})
        items.append(VideoItem(tmp_path / f"{clip}.mp4", CLASSES.index(cls), clip))
        meta[clip] = {"start_frame": 31, "end_frame": 81}
    return GestureDataset("test", CLASSES, items, meta), cache


def _clips(ds, cache, p, spans=True):
    return CachedClips(ds.items, [FIELDS] * 3, cache, classes=CLASSES, segments=3, length=5, input_size=16, seed=0,
                       spans=gesture_spans(ds, ds.items) if spans else None, partial_none=p)


def test_cut_samples_are_none_and_the_others_are_unchanged(tmp_path):
    ds, cache = _dataset(tmp_path)
    assert gesture_spans(ds, ds.items) == [(30, 79), (30, 79), None]  # a none clip has no gesture to cut
    plain, cut = _clips(ds, cache, 0.0), _clips(ds, cache, 0.5)
    labels = {0: 0, 1: 0}
    for step in range(60):
        for i in range(3):
            a, b = plain[(step, i)], cut[(step, i)]
            if i == 2:
                assert b["label"] == a["label"] == 1 and torch.equal(a["x"], b["x"])
            elif b["label"] == 0:
                assert torch.equal(a["x"], b["x"])  # not cut: the very sample a run without the option sees
            labels[b["label"]] += 1
    assert 30 < labels[1] - 60 < 90 and labels[0] > 30  # about half of the 120 gesture samples cut


def test_partial_none_needs_spans_and_a_none_class(tmp_path):
    ds, cache = _dataset(tmp_path)
    with pytest.raises(MiburiError, match="start/end frames"):
        _clips(ds, cache, 0.3, spans=False)
    with pytest.raises(MiburiError, match="no `none`"):
        CachedClips(ds.items, [FIELDS] * 3, cache, classes=["wave", "rest"], segments=3, length=5, input_size=16,
                    seed=0, spans=gesture_spans(ds, ds.items), partial_none=0.3)
