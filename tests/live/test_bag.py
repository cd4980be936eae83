"""ROS bags in and out: bags written here with rosbags (ROS 1 and ROS 2, sqlite3 and mcap, raw
and compressed images) play through `miburi run`, `--sink bag:` writes commands that read back,
`miburi record` cuts a clip out of a bag, and a foreign or truncated file is a clear error."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from live_clips import CLASSES, FLOW_SIZE, FPS, RIGHT, HorizontalMotion, render
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from miburi.cli.main import main
from miburi.gesture.data import load_miburi, probe_video
from miburi.live.recognizer import save_window_model
from miburi.ros.bag import BagImages

T0 = 1_700_000_000 * 10**9  # a plausible epoch: bags hold absolute times


def write_bag(path, frames, *, ros: int = 1, compressed: bool = False, storage=StoragePlugin.SQLITE3,
              topic="/camera/image_raw", extra_topic: str | None = "/chatter", stamps: bool = True):
    """Frames as sensor_msgs/Image (bgr8, padded rows) or CompressedImage (JPEG) at FPS."""
    store = get_typestore(Stores.ROS1_NOETIC if ros == 1 else Stores.LATEST)
    T = store.types
    Image, Compressed, Header, Time, String = (T["sensor_msgs/msg/Image"], T["sensor_msgs/msg/CompressedImage"],
                                               T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"],
                                               T["std_msgs/msg/String"])
    writer = Writer1(path) if ros == 1 else Writer2(path, version=9, storage_plugin=storage)
    ser = store.serialize_ros1 if ros == 1 else store.serialize_cdr
    kind = "sensor_msgs/msg/CompressedImage" if compressed else "sensor_msgs/msg/Image"
    with writer:
        extra = writer.add_connection(extra_topic, "std_msgs/msg/String", typestore=store) if extra_topic else None
        conn = writer.add_connection(topic, kind, typestore=store)
        for i, rgb in enumerate(frames):
            ns = T0 + i * 10**9 // FPS
            stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9) if stamps else Time(sec=0, nanosec=0)
            header = Header(seq=i, stamp=stamp, frame_id="cam") if ros == 1 else Header(stamp=stamp, frame_id="cam")
            bgr = np.ascontiguousarray(rgb[..., ::-1])
            if compressed:
                ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 95])
                msg = Compressed(header=header, format="jpeg", data=buf.ravel())
            else:
                h, w = bgr.shape[:2]
                padded = np.zeros((h, w * 3 + 4), np.uint8)  # rows padded to `step`
                padded[:, :w * 3] = bgr.reshape(h, -1)
                msg = Image(header=header, height=h, width=w, encoding="bgr8", is_bigendian=0, step=w * 3 + 4,
                            data=padded.ravel())
            writer.write(conn, ns + 5_000_000, ser(msg, kind))  # recorded 5 ms after capture
            if extra is not None and i % 10 == 0:
                writer.write(extra, ns, ser(String(data="hello"), "std_msgs/msg/String"))
    return path


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    d = tmp_path_factory.mktemp("bagmodel")
    return save_window_model(d / "model", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE, snippets=5,
                             flow_method="dis-fast")


@pytest.mark.slow
@pytest.mark.parametrize("ros, compressed, storage", [
    (1, False, None), (1, True, None), (2, False, StoragePlugin.SQLITE3), (2, True, StoragePlugin.MCAP)])
def test_a_bag_plays_through_run_like_the_video(model, tmp_path, capsys, ros, compressed, storage):
    frames = render(RIGHT)
    bag = write_bag(tmp_path / ("cam.bag" if ros == 1 else "cam"), frames, ros=ros, compressed=compressed,
                    storage=storage)
    images = BagImages(bag)  # the first image topic, though another topic comes first in the bag
    got = list(images.frames())
    images.close()
    assert images.topic == "/camera/image_raw" and len(got) == len(frames)
    assert [round(t * FPS, 3) for t, _ in got[:3]] == [0.0, 1.0, 2.0]  # header stamps, from the first image
    err = np.abs(got[20][1].astype(int) - frames[20]).mean()
    swapped = np.abs(got[20][1][..., ::-1].astype(int) - frames[20]).mean()
    assert err < (12.0 if compressed else 1e-9) and swapped > 2 * err  # raw bgr8, padded rows: exact; JPEG: RGB, close
    out = tmp_path / ("cmds.bag" if ros == 1 else "cmds")
    rc = main(["run", "--source", f"bag:{bag}", "--model", str(model), "--sink", "stdout", "--sink", f"bag:{out}"])
    printed = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert rc == 0 and [m["gesture"] for m in printed] == ["on-the-right"]
    with AnyReader([out]) as reader:
        (conn,) = reader.connections
        assert conn.topic == "/miburi/command" and conn.msgtype == "std_msgs/msg/String"
        sent = [json.loads(reader.deserialize(raw, conn.msgtype).data) for _, _, raw in reader.messages()]
    assert sent == printed  # the same JSON as every other sink


@pytest.mark.slow
def test_topics_times_and_realtime_pacing(model, tmp_path, capsys):
    frames = render(RIGHT)[:20]
    bag = write_bag(tmp_path / "two.bag", frames, topic="/front/image", stamps=False)
    b = BagImages(f"{bag}", "/front/image")
    times = [t for t, _ in b.frames()]
    b.close()
    assert times[0] == 0 and abs(times[1] - 1 / FPS) < 1e-6  # no header stamps: the bag's record times
    assert main(["run", "--source", f"bag:{bag}:/front/image", "--model", str(model), "--realtime", "--stats"]) == 0
    assert "dropped_capture=0" in capsys.readouterr().err


@pytest.mark.parametrize("make, words", [
    (lambda p: p.write_bytes(b"#ROSBAG V2.0\n" + b"\0" * 40), "not a readable ROS bag"),
    (lambda p: p.write_text("just text\n"), "not a readable ROS bag"),
    (lambda p: p.write_bytes(write_bag(p.with_suffix(".full.bag"), render(RIGHT)[:6]).read_bytes()[:3000]),
     "not a readable ROS bag"),
])
def test_foreign_and_truncated_files_are_clear_errors(model, tmp_path, capsys, make, words):
    bad = tmp_path / "bad.bag"
    make(bad)
    assert main(["run", "--source", f"bag:{bad}", "--model", str(model)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"miburi: error: {bad}: {words}") and "\n" not in err


def test_a_bag_without_the_topic_names_what_it_has(model, tmp_path, capsys):
    bag = write_bag(tmp_path / "cam.bag", render(RIGHT)[:4])
    assert main(["run", "--source", f"bag:{bag}:/rear/image", "--model", str(model)]) == 2
    assert (f"{bag}: no topic /rear/image; it has /chatter (std_msgs/msg/String), "
            "/camera/image_raw (sensor_msgs/msg/Image)") in capsys.readouterr().err
    assert main(["run", "--source", f"bag:{bag}:/chatter", "--model", str(model)]) == 2
    assert "topic /chatter is std_msgs/msg/String, not sensor_msgs/Image" in capsys.readouterr().err
    text_only = tmp_path / "text"
    store = get_typestore(Stores.LATEST)
    with Writer2(text_only, version=9) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        w.write(c, T0, store.serialize_cdr(store.types["std_msgs/msg/String"](data="x"), "std_msgs/msg/String"))
    assert main(["run", "--source", f"bag:{text_only}", "--model", str(model)]) == 2
    assert "no sensor_msgs/Image or CompressedImage topic; it has /chatter" in capsys.readouterr().err
    assert main(["run", "--source", f"bag:{tmp_path / 'missing.bag'}", "--model", str(model)]) == 2
    assert "no such bag" in capsys.readouterr().err


def test_a_bag_sink_never_replaces_a_file(model, tmp_path, capsys):
    clip = write_bag(tmp_path / "cam.bag", render(RIGHT)[:4])
    out = tmp_path / "cmds.bag"
    out.write_text("keep me")
    assert main(["run", "--source", f"bag:{clip}", "--model", str(model), "--sink", f"bag:{out}"]) == 2
    assert "exists; a bag is written new" in capsys.readouterr().err and out.read_text() == "keep me"


def test_record_cuts_a_clip_out_of_a_bag(tmp_path, capsys):
    frames = render(RIGHT)  # 60 frames at 15 fps
    bag = write_bag(tmp_path / "robot", frames, ros=2, compressed=True, storage=StoragePlugin.MCAP)
    root = tmp_path / "ours"
    assert main(["record", "--source", f"bag:{bag}:/camera/image_raw", "--start", "1", "--end", "2.5",
                 "--gesture", "swipe-right", "--user", "1", "--out", str(root)]) == 0
    ann = load_miburi(root).meta["swipe-right/u01_r1"]
    info = probe_video(root / ann["path"])
    assert ann["frames"] == info.frames == 23 and abs(info.fps - FPS) < 0.01  # [1, 2.5) s of 15 fps
    assert main(["record", "--source", f"bag:{bag}", "--start", "9", "--gesture", "swipe-right", "--user", "1",
                 "--out", str(root)]) == 2
    assert "0 image(s) of /camera/image_raw in [9.0, end] s" in capsys.readouterr().err


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_a_truncated_ros2_bag_is_a_clear_error(model, tmp_path, capsys, storage):
    bag = write_bag(tmp_path / "r2", render(RIGHT)[:6], ros=2, compressed=True, storage=storage)
    data = next(f for f in bag.iterdir() if f.name != "metadata.yaml")
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    assert main(["run", "--source", f"bag:{bag}", "--model", str(model)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"miburi: error: {bag}: not a readable ROS bag (") and "\n" not in err
