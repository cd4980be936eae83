"""`ros:/topic` — a ROS 1 std_msgs/String publisher that survives the master going away.

rospy cannot re-init in one process and does not re-register with a restarted master, so the
publisher is a child process (miburi.ros.ros1_child) under a supervisor thread that polls the
master every `poll` s:
* master down: the child is kept — ROS 1 connections are peer-to-peer, so subscribers already
  connected still get commands — and the outage is reported once; recognition never waits;
* master back (a new pid, even if the outage fell between two polls) or child dead: a new child
  registers with the new master; the outage and the recovery are reported.
Commands sent while no child is running are counted as unsent, not queued: they would be stale.
"""

from __future__ import annotations

import sys
import threading
from typing import Any, Callable

from miburi.errors import MiburiError
from miburi.ros.names import check_topic
from miburi.ros.ros1 import RosChild, master_pid, master_uri, ros_missing

from .messages import encode


def _stderr(msg: str) -> None:
    print(f"miburi: {msg}", file=sys.stderr, flush=True)


class Ros1Sink:
    def __init__(self, topic: str, *, node: str = "miburi", latch: bool = False, queue_size: int = 10,
                 poll: float = 0.5, log: Callable[[str], None] | None = None, stats=None) -> None:
        self.topic = check_topic(topic, f"sink 'ros:{topic}'")
        self.name = f"ros:{topic}"
        missing = ros_missing()
        if missing:
            raise MiburiError(f"sink {self.name}: {missing}")
        self.node, self.latch, self.queue_size, self.poll = node, latch, queue_size, poll
        self.log, self.stats = log or _stderr, stats
        self.uri = master_uri()
        self._child: RosChild | None = None
        self._pid: int | None = None
        self._up = False
        self.sent = self.published = self.unsent = self.restarts = 0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._check()
        if not self._up:
            self.log(f"ROS master {self.uri} is not reachable: recognising anyway; "
                     f"{self.name} publishes once it is up")
        self._thread = threading.Thread(target=self._supervise, daemon=True, name="ros1-sink")
        self._thread.start()

    # -- supervision -----------------------------------------------------------------------
    def _supervise(self) -> None:
        while not self._stop.wait(self.poll):
            try:
                self._check()
            except Exception as exc:  # noqa: BLE001 - the supervisor must outlive any hiccup
                self.log(f"{self.name}: supervisor error: {exc}")

    def _check(self) -> None:
        pid = master_pid(self.uri, timeout=min(1.0, max(self.poll, 0.2)))
        with self._lock:
            if pid is None:
                if self._up:
                    self._up = False
                    self._event(f"ROS master {self.uri} went down: still recognising; "
                                f"{self.name} reaches only subscribers already connected")
                return
            restarted = self._pid is not None and pid != self._pid
            dead = self._child is not None and not self._child.alive()
            if self._child is None or restarted or dead:
                why = ("master restarted" if restarted else
                       f"publisher exited ({self._child.last_error()})" if dead else "")
                self._spawn(why)
            elif not self._up:
                self._event(f"ROS master {self.uri} is back (same master): {self.name} continues")
            self._pid, self._up = pid, True

    def _spawn(self, why: str) -> None:
        if self._child is not None:
            self._child.stop()
            self.restarts += 1
        args = ["--node", self.node, "--queue-size", str(self.queue_size)] + (["--latch"] if self.latch else [])
        self._child = child = RosChild("pub-string", self.topic, *args)
        threading.Thread(target=self._acks, args=(child,), daemon=True).start()
        if why:
            self._event(f"{why}: publisher restarted on {self.name} ({self.uri})")

    def _acks(self, child: RosChild) -> None:
        for line in child.lines():
            if line.startswith("sent"):
                with self._lock:
                    self.published += 1
                if self.stats is not None:
                    self.stats.count("ros_published")

    def _event(self, msg: str) -> None:
        self.log(msg)
        if self.stats is not None:
            self.stats.event(msg)

    # -- sink ------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._up and self._child is not None and self._child.alive()

    def send(self, message: dict[str, Any]) -> bool:
        with self._lock:
            child = self._child
            if child is None or not child.alive():
                self.unsent += 1
                if self.stats is not None:
                    self.stats.count("ros_unsent")
                return False
            try:
                child.proc.stdin.write(encode(message) + "\n")
                child.proc.stdin.flush()
            except (BrokenPipeError, OSError, ValueError):
                self.unsent += 1
                return False
            self.sent += 1
            return True

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        with self._lock:
            if self._child is not None:
                child, self._child = self._child, None
                try:
                    child.proc.stdin.close()  # the child publishes what it has, then exits
                    child.proc.wait(5.0)
                except Exception:  # noqa: BLE001
                    pass
                child.stop()
