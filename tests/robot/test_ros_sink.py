"""The ROS 1 sink against a real master and a rospy subscriber in another process."""

import json
import queue
import threading
import time

from miburi.robot.sinks import open_sink
from miburi.ros.ros1 import RosChild

TOPIC = "/miburi/command"


def _subscriber() -> RosChild:
    """A rospy subscriber process; its messages land in `sub.inbox` (a queue)."""
    sub = RosChild("sub-string", TOPIC, "--node", "test_listener")
    assert sub.proc.stdout.readline().strip() == "ready"
    inbox = sub.inbox = queue.Queue()
    threading.Thread(target=lambda: [inbox.put(ln) for ln in sub.lines()], daemon=True).start()
    return sub


def _read(sub: RosChild, n: int, timeout: float = 10.0) -> list[dict]:
    out, deadline = [], time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        try:
            out.append(json.loads(sub.inbox.get(timeout=max(0.01, deadline - time.monotonic()))))
        except queue.Empty:
            break
    return out


def _wait(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.05)
    return cond()


def test_subscriber_receives_exactly_the_commands(ros_master):
    sub = _subscriber()
    logs = []
    sink = open_sink(f"ros:{TOPIC}", node="miburi_test", log=logs.append)
    try:
        msgs = [{"seq": i, "gesture": g, "command": {"action": g}} for i, g in enumerate(["yes", "no", "pick-bag"])]
        for m in msgs:
            assert sink.send(m)
        got = _read(sub, 3)
        time.sleep(0.3)
        got += _read(sub, 1, timeout=0.3)  # nothing more may arrive
        assert got == msgs
        assert _wait(lambda: sink.published == 3)
    finally:
        sink.close()
        sub.stop()


def test_master_restart_mid_run(ros_master):
    logs = []
    sink = open_sink(f"ros:{TOPIC}", node="miburi_test", log=logs.append)
    sub = _subscriber()
    try:
        assert sink.send({"seq": 0}) and _read(sub, 1) == [{"seq": 0}]
        ros_master.stop()
        assert _wait(lambda: not sink.connected or any("went down" in m for m in logs))
        # still usable while down: connected peers keep receiving, nothing blocks or raises
        t0 = time.monotonic()
        sink.send({"seq": 1})
        assert time.monotonic() - t0 < 0.5
        assert _read(sub, 1) == [{"seq": 1}]
        sub.stop()
        ros_master.start()  # same port, new pid: the sink must notice and re-register
        assert _wait(lambda: any("restarted" in m for m in logs)), logs
        sub2 = _subscriber()
        try:
            for i in range(2, 5):
                sink.send({"seq": i})
            assert _read(sub2, 3) == [{"seq": 2}, {"seq": 3}, {"seq": 4}]
        finally:
            sub2.stop()
        assert sink.restarts == 1
    finally:
        sink.close()
        sub.stop()


def test_master_down_at_start_then_up(tmp_path, ros_master):
    ros_master.stop()
    logs = []
    sink = open_sink(f"ros:{TOPIC}", node="miburi_test", log=logs.append)
    try:
        assert "not reachable" in logs[0]
        assert sink.send({"seq": 0}) is False and sink.unsent == 1
        ros_master.start()
        sub = _subscriber()
        try:
            assert _wait(lambda: sink.connected)
            sink.send({"seq": 1})
            assert _read(sub, 1) == [{"seq": 1}]
        finally:
            sub.stop()
    finally:
        sink.close()
