"""Gesture video decoding and every data-set loader, on tiny videos in their real layouts."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest
from gesture_videos import truncated_copy, write_clip

from miburi.errors import DataError, MiburiError
from miburi.gesture.data import (
    TruncatedVideo,
    iter_frames,
    load_folder,
    load_isogd,
    load_miburi,
    load_ucf,
    parse_gesture_spec,
    probe_video,
    read_video,
)
from miburi.gesture.data import video as video_mod
from miburi.gesture.layout import Annotation, write_annotations, write_tsn_lists

# --- video decoding ------------------------------------------------------------------------

@pytest.mark.parametrize("ext,codec", [(".mp4", "libx264"), (".avi", "mpeg4"), (".mkv", "mpeg4")])
def test_read_video_containers_and_resize(tmp_path, ext, codec):
    p = write_clip(tmp_path / f"v{ext}", codec=codec)
    info = probe_video(p)
    assert (info.width, info.height, round(info.fps)) == (64, 48, 25)
    assert info.frames == 10
    v = read_video(p)
    assert v.dtype == np.uint8 and v.shape == (10, 48, 64, 3)
    assert read_video(p, size=(32, 24), max_frames=4).shape == (4, 24, 32, 3)
    times = [t for t, _ in iter_frames(p, with_times=True)]
    assert np.allclose(np.diff(times), 1 / 25, atol=1e-3)


def test_truncated_video_reports_and_keeps_decodable_frames(tmp_path):
    full = write_clip(tmp_path / "full.mp4", n=10, opts={"movflags": "+faststart"}, fresh=True)
    cut = truncated_copy(full, tmp_path / "cut.mp4")
    with pytest.raises(TruncatedVideo) as exc:
        read_video(cut)
    assert "cut.mp4" in str(exc.value) and "truncated" in str(exc.value)
    assert exc.value.partial is not None and 0 < exc.value.partial.shape[0] < 10
    assert exc.value.expected == 10


def test_unreadable_video_names_file(tmp_path):
    bad = tmp_path / "garbage.mp4"
    bad.write_bytes(b"not a video at all" * 10)
    with pytest.raises(DataError, match="garbage.mp4"):
        read_video(bad)
    with pytest.raises(DataError, match="missing.avi"):
        probe_video(tmp_path / "missing.avi")


def test_opencv_fallback_when_pyav_cannot_open(tmp_path, monkeypatch):
    p = write_clip(tmp_path / "v.avi", codec="mpeg4")
    ref = read_video(p)

    def refuse(path):
        raise av.error.InvalidDataError(1094995529, "pretend", str(path))

    monkeypatch.setattr(video_mod, "_av_open", refuse)
    assert probe_video(p).backend == "opencv"
    v = read_video(p, size=(32, 24))
    assert v.shape == (10, 24, 32, 3)
    assert np.abs(read_video(p).astype(int) - ref).mean() < 3  # same decoder, RGB order kept


# --- MIBURI layout ---------------------------------------------------------------------------

def make_miburi(root: Path, *, annotate: bool) -> list[Annotation]:
    rows = []
    for g in ("pick-bag", "yes"):
        for rep in (1, 2, 3, 4):
            rel = f"videos/{g}/u01_r{rep}.mp4"
            write_clip(root / rel, n=4, seed=rep)
            rows.append(Annotation(rel, g, 1, rep, 4, 25.0, 64, 48, 1, 4))
    if annotate:
        write_annotations(root, rows)
        write_tsn_lists(root, rows)
    return rows


@pytest.mark.parametrize("annotate", [True, False])
def test_miburi_protocol_split(tmp_path, annotate):
    make_miburi(tmp_path, annotate=annotate)
    train, test = load_miburi(tmp_path, "train"), load_miburi(tmp_path, "test")
    assert len(train) == 6 and len(test) == 2 and len(load_miburi(tmp_path)) == 8
    assert train.classes[0] == "pick-bag" and len(train.classes) == 10
    assert [i.clip_id for i in test.items] == ["pick-bag/u01_r4", "yes/u01_r4"]
    assert [i.label for i in test.items] == [0, train.classes.index("yes")]
    assert test[0].path == tmp_path / "videos/pick-bag/u01_r4.mp4"
    assert bool(test.meta) == annotate
    assert len(parse_gesture_spec(f"miburi:{tmp_path}:test")) == 2


def test_leave_people_out_split_holds_the_named_users_out(tmp_path):
    rows = make_miburi(tmp_path, annotate=True)
    for g in ("pick-bag", "yes"):  # a second and a third person
        for user in (2, 3):
            rel = f"videos/{g}/u{user:02d}_r1.mp4"
            write_clip(tmp_path / rel, n=4, seed=user)
            rows.append(Annotation(rel, g, user, 1, 4, 25.0, 64, 48, 1, 4))
    write_annotations(tmp_path, rows)
    test = parse_gesture_spec(f"miburi:{tmp_path}:test@users=3,2")
    train = parse_gesture_spec(f"miburi:{tmp_path}:train@users=2,3")
    assert sorted(i.clip_id for i in test.items) == ["pick-bag/u02_r1", "pick-bag/u03_r1", "yes/u02_r1", "yes/u03_r1"]
    assert {i.clip_id.split("/u")[1][:2] for i in train.items} == {"01"} and len(train) == 8  # all of user 1's reps
    assert not {i.clip_id for i in test.items} & {i.clip_id for i in train.items}
    assert train.classes == test.classes
    for bad, msg in (("test@users=9", "no clips of user"), ("test@users=a", "users are numbers"),
                     ("all@users=2", "train@users"), ("test@users=", "users are numbers")):
        with pytest.raises(MiburiError, match=msg):
            parse_gesture_spec(f"miburi:{tmp_path}:{bad}")


def test_every_kth_video_spreads_over_the_classes_where_head_takes_one(tmp_path):
    make_miburi(tmp_path, annotate=True)
    everything = load_miburi(tmp_path)
    spread = everything.every(4)
    assert [i.clip_id for i in spread.items] == ["pick-bag/u01_r1", "yes/u01_r1"]
    assert {i.clip_id.split("/")[0] for i in everything.head(2).items} == {"pick-bag"}
    assert spread.name != everything.name and set(spread.meta) == {"pick-bag/u01_r1", "yes/u01_r1"}
    assert everything.every(None) is everything and everything.every(1) is everything
    assert [i.clip_id for i in everything.every(4).head(1).items] == ["pick-bag/u01_r1"]
    with pytest.raises(ValueError):
        everything.every(0)


def test_miburi_takes_its_classes_from_the_set(tmp_path):
    for g in ("wave", "none", "come-here"):  # a team's own vocabulary, no classInd.txt yet
        for u in (1, 2):
            write_clip(tmp_path / f"videos/{g}/u{u:02d}_r1.mp4", n=2)
    ds = load_miburi(tmp_path)
    assert ds.classes == ["come-here", "wave", "none"]  # sorted, the no-command class last
    assert [(i.clip_id, i.label) for i in ds.items][:3] == [("come-here/u01_r1", 0), ("come-here/u02_r1", 0),
                                                         ("wave/u01_r1", 1)]
    (tmp_path / "classInd.txt").write_text("1 wave\n2 none\n3 come-here\n")  # its order rules where present
    held = load_miburi(tmp_path, "test@users=2")
    assert held.classes == ["wave", "none", "come-here"]
    assert [(i.clip_id, i.label) for i in held.items] == [("wave/u02_r1", 0), ("none/u02_r1", 1),
                                                         ("come-here/u02_r1", 2)]
    (tmp_path / "classInd.txt").write_text("1 wave\n")  # a class it lacks goes after the listed ones
    assert load_miburi(tmp_path).classes == ["wave", "come-here", "none"]


def test_miburi_unknown_gesture_folder(tmp_path):
    make_miburi(tmp_path, annotate=True)
    write_clip(tmp_path / "videos/Wave Hello/u01_r1.mp4", n=2)
    with pytest.raises(MiburiError, match="bad gesture name 'Wave Hello'"):
        load_miburi(tmp_path)


# --- IsoGD ------------------------------------------------------------------------------------

def make_isogd(root: Path) -> Path:
    ph = root / "IsoGD_phase_1"
    lines = []
    for vid, label in (("00001", 1), ("00002", 249)):
        write_clip(ph / f"train/001/M_{vid}.avi", n=3, codec="mpeg4")
        write_clip(ph / f"train/001/K_{vid}.avi", n=3, codec="mpeg4")
        lines.append(f"train/001/M_{vid}.avi train/001/K_{vid}.avi {label}")
    (ph / "train_list.txt").write_text("\n".join(lines) + "\n")
    return ph / "train_list.txt"


def test_isogd_list(tmp_path):
    make_isogd(tmp_path)
    ds = parse_gesture_spec(f"isogd:{tmp_path}:train")
    assert len(ds.classes) == 249
    assert [(i.label, i.clip_id) for i in ds.items] == [(0, "train/001/M_00001"), (248, "train/001/M_00002")]
    assert ds[0].path.name == "M_00001.avi"
    with pytest.raises(MiburiError, match="isogd needs an option"):
        parse_gesture_spec(f"isogd:{tmp_path}")


def test_isogd_malformed_line(tmp_path):
    lst = make_isogd(tmp_path)
    lst.write_text(lst.read_text() + "train/001/M_00003.avi, oops 17 extra\n")
    with pytest.raises(MiburiError) as exc:
        load_isogd(tmp_path, "train")
    msg = str(exc.value)
    assert f"{lst}:3:" in msg and "M_00003.avi, oops 17 extra" in msg


# --- folder and UCF-style lists ----------------------------------------------------------------

def test_folder_per_class(tmp_path):
    write_clip(tmp_path / "wave/a.mp4", n=2)
    write_clip(tmp_path / "wave/b.avi", n=2, codec="mpeg4")
    write_clip(tmp_path / "point/sub/c.mkv", n=2, codec="mpeg4")
    (tmp_path / "empty").mkdir()
    ds = load_folder(tmp_path)
    assert ds.classes == ["empty", "point", "wave"]
    assert [(i.clip_id, i.label) for i in ds.items] == [("point/sub/c", 1), ("wave/a", 2), ("wave/b", 2)]


def test_ucf_lists(tmp_path):
    lists = tmp_path / "ucfTrainTestlist"
    lists.mkdir()
    (lists / "classInd.txt").write_text("1 ApplyEyeMakeup\n2 Archery\n")
    for c in ("ApplyEyeMakeup", "Archery"):
        for g in (1, 8):
            write_clip(tmp_path / f"UCF-101/{c}/v_{c}_g{g:02d}_c01.avi", n=2, codec="mpeg4")
    (lists / "trainlist01.txt").write_text(
        "ApplyEyeMakeup/v_ApplyEyeMakeup_g08_c01.avi 1\nArchery/v_Archery_g08_c01.avi 2\n")
    (lists / "testlist01.txt").write_text(
        "ApplyEyeMakeup/v_ApplyEyeMakeup_g01_c01.avi\nArchery/v_Archery_g01_c01.avi\n")
    train, test = load_ucf(tmp_path, "train"), parse_gesture_spec(f"ucf:{tmp_path}:test")
    assert train.classes == ["ApplyEyeMakeup", "Archery"]
    assert [i.label for i in train.items] == [0, 1] and [i.label for i in test.items] == [0, 1]
    assert test[1].clip_id == "Archery/v_Archery_g01_c01"
    assert len(parse_gesture_spec(f"ucf:{tmp_path}:ucfTrainTestlist/testlist01.txt")) == 2
    (lists / "trainlist01.txt").write_text("Archery/v_Archery_g08_c01.avi 7\n")
    with pytest.raises(MiburiError, match=r"trainlist01.txt:1: class index 7"):
        load_ucf(tmp_path, "train")


def test_ucf_reads_miburi_lists_and_spec_sums(tmp_path):
    make_miburi(tmp_path, annotate=True)
    train = parse_gesture_spec(f"ucf:{tmp_path}:train")
    assert [i.clip_id for i in train.items] == [i.clip_id for i in load_miburi(tmp_path, "train").items]
    both = parse_gesture_spec(f"miburi:{tmp_path}:train+miburi:{tmp_path}:test")
    assert len(both) == 8 and both.classes == train.classes
    with pytest.raises(MiburiError, match="clip ids must be unique"):
        parse_gesture_spec(f"miburi:{tmp_path}+miburi:{tmp_path}:test")
    with pytest.raises(MiburiError, match="unknown miburi option 'val'"):
        parse_gesture_spec(f"miburi:{tmp_path}:val")
    with pytest.raises(MiburiError, match="expected KIND:ROOT"):
        parse_gesture_spec(f"hmdb:{tmp_path}")
