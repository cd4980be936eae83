"""ROS 1 `.bag` files and ROS 2 bag folders (sqlite3 or mcap) through the pure-Python
`rosbags`, so a robot's recordings play through miburi without a ROS install.

Images are sensor_msgs/Image (any encoding `image.decode_image` knows) or CompressedImage
(JPEG/PNG). A frame's time is its header stamp where the recorder set one — the camera's
capture time — else the time the bag recorded it; times are seconds from the first image.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Iterator

import numpy as np

from miburi.errors import DataError, MiburiError

from .image import decode_image
from .names import check_topic

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
STRING = "std_msgs/msg/String"
COMMAND_TOPIC = "/miburi/command"


def parse_bag_spec(spec: str, *, what: str = "source") -> tuple[Path, str | None]:
    """'FILE[:TOPIC]' (the part after 'bag:') -> (path, topic or None). A topic starts with '/',
    so a path holding ':' still parses."""
    path, sep, topic = spec.rpartition(":")
    if not sep or not topic.startswith("/") or not path:
        path, topic = spec, None
    if not path:
        raise MiburiError(f"{what} 'bag:{spec}': expected bag:FILE or bag:FILE:/topic")
    if topic is not None:
        check_topic(topic, f"{what} 'bag:{spec}'")
    return Path(path), topic


def _reader(path: Path):
    from rosbags.highlevel import AnyReader, AnyReaderError

    if not path.exists():
        raise MiburiError(f"{path}: no such bag (a ROS 1 .bag file or a ROS 2 bag folder)")
    try:
        reader = AnyReader([path])
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{path}: not a readable ROS bag ({why[:200]})") from None
    return reader


def _stamp_ns(msg) -> int:
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    return 0 if stamp is None else int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def image_from_message(msg, msgtype: str) -> np.ndarray:
    """(H,W,3) uint8 RGB from a deserialized Image or CompressedImage; DataError if it cannot."""
    if msgtype == COMPRESSED:
        import cv2

        bgr = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            raise DataError(f"compressed image ({msg.format or 'no format'}) does not decode")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    return decode_image(msg.encoding, int(msg.height), int(msg.width), int(msg.step), bytes(msg.data),
                        bool(msg.is_bigendian))


class BagImages:
    """One image topic of a bag, in time order. `topic=None` takes the bag's first image topic."""

    def __init__(self, path: str | Path, topic: str | None = None) -> None:
        self.path = Path(path)
        self.reader = _reader(self.path)
        try:
            self.connections = self._pick(topic)
        except BaseException:
            self.reader.close()
            raise
        self.topic, self.msgtype = self.connections[0].topic, self.connections[0].msgtype
        self.count = sum(c.msgcount for c in self.connections)
        if self.count == 0:
            self.reader.close()
            raise DataError(f"{self.path}: topic {self.topic} holds no images")
        span = (self.reader.end_time - self.reader.start_time) / 1e9
        self.fps = (self.count - 1) / span if self.count > 1 and span > 0 else None  # bag times: a first guess

    def _pick(self, topic: str | None):
        conns = self.reader.connections
        images = [c for c in conns if c.msgtype in (IMAGE, COMPRESSED)]
        listing = ", ".join(f"{t} ({m})" for t, m in dict.fromkeys((c.topic, c.msgtype) for c in conns)) or "no topics"
        if topic is None:
            if not images:
                raise DataError(f"{self.path}: no sensor_msgs/Image or CompressedImage topic; it has {listing}")
            topic = images[0].topic
        chosen = [c for c in conns if c.topic == topic]
        if not chosen:
            raise DataError(f"{self.path}: no topic {topic}; it has {listing}")
        if chosen[0].msgtype not in (IMAGE, COMPRESSED):
            raise DataError(f"{self.path}: topic {topic} is {chosen[0].msgtype}, not sensor_msgs/Image or CompressedImage")
        return chosen

    def frames(self) -> Iterator[tuple[float, np.ndarray | None]]:
        """(seconds from the first image, RGB image or None where a message does not decode)."""
        from rosbags.highlevel import AnyReaderError

        t0, use_stamps = None, None
        try:
            for conn, bag_ns, raw in self.reader.messages(connections=self.connections):
                try:
                    msg = self.reader.deserialize(raw, conn.msgtype)
                except AnyReaderError:
                    msg = None
                stamp = _stamp_ns(msg) if msg is not None else 0
                if use_stamps is None:
                    use_stamps = stamp > 0
                ns = stamp if use_stamps and stamp > 0 else bag_ns
                t0 = ns if t0 is None else t0
                try:
                    image = image_from_message(msg, conn.msgtype) if msg is not None else None
                except DataError:
                    image = None
                yield (ns - t0) / 1e9, image
        except AnyReaderError as exc:  # a chunk damaged past the index
            raise DataError(f"{self.path}: damaged ({str(exc)[:200]})") from None

    def close(self) -> None:
        self.reader.close()


class BagWriter:
    """Text messages (std_msgs/String) into a new bag: ROS 1 where the path ends in `.bag`,
    else a ROS 2 bag folder (mcap, the rosbag2 default since Iron). A bag is never appended to:
    an existing path is an error, as rosbag and ros2 bag record refuse it."""

    def __init__(self, path: str | Path, topic: str = COMMAND_TOPIC) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.path, self.topic = Path(path), topic
        if self.path.exists() or self.path.is_symlink():
            raise MiburiError(f"{self.path}: exists; a bag is written new (remove it or name another)")
        self.ros1 = self.path.suffix == ".bag"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if self.ros1:
                from rosbags.rosbag1 import Writer

                self.store = get_typestore(Stores.ROS1_NOETIC)
                self.writer = Writer(self.path)
            else:
                from rosbags.rosbag2 import StoragePlugin, Writer

                self.store = get_typestore(Stores.LATEST)
                self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
            self.writer.open()
            self.conn = self.writer.add_connection(topic, STRING, typestore=self.store)
        except OSError as exc:
            raise MiburiError(f"{self.path}: cannot write a bag ({exc.strerror or exc})") from None
        self.String = self.store.types[STRING]

    def write(self, text: str, *, ns: int | None = None) -> None:
        msg = self.String(data=text)
        data = self.store.serialize_ros1(msg, STRING) if self.ros1 else self.store.serialize_cdr(msg, STRING)
        self.writer.write(self.conn, time.time_ns() if ns is None else int(ns), data)

    def close(self) -> None:
        self.writer.close()
