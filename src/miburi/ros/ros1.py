"""ROS 1 plumbing shared by the ROS image source, the command sink and robot-sim.

rospy allows one `init_node` per process and never re-registers with a restarted master, so
all rospy work happens in a child process (`miburi.ros.ros1_child`) that the parent watches:
the parent polls the master over XML-RPC (cheap, with a timeout, no rospy needed) and replaces
the child when the master comes back — a new master pid means a restart, even one between
polls. The parent itself never imports rospy, so it keeps recognising while ROS is down.
"""

from __future__ import annotations

import collections
import http.client
import importlib.util
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import xmlrpc.client
from pathlib import Path

DEFAULT_MASTER = "http://localhost:11311"


def master_uri() -> str:
    return os.environ.get("ROS_MASTER_URI", DEFAULT_MASTER)


def ros_missing() -> str | None:
    """Why ROS 1 cannot be used here (None when rospy imports)."""
    if importlib.util.find_spec("rospy") is None:
        return "rospy is not importable (apt-get install python3-rospy; then tools/ros_venv.sh)"
    return None


class _TimeoutTransport(xmlrpc.client.Transport):
    def __init__(self, timeout: float) -> None:
        super().__init__()
        self.timeout = timeout

    def make_connection(self, host):
        conn = http.client.HTTPConnection(host, timeout=self.timeout)
        self._connection = host, conn
        return conn


def master_pid(uri: str | None = None, *, timeout: float = 0.5) -> int | None:
    """The master's pid, or None when it does not answer within `timeout`."""
    uri = uri or master_uri()
    try:
        proxy = xmlrpc.client.ServerProxy(uri, transport=_TimeoutTransport(timeout))
        code, _msg, pid = proxy.getPid("/miburi_probe")
        return int(pid) if code == 1 else None
    except (OSError, xmlrpc.client.Error, ValueError, socket.timeout):
        return None


class RosChild:
    """One `python -m miburi.ros.ros1_child MODE ...` process with piped stdin/stdout.

    stderr is kept (last lines) so a failure can be reported in one line."""

    def __init__(self, mode: str, *args: str, binary: bool = False) -> None:
        cmd = [sys.executable, "-m", "miburi.ros.ros1_child", mode, *args]
        env = dict(os.environ)
        env.setdefault("ROS_HOME", str(Path(os.environ.get("TMPDIR", "/tmp")) / f"miburi-ros-{os.getuid()}"))
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, env=env, bufsize=0 if binary else -1,
                                     text=not binary)
        self.stderr_tail: collections.deque[str] = collections.deque(maxlen=20)
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        for line in _lines(self.proc.stderr):
            self.stderr_tail.append(line.decode(errors="replace") if isinstance(line, bytes) else line)

    def lines(self):
        """The child's stdout lines until it exits or is stopped (no error on a closed pipe)."""
        return _lines(self.proc.stdout)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def last_error(self) -> str:
        lines = [ln.strip() for ln in self.stderr_tail if ln.strip()]
        return lines[-1] if lines else f"exit status {self.proc.returncode}"

    def stop(self, timeout: float = 2.0) -> None:
        """Safe from any thread: a process, unlike a cv2 handle, can be killed from outside."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdin, self.proc.stdout):
            try:
                stream.close()
            except OSError:
                pass


def _lines(stream):
    try:
        yield from stream
    except (ValueError, OSError):  # closed by stop() from another thread
        return


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RosMaster:
    """A private `rosmaster --core` on a free port (tests, and robot-sim without a robot).

    Sets nothing globally: use `.uri` as ROS_MASTER_URI for the processes that should see it."""

    def __init__(self, port: int | None = None, *, home: str | os.PathLike | None = None) -> None:
        self.port = port or free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.home = str(home) if home else None
        self.proc: subprocess.Popen | None = None

    def start(self, timeout: float = 10.0) -> "RosMaster":
        exe = shutil.which("rosmaster")
        if exe is None:
            raise RuntimeError("rosmaster not found (apt-get install python3-rosmaster)")
        env = dict(os.environ, ROS_MASTER_URI=self.uri)
        if self.home:
            env["ROS_HOME"] = self.home
        self.proc = subprocess.Popen([exe, "--core", "-p", str(self.port)], env=env,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout
        while master_pid(self.uri) is None:
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"rosmaster on port {self.port} did not come up")
            time.sleep(0.05)
        return self

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def __enter__(self) -> "RosMaster":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
