"""Frame sources: files, pacing, folders, corrupt data, and live sources that stall or vanish."""

import http.server
import socketserver
import threading
import time

import cv2
import numpy as np
import pytest
from live_clips import FPS, STILL, render, write_video

from miburi.errors import MiburiError
from miburi.flow.io import write_image
from miburi.live.dropqueue import Closed, DropQueue
from miburi.live.sources import open_source
from miburi.live.stats import Stats


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return write_video(tmp_path_factory.mktemp("clip") / "still.mp4", render([(15, (0, 0))]))


def test_video_file_all_frames_with_timestamps(clip):
    frames = list(open_source(str(clip)))
    assert len(frames) == 15 and [f.index for f in frames] == list(range(15))
    assert np.allclose(np.diff([f.t for f in frames]), 1 / FPS, atol=1e-3)
    assert frames[0].image.shape == (96, 128, 3) and frames[0].image.dtype == np.uint8


def test_realtime_paces_a_file_at_its_fps(clip):
    t0 = time.monotonic()
    frames = list(open_source(str(clip), realtime=True))
    took = time.monotonic() - t0
    assert len(frames) >= 14  # a camera-like source may drop when the consumer lags
    assert took >= 14 / FPS * 0.9
    walls = np.array([f.wall for f in frames]) - frames[0].wall
    ts = np.array([f.t for f in frames]) - frames[0].t
    assert np.abs(walls - ts).max() < 0.1


def test_image_folder_skips_corrupt_and_odd_sized(tmp_path):
    frames = render(STILL)[:4]
    for i, f in enumerate(frames):
        write_image(tmp_path / f"{i:03d}.png", f)
    (tmp_path / "001b.png").write_bytes(b"\x89PNG\r\n\x1a\nnot really")
    write_image(tmp_path / "002b.png", np.zeros((10, 10, 3), np.uint8))
    stats = Stats()
    out = list(open_source(str(tmp_path), fps=10, stats=stats))
    assert len(out) == 4 and stats.counts["corrupt_frames"] == 2
    assert [f.t for f in out] == pytest.approx([0.0, 0.1, 0.3, 0.5])  # 6 files in name order at 10 fps


def test_truncated_video_delivers_good_frames_then_reports(tmp_path):
    data = write_video(tmp_path / "full.avi", render([(15, (2, 0))])).read_bytes()
    cut = tmp_path / "cut.avi"  # a recording cut short, e.g. copied while still being written
    cut.write_bytes(data[: len(data) * 2 // 3])
    stats = Stats()
    frames = list(open_source(str(cut), stats=stats))
    assert 5 < len(frames) < 15 and stats.counts["truncated"] == 1
    assert "truncated video" in stats.events[0]


def test_missing_source_is_one_line_error(tmp_path):
    with pytest.raises(MiburiError, match="no such file"):
        open_source(str(tmp_path / "nope.mp4"))


def test_sources_that_cannot_exist_are_refused_not_retried():
    for spec, msg in [("camera:abc", "needs a device index"), ("camera:-1", "needs a device index"),
                      ("ros:bad topic", "not a ROS topic"), ("ros:camera", "not a ROS topic"), ("ros:/", "not a ROS topic")]:
        with pytest.raises(MiburiError, match=msg):
            open_source(spec)
    open_source("ros:/camera/image_raw").close()  # a good name is accepted (and retried while absent)


def test_fake_camera_gives_up_with_backoff():
    stats = Stats()
    stream = open_source("camera:97", timeout=0.3, max_reopens=3, stats=stats)
    t0 = time.monotonic()
    with pytest.raises(MiburiError, match="gave up after 3"):
        list(stream)
    assert time.monotonic() - t0 < 10
    delays = [float(e.split("reopening in ")[1].rstrip("s")) for e in stats.events]
    assert delays == [0.25, 0.5, 1.0]


def test_camera_url_that_appears_later_is_reopened(tmp_path):
    path = tmp_path / "late.mp4"
    stream = open_source(f"camera:{path}", timeout=0.5)
    threading.Timer(0.6, lambda: write_video(tmp_path / "tmp.mp4", render(STILL)[:10]).rename(path)).start()
    frames = []
    t0 = time.monotonic()
    for f in stream:
        frames.append(f)
        if len(frames) == 5 or time.monotonic() - t0 > 20:
            break
    assert len(frames) == 5 and stream.reopens >= 1


class _Mjpeg(http.server.BaseHTTPRequestHandler):
    """An IP camera whose first connection stalls after 10 frames (socket open, no data)."""

    connections: list = []

    def log_message(self, *a):
        pass

    def do_GET(self):
        n = len(self.connections)
        self.connections.append(n)
        self.send_response(200)
        self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
        self.end_headers()
        for i in range(100):
            ok, jpg = cv2.imencode(".jpg", np.full((48, 64, 3), (i * 10 + 100 * n) % 255, np.uint8))
            try:
                self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                 % len(jpg) + jpg.tobytes() + b"\r\n")
                self.wfile.flush()
            except OSError:
                return
            time.sleep(0.04)
            if n == 0 and i == 9:
                time.sleep(3)
                return


def test_stalled_stream_is_detected_and_reopened():
    srv = socketserver.ThreadingTCPServer(("127.0.0.1", 0), _Mjpeg)
    srv.daemon_threads = True
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    stats = Stats()
    stream = open_source(f"http://127.0.0.1:{srv.server_address[1]}/cam.mjpg", timeout=0.5, stats=stats)
    try:
        t0, frames = time.monotonic(), []
        for f in stream:
            frames.append(f)
            if len(frames) == 20 or time.monotonic() - t0 > 20:
                break
        assert len(frames) == 20
        assert _Mjpeg.connections == [0, 1] and stats.counts["source_reopens"] == 1
        assert "no frame for 0.5s" in stats.events[0]
        gap = max(np.diff([f.wall for f in frames]))
        assert 0.5 <= gap < 2.5  # detected after the timeout, not after the 3 s stall
    finally:
        srv.shutdown()
        srv.server_close()


def test_drop_queue_drops_oldest_and_never_hangs():
    q = DropQueue(2)
    for i in range(5):
        q.put(i)
    assert (q.get(0), q.get(0), q.dropped) == (3, 4, 3)
    assert q.get(timeout=0.05) is None
    q.close()
    with pytest.raises(Closed):
        q.get(timeout=1)
    blocking = DropQueue(1, drop_oldest=False)
    blocking.put(1)
    threading.Timer(0.1, blocking.get).start()
    assert blocking.put(2) and blocking.dropped == 0
