"""TSN training and evaluation end to end, on tiny data sets built here.

Cached flow: synthetic fields whose motion depends on the class (a square moving up, down, or
sideways), behind a folder data set of placeholder videos (cache mode never decodes them).
Frames: a few real 64x48 videos of a square moving up or down (on-the-fly classical flow), and
a tiny `miburi data gestures` set with exact flow for end-to-end training of a 1/8-width FlowNetS.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from gesture_videos import generate_mirror_pair

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.gesture.data.base import GestureDataset
from miburi.gesture.flowcache import ClipWriter
from miburi.gesture.train import TSNTrainConfig, train
from miburi.gesture.train.data import check_labels
from miburi.gesture.tsn.modeldir import load_tsn, read_card
from miburi.gesture.tsn.transforms import center_crop

MOTION = {"up": (0.0, -4.0), "down": (0.0, 4.0), "side": (4.0, 0.0)}  # all their own mirror image
H, W = 48, 64


pytestmark = pytest.mark.usefixtures("one_thread")


def _square_flow(rng, motion, fields: int) -> np.ndarray:
    flow = rng.normal(0, 0.3, (fields, 2, H, W)).astype(np.float32)
    y, x = rng.integers(4, H - 20), rng.integers(4, W - 20)
    u, v = motion
    if v == 0:
        u *= rng.choice([-1, 1])
    flow[:, 0, y:y + 16, x:x + 16] += u
    flow[:, 1, y:y + 16, x:x + 16] += v
    return flow


@pytest.fixture(scope="module")
def cached(tmp_path_factory):
    root = tmp_path_factory.mktemp("cached")
    rng = np.random.default_rng(0)
    for cls, motion in MOTION.items():
        for i in range(4):
            (root / "videos" / cls).mkdir(parents=True, exist_ok=True)
            (root / "videos" / cls / f"c{i}.mp4").write_bytes(b"")  # never decoded in cache mode
            w = ClipWriter(root / "cache" / cls / f"c{i}", "npy")
            w.write(_square_flow(rng, motion, 12))
            w.finish({"clip_id": f"{cls}/c{i}", "method": "farneback", "size": f"{W}x{H}", "width": W, "height": H})
    return root


def _cfg(root: Path, out: Path, **kw) -> TSNTrainConfig:
    base = dict(dataset=f"folder:{root / 'videos'}", flow=f"cache:{root / 'cache'}", out=str(out), backbone="small",
                input_size=32, batch=6, optimizer="adam", lr=2e-3, steps=30, log_every=10, ckpt_every=10,
                progress=False)
    return TSNTrainConfig(**{**base, **kw})


def _cached_accuracy(model_dir: Path, root: Path) -> float:
    from miburi.gesture.flowcache import read_flow_stacks

    card = read_card(model_dir)
    tsn = load_tsn(model_dir, card)
    correct = n = 0
    for label, cls in enumerate(card["classes"]):
        for i in range(4):
            stacks = torch.from_numpy(read_flow_stacks(root / "cache", [0, 3, 7], clip_id=f"{cls}/c{i}"))
            with torch.no_grad():
                pred = int(tsn.predict(center_crop(stacks, card["input_size"])[None]).argmax())
            correct += pred == label
            n += 1
    return correct / n


@pytest.mark.slow
def test_training_on_cached_flow_beats_chance_and_resumes(cached, tmp_path):
    out = tmp_path / "model"
    card = train(_cfg(cached, out))
    assert card["classes"] == ["down", "side", "up"] and card["steps"] == 30
    assert card["flow"]["method"] == "farneback" and card["flow"]["size"] == [W, H]
    acc = _cached_accuracy(out, cached)
    assert acc > 0.6, acc  # chance is 1/3
    log = [json.loads(line) for line in (out / "train" / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [10, 20, 30]
    with pytest.raises(MiburiError, match="--resume"):
        train(_cfg(cached, out))
    with pytest.raises(MiburiError, match="cannot change"):
        train(_cfg(cached, out, steps=34, lr=1e-2), resume=True, explicit={"steps", "lr"})
    card = train(_cfg(cached, out, steps=34), resume=True, explicit={"steps"})
    assert card["steps"] == 34
    assert (out / "model.safetensors").stat().st_size + (out / "card.json").stat().st_size < 20e6


@pytest.mark.slow
def test_a_paused_and_resumed_run_is_bit_identical_to_an_uninterrupted_one(cached, tmp_path):
    """Issue 20 item 5: data, augmentation and dropout are keyed by the step, so pausing (or a
    kill) and --resume give the uninterrupted run's weights, and each step is logged once. The
    log of a kill after the checkpoint (steps 11-14 written, checkpoint at 10) is cut back too."""
    from safetensors.torch import load_file

    kw = dict(steps=20, log_every=2, ckpt_every=10, dropout=0.5)
    full = tmp_path / "full"
    train(_cfg(cached, full, **kw))
    paused = tmp_path / "paused"
    card = train(_cfg(cached, paused, **kw), stop_at=10)
    assert card["steps"] == 10
    log = paused / "train" / "log.jsonl"
    with open(log, "a") as fh:  # what a kill at step 14 leaves: lines past the checkpoint, the last one cut
        fh.write('{"step": 12, "loss": 9.0}\n{"step": 14, "loss": 9.0}\n{"step": 1')
    train(_cfg(cached, paused, **kw), resume=True, explicit=set())
    a, b = load_file(full / "model.safetensors"), load_file(paused / "model.safetensors")
    assert a.keys() == b.keys() and len(a) > 0
    for k in a:
        assert torch.equal(a[k], b[k]), k
    steps = [json.loads(line)["step"] for line in log.read_text().splitlines()]
    assert steps == list(range(2, 21, 2))
    full_log = (full / "train" / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["loss"] for x in full_log] == [json.loads(x)["loss"] for x in log.read_text().splitlines()]


def test_init_starts_from_a_trained_model_or_gives_its_backbone_to_other_classes(cached, tmp_path):
    first = tmp_path / "first"
    train(_cfg(cached, first, steps=10))
    out = tmp_path / "fine"
    train(_cfg(cached, out, steps=2, lr=1e-12, init=str(first)))  # a negligible step: still the first model
    a, b = load_tsn(first).state_dict(), load_tsn(out).state_dict()
    convs = [k for k in a if k.endswith("conv1.weight") or k.endswith("fc.weight")]
    assert convs and all(torch.allclose(a[k], b[k], atol=1e-6) for k in convs)
    fresh = tmp_path / "fresh"
    train(_cfg(cached, fresh, steps=2, lr=1e-12))
    assert not torch.allclose(load_tsn(fresh).state_dict()[convs[0]], a[convs[0]])
    card = json.loads((first / "card.json").read_text())
    card["classes"] = ["a", "b", "c"]  # another vocabulary: its backbone, a fresh classifier
    (first / "card.json").write_text(json.dumps(card))
    moved = tmp_path / "moved"
    train(_cfg(cached, moved, steps=2, lr=1e-12, init=str(first)))
    c = load_tsn(moved).state_dict()
    assert all(torch.allclose(a[k], c[k], atol=1e-6) for k in convs if not k.startswith("fc."))
    assert not torch.allclose(a["fc.weight"], c["fc.weight"])
    card["classes"], card["length"] = list(MOTION), 3
    (first / "card.json").write_text(json.dumps(card))
    with pytest.raises(MiburiError, match="--init model is a small TSN of 3-field stacks"):
        train(_cfg(cached, tmp_path / "bad", steps=2, init=str(first)))


def _write_videos(root: Path, classes: dict[str, float], clips: int = 2, frames: int = 12) -> None:
    from miburi.gesture.synth.video import VideoWriter

    rng = np.random.default_rng(1)
    for cls, dy in classes.items():
        (root / cls).mkdir(parents=True, exist_ok=True)
        for i in range(clips):
            bg = rng.integers(0, 255, (H, W, 3)).astype(np.uint8)
            x0, y0 = rng.integers(8, 40), 16
            with VideoWriter(root / cls / f"v{i}.mp4", fps=10, size=(W, H)) as vw:
                for t in range(frames):
                    img = bg.copy()
                    y = int(np.clip(y0 + dy * t, 0, H - 12))
                    img[y:y + 12, x0:x0 + 12] = (255, 40, 40)
                    vw.write(img)


@pytest.fixture(scope="module")
def videos(tmp_path_factory):
    root = tmp_path_factory.mktemp("videos")
    _write_videos(root / "train", {"up": -2.0, "down": 2.0})
    from miburi.flow.models import create_model
    from miburi.flow.weights import save_weights

    torch.manual_seed(0)
    save_weights(create_model("flownets", width=0.125), root / "flow.safetensors",
                 {"model": "flownets", "width": 0.125})
    return root


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """Two mirror-image gestures from `miburi data gestures`, with exact ground-truth flow."""
    return generate_mirror_pair(tmp_path_factory.mktemp("miburi"), W, H)


def test_end_to_end_trains_the_flow_network_and_eval_reports(generated, videos, tmp_path, capsys):
    from safetensors.torch import load_file

    out = tmp_path / "e2e"
    cfg = TSNTrainConfig(dataset=f"miburi:{generated}:train", flow="flownets", flow_weights=str(videos / "flow.safetensors"),
                         flow_size=(W, H), flow_pool=2, out=str(out), backbone="small", input_size=32, batch=2, steps=2,
                         end_to_end=True, flow_lr=1e-3, optimizer="adam", log_every=1, progress=False)
    card = train(cfg)
    assert card["flow"]["end_to_end"] and card["flow"]["weights"] == "flow.safetensors"
    before, after = load_file(str(videos / "flow.safetensors")), load_file(str(out / "flow.safetensors"))
    assert before.keys() == after.keys()
    assert any(not torch.equal(before[k], after[k]) for k in before)  # gradients reached the flow network
    assert json.loads((out / "flow.json").read_text())["model"] == "flownets"
    log = [json.loads(line) for line in (out / "train" / "log.jsonl").read_text().splitlines()]
    assert all(r["flow_epe"] > 0 for r in log)  # the generated set's exact flow was used (pooled like the flow)

    report = tmp_path / "eval.json"
    png = tmp_path / "confusion.png"
    rc = main(["gesture", "eval", "--dataset", f"miburi:{generated}:train", "--checkpoint", str(out),
               "--json", str(report), "--confusion", str(png), "--snippets", "3", "--quiet"])
    assert rc == 0
    res = json.loads(report.read_text())
    assert {"accuracy", "per_class", "seconds_per_video", "confusion"} <= res.keys()
    assert 0.0 <= res["accuracy"] <= 1.0 and res["videos"] == 4 and res["seconds_per_video"] > 0
    assert res["per_class"]["yes"] is None and res["support"]["on-the-left"] == 2
    assert np.asarray(res["confusion"]).sum() == 4 and png.stat().st_size > 1000

    capsys.readouterr()
    rc = main(["gesture", "eval", "--dataset", f"folder:{videos / 'train'}", "--checkpoint", str(out), "--quiet"])
    assert rc == 2 and "does not know" in capsys.readouterr().err

    from miburi.gesture.tsn.modeldir import load_flow

    card = json.loads((out / "card.json").read_text())
    card["flow"]["weights"] = "../../elsewhere/flow.safetensors"  # a card may only name its own files
    with pytest.raises(MiburiError, match="points outside the model folder"):
        load_flow(out, card)


def test_recognizer_predicts_from_frames(videos, tmp_path):
    from miburi.gesture.data.video import read_video
    from miburi.gesture.tsn.opening import open_recognizer

    out = tmp_path / "fixed"
    train(TSNTrainConfig(dataset=f"folder:{videos / 'train'}", flow="farneback", flow_size=(W, H), out=str(out),
                         backbone="small", input_size=32, batch=2, steps=1, progress=False))
    assert read_card(out)["flow"]["weights"] is None  # a classical method needs none
    rec = open_recognizer(out, crops=10, snippets=4)
    probs, seconds = rec.predict(read_video(videos / "train" / "up" / "v0.mp4", size=(2 * W, 2 * H)))
    assert probs.shape == (2,) and abs(float(probs.sum()) - 1) < 1e-4 and seconds > 0
    assert rec.label(probs) in ("down", "up") and rec.last_timing["flow"] > 0


def test_a_centre_crop_recognizer_computes_only_the_columns_it_reads(videos, tmp_path):
    from miburi.gesture.data.video import read_video
    from miburi.gesture.tsn.opening import open_recognizer

    out = tmp_path / "band"
    train(TSNTrainConfig(dataset=f"folder:{videos / 'train'}", flow="farneback", flow_size=(2 * W, 2 * H), flow_pool=2,
                         out=str(out), backbone="small", input_size=32, batch=2, steps=1, progress=False))
    frames = read_video(videos / "train" / "up" / "v0.mp4", size=(2 * W, 2 * H))
    rec, whole = open_recognizer(out, snippets=3, flow_margin=0), open_recognizer(out, snippets=3, flow_margin=None)
    c0, c1 = rec.flow_columns()
    assert 0 < c0 < c1 < 2 * W and c0 % 2 == 0 and c1 % 2 == 0  # pooled by 2: whole pooled pixels
    clip, _ = rec.frame_stacks(frames)
    stacks, full = clip.stacks(), whole.frame_stacks(frames)[0].stacks()
    assert stacks.shape == full.shape == clip.shape
    assert torch.isnan(stacks[..., :c0 // 2]).all() and torch.isnan(stacks[..., c1 // 2:]).all()
    assert torch.isfinite(stacks[..., c0 // 2:c1 // 2]).all()
    probs, _ = rec.predict(frames)
    assert np.isfinite(probs).all() and abs(float(probs.sum()) - 1) < 1e-4
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.train.evaluate import evaluate

    res = evaluate(rec, parse_gesture_spec(f"folder:{videos / 'train'}").head(2), progress=False)
    assert res["flow_columns"] == [c0, c1] and res["videos"] == 2  # the record says where flow was computed
    ten = open_recognizer(out, snippets=3, crops=10)
    assert ten.flow_columns() is None  # corner crops read the sides
    fields, _ = whole.frame_stacks(frames)  # per field, then stacked: the same test input as per stack
    for r in (whole, ten):
        torch.testing.assert_close(r.test_input(fields), r.test_input(full), atol=1e-4, rtol=0)


class _Killed(Exception):
    pass


class _DiesAfter:
    """The real recognizer, killed after `n` videos: a session ending in the middle of an evaluation."""

    def __init__(self, rec, n: int) -> None:
        self.rec, self.n, self.calls = rec, n, 0

    def __getattr__(self, name):
        return getattr(self.rec, name)

    def predict(self, frames):
        if self.calls == self.n:
            raise _Killed
        self.calls += 1
        return self.rec.predict(frames)


def test_a_killed_evaluation_resumes_from_its_journal(videos, tmp_path, capsys):
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.train.evaluate import evaluate, open_journal
    from miburi.gesture.tsn.opening import open_recognizer

    out = tmp_path / "model"
    train(TSNTrainConfig(dataset=f"folder:{videos / 'train'}", flow="farneback", flow_size=(W, H), out=str(out),
                         backbone="small", input_size=32, batch=2, steps=1, progress=False))
    spec = f"folder:{videos / 'train'}"
    data, rec = parse_gesture_spec(spec), open_recognizer(out, snippets=3)
    whole = evaluate(rec, data, progress=False)

    report = tmp_path / "eval.json"
    dying = _DiesAfter(rec, 2)
    with pytest.raises(_Killed):
        evaluate(dying, data, progress=False, journal=open_journal(report, rec, data, out))
    journal = report.parent / "eval.json.partial.jsonl"
    assert len(journal.read_text().splitlines()) == 1 + 2  # header + the two finished videos
    with open(journal, "a") as fh:
        fh.write('{"clip_id": "up/v1", "lab')  # killed mid-write: a torn last line

    again = _DiesAfter(rec, 99)
    res = evaluate(again, data, progress=False, journal=open_journal(report, rec, data, out))
    assert again.calls == len(data.items) - 2 and res["resumed_videos"] == 2
    assert res["confusion"] == whole["confusion"] and res["accuracy"] == whole["accuracy"]
    assert [v["clip_id"] for v in res["per_video"]] == [it.clip_id for it in data.items]

    with pytest.raises(MiburiError, match="journal of another evaluation.*snippets"):  # never mixes settings
        open_journal(report, open_recognizer(out, snippets=5), data, out)

    rc = main(["gesture", "eval", "--dataset", spec, "--checkpoint", str(out), "--json", str(report),
               "--snippets", "3", "--quiet"])
    assert rc == 0 and "resuming, 4 of 4 videos done" in capsys.readouterr().err
    assert json.loads(report.read_text())["confusion"] == whole["confusion"] and not journal.exists()


def test_unusable_splits_are_clear_errors(tmp_path):
    with pytest.raises(MiburiError, match="no videos"):
        check_labels(GestureDataset("miburi:X:test", ["a", "b"], []))
    with pytest.raises(MiburiError, match="not a gesture model folder"):
        from miburi.gesture.tsn.opening import open_recognizer

        open_recognizer(tmp_path)
    with pytest.raises(MiburiError, match="end-to-end"):
        TSNTrainConfig(dataset="x", flow="cache:/tmp", out="o", end_to_end=True)


def test_gt_cache_holds_the_exact_flow_at_the_cache_size(generated, tmp_path):
    """The upper-bound cache: exact flow resized to the cache size, values in its pixels."""
    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.flowcache import read_flow_cache, read_marker
    from miburi.gesture.synth.gt import load_flow
    from miburi.gesture.train.gtcache import main as gtcache_main

    ds = parse_gesture_spec(f"miburi:{generated}")
    out = tmp_path / "gt"
    assert gtcache_main(["--dataset", f"miburi:{generated}", "--size", "32x32", "--out", str(out), "--quiet"]) == 0
    clip = ds.items[0].clip_id
    cached = read_flow_cache(out, clip)
    full = load_flow(generated, clip, 3)
    assert cached.shape[1:] == (2, 32, 32) and read_marker(out / clip)["method"] == "exact"
    # mean flow is preserved by area resizing once values are scaled by the size ratio
    scale = np.array([32 / W, 32 / H])
    assert np.allclose(cached[2].mean(axis=(1, 2)), full.mean(axis=(0, 1)) * scale, atol=2e-2)
    assert gtcache_main(["--dataset", f"miburi:{generated}", "--size", "32x32", "--out", str(out), "--quiet"]) == 0


@pytest.mark.slow
def test_end_to_end_backward_through_a_bn_block_network_from_decoded_frames(tmp_path):
    """Decoded frames arrive as channels-last views; backward through FlowNeXt on them segfaulted
    (torch 2.13, CPU), killing `--end-to-end` at its first step. A subprocess, so a crash fails here."""
    import subprocess
    import sys

    code = (
        "import torch\n"
        "from miburi.flow.models import create_model\n"
        "from miburi.gesture.tsn.flowstack import compute_flow, frames_tensor\n"
        "net = create_model('flownext32', width=0.25).eval()\n"
        "fr = torch.randint(0, 255, (4, 48, 64, 3), dtype=torch.uint8)\n"
        "flow = compute_flow(net, frames_tensor(fr[:2]), frames_tensor(fr[2:]), batch=2)\n"
        "flow.abs().mean().backward()\n"
        "assert all(p.grad is not None for p in net.parameters() if p.requires_grad)\n"
        "print('backward ok')\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "backward ok" in res.stdout, res.stderr[-2000:]


def test_exact_flow_cache_trains_and_scores_a_model_on_a_subset_of_its_classes(generated, tmp_path, capsys):
    """The ceiling row: `extract-flow --flow exact` writes the generator's flow like any method's
    cache; a TSN trained on it is scored with `eval --flow-cache` (it cannot compute its flow),
    also on a test set holding only some of its classes."""
    import shutil

    from miburi.gesture.flowcache import read_flow_cache, read_marker
    from miburi.gesture.synth.gt import load_flow, resize_flow

    cache = tmp_path / "exact"
    assert main(["gesture", "extract-flow", "--dataset", f"miburi:{generated}", "--flow", "exact", "--size", f"{W}x{H}",
                 "--pool", "2", "--format", "npy", "--out", str(cache), "--quiet"]) == 0
    clip = "on-the-left/u01_r1"
    marker = read_marker(cache / clip)
    assert (marker["method"], marker["size"], marker["pool"]) == ("exact", f"{W}x{H}", 2)
    want = resize_flow(load_flow(generated, clip, 4), (W // 2, H // 2)).transpose(2, 0, 1)
    assert np.allclose(read_flow_cache(cache, clip)[3], want, atol=1e-2)  # float16 storage
    capsys.readouterr()
    assert main(["gesture", "extract-flow", "--dataset", f"miburi:{generated}", "--flow", "exact", "--size", f"{W}x{H}",
                 "--out", str(cache), "--quiet"]) == 2  # pool 1 into a pool-2 cache
    assert "already extracted" in capsys.readouterr().err

    out = tmp_path / "tsn"
    train(TSNTrainConfig(dataset=f"miburi:{generated}", flow=f"cache:{cache}", out=str(out), backbone="small",
                         input_size=16, batch=2, steps=6, optimizer="adam", lr=2e-3, progress=False))
    assert read_card(out)["flow"] == {**read_card(out)["flow"], "method": "exact", "size": [W, H], "pool": 2}
    capsys.readouterr()
    assert main(["gesture", "eval", "--dataset", f"miburi:{generated}", "--checkpoint", str(out), "--quiet"]) == 2
    assert "--flow-cache" in capsys.readouterr().err  # no method computes exact flow from frames

    # a test set with two of the model's ten classes: a folder set of the same videos
    sub = tmp_path / "sub"
    for g in ("on-the-left", "on-the-right"):
        shutil.copytree(generated / "videos" / g, sub / g)
    report = tmp_path / "r.json"
    assert main(["gesture", "eval", "--dataset", f"folder:{sub}", "--checkpoint", str(out), "--flow-cache", str(cache),
                 "--snippets", "3", "--json", str(report), "--quiet"]) == 0
    res = json.loads(report.read_text())
    assert res["videos"] == 4 and len(res["classes"]) == 10 and res["flow_cache"] == str(cache)
    assert res["flow_columns"] is None  # read from a cache: whole fields
    assert res["support"]["on-the-left"] == 2 and res["per_class"]["yes"] is None
    assert {v["label"] for v in res["per_video"]} == {"on-the-left", "on-the-right"}
    assert np.asarray(res["confusion"]).sum() == 4
    capsys.readouterr()
    empty = tmp_path / "empty-cache"
    empty.mkdir()
    assert main(["gesture", "eval", "--dataset", f"folder:{sub}", "--checkpoint", str(out), "--flow-cache",
                 str(empty), "--quiet"]) == 2
    assert "no extracted flow" in capsys.readouterr().err


def test_an_average_consensus_model_starts_an_order_consensus_run_as_the_same_function(cached, tmp_path):
    first = tmp_path / "avg"
    train(_cfg(cached, first, steps=10))
    out = tmp_path / "order"
    train(_cfg(cached, out, steps=1, lr=1e-12, init=str(first), consensus="order"))
    a, b = load_tsn(first), load_tsn(out)
    assert b.consensus == "order" and b.fc.weight.shape[0] == 3 * a.fc.weight.shape[0]
    # each segment's classifier is the average model's (a negligible step moved BN statistics only)
    for k in range(3):
        assert torch.allclose(b.fc.weight.reshape(3, 3, -1)[k], a.fc.weight, atol=1e-6)
        assert torch.allclose(b.fc.bias.reshape(3, 3)[k], a.fc.bias, atol=1e-6)
    with pytest.raises(MiburiError, match="consensus"):  # the other way has no one classifier to start from
        train(_cfg(cached, tmp_path / "back", steps=1, init=str(out)))


def test_familiar_cli_fits_calibrates_and_eval_reports_it(cached, tmp_path, capsys):
    """`gesture familiar` writes the folder's familiarity; the model then carries it (eval counts
    the clips it would reject) and live spotting reads it (SnippetRecognizer.from_tsn)."""
    from miburi.gesture.tsn.opening import open_recognizer
    from miburi.live.recognizer import SnippetRecognizer

    out = tmp_path / "model"
    train(_cfg(cached, out, steps=20))
    spec, cache = f"folder:{cached / 'videos'}", str(cached / "cache")
    assert main(["gesture", "familiar", "--model", str(out), "--fit", spec, "--fit-cache", cache, "--calibrate", spec,
                 "--calibrate-cache", cache, "--margin", "1.5", "--snippets", "3", "--quiet"]) == 0
    entry = read_card(out)["familiarity"]
    assert entry["margin"] == 1.5 and entry["threshold"] == pytest.approx(1.5 * entry["distances"]["calibration"]["max"], rel=1e-3)
    rec = open_recognizer(out, with_flow=False, snippets=3)
    assert rec.familiarity is not None and rec.familiarity.threshold == pytest.approx(entry["threshold"], rel=1e-6)
    report = tmp_path / "eval.json"
    assert main(["gesture", "eval", "--dataset", spec, "--checkpoint", str(out), "--flow-cache", cache, "--snippets", "3",
                 "--json", str(report), "--quiet"]) == 0
    res = json.loads(report.read_text())
    assert res["familiarity"]["unfamiliar"] == 0  # the calibration clips themselves, with a margin
    assert all("distance" in v for v in res["per_video"]) and len(res["per_video"]) == 12
    live = SnippetRecognizer.from_tsn(rec)
    wild = np.random.default_rng(0).normal(0, 15, (12, 2, H, W)).astype(np.float32)
    probs = live.predict(wild)
    assert live.last_unfamiliar and np.allclose(probs, 1 / 3)  # no `none` class here: nothing above chance
    assert main(["gesture", "familiar", "--model", str(out), "--fit", spec, "--fit-cache", cache, "--fit-cache", cache,
                 "--calibrate", spec, "--quiet"]) == 2
    assert "one per --fit" in capsys.readouterr().err


@pytest.mark.slow
def test_fuse_averages_the_members_scores_and_is_a_model_folder(cached, tmp_path, capsys, monkeypatch):
    from miburi.gesture.flowcache import read_flow_stacks
    from miburi.gesture.tsn.opening import open_recognizer

    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    train(_cfg(cached, a, steps=10))
    train(_cfg(cached, b, steps=10, seed=1))
    train(_cfg(cached, c, steps=10, length=3))
    fused = tmp_path / "fused"
    assert main(["gesture", "fuse", "--members", f"{a},{b}", "--weights", "1,3", "--out", str(fused)]) == 0
    rec = open_recognizer(fused, with_flow=False, snippets=3)
    ra, rb = (open_recognizer(m, with_flow=False, snippets=3) for m in (a, b))
    stacks = torch.from_numpy(read_flow_stacks(cached / "cache", [0, 3, 6], clip_id="up/c1"))
    (sa, fa), (sb, _) = ra.window_scores(stacks), rb.window_scores(stacks)
    want = torch.softmax((0.25 * sa + 0.75 * sb).mean(dim=0), dim=-1).numpy()
    assert np.allclose(rec.predict_stacks(stacks)[0], want, atol=1e-5)
    assert rec.last_feature.shape == (2 * fa.shape[0],)  # familiarity reads every member's features
    from miburi.live.recognizer import SnippetRecognizer, snippet_index

    live = SnippetRecognizer.from_tsn(rec)  # a stream crops each field once, for both members
    fields = stacks.reshape(-1, 2, *stacks.shape[-2:]).numpy()
    index = torch.from_numpy(snippet_index(len(fields), 3, rec.length)).reshape(-1)
    whole = rec.window_scores(torch.from_numpy(fields)[index].reshape(3, -1, *stacks.shape[-2:]))[0]
    prepared = np.stack([live.prepare(f[None])[0] for f in fields])
    assert np.allclose(live.predict_prepared(prepared), torch.softmax(whole.mean(0), -1).numpy(), atol=1e-5)
    report = tmp_path / "eval.json"
    spec, cache = f"folder:{cached / 'videos'}", str(cached / "cache")
    assert main(["gesture", "eval", "--dataset", spec, "--checkpoint", str(fused), "--flow-cache", cache, "--snippets", "3",
                 "--json", str(report), "--quiet"]) == 0
    assert json.loads(report.read_text())["videos"] == 12
    assert main(["gesture", "fuse", "--members", f"{a},{c}", "--out", str(tmp_path / "bad")]) == 2
    assert "length" in capsys.readouterr().err  # members must read the same snippets of the same flow
    assert main(["gesture", "fuse", "--members", str(a), "--out", str(tmp_path / "one")]) == 2
    import shutil

    from miburi.perf import recognition

    (tmp_path / "models").mkdir()
    shutil.copytree(fused, tmp_path / "models" / "gesture")
    monkeypatch.setenv("MIBURI_MODELS", str(tmp_path / "models"))
    shipped = recognition._shipped()
    deployed, kind, _ = recognition._recognizer(*recognition.own_method(*shipped[:2]), shipped)
    assert kind == "shipped" and len(deployed.members) == 2  # the bench times the fusion as shipped, every member
    few = tmp_path / "few"  # a fusion's own snippets at test, over the members' 25
    assert main(["gesture", "fuse", "--members", f"{a},{b}", "--snippets", "2", "--out", str(few)]) == 0
    assert open_recognizer(few, with_flow=False).snippets == 2 and open_recognizer(fused, with_flow=False).snippets == 25
    assert open_recognizer(few, with_flow=False, snippets=4).snippets == 4  # --snippets of eval still wins
    bad = json.loads((few / "card.json").read_text())
    (few / "card.json").write_text(json.dumps({**bad, "test_snippets": "2"}))
    with pytest.raises(MiburiError, match="test_snippets"):
        open_recognizer(few, with_flow=False)
    card = json.loads((fused / "card.json").read_text())
    card["members"][1] = "../../a"
    (fused / "card.json").write_text(json.dumps(card))
    with pytest.raises(MiburiError, match="outside"):
        open_recognizer(fused, with_flow=False)


def test_eval_counts_a_truncated_video_as_failed(videos, tmp_path):
    """Issue 20 item 9: part of a clip is not the clip; eval reports it failed, as extract-flow does."""
    import shutil

    from gesture_videos import truncated_copy, write_clip

    from miburi.gesture.data.spec import parse_gesture_spec
    from miburi.gesture.train.evaluate import evaluate
    from miburi.gesture.tsn.opening import open_recognizer

    root = tmp_path / "set"
    shutil.copytree(videos / "train", root)
    full = write_clip(tmp_path / "full.mp4", n=12, opts={"movflags": "+faststart"}, fresh=True)
    truncated_copy(full, root / "up" / "v1.mp4")
    out = tmp_path / "model"
    train(TSNTrainConfig(dataset=f"folder:{videos / 'train'}", flow="farneback", flow_size=(W, H), out=str(out),
                         backbone="small", input_size=32, batch=2, steps=1, progress=False))
    warnings: list[str] = []
    res = evaluate(open_recognizer(out, snippets=3), parse_gesture_spec(f"folder:{root}"), progress=False,
                   warn=warnings.append)
    assert res["videos"] == 3 and len(res["failed"]) == 1 and res["failed"][0].endswith("v1.mp4")
    assert any("truncated" in w and "counted as failed" in w for w in warnings)
