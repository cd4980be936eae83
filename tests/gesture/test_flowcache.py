"""Flow cache format (TSN's JPEG quantisation, float16 npy), extraction, failures and resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from gesture_videos import truncated_copy, write_clip

from miburi.cli.main import main
from miburi.errors import DataError, MiburiError
from miburi.gesture.data import load_folder
from miburi.gesture.extract import LOG, extract_dataset
from miburi.gesture.flowcache import (
    ClipWriter,
    dequantize,
    flow_length,
    quantize,
    read_flow_cache,
    read_flow_stack,
    read_flow_stacks,
)

STEP = 40 / 255  # one grey level in pixels


def smooth_field(n: int = 3, h: int = 48, w: int = 64) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    f = [np.stack([8 * np.sin(x / 9 + k) + 3 * np.cos(y / 7), 6 * np.cos(x / 11 + y / 13) - 2 + k]) for k in range(n)]
    return np.stack(f).astype(np.float32)


class ConstantFlow(torch.nn.Module):
    """A flow 'method' with a known answer: (u, v) everywhere."""

    def __init__(self, u: float, v: float):
        super().__init__()
        self.uv = (u, v)
        self.calls: list[int] = []

    def forward(self, img1, img2):
        self.calls.append(img1.shape[0])
        b, _, h, w = img1.shape
        flow = torch.empty(b, 2, h, w)
        flow[:, 0], flow[:, 1] = self.uv
        return {"flow": flow}


def test_quantisation_is_tsn_mapping():
    assert quantize(np.array([-20.0, 0.0, 20.0, 35.0, -99.0])).tolist() == [0, 128, 255, 255, 0]
    f = np.linspace(-20, 20, 1001, dtype=np.float32)
    assert np.abs(dequantize(quantize(f)) - f).max() <= 20 / 255 + 1e-5  # half a step, before JPEG


@pytest.mark.parametrize("fmt,bound", [("npy", 1e-2), ("jpg", 1.5 * STEP)])
def test_round_trip_bound(tmp_path, fmt, bound):
    # JPEG quality 95 moves a smooth field by at most one grey level here (measured), so the
    # honest bound is half a quantisation step plus one level: 60/255 px, not 20/255.
    flow = smooth_field()
    w = ClipWriter(tmp_path / "c", fmt)
    w.write(flow[:2])
    w.write(flow[2:])
    w.finish({"method": "test"})
    back = read_flow_cache(tmp_path / "c")
    assert back.dtype == np.float32 and back.shape == flow.shape
    assert np.abs(back - flow).max() <= bound + 1e-5
    if fmt == "jpg":
        assert sorted(p.name for p in (tmp_path / "c").glob("flow_x_*")) == [
            "flow_x_00001.jpg", "flow_x_00002.jpg", "flow_x_00003.jpg"]
    stack = read_flow_stack(tmp_path, 1, length=5, clip_id="c")  # runs past the end: last repeats
    assert stack.shape == (10, 48, 64)
    assert np.allclose(stack[0], back[1, 0]) and np.allclose(stack[1], back[1, 1])
    assert np.allclose(stack[9], back[2, 1])
    assert read_flow_stacks(tmp_path / "c", [0, 2]).shape == (2, 10, 48, 64)


def test_incomplete_clip_is_never_read(tmp_path):
    w = ClipWriter(tmp_path / "c", "jpg")
    w.write(smooth_field(1))
    with pytest.raises(DataError, match="no extracted flow"):
        read_flow_cache(tmp_path / "c")


def make_videos(root: Path, *, bad: bool = False) -> None:
    write_clip(root / "wave/a.mp4", n=6, seed=1)
    write_clip(root / "wave/b.avi", n=5, codec="mpeg4", seed=2)
    if bad:
        full = write_clip(root.parent / "full.mp4", n=10, opts={"movflags": "+faststart"}, fresh=True)
        (root / "point").mkdir()
        truncated_copy(full, root / "point/cut.mp4")
        (root / "point/garbage.mp4").write_bytes(b"\0" * 100)


def test_extract_writes_tsn_layout_and_resumes(tmp_path):
    make_videos(tmp_path / "v")
    ds = load_folder(tmp_path / "v")
    out = tmp_path / "flow"
    method = ConstantFlow(3.0, -1.5)
    s = extract_dataset(ds, method, out, method_name="const", size=(40, 32), batch=2, progress=False)
    assert len(s.done) == 2 and not s.failed and s.skipped == 0
    assert method.calls == [2, 2, 1, 2, 2]  # 5 pairs then 4 pairs, in batches of 2
    marker = json.loads((out / "wave/a/.done").read_text())
    assert marker["frames"] == 6 and marker["pairs"] == 5 and marker["size"] == "40x32"
    assert marker["method"] == "const" and marker["seconds"] >= marker["flow_seconds"] > 0
    assert len(list((out / "wave/a").glob("flow_y_*.jpg"))) == 5
    flow = read_flow_cache(out, "wave/a")
    assert flow.shape == (5, 2, 32, 40) and flow_length(out / "wave/a") == 5
    assert np.abs(flow[:, 0] - 3.0).max() <= 1.5 * STEP and np.abs(flow[:, 1] + 1.5).max() <= 1.5 * STEP
    log = [json.loads(line) for line in (out / LOG).read_text().splitlines()]
    assert [r["status"] for r in log] == ["done", "done"] and all(r["seconds"] > 0 for r in log)

    again = extract_dataset(ds, method, out, method_name="const", size=(40, 32), progress=False)
    assert again.skipped == 2 and not again.done and len(method.calls) == 5
    with pytest.raises(MiburiError, match="already extracted"):
        extract_dataset(ds, method, out, method_name="other", size=(40, 32), progress=False)


def test_bad_videos_are_skipped_and_counted(tmp_path):
    make_videos(tmp_path / "v", bad=True)
    ds = load_folder(tmp_path / "v")
    warnings: list[str] = []
    s = extract_dataset(ds, ConstantFlow(0, 0), tmp_path / "flow", method_name="const", size=None, fmt="npy",
                        progress=False, warn=warnings.append)
    assert len(s.done) == 2 and len(s.failed) == 2 and s.ok
    assert any("cut.mp4" in w and "truncated" in w for w in warnings)
    assert any("garbage.mp4" in w for w in warnings)
    assert not (tmp_path / "flow/point/cut").exists() or not any((tmp_path / "flow/point/cut").iterdir())
    assert read_flow_cache(tmp_path / "flow", "wave/b").shape == (4, 2, 48, 64)


def test_cli_extract_flow(tmp_path, capsys):
    make_videos(tmp_path / "v", bad=True)
    args = ["gesture", "extract-flow", "--dataset", f"folder:{tmp_path / 'v'}", "--flow", "farneback",
            "--size", "64x48", "--out", str(tmp_path / "flow"), "--quiet"]
    assert main(args) == 0
    err = capsys.readouterr()
    assert "extracted 2, already done 0, failed 2 of 4" in err.out
    assert "warning" in err.err and "cut.mp4" in err.err
    flow = read_flow_cache(tmp_path / "flow/wave/a")
    assert flow.shape == (5, 2, 48, 64) and flow[:, 0].mean() > 0.5  # texture moves right
    assert main(args + ["--limit", "3"]) == 0 and "already done 1" in capsys.readouterr().out  # sorted: point/ first
    only_bad = tmp_path / "bad"
    (only_bad / "x").mkdir(parents=True)
    (only_bad / "x/garbage.mp4").write_bytes(b"\0" * 100)
    assert main([*args[:3], f"folder:{only_bad}", *args[4:]]) == 2


def test_cli_extract_flow_pooled(tmp_path, capsys):
    """--pool N: flow computed at --size, stored N times coarser in coarse-grid px, recorded in
    the marker so a cache of another pool factor is not mixed in on resume."""
    make_videos(tmp_path / "v")
    base = ["gesture", "extract-flow", "--dataset", f"folder:{tmp_path / 'v'}", "--flow", "farneback",
            "--size", "64x48", "--format", "npy", "--quiet"]
    assert main([*base, "--out", str(tmp_path / "full")]) == 0
    assert main([*base, "--out", str(tmp_path / "pooled"), "--pool", "4"]) == 0
    full = read_flow_cache(tmp_path / "full/wave/a").astype(np.float32)
    pooled = read_flow_cache(tmp_path / "pooled/wave/a")
    assert pooled.shape == (5, 2, 12, 16)
    want = full.reshape(5, 2, 12, 4, 16, 4).mean((3, 5)) / 4
    assert np.abs(pooled - want).max() < 2e-2  # float16 storage
    capsys.readouterr()
    for other in (["--pool", "2"], []):  # resuming with another factor is refused, naming it
        assert main([*base, "--out", str(tmp_path / "pooled"), *other]) == 2
        assert "'pool': 4" in capsys.readouterr().err


def test_shards_side_by_side_split_the_work_and_fill_one_cache(tmp_path):
    """Two `--shard K/2` processes at once into one --out: every clip done exactly once, whole
    log lines, and the cache then reads as if one process had made it."""
    import subprocess
    import sys

    make_videos(tmp_path / "v")
    write_clip(tmp_path / "v/point/c.mp4", n=4, seed=3)
    out = tmp_path / "flow"
    cmd = [sys.executable, "-m", "miburi", "gesture", "extract-flow", "--dataset", f"folder:{tmp_path / 'v'}",
           "--flow", "farneback", "--size", "64x48", "--format", "npy", "--out", str(out), "--quiet"]
    procs = [subprocess.Popen([*cmd, "--shard", f"{k}/2"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for k in range(2)]
    outs = [p.communicate(timeout=120)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert "extracted 2, already done 0, failed 0 of 2 videos (shard 0/2 of 3)" in outs[0]
    assert "extracted 1, already done 0, failed 0 of 1 videos (shard 1/2 of 3)" in outs[1]
    log = [json.loads(line) for line in (out / LOG).read_text().splitlines()]
    assert sorted(r["clip_id"] for r in log) == ["point/c", "wave/a", "wave/b"]
    assert read_flow_cache(out, "point/c").shape == (3, 2, 48, 64)
    assert main([*cmd[3:], "--shard", "1/2"]) == 0  # a rerun of a finished shard skips its clips
    assert len((out / LOG).read_text().splitlines()) == 3


@pytest.mark.parametrize("bad", ["2/2", "1", "a/b", "0/0", "-1/2"])
def test_bad_shard_is_a_usage_error(tmp_path, capsys, bad):
    with pytest.raises(SystemExit) as exc:
        main(["gesture", "extract-flow", "--dataset", f"folder:{tmp_path}", "--flow", "farneback",
              "--out", str(tmp_path / "f"), f"--shard={bad}"])
    assert exc.value.code == 2 and "expected K/N" in capsys.readouterr().err
