"""Flow extraction for TSN: every video of a data set -> the flow cache, resumably.

Frames stream from the decoder into batches of consecutive pairs, so a network sees B pairs per
forward pass and no clip is held whole in memory (JPEG output). Each clip is timed (decode and
flow separately) because the paper reports recognition runtime, and extraction is the bulk of
it. A broken video is named, skipped and counted; one bad file never costs a night's run.
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from tqdm import tqdm

from miburi.errors import DataError, MiburiError
from miburi.flow.frames import pair_flow
from miburi.gesture.data.base import GestureDataset, VideoItem
from miburi.gesture.data.video import Size, iter_frames, probe_video
from miburi.gesture.flowcache import ClipWriter, clear_clip, clip_dir, read_marker
from miburi.gesture.tsn.rgb import RGB

LOG = "extract_log.jsonl"


@dataclass
class ExtractSummary:
    done: list[dict] = field(default_factory=list)  # markers of clips extracted in this run
    skipped: int = 0  # already done before this run
    failed: list[tuple[str, str]] = field(default_factory=list)  # (video path, reason)

    @property
    def ok(self) -> bool:
        """True when something usable exists: extracted now or before, and not all failed."""
        return bool(self.done or self.skipped) or not self.failed


def _size_text(size: Size | None) -> str:
    return "native" if size is None else f"{size[0]}x{size[1]}"


def _check_compatible(marker: dict, *, method: str, size: Size | None, fmt: str, tags: dict, where: Path) -> None:
    want = {"method": method, "size": _size_text(size), "format": fmt, **tags}
    have = {k: marker.get(k) for k in want}
    if have != want:
        raise MiburiError(f"{where}: already extracted with {have}, not {want}; use another --out")


def _log(out: Path, record: dict) -> None:
    """One JSON line per clip; appends are small single writes, so concurrent readers see whole lines."""
    with open(out / LOG, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record, sort_keys=True) + "\n")


def extract_clip(method: torch.nn.Module, item: VideoItem, out: str | Path, *, method_name: str,
                 size: Size | None = (340, 256), fmt: str = "jpg", batch: int = 8,
                 device: str | torch.device = "cpu", tags: dict | None = None) -> dict:
    """Extract one video; returns its done marker. Raises DataError for an unusable video
    (its partial outputs are removed first). `tags` (e.g. weights, network width) are stored in
    the marker and must match on resume."""
    device = torch.device(device)
    target = clip_dir(out, item.clip_id)
    writer = ClipWriter(target, fmt, dtype=np.uint8 if method_name == RGB else np.float16)  # frames are bytes
    t_decode = t_flow = t_write = 0.0
    frames: list[np.ndarray] = []
    n_frames = 0
    shape = None

    def run(buf: list[np.ndarray]) -> None:
        nonlocal t_flow, t_write
        t0 = time.perf_counter()
        with torch.inference_mode():
            flow = pair_flow(method, np.stack(buf), np.arange(len(buf) - 1), batch=batch, device=device).cpu().numpy()
        t1 = time.perf_counter()
        writer.write(flow)
        t_write += time.perf_counter() - t1
        t_flow += t1 - t0

    it = None
    try:
        info = probe_video(item.path)
        it = iter_frames(item.path, size=size)
        while True:
            t0 = time.perf_counter()
            frame = next(it, None)
            t_decode += time.perf_counter() - t0
            if frame is None:
                break
            shape = frame.shape
            n_frames += 1
            frames.append(frame)
            if len(frames) == batch + 1:
                run(frames)
                frames = frames[-1:]
        if n_frames < 2:
            raise DataError(f"{item.path}: {n_frames} frame(s); flow needs at least 2")
        if len(frames) >= 2:
            run(frames)
    except DataError:
        clear_clip(target)
        raise
    finally:
        if it is not None:
            it.close()
    marker = {
        "clip_id": item.clip_id, "video": str(item.path), "label": item.label, "method": method_name,
        "size": _size_text(size), "width": int(shape[1]), "height": int(shape[0]), "frames": n_frames,
        "fps": info.fps, "seconds": round(t_decode + t_flow, 4), "decode_seconds": round(t_decode, 4),
        "flow_seconds": round(t_flow, 4), "write_seconds": round(t_write, 4), "device": str(device),
        **(tags or {}),
    }
    return writer.finish(marker)


def extract_dataset(dataset: GestureDataset, method: torch.nn.Module, out: str | Path, *, method_name: str,
                    size: Size | None = (340, 256), fmt: str = "jpg", batch: int = 8,
                    device: str | torch.device = "cpu", tags: dict | None = None, progress: bool = True,
                    warn: Callable[[str], None] | None = None, shard: tuple[int, int] | None = None) -> ExtractSummary:
    """Extract every clip not yet done; a clip done with another method/size/format is an error.

    `shard=(k, n)` takes every n-th clip from the k-th: n processes (or machines sharing the
    folder) split a slow method's work with no clip done twice; each clip's files and marker are
    its own, and log lines are single appends, so they can write one cache side by side."""
    if batch < 1:
        raise MiburiError(f"batch must be >= 1, got {batch}")
    items = dataset.items
    if shard is not None:
        k, n = shard
        if n < 1 or not 0 <= k < n:
            raise MiburiError(f"shard must be K/N with 0 <= K < N, got {k}/{n}")
        items = items[k::n]
    warn = warn or (lambda msg: print(f"miburi: warning: {msg}", file=sys.stderr))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    method = method.to(device).eval()
    summary = ExtractSummary()
    bar = tqdm(items, unit="video", desc=f"flow {method_name}", disable=not progress, dynamic_ncols=True)
    pairs, flow_s = 0, 0.0
    for item in bar:
        target = clip_dir(out, item.clip_id)
        marker = read_marker(target)
        if marker is not None:
            _check_compatible(marker, method=method_name, size=size, fmt=fmt, tags=tags or {}, where=target)
            summary.skipped += 1
            continue
        try:
            marker = extract_clip(method, item, out, method_name=method_name, size=size, fmt=fmt,
                                  batch=batch, device=device, tags=tags)
        except DataError as exc:
            summary.failed.append((str(item.path), str(exc)))
            warn(str(exc))
            _log(out, {"clip_id": item.clip_id, "video": str(item.path), "status": "failed", "error": str(exc),
                       "method": method_name, "time": time.time()})
            continue
        summary.done.append(marker)
        _log(out, dict(marker, status="done", time=time.time()))
        pairs += marker["pairs"]
        flow_s += marker["seconds"]
        bar.set_postfix_str(f"{pairs / max(flow_s, 1e-9):.1f} pairs/s")
    bar.close()
    return summary
