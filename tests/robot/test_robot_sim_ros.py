"""robot-sim listening on the ROS topic that `miburi run`'s sink publishes to."""

import subprocess
import sys
import time
import xmlrpc.client

from miburi.robot.commands import load_commands
from miburi.robot.sinks import open_sink

TOPIC = "/miburi/command"


def _subscribed(uri: str) -> bool:
    _c, _m, (_pubs, subs, _srvs) = xmlrpc.client.ServerProxy(uri).getSystemState("/test")
    return any(name == TOPIC and nodes for name, nodes in subs)


def test_dialogue_over_ros(ros_master):
    sim = subprocess.Popen([sys.executable, "-m", "miburi", "robot-sim", "--topic", TOPIC, "--duration", "20"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sink = open_sink(f"ros:{TOPIC}", node="miburi_test", log=lambda m: None)
    try:
        deadline = time.monotonic() + 20
        while not _subscribed(ros_master.uri) and time.monotonic() < deadline:
            time.sleep(0.1)
        cmds = load_commands().commands
        for seq, g in enumerate(["bring-drink", "on-the-left", "yes"]):
            assert sink.send({"seq": seq, "gesture": g, "command": cmds[g]})
        said = []
        while len(said) < 3:
            line = sim.stdout.readline()
            assert line, sim.stderr.read()
            said.append(line.strip())
        assert said == ["robot: bring the drink? (left or right? yes/no)",
                        "robot: bring the drink (on the left)? (yes/no)",
                        "robot: executing: bring the drink (on the left)"]
    finally:
        sink.close()
        sim.terminate()
        sim.wait(10)


def test_duration_ends_robot_sim_without_a_master(tmp_path):
    """`--duration` is a promise even when no ROS master ever answers (it used to wait forever)."""
    import shutil
    import subprocess
    import sys
    import time

    import pytest

    from miburi.ros.ros1 import ros_missing

    why = ros_missing() or (None if shutil.which("rosmaster") else "rosmaster not installed")
    if why:
        pytest.skip(f"ROS 1 not available: {why} (run tools/ros_venv.sh as root)")
    env = {**__import__("os").environ, "ROS_MASTER_URI": "http://127.0.0.1:9", "ROS_HOME": str(tmp_path)}
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "miburi", "robot-sim", "--topic", "/miburi/command", "--duration", "1.5"],
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert time.monotonic() - t0 < 30 and "not reachable" in proc.stderr
