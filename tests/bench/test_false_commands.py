"""bench/false_commands.py: every command `miburi run` sends on a clip is counted, and the table
adds them up per model."""

import sys
from pathlib import Path

import pytest
import torch
from bench_scripts import load

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "live"))

from live_clips import CLASSES, FLOW_SIZE, STILL, HorizontalMotion, render, write_video  # noqa: E402

from miburi.live.recognizer import save_window_model  # noqa: E402


@pytest.mark.slow
def test_commands_on_real_clips_are_counted_and_reported(tmp_path, monkeypatch):
    torch.set_num_threads(1)
    bench = load("false_commands")
    monkeypatch.setattr(bench, "ROOT", tmp_path)
    monkeypatch.setattr(bench, "RECORDS", tmp_path / "records")
    monkeypatch.setattr(bench, "REPORT", tmp_path / "report.md")
    monkeypatch.setattr(bench, "idle_scene", lambda seed, user: write_video(tmp_path / f"idle{user}.mp4", render(STILL[:40])))
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE, snippets=5,
                              flow_method="dis-fast")
    real = tmp_path / "real"
    real.mkdir()
    write_video(real / "walker.mp4", render([(15, (0, 0)), (21, (3, 0)), (20, (0, 0))]))  # moves right: a command
    rec = bench.measure(str(model), real, 1)
    walker = rec["sets"]["real"][0]
    assert [c["gesture"] for c in walker["commands"]] == ["on-the-right"] and walker["seconds"] > 3
    assert len(rec["sets"]["idle"]) == 3 and all(not c["commands"] for c in rec["sets"]["idle"])
    text = bench.report()
    assert "| m (`" in text and "| 1, 0.1 | 1 |" in text and "walker.mp4: on-the-right" in text
