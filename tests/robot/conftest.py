"""A private ROS 1 master per test (real `rosmaster --core` on a free port), or a skip saying why."""

import shutil

import pytest

from miburi.ros.ros1 import RosMaster, ros_missing


@pytest.fixture
def ros_master(tmp_path, monkeypatch):
    why = ros_missing() or (None if shutil.which("rosmaster") else "rosmaster not installed")
    if why:
        pytest.skip(f"ROS 1 not available: {why} (run tools/ros_venv.sh as root)")
    master = RosMaster(home=tmp_path / "ros")
    monkeypatch.setenv("ROS_MASTER_URI", master.uri)
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "ros"))
    master.start()
    yield master
    master.stop()
