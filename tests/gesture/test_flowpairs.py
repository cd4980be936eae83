"""A generated gesture set read as a flow data set (`gestures:ROOT`): frames as decoded, exact flow."""

from __future__ import annotations

import json

import numpy as np
import pytest
from gesture_videos import generate_mirror_pair

from miburi.cli.main import main
from miburi.errors import MiburiError

W, H = 64, 48


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    return generate_mirror_pair(tmp_path_factory.mktemp("gen"), W, H)


def test_frame_pairs_carry_the_exact_flow_and_the_person(generated):
    from miburi.cli.flow import with_gesture_data
    from miburi.flow.data import parse_dataset_spec
    from miburi.gesture.data.flowpairs import GesturePairs
    from miburi.gesture.synth.gt import load_flow, load_person_mask

    with_gesture_data()  # the CLI registers the kind: the flow layer never imports the gesture one
    ds = parse_dataset_spec(f"gestures:{generated}:all")
    assert isinstance(ds, GesturePairs) and len(ds) == len(ds.names) > 0
    every = GesturePairs(generated, "all", stride=1)
    assert len(every) > len(ds)  # one pair in 10 by default
    img1, img2, flow, valid = ds[1]
    assert img1.shape == img2.shape == (3, H, W) and flow.shape == (2, H, W) and bool(valid.all())
    clip, t = ds.names[1].split("#")
    assert np.allclose(flow.numpy().transpose(1, 2, 0), load_flow(generated, clip, int(t) + 1))
    person = ds.masks(1)["person"]
    assert person.shape == (H, W) and person.any() and np.array_equal(person, load_person_mask(generated, clip, int(t) + 1))


def test_flow_eval_on_the_gestures_reports_epe_on_the_person(generated, tmp_path):
    from miburi.flow.data import parse_dataset_spec

    out = tmp_path / "zero.json"
    assert main(["flow", "eval", "--model", "zero", "--dataset", f"gestures:{generated}:all", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    ds = parse_dataset_spec(f"gestures:{generated}:all")
    magnitude = np.mean([float(np.linalg.norm(ds[i][2].numpy(), axis=0).mean()) for i in range(len(ds))])
    assert res["mean_epe"] == pytest.approx(magnitude, rel=1e-5)  # zero flow's error is the motion itself
    assert res["mean_epe_person"] > res["mean_epe"]  # the person is what moves


def test_a_set_without_exact_flow_is_a_clear_error(generated, tmp_path):
    import shutil

    from miburi.gesture.data.flowpairs import GesturePairs

    copy = tmp_path / "copy"
    shutil.copytree(generated, copy)
    victim = sorted((copy / "gt").rglob("*.npz"))[0]
    victim.unlink()
    with pytest.raises(MiburiError, match=f"{victim}: no exact flow"):
        GesturePairs(copy, "all")


def test_a_flow_network_trains_on_the_gestures(generated, tmp_path):
    out = tmp_path / "net"
    assert main(["flow", "train", "--model", "flownets", "--width", "0.125", "--dataset", f"gestures:{generated}:all",
                 "--steps", "2", "--batch", "2", "--crop", "32x48", "--workers", "0", "--out", str(out), "--quiet"]) == 0
    assert (out / "model.safetensors").stat().st_size > 0
    assert (generated / "cache" / "pairs-all-s10.npy").is_file()  # training decodes the pairs once, into the cache


def test_the_pair_cache_gives_the_decoded_pairs_and_follows_the_videos(generated, tmp_path, capsys):
    import os
    import pickle
    import shutil

    from miburi.gesture.data.flowpairs import GesturePairs

    copy = tmp_path / "copy"
    shutil.copytree(generated, copy, ignore=shutil.ignore_patterns("cache"))
    plain = GesturePairs(copy, "all", stride=3)
    cached = GesturePairs(copy, "all", stride=3)
    cached.prepare_random_access(progress=False)
    path = copy / "cache" / "pairs-all-s3.npy"
    assert path.is_file() and len(plain) > 2
    for i in reversed(range(len(plain))):  # out of clip order, as training draws
        for a, b in zip(plain[i], cached[i], strict=True):
            assert np.array_equal(a.numpy(), b.numpy())
    assert np.array_equal(cached.masks(1)["person"], plain.masks(1)["person"])
    again = pickle.loads(pickle.dumps(cached))  # a loader process maps the cache itself
    assert np.array_equal(again[2][0].numpy(), plain[2][0].numpy())

    built = path.stat().st_mtime_ns
    GesturePairs(copy, "all", stride=3).prepare_random_access(progress=False)
    assert path.stat().st_mtime_ns == built  # kept: the same videos and pairs
    video = sorted((copy / "videos").rglob("*.mp4"))[0]
    os.utime(video, ns=(built + 10**9, built + 10**9))  # a regenerated clip
    GesturePairs(copy, "all", stride=3).prepare_random_access(progress=False)
    assert path.stat().st_mtime_ns != built

    ro = tmp_path / "ro"
    shutil.copytree(generated, ro, ignore=shutil.ignore_patterns("cache"))
    (ro / "cache").write_text("not a folder")  # the cache cannot be written: pairs are decoded per draw
    slow = GesturePairs(ro, "all", stride=3)
    slow.prepare_random_access(progress=False)
    assert "no pair cache" in capsys.readouterr().out
    assert np.array_equal(slow[1][1].numpy(), plain[1][1].numpy())
