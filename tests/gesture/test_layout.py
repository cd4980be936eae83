"""The MIBURI layout contract: clip ids, annotations, protocol split and UCF101/TSN lists."""

from __future__ import annotations

import pytest

from miburi.errors import MiburiError
from miburi.gesture.layout import (
    ANNOTATION_COLUMNS,
    CLASSES,
    GESTURES,
    Annotation,
    ClipId,
    class_index,
    clip_id,
    parse_clip_id,
    protocol_split,
    read_annotations,
    read_class_index,
    read_split_list,
    scan_videos,
    video_path,
    write_annotations,
    write_tsn_lists,
)


def _rows(gestures=("pick-bag", "no"), users=(1, 2), reps=(1, 2, 3, 4)):
    return [Annotation(f"videos/{g}/u{u:02d}_r{r}.mp4", g, u, r, 100, 30.0, 640, 480, 10, 90)
            for g in gestures for u in users for r in reps]


def test_ten_gestures_in_paper_order():
    assert GESTURES == ("pick-bag", "drop-bag", "follow-me", "stop-follow-me", "bring-drink",
                        "bring-food", "on-the-left", "on-the-right", "yes", "no")
    assert CLASSES[-1] == "none"


def test_clip_ids_round_trip_and_tolerate_paths():
    c = parse_clip_id("bring-food/u07_r3")
    assert c == ClipId("bring-food", 7, 3) and str(c) == "bring-food/u07_r3" and c.split == "train"
    assert parse_clip_id("videos/no/u12_r4.mp4") == ClipId("no", 12, 4)
    assert parse_clip_id("no/u12_r4").split == "test"
    assert clip_id("yes", 3, 1) == "yes/u03_r1"
    assert video_path("/r", "yes/u03_r1").as_posix() == "/r/videos/yes/u03_r1.mp4"


@pytest.mark.parametrize("bad", ["Pick-Bag/u01_r1", "-x/u01_r1", "yes/01_r1", "yes", "yes/u01"])
def test_bad_clip_ids_name_the_value(bad):
    with pytest.raises(MiburiError, match=bad.split("/")[0]):
        parse_clip_id(bad)


def test_annotations_round_trip_sorted_and_atomic(tmp_path):
    rows = _rows()[::-1]
    write_annotations(tmp_path, rows)
    header = (tmp_path / "annotations.csv").read_text().splitlines()[0]
    assert header.split(",") == list(ANNOTATION_COLUMNS)
    back = read_annotations(tmp_path)
    assert back == sorted(rows, key=lambda a: (CLASSES.index(a.gesture), a.user, a.repetition))
    assert [p.name for p in tmp_path.iterdir()] == ["annotations.csv"]  # no temp file left


def test_unknown_gesture_in_annotations_is_named(tmp_path):
    write_annotations(tmp_path, _rows(gestures=("yes",), users=(1,), reps=(1,)))
    p = tmp_path / "annotations.csv"
    p.write_text(p.read_text().replace(",yes,", ",Wave Hello,"))
    with pytest.raises(MiburiError, match="bad gesture name 'Wave Hello' in .*annotations.csv:2"):
        read_annotations(tmp_path)


def test_bad_gesture_folder_is_named(tmp_path):
    for g in ("yes", "dance-2"):  # a class of one's own is a class like the paper's
        (tmp_path / "videos" / g).mkdir(parents=True)
        (tmp_path / "videos" / g / "u01_r1.mp4").write_bytes(b"")
    assert [str(c) for c, _ in scan_videos(tmp_path)] == ["dance-2/u01_r1", "yes/u01_r1"]
    (tmp_path / "videos" / "Dance_3").mkdir()
    with pytest.raises(MiburiError, match="bad gesture name 'Dance_3'.*lowercase letters, digits and '-'"):
        scan_videos(tmp_path)


def test_protocol_reps_1_to_3_train_rep_4_tests():
    train, test = protocol_split(_rows())
    assert {a.repetition for a in train} == {1, 2, 3} and {a.repetition for a in test} == {4}
    assert len(train) == 12 and len(test) == 4


def test_tsn_lists(tmp_path):
    rows = _rows() + [Annotation("videos/none/u01_r1.mp4", "none", 1, 1, 50, 30.0, 640, 480, 1, 50)]
    write_tsn_lists(tmp_path, rows)
    ind = (tmp_path / "classInd.txt").read_text().splitlines()
    assert ind[0] == "1 pick-bag" and ind[9] == "10 no" and ind[10] == "11 none" and len(ind) == 11
    train = (tmp_path / "trainlist.txt").read_text().splitlines()
    test = (tmp_path / "testlist.txt").read_text().splitlines()
    assert train[0] == "pick-bag/u01_r1.mp4 1" and "no/u02_r3.mp4 10" in train and "none/u01_r1.mp4 11" in train
    assert test == ["pick-bag/u01_r4.mp4", "pick-bag/u02_r4.mp4", "no/u01_r4.mp4", "no/u02_r4.mp4"]
    assert read_class_index(tmp_path / "classInd.txt") == class_index(include_none=True)
    assert read_split_list(tmp_path / "testlist.txt")[2] == ("no/u01_r4.mp4", 9)
    assert read_split_list(tmp_path / "trainlist.txt")[0] == ("pick-bag/u01_r1.mp4", 0)
    write_tsn_lists(tmp_path, _rows())  # without `none` rows there are ten classes
    assert len((tmp_path / "classInd.txt").read_text().splitlines()) == 10
