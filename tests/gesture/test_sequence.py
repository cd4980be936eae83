import numpy as np
import pytest

from miburi.gesture.data.video import read_video
from miburi.gesture.synth.sequence import parse_script, render_sequence


def test_parse_script():
    assert parse_script("follow-me, none:distractor,yes") == [("follow-me", None), ("none", "distractor"), ("yes", None)]
    for bad in ("wave", "yes:walk", "none:dance", " , "):
        with pytest.raises(ValueError):
            parse_script(bad)


def test_sequence_timeline_matches_the_motion_in_the_video(tmp_path):
    """Actions sit where the video moves; the still frames around each are the pauses."""
    out = tmp_path / "scene.mp4"
    timeline = render_sequence(parse_script("on-the-right,none:still"), out, seed=5, user=2, size=(160, 120), fps=15)
    assert [s.gesture for s in timeline] == ["on-the-right", "none"] and timeline[1].kind == "still"
    assert 0 < timeline[0].start < timeline[0].end < timeline[1].start < timeline[1].end
    frames = read_video(out).astype(np.float32)
    diff = np.abs(np.diff(frames, axis=0)).mean(axis=(1, 2, 3))  # diff[i]: frame i -> i+1
    t = (np.arange(len(diff)) + 1) / 15
    inside = (t > timeline[0].start + 0.2) & (t < timeline[0].end - 0.2)
    still = t > timeline[1].start
    assert diff[inside].mean() > 1.5 * diff[still].mean()  # still frames keep noise and camera shake
