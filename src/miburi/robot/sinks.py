"""Where commands go: `stdout`, `jsonl:FILE`, `ros:/topic` (ROS 1), `ros2:/topic` (rclpy),
`bag:FILE[:TOPIC]` (a ROS 1 .bag or a ROS 2 bag folder, std_msgs/String).

Every sink receives the same JSON object (see `command_message`), one per recognised gesture,
so a robot integration can be developed against stdout or a file and deployed on ROS unchanged.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Callable

from miburi.errors import MiburiError

from .messages import Sink, encode


class StdoutSink:
    name = "stdout"

    def __init__(self, stream=None) -> None:
        self.stream = stream or sys.stdout

    def send(self, message: dict[str, Any]) -> bool:
        self.stream.write(encode(message) + "\n")
        self.stream.flush()
        return True

    def close(self) -> None:
        pass


class JsonlSink:
    """Appends one line per command, flushed at once: a crash loses nothing already sent."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = f"jsonl:{self.path}"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.fh = open(self.path, "a", encoding="utf-8")
        except OSError as exc:
            raise MiburiError(f"{self.path}: cannot open command log ({exc.strerror or exc})") from None

    def send(self, message: dict[str, Any]) -> bool:
        self.fh.write(encode(message) + "\n")
        self.fh.flush()
        return True

    def close(self) -> None:
        self.fh.close()


class BagSink:
    """Each command as a std_msgs/String of the same JSON, on TOPIC (default /miburi/command),
    stamped with the time it was sent: replayed with `rosbag play` / `ros2 bag play`, the robot
    sees what it would have seen live. The bag is complete once closed (the run's end, Ctrl-C or
    SIGTERM)."""

    def __init__(self, spec: str) -> None:
        from miburi.ros.bag import COMMAND_TOPIC, BagWriter, parse_bag_spec

        path, topic = parse_bag_spec(spec, what="sink")
        self.writer = BagWriter(path, topic or COMMAND_TOPIC)
        self.name = f"bag:{path}"

    def send(self, message: dict[str, Any]) -> bool:
        self.writer.write(encode(message))
        return True

    def close(self) -> None:
        self.writer.close()


class DispatcherSink:
    """Hands each command straight to an in-process robot (`Dispatcher`), no middleware: what
    `miburi demo` does, and a way to test a dispatcher subclass against the live pipeline."""

    name = "robot-sim"

    def __init__(self, dispatcher, *, say: Callable[[str, dict], None] | None = None) -> None:
        self.dispatcher, self.say = dispatcher, say
        self.messages: list[dict[str, Any]] = []

    def send(self, message: dict[str, Any]) -> bool:
        self.messages.append(message)
        for sentence in self.dispatcher.handle(message):
            if self.say is not None:
                self.say(sentence, message)
        return True

    def close(self) -> None:
        pass


def open_sink(spec: str, *, node: str = "miburi", latch: bool = False, queue_size: int = 10,
              log: Callable[[str], None] | None = None, stats=None) -> Sink:
    if spec in ("stdout", "-"):
        return StdoutSink()
    if spec.startswith("jsonl:") and len(spec) > 6:
        return JsonlSink(spec[6:])
    if spec.startswith("bag:") and len(spec) > 4:
        return BagSink(spec[4:])
    if spec.startswith("ros:"):
        from .ros1_sink import Ros1Sink

        return Ros1Sink(spec[4:], node=node, latch=latch, queue_size=queue_size, log=log, stats=stats)
    if spec.startswith("ros2:"):
        from .ros2_sink import Ros2Sink

        return Ros2Sink(spec[5:], node=node, latch=latch, queue_size=queue_size)
    raise MiburiError(f"sink {spec!r}: expected stdout, jsonl:FILE, bag:FILE, ros:/topic or ros2:/topic")
