"""The synthetic MIBURI generator: exact flow, determinism, layout files, resume, export-flow.

One tiny clean set (2 users x 1 rep x 3 gestures + 1 `none`, 160x120 at 15 fps) is generated
once through the CLI and shared by the tests."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest

from miburi.cli.main import main
from miburi.flow.io import read_flo, read_image
from miburi.gesture.layout import read_annotations
from miburi.gesture.synth.gt import GroundTruth, flow_from_affines, load_flow, load_person_mask
from miburi.gesture.synth.people import person_for_user

GESTURES = "pick-bag,bring-drink,no"
ARGS = ["--users", "2", "--reps", "1", "--size", "160x120", "--fps", "15", "--clean", "--quiet",
        "--gestures", GESTURES]


def _gen(out, *extra) -> int:
    return main(["data", "gestures", "--out", str(out), *ARGS, *extra])


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    out = tmp_path_factory.mktemp("miburi")
    assert _gen(out, "--negatives", "1", "--workers", "2") == 0
    return out


def _decode(path) -> np.ndarray:
    with av.open(str(path)) as c:
        return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(video=0)]).astype(np.float32)


def test_flow_warps_next_frame_onto_this_one(root):
    """Independent check: cv2.remap of frame t+1 by the GT flow reproduces frame t on the
    person's non-occluded moving pixels far better than assuming zero flow."""
    warp_err, zero_err = [], []
    for clip in ("pick-bag/u01_r1", "bring-drink/u02_r1", "no/u01_r1"):
        video = _decode(root / "videos" / f"{clip}.mp4")
        gt = GroundTruth.of(root, clip)
        assert len(video) == gt.frames
        H, W = video.shape[1:3]
        ys, xs = np.mgrid[0:H, 0:W].astype(np.float32)
        for n in range(1, gt.frames, 2):
            flow = load_flow(root, clip, n)
            assert flow.shape == (H, W, 2) and flow.dtype == np.float32
            la, lb = gt.labels(n), gt.labels(n + 1)
            xt = np.rint(xs + flow[..., 0]).astype(int).clip(0, W - 1)
            yt = np.rint(ys + flow[..., 1]).astype(int).clip(0, H - 1)
            keep = (la == lb[yt, xt]) & load_person_mask(root, clip, n)
            keep = cv2.erode(keep.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0  # away from part edges
            keep &= np.linalg.norm(flow, axis=2) > 0.5
            if keep.sum() < 10:
                continue
            warped = cv2.remap(video[n], xs + flow[..., 0], ys + flow[..., 1], cv2.INTER_LINEAR)
            warp_err.append(np.abs(warped - video[n - 1])[keep].mean())
            zero_err.append(np.abs(video[n] - video[n - 1])[keep].mean())
    assert len(warp_err) >= 10
    assert np.mean(warp_err) < 0.5 * np.mean(zero_err), (np.mean(warp_err), np.mean(zero_err))


def test_flow_from_affines_matches_a_known_motion():
    labels = np.zeros((6, 8), np.uint8)
    labels[2:4, 2:5] = 1
    lut = np.full(256, -1)
    lut[[0, 1]] = [0, 1]
    eye = np.array([[1.0, 0, 0], [0, 1, 0]])
    rot = np.array([[0.0, -1, 3], [1, 0, 1]])  # part 1 rotates by 90 degrees and shifts
    a, b = np.stack([eye, eye]), np.stack([eye, rot @ np.vstack([eye, [0, 0, 1]])])
    cam = np.array([[1.0, 0, 2], [0, 1, 0]])  # the camera shifts everything by (2, 0)
    f = flow_from_affines(labels, lut, a, b, cam, cam)
    assert np.allclose(f[0, 0], 0)
    for y, x in ((2, 3), (3, 4), (2, 2)):
        xw, yw = x - 2, y  # undo the camera, move, redo it
        assert np.allclose(f[y, x], [(-yw + 3 + 2) - x, (xw + 1) - y])
    assert np.allclose(f[3, 4], [-2, 0])


def test_annotations_and_lists(root):
    rows = read_annotations(root)
    assert [str(r.clip) for r in rows] == ["pick-bag/u01_r1", "pick-bag/u02_r1", "bring-drink/u01_r1",
                                           "bring-drink/u02_r1", "no/u01_r1", "no/u02_r1", "none/u01_r1"]
    for r in rows:
        assert (r.width, r.height, r.fps) == (160, 120, 15.0)
        assert 1 <= r.start_frame < r.end_frame <= r.frames
        assert 2.5 <= r.frames / r.fps <= 6.0
        assert GroundTruth.of(root, r.clip).frames == r.frames
    ind = (root / "classInd.txt").read_text().splitlines()
    assert ind[0] == "1 pick-bag" and ind[-1] == "11 none"
    assert "bring-drink/u02_r1.mp4 5" in (root / "trainlist.txt").read_text().splitlines()
    assert (root / "testlist.txt").read_text() == ""  # only repetition 1 was generated


def test_same_seed_same_bytes_new_seed_new_people(root, tmp_path):
    assert _gen(tmp_path, "--workers", "1") == 0
    for sub in ("videos/no/u02_r1.mp4", "gt/no/u02_r1.npz", "videos/pick-bag/u01_r1.mp4"):
        assert (tmp_path / sub).read_bytes() == (root / sub).read_bytes(), sub
    a, b = person_for_user(0, 1), person_for_user(1, 1)
    assert (a.height, a.x, tuple(a.shirt)) != (b.height, b.x, tuple(b.shirt))
    assert person_for_user(0, 1).height == a.height  # a user is stable across clips
    other = tmp_path / "seed1"
    assert main(["data", "gestures", "--out", str(other), *ARGS[:-2], "--gestures", "no", "--users", "1",
                 "--seed", "1"]) == 0
    assert (other / "videos/no/u01_r1.mp4").read_bytes() != (root / "videos/no/u01_r1.mp4").read_bytes()


def test_noisy_clips_do_not_depend_on_what_a_worker_rendered_before(tmp_path):
    """Camera shake, lighting, noise: all from the clip's seed, none from global RNG state."""
    base = ["--users", "1", "--reps", "1", "--size", "64x48", "--fps", "10", "--quiet", "--workers", "1"]
    assert main(["data", "gestures", "--out", str(tmp_path / "a"), *base, "--gestures", "no"]) == 0
    assert main(["data", "gestures", "--out", str(tmp_path / "b"), *base, "--gestures", "yes,no"]) == 0
    for sub in ("videos/no/u01_r1.mp4", "gt/no/u01_r1.npz"):
        assert (tmp_path / "a" / sub).read_bytes() == (tmp_path / "b" / sub).read_bytes(), sub


def test_rerun_skips_done_clips_and_redoes_missing_ones(root, capsys):
    video = root / "videos/no/u01_r1.mp4"
    before = video.stat().st_mtime_ns
    (root / "gt/bring-drink/u01_r1.done").unlink()
    assert _gen(root, "--negatives", "1", "--json") == 0
    out = capsys.readouterr().out
    assert '"rendered": 1' in out and '"skipped": 6' in out
    assert video.stat().st_mtime_ns == before
    assert (root / "gt/bring-drink/u01_r1.done").is_file()


def test_other_settings_into_the_same_root_are_refused(root, capsys):
    assert main(["data", "gestures", "--out", str(root), *ARGS, "--seed", "5"]) == 2
    assert "seed" in capsys.readouterr().err


def test_export_flow_cli(root, tmp_path, capsys):
    flo, mask = tmp_path / "f.flo", tmp_path / "m.png"
    assert main(["data", "export-flow", "--dataset", f"miburi:{root}", "--clip", "pick-bag/u02_r1",
                 "--frame", "20", "--out", str(flo), "--mask", str(mask)]) == 0
    assert np.array_equal(read_flo(flo), load_flow(root, "pick-bag/u02_r1", 20))
    flo.unlink()  # the other commands' spec with a split names the same set
    assert main(["data", "export-flow", "--dataset", f"miburi:{root}:all", "--clip", "pick-bag/u02_r1",
                 "--frame", "20", "--out", str(flo)]) == 0
    assert np.array_equal(read_flo(flo), load_flow(root, "pick-bag/u02_r1", 20))
    m = read_image(mask)[..., 0] > 127
    assert np.array_equal(m, load_person_mask(root, "pick-bag/u02_r1", 20)) and m.any()
    last = GroundTruth.of(root, "pick-bag/u02_r1").frames
    assert main(["data", "export-flow", "--dataset", str(root), "--clip", "pick-bag/u02_r1",
                 "--frame", str(last), "--out", str(flo)]) == 2
    assert main(["data", "export-flow", "--dataset", str(root), "--clip", "wave/u01_r1",
                 "--frame", "1", "--out", str(flo)]) == 2
    err = capsys.readouterr().err
    assert "out of range" in err and "wave" in err


def test_negatives_only_set_of_the_same_people_with_kinds_in_turn(tmp_path, capsys):
    """`--reps 0 --first-rep 5 --negative-kinds`: more none clips of the same people under new ids,
    every user performing each listed kind once; the same rng stream, so a kind forced to what the
    seed drew gives the very clip a set drawn by chance has."""
    import json

    from miburi.gesture.synth.dataset import GenOptions, plan
    from miburi.gesture.synth.motion import perform

    base = ["--users", "2", "--size", "64x48", "--fps", "10", "--quiet", "--workers", "1", "--seed", "3"]
    out = tmp_path / "neg"
    assert main(["data", "gestures", "--out", str(out), *base, "--reps", "0", "--first-rep", "5",
                 "--negatives", "4", "--negative-kinds", "scratch,walk"]) == 0
    rows = read_annotations(out)
    assert sorted((r.gesture, r.user, r.repetition) for r in rows) == [("none", u, r) for u in (1, 2) for r in (5, 6)]
    kinds = {}
    for r in rows:
        with np.load(out / "gt" / "none" / f"u{r.user:02d}_r{r.repetition}.npz") as z:
            kinds[r.user, r.repetition] = json.loads(bytes(z["meta"]).decode())["negative"]
    assert kinds == {(1, 5): "scratch", (2, 5): "walk", (1, 6): "walk", (2, 6): "scratch"}
    assert (out / "testlist.txt").read_text() == ""  # reps 5+ are training repetitions
    assert "negative_kinds" in json.loads((out / "generator.json").read_text())
    drawn = perform(plan(GenOptions(out="x", users=1, reps=0, negatives=1, seed=3))[0])
    forced = perform(plan(GenOptions(out="x", users=1, reps=0, negatives=1, seed=3, negative_kinds=(drawn.negative,)))[0])
    assert drawn.tracks and np.array_equal(drawn.times, forced.times) and all(np.array_equal(drawn.tracks[k], forced.tracks[k]) for k in drawn.tracks)
    assert main(["data", "gestures", "--out", str(tmp_path / "bad"), *base, "--negatives", "1", "--negative-kinds", "dance"]) == 2
    assert "dance" in capsys.readouterr().err
    gest = tmp_path / "gest"  # asked-for only: talking with the hands, in front of the torso
    assert main(["data", "gestures", "--out", str(gest), *base, "--reps", "0", "--negatives", "1",
                 "--negative-kinds", "gesticulate"]) == 0
    with np.load(gest / "gt" / "none" / "u01_r1.npz") as z:
        assert json.loads(bytes(z["meta"]).decode())["negative"] == "gesticulate"
    g = perform(plan(GenOptions(out="x", users=1, reps=0, negatives=1, seed=3, negative_kinds=("gesticulate",)))[0])
    assert np.ptp(g.tracks["d.y"]) > 0.05 and g.act.negative == "gesticulate"  # the hand moves
    assert main(["data", "gestures", "--out", str(tmp_path / "none"), *base, "--reps", "0"]) == 2
    assert "--negatives" in capsys.readouterr().err
