"""The spotting study's replay: spotting over recorded window probabilities gives exactly the
commands of the live run that recorded them, so settings can be tuned without the network."""

import sys
from pathlib import Path

import pytest
import torch
from bench_scripts import load

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "live"))

from live_clips import CLASSES, FLOW_SIZE, HorizontalMotion, render, write_video  # noqa: E402

from miburi.gesture.synth.sequence import Scripted  # noqa: E402
from miburi.live.recognizer import save_window_model  # noqa: E402


def test_replay_gives_the_live_runs_commands_and_other_settings_change_them(tmp_path, monkeypatch):
    torch.set_num_threads(1)
    study = load("spotting_study")
    monkeypatch.setattr(study, "SCENES_DIR", tmp_path / "spotting")
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE, snippets=10,
                              flow_method="dis-fast")
    moves = [(50, (0, 0)), (21, (3, 0)), (30, (0, 0)), (21, (-3, 0)), (50, (0, 0))]  # right, rest, left (15 fps)
    video = write_video(tmp_path / "scene.mp4", render(moves))
    timeline = [Scripted("on-the-right", 50 / 15, 71 / 15), Scripted("on-the-left", 101 / 15, 122 / 15)]
    live = study.spot(str(model), video, timeline, 1)  # run_live, windows recorded
    assert (tmp_path / "spotting" / "probs" / f"m_{video.stem}.npz").exists()
    defaults = {"threshold": 0.5, "release": 0.35, "min_windows": 2, "switch_hold": 0}  # what run_live used
    again = study.replay(str(model), video, timeline, dict(defaults))
    assert [o["got"] for o in again["outcomes"]] == [o["got"] for o in live["outcomes"]]
    assert live["correct"] == 2  # both gestures commanded once
    strict = study.replay(str(model), video, timeline, {**defaults, "threshold": 1.0, "release": 0.9})
    assert strict["correct"] == 0  # no window is that sure: the replay does follow its settings


def test_recorded_windows_outlive_a_spotting_change_only_and_an_interrupted_run_records_nothing(tmp_path, monkeypatch):
    """`--tune --write` rewrites the card's spotting entry, which changes no window: the recording
    stays usable. Any other card change makes it stale. A live run that stops before the scene's
    end (run_live returns normally on SIGTERM) must not be kept as if it were whole."""
    import json

    torch.set_num_threads(1)
    study = load("spotting_study")
    monkeypatch.setattr(study, "SCENES_DIR", tmp_path / "spotting")
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE, snippets=10,
                              flow_method="dis-fast")
    moves = [(30, (0, 0)), (21, (3, 0)), (30, (0, 0))]
    video = write_video(tmp_path / "scene.mp4", render(moves))
    probs = tmp_path / "spotting" / "probs" / f"m_{video.stem}.npz"
    cut = [Scripted("on-the-right", 30 / 15, 99.0)]  # the scene would go on long after the video ends
    with pytest.raises(SystemExit, match="not recorded"):
        study.spot(str(model), video, cut, 1)
    assert not probs.exists()
    study.spot(str(model), video, [Scripted("on-the-right", 30 / 15, 51 / 15)], 1)
    assert study._fresh(str(model), probs)
    card_path = Path(model) / "recognizer.json"
    card = json.loads(card_path.read_text())
    card_path.write_text(json.dumps({**card, "spotting": {"threshold": 0.6}}))
    assert study._fresh(str(model), probs)  # spotting settings only: the windows stand
    card_path.write_text(json.dumps({**card, "snippets": 5}))
    assert not study._fresh(str(model), probs)
