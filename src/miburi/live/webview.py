"""`--show`: the annotated live view as a local web page (MJPEG), loopback only.

http.server and multipart JPEG need nothing but a browser on the robot's laptop; binding to
127.0.0.1 keeps a camera feed of people's homes off the network (use an SSH tunnel to watch
from elsewhere). One thread renders at most `fps` pictures a second, whatever the number of
viewers; each viewer gets the newest picture, never a backlog.
"""

from __future__ import annotations

import http.server
import json
import socketserver
import sys
import threading

import cv2

from .view import ViewState, render

PAGE = b"""<!doctype html><html><head><meta charset="utf-8"><title>miburi live</title>
<style>body{background:#181818;color:#ddd;font-family:sans-serif;margin:1em}</style></head>
<body><h3>miburi live</h3><img id="view" src="/stream.mjpg" alt="live view">
<pre id="status"></pre><script>
setInterval(()=>fetch('/status.json').then(r=>r.json()).then(s=>{
document.getElementById('status').textContent=JSON.stringify(s,null,1)}),1000);
</script></body></html>"""


LOCAL_HOSTS = ("127.0.0.1", "localhost", "[::1]")  # a page on another name is a DNS-rebinding attempt


class _Server(socketserver.ThreadingTCPServer):
    daemon_threads = True
    allow_reuse_address = True

    def handle_error(self, request, client_address) -> None:
        """A viewer that closes its tab mid-response is routine, not a traceback on the robot's
        terminal; anything else is still reported as socketserver does."""
        if isinstance(sys.exc_info()[1], (ConnectionError, TimeoutError)):
            return
        super().handle_error(request, client_address)


class WebView:
    def __init__(self, state: ViewState, *, port: int = 0, fps: float = 10.0, idle_timeout: float = 10.0) -> None:
        self.state, self.fps = state, fps
        self._jpeg: bytes | None = None
        self._seq = 0
        self._cond = threading.Condition()
        self._stop = threading.Event()
        view = self

        class Handler(http.server.BaseHTTPRequestHandler):
            timeout = idle_timeout  # a connection that sends nothing (or stops reading) is closed, not kept forever

            def log_message(self, *args) -> None:
                pass

            def do_GET(self) -> None:
                host = (self.headers.get("Host") or "").strip().lower()
                name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
                if name not in LOCAL_HOSTS:
                    self.send_error(403, "the view answers requests to 127.0.0.1 or localhost only")
                    return
                if self.path in ("/", "/index.html"):
                    self._send(PAGE, "text/html; charset=utf-8")
                elif self.path == "/status.json":
                    snap = view.state.snapshot()
                    body = {"t": snap["t"], "said": snap["said"], "stats": snap["stats"],
                            "probs": dict(zip(snap["classes"], map(float, snap["probs"])))
                            if snap["probs"] is not None else None}
                    self._send(json.dumps(body).encode(), "application/json")
                elif self.path == "/frame.jpg":
                    self._send(view.wait_jpeg(0, 5.0)[1] or b"", "image/jpeg")
                elif self.path == "/stream.mjpg":
                    self._stream()
                else:
                    self.send_error(404)

            def _send(self, body: bytes, kind: str) -> None:
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def _stream(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                seq = 0
                while not view._stop.is_set():
                    seq, jpeg = view.wait_jpeg(seq, 1.0)
                    if jpeg is None:
                        continue
                    try:
                        self.wfile.write(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                                         % len(jpeg) + jpeg + b"\r\n")
                        self.wfile.flush()
                    except OSError:
                        return

        self.server = _Server(("127.0.0.1", port), Handler, bind_and_activate=False)
        self.server.server_bind()
        self.server.server_activate()
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/"
        threading.Thread(target=self.server.serve_forever, daemon=True, name="webview").start()
        threading.Thread(target=self._render_loop, daemon=True, name="webview-render").start()

    def _render_loop(self) -> None:
        last = -1.0
        while not self._stop.wait(1.0 / self.fps):
            snap = self.state.snapshot()
            if snap["frame"] is None or self.state.updated == last:
                continue
            last = self.state.updated
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(render(snap), cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 80])
            if ok:
                with self._cond:
                    self._jpeg, self._seq = buf.tobytes(), self._seq + 1
                    self._cond.notify_all()

    def wait_jpeg(self, after: int, timeout: float) -> tuple[int, bytes | None]:
        """The newest picture once it is newer than `after` (or None after `timeout` s)."""
        with self._cond:
            self._cond.wait_for(lambda: self._seq > after or self._stop.is_set(), timeout)
            return self._seq, (self._jpeg if self._seq > after else None)

    def close(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self.server.shutdown()
        self.server.server_close()
