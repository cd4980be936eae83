"""`miburi record`: cutting a video file (and a camera-like source) into the MIBURI layout."""

from __future__ import annotations

import pytest
from gesture_videos import write_clip

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.gesture.data import load_miburi, probe_video
from miburi.gesture.layout import read_annotations
from miburi.gesture.record import capture_camera, file_take, next_repetition, record_from_file


def test_record_from_file_files_next_repetition(tmp_path, capsys):
    src = write_clip(tmp_path / "take.avi", n=10, codec="mpeg4", fps=25)
    root = tmp_path / "miburi"
    base = ["record", "--gesture", "follow-me", "--user", "3", "--source", str(src), "--out", str(root)]
    assert main(base + ["--start", "0.1", "--end", "0.3"]) == 0  # frames at 0.12 .. 0.28 s
    assert "repetition 1 (train)" in capsys.readouterr().out
    assert main(base) == 0
    rows = read_annotations(root)
    assert [(r.path, r.repetition, r.frames, r.start_frame, r.end_frame) for r in rows] == [
        ("videos/follow-me/u03_r1.mp4", 1, 5, 1, 5), ("videos/follow-me/u03_r2.mp4", 2, 10, 1, 10)]
    assert rows[0].fps == 25 and (rows[0].width, rows[0].height) == (64, 48)
    info = probe_video(root / rows[0].path)
    assert info.frames == 5 and round(info.fps) == 25
    assert next_repetition(root, "follow-me", 3) == 3 and next_repetition(root, "yes", 3) == 1
    assert "follow-me/u03_r2.mp4 3" in (root / "trainlist.txt").read_text()  # TSN lists kept in step
    assert [i.clip_id for i in load_miburi(root, "train").items] == ["follow-me/u03_r1", "follow-me/u03_r2"]

    assert main(base + ["--rep", "1", "--end", "0.1"]) == 0  # a re-take replaces repetition 1
    assert [r.frames for r in read_annotations(root)] == [3, 10]
    assert main(base + ["--start", "5"]) == 2  # nothing in range: error, nothing filed
    assert "0 frame(s)" in capsys.readouterr().err


def test_record_adopts_unannotated_recordings(tmp_path):
    root = tmp_path / "miburi"
    write_clip(root / "videos/yes/u01_r1.mp4", n=4)
    write_clip(root / "videos/yes/u01_r2.mp4", n=4)
    ann = record_from_file(write_clip(tmp_path / "t.mp4", n=6), root=root, gesture="yes", user=1)
    assert ann.repetition == 3 and ann.split == "train"
    assert [(r.repetition, r.frames) for r in read_annotations(root)] == [(1, 4), (2, 4), (3, 6)]
    with pytest.raises(MiburiError, match="bad gesture name 'Wave!'"):
        record_from_file(tmp_path / "t.mp4", root=root, gesture="Wave!", user=1)


def test_record_any_vocabulary_keeps_class_indices(tmp_path):
    root, clip = tmp_path / "mine", write_clip(tmp_path / "t.mp4", n=4)
    for g in ("wave", "come-here"):
        record_from_file(clip, root=root, gesture=g, user=1)
    assert (root / "classInd.txt").read_text() == "1 wave\n2 come-here\n"  # in the order first recorded
    record_from_file(clip, root=root, gesture="none", user=1)
    record_from_file(clip, root=root, gesture="thumbs-up", user=1)  # each new class goes last: indices stay
    assert (root / "classInd.txt").read_text() == "1 wave\n2 come-here\n3 none\n4 thumbs-up\n"
    assert "thumbs-up/u01_r1.mp4 4" in (root / "trainlist.txt").read_text()
    assert load_miburi(root).classes == ["wave", "come-here", "none", "thumbs-up"]


def test_camera_capture_files_a_take(tmp_path):
    # any OpenCV source stands in for a camera; no TTY, no countdown
    src = write_clip(tmp_path / "cam.avi", n=8, codec="mpeg4", fps=25)
    said: list[str] = []
    frames, fps = capture_camera(str(src), seconds=5, countdown=0, interactive=False, say=said.append)
    assert len(frames) == 8 and fps == 25 and any("recording" in s for s in said)
    ann = file_take(frames, root=tmp_path / "m", gesture="no", user=2, fps=fps)
    assert ann.path == "videos/no/u02_r1.mp4" and ann.frames == 8
