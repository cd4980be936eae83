"""`--show` (local MJPEG page, checked in headless chromium) and `--save` (annotated mp4)."""

import json
import os
import shutil
import subprocess
import sys
import time
import urllib.request

import cv2
import numpy as np
import pytest
from live_clips import CLASSES, FLOW_SIZE, RIGHT, HorizontalMotion, render, write_video

from miburi.gesture.data.video import read_video
from miburi.live.recognizer import save_window_model
from miburi.ros.ros1 import free_port


def _get(url: str, timeout: float = 10.0) -> bytes:
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return r.read()


def _mjpeg_parts(url: str, n: int) -> list[np.ndarray]:
    with urllib.request.urlopen(url, timeout=10) as r:
        assert r.headers["Content-Type"].startswith("multipart/x-mixed-replace")
        out = []
        while len(out) < n:
            line = r.readline()
            if line.lower().startswith(b"content-length:"):
                r.readline()
                data = r.read(int(line.split(b":")[1]))
                out.append(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR))
        return out


def _wait_until_live(base: str, proc: subprocess.Popen, seconds: float) -> None:
    """Until the view reports half a second of stream (or the run ends, or time is up)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            if json.loads(_get(base + "status.json", 1.0))["t"] > 0.5:
                return
        except OSError:
            pass
        time.sleep(0.1)


@pytest.mark.slow
def test_show_and_save(tmp_path):
    clip = write_video(tmp_path / "right.mp4", render(RIGHT))
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                              snippets=5, flow_method="dis-fast")
    port, saved = free_port(), tmp_path / "out" / "view.mp4"
    proc = subprocess.Popen([sys.executable, "-m", "miburi", "run", "--source", str(clip), "--model", str(model),
                             "--realtime", "--show", str(port), "--save", str(saved)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}/"
    try:
        _wait_until_live(base, proc, 30)
        assert b"stream.mjpg" in _get(base)
        frame = cv2.imdecode(np.frombuffer(_get(base + "frame.jpg"), np.uint8), cv2.IMREAD_COLOR)
        assert frame.shape[1] == 640 and frame.shape[0] % 2 == 0
        parts = _mjpeg_parts(base + "stream.mjpg", 2)
        assert all(p.shape == frame.shape for p in parts)
    finally:
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert json.loads(out.splitlines()[0])["gesture"] == "on-the-right"
    video = read_video(saved)
    assert video.shape[1:] == frame.shape and 50 <= len(video) <= 60


@pytest.mark.slow
def test_show_page_renders_in_a_browser(tmp_path):
    """The page as a browser draws it, while the run is live: a 12 s clip, stopped once the page
    is checked (a 4 s clip could end, and its server with it, before a loaded machine's
    headless Chromium has shot the page: CI saw Chromium's white error page)."""
    import signal

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("chromium not installed: the page is checked over HTTP only (apt-get install chromium)")
    clip = write_video(tmp_path / "right.mp4", render(RIGHT * 3))
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                              snippets=5, flow_method="dis-fast")
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "miburi", "run", "--source", str(clip), "--model", str(model),
                             "--realtime", "--show", str(port)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    base = f"http://127.0.0.1:{port}/"
    try:
        _wait_until_live(base, proc, 60)
        _check_rendered_page(chromium, base, tmp_path / "shot.png")
        assert proc.poll() is None, "the run ended before the page was checked"
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=60)


def _check_rendered_page(chromium: str, base: str, shot) -> None:
    """The page as a browser draws it: the dark page with the live frame on it. On a loaded
    machine headless Chromium can shoot before the first styled paint (a white page), so it gets
    three tries; one of them must show the page and the frame."""
    for _ in range(3):
        subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--window-size=700,600",
                        "--virtual-time-budget=4000", f"--screenshot={shot}", base],
                       capture_output=True, timeout=60, check=True)
        img = cv2.imread(str(shot))
        assert img.shape[:2] == (600, 700)
        page = img[5, 5].astype(int)  # the page background (#181818)
        body = img[80:280, 30:330].astype(int)  # where the live frame is drawn
        drawn = abs(page - 24).max() < 8 and np.abs(body - page).max() > 100
        if drawn:
            break
    assert drawn, (page, np.abs(body - page).max())


@pytest.mark.slow
def test_sigterm_finalises_the_recording_as_ctrl_c_does(tmp_path):
    """systemd and roslaunch stop nodes with SIGTERM: what was recorded is a playable file, and
    no hidden temp file is left beside it."""
    import signal

    clip = write_video(tmp_path / "right.mp4", render(RIGHT * 3))
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                              snippets=5, flow_method="dis-fast")
    saved = tmp_path / "out" / "view.mp4"
    proc = subprocess.Popen([sys.executable, "-m", "miburi", "run", "--source", str(clip), "--model", str(model),
                             "--realtime", "--save", str(saved)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60  # start-up (slower on a loaded machine), then a second or two of the 12 s clip
    while time.time() < deadline and not (saved.exists() and saved.stat().st_size > 0) and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "interrupted" in err
    video = read_video(saved)
    assert 5 <= len(video) < 180  # what was seen up to the signal, not the whole clip
    assert [p.name for p in saved.parent.iterdir()] == ["view.mp4"]


@pytest.mark.slow
def test_kill_minus_nine_leaves_a_playable_recording(tmp_path):
    """Issue 20 item 4: --save writes a fragmented MP4 in place, so a run killed outright keeps
    all but its last second, playable, and no hidden temp file."""
    import signal

    clip = write_video(tmp_path / "right.mp4", render(RIGHT * 3))
    model = save_window_model(tmp_path / "m", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                              snippets=5, flow_method="dis-fast")
    saved = tmp_path / "out" / "view.mp4"
    proc = subprocess.Popen([sys.executable, "-m", "miburi", "run", "--source", str(clip), "--model", str(model),
                             "--realtime", "--save", str(saved)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (saved.exists() and saved.stat().st_size > 20_000):
            assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
            time.sleep(0.1)
        time.sleep(1.5)  # a fragment or two more
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    from miburi.gesture.data.video import TruncatedVideo

    try:
        video = read_video(saved)
    except TruncatedVideo as exc:  # the fragment the kill cut short; every whole one before it plays
        video = exc.partial
    assert video is not None and 15 <= len(video) < 180  # at least the first fragment (1 s at 15 fps), not the clip
    assert [p.name for p in saved.parent.iterdir()] == ["view.mp4"]


def test_view_server_answers_local_names_only_and_drops_idle_connections():
    """Issue 20 item 9: a page served under another host name (DNS rebinding) is refused, and a
    connection that sends nothing is closed after the idle timeout instead of held forever."""
    import socket

    from miburi.live.view import ViewState
    from miburi.live.webview import WebView

    web = WebView(ViewState(classes=CLASSES), port=0, idle_timeout=0.5)
    port = int(web.url.rsplit(":", 1)[1].strip("/"))

    def get(host: str) -> bytes:
        with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
            s.sendall(f"GET / HTTP/1.0\r\nHost: {host}\r\n\r\n".encode())
            return s.recv(64)

    try:
        assert get(f"127.0.0.1:{port}").startswith(b"HTTP/1.0 200")
        assert get(f"localhost:{port}").startswith(b"HTTP/1.0 200")
        assert get("evil.example").startswith(b"HTTP/1.0 403")
        idle = socket.create_connection(("127.0.0.1", port), timeout=5)
        t0 = time.monotonic()
        assert idle.recv(64) == b""  # closed by the server, not by our 5 s timeout
        assert time.monotonic() - t0 < 4
        idle.close()
    finally:
        web.close()


def test_a_viewer_that_hangs_up_mid_request_prints_no_traceback(capfd):
    """A browser tab closed mid-request or mid-response (ECONNRESET, EPIPE) is routine: it printed
    socketserver's whole traceback on the robot's terminal; the view stays quiet and serves on."""
    import socket
    import struct
    from types import SimpleNamespace

    from miburi.live.view import ViewState
    from miburi.live.webview import WebView

    state = ViewState(classes=CLASSES)
    web = WebView(state, port=0, fps=50)
    port = int(web.url.rsplit(":", 1)[1].strip("/"))

    def hang_up(request: bytes) -> None:
        s = socket.create_connection(("127.0.0.1", port), timeout=5)
        s.sendall(request)
        time.sleep(0.2)  # the server is reading (or waiting for a picture) when the reset comes
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # close with RST
        s.close()

    try:
        hang_up(b"GET /status")  # half a request line: the server's read is reset
        hang_up(b"GET /frame.jpg HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")  # it waits for a picture ...
        state.on_frame(SimpleNamespace(image=np.zeros((48, 64, 3), np.uint8), t=0.1), None)  # ... and writes it
        time.sleep(1.0)
        assert _get(web.url + "status.json").startswith(b"{")
    finally:
        web.close()
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Exception occurred" not in err, err
