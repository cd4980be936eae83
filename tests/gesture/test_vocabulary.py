"""A team's own gesture vocabulary end to end through the CLI: record takes under names of
one's own, extract flow, train on some people, evaluate on another, all on real video files."""

from __future__ import annotations

import json
from pathlib import Path

import av
import numpy as np
import pytest

from miburi.cli.main import main

MOVES = {"raise-hand": (0, -2), "lower-hand": (0, 2), "wave-off": (2, 0)}  # px per frame
W, H, N = 64, 48, 12


pytestmark = pytest.mark.usefixtures("one_thread")


def _take(path: Path, move: tuple[int, int], seed: int) -> Path:
    """A noise texture sliding by `move` every frame: the take's motion is its class."""
    rng = np.random.default_rng(seed)
    pad = 2 * N + 4
    tex = rng.integers(0, 256, (H + 2 * pad, W + 2 * pad, 3), dtype=np.uint8)
    with av.open(str(path), "w") as out:
        s = out.add_stream("libx264", rate=10)
        s.width, s.height, s.pix_fmt = W, H, "yuv420p"
        for i in range(N):
            y, x = pad - move[1] * i, pad - move[0] * i
            out.mux(s.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(tex[y:y + H, x:x + W]), format="rgb24")))
        out.mux(s.encode(None))
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("vocab")
    root = d / "ours"
    for user in (1, 2, 3):
        for rep in (1, 2):
            for k, (name, move) in enumerate(MOVES.items()):
                src = _take(d / f"{name}{user}{rep}.mp4", move, seed=100 * user + 10 * rep + k)
                assert main(["record", "--source", str(src), "--gesture", name, "--user", str(user),
                             "--out", str(root)]) == 0
    return root


@pytest.mark.slow
def test_record_train_and_evaluate_a_vocabulary_of_ones_own(recorded, tmp_path, capsys):
    root = recorded
    assert (root / "classInd.txt").read_text() == "1 raise-hand\n2 lower-hand\n3 wave-off\n"
    cache, model, report = tmp_path / "cache", tmp_path / "model", tmp_path / "eval.json"
    assert main(["gesture", "extract-flow", "--dataset", f"miburi:{root}:all", "--flow", "dis-fast",
                 "--size", f"{W}x{H}", "--out", str(cache), "--quiet"]) == 0
    assert main(["gesture", "train", "--dataset", f"miburi:{root}:train@users=3", "--flow", f"cache:{cache}",
                 "--segments", "3", "--length", "3", "--input-size", "32", "--dropout", "0", "--optimizer", "adam",
                 "--lr", "0.003", "--batch", "6", "--steps", "60", "--out", str(model), "--quiet"]) == 0
    assert json.loads((model / "card.json").read_text())["classes"] == list(MOVES)
    capsys.readouterr()
    assert main(["gesture", "eval", "--dataset", f"miburi:{root}:test@users=3", "--checkpoint", str(model),
                 "--flow-cache", str(cache), "--json", str(report), "--quiet"]) == 0
    res = json.loads(report.read_text())
    assert res["videos"] == 6 and set(res["per_class"]) == set(MOVES)
    assert res["accuracy"] >= 5 / 6, res  # three motions that differ in direction: the held-out person is read


def test_bad_class_names_are_refused_before_anything_is_written(recorded, tmp_path, capsys):
    src = _take(tmp_path / "t.mp4", (2, 0), seed=1)
    for bad in ("Wave", "wave_off", "-wave", "wave off"):
        assert main(["record", "--source", str(src), f"--gesture={bad}", "--user", "1", "--out", str(tmp_path / "r")]) == 2
        err = capsys.readouterr().err
        assert f"bad gesture name {bad!r}" in err and "lowercase letters, digits and '-'" in err
    assert not (tmp_path / "r").exists()
