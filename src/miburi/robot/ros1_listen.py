"""Subscribe to a ROS 1 String topic and survive master restarts (robot-sim's input).

Same design as the sink: the rospy subscriber is a child process, replaced when the master
comes back with a new pid (rospy would not re-register on its own)."""

from __future__ import annotations

import queue
import sys
import threading
import time
from typing import Callable, Iterator

from miburi.errors import MiburiError
from miburi.ros.ros1 import RosChild, master_pid, master_uri, ros_missing


class Ros1Listener:
    def __init__(self, topic: str, *, node: str = "miburi_robot_sim", poll: float = 0.5,
                 log: Callable[[str], None] | None = None) -> None:
        missing = ros_missing()
        if missing:
            raise MiburiError(f"ros:{topic}: {missing}")
        self.topic, self.node, self.poll = topic, node, poll
        self.log = log or (lambda m: print(f"miburi: {m}", file=sys.stderr, flush=True))
        self.uri = master_uri()
        self.lines: queue.Queue[str] = queue.Queue()
        self._child: RosChild | None = None
        self._pid: int | None = None
        self._stop = threading.Event()
        self._up: bool | None = None
        self._thread = threading.Thread(target=self._supervise, daemon=True, name="ros1-listen")
        self._thread.start()

    def _supervise(self) -> None:
        while True:
            pid = master_pid(self.uri, timeout=min(1.0, max(self.poll, 0.2)))
            if pid is None and self._up is not False:
                self.log(f"ROS master {self.uri} not reachable; waiting for it")
                self._up = False
            elif pid is not None:
                dead = self._child is not None and not self._child.alive()
                if self._child is None or dead or pid != self._pid:
                    if self._child is not None:
                        self._child.stop()
                    self._child = RosChild("sub-string", self.topic, "--node", self.node)
                    threading.Thread(target=self._read, args=(self._child,), daemon=True).start()
                    self.log(f"listening on ros:{self.topic} ({self.uri})")
                self._pid, self._up = pid, True
            if self._stop.wait(self.poll):
                return

    def _read(self, child: RosChild) -> None:
        for line in child.lines():
            if line.strip() and line.strip() != "ready":
                self.lines.put(line.rstrip("\n"))

    def __iter__(self) -> Iterator[str]:
        return self.until(None)

    def until(self, deadline: float | None) -> Iterator[str]:
        """Lines as they come, ending at `deadline` (time.monotonic()) even if none ever comes
        (no master, nobody publishing)."""
        while not self._stop.is_set() and (deadline is None or time.monotonic() < deadline):
            try:
                yield self.lines.get(timeout=0.2)
            except queue.Empty:
                continue

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        if self._child is not None:
            self._child.stop()
