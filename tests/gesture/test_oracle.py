"""The motion oracle: joint tracks replayed from the generator's seed, and a classifier over them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from miburi.cli.main import main
from miburi.gesture.synth.body import PERSON_PARTS
from miburi.gesture.synth.clip import ClipScene, ClipSpec
from miburi.gesture.synth.motion import TRACKS, perform, rig_of, trajectories

SIZE = (64, 48)


def _track(spec: ClipSpec, name: str) -> np.ndarray:
    perf = perform(spec)
    return trajectories(perf, spec.size)[:, TRACKS.index(name)], perf


def test_tracks_are_the_motion_the_renderer_draws():
    """The renderer draws each part with the matrices FK makes from the very tracks `perform`
    replays: the hand layer's matrix moves exactly as the hand's track (in body heights)."""
    spec = ClipSpec("follow-me", 2, 1, seed=3, size=(320, 240))
    scene = ClipScene(spec)
    perf = perform(spec)
    for key, v in perf.tracks.items():
        assert np.array_equal(v, scene.performance.tracks[key]), key
    side = "r" if perf.person.dominant == -1 else "l"
    label = 1 + PERSON_PARTS.index(f"hand_{side}")  # the gesturing person's (a passer-by has the same parts)
    j = list(scene.label_ids).index(label)
    layer = scene.affines[:, j]  # sprite pixel -> world: the joint's matrix after the sprite's origin offset
    _, pelvis0 = rig_of(perf, spec.size)
    joint = trajectories(perf, spec.size)[:, TRACKS.index(f"hand_{side}")] * perf.dims.H + pelvis0
    # joint_t = layer_t(o) for one fixed sprite point o (the joint's place on the sprite)
    o = np.einsum("tij,tj->ti", np.linalg.inv(layer[:, :, :2]), joint - layer[:, :, 2])
    assert np.ptp(np.linalg.norm(joint - joint[0], axis=1)) > 5  # the hand moves
    assert np.allclose(o, o[0], atol=1e-6)


def test_tracks_tell_the_gestures_apart_by_what_they_are():
    bag_pick, _ = _track(ClipSpec("pick-bag", 1, 1, size=SIZE), "bag")
    bag_drop, _ = _track(ClipSpec("drop-bag", 1, 1, size=SIZE), "bag")
    assert bag_pick[-1, 1] < bag_pick[0, 1] - 0.05  # picked up: it ends higher (image y up is negative)
    assert bag_drop[-1, 1] > bag_drop[0, 1] + 0.05  # put down
    for gesture, sign in (("on-the-left", 1), ("on-the-right", -1)):  # the user's left is image right
        spec = ClipSpec(gesture, 1, 1, size=SIZE)
        perf = perform(spec)
        side = "r" if perf.person.dominant == -1 else "l"
        grip = trajectories(perf, SIZE)[:, TRACKS.index(f"grip_{side}")]
        mid = np.searchsorted(perf.times, (perf.act.start + perf.act.end) / 2)
        assert sign * (grip[mid, 0] - grip[0, 0]) > 0.05, gesture
    still, perf = _track(ClipSpec("none", 1, 1, size=SIZE, negative="still"), "hand_r")
    assert perf.negative == "still" and np.ptp(still, axis=0).max() < 0.02


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("oracle")
    common = ["--size", "64x48", "--fps", "10", "--clean", "--quiet", "--gestures", "on-the-left,on-the-right,yes"]
    assert main(["data", "gestures", "--out", str(root / "a"), "--users", "3", "--reps", "2", "--seed", "0", *common]) == 0
    assert main(["data", "gestures", "--out", str(root / "b"), "--users", "2", "--reps", "1", "--seed", "1", *common]) == 0
    return root


def test_oracle_cli_scores_unseen_people_and_its_result_compares(sets, tmp_path, capsys):
    out, png = tmp_path / "o.json", tmp_path / "o.png"
    rc = main(["gesture", "oracle", "--train", f"miburi:{sets / 'a'}:train", "--val", f"miburi:{sets / 'a'}:all",
               "--test", f"miburi:{sets / 'b'}:all", "--json", str(out), "--confusion", str(png), "--quiet"])
    assert rc == 0
    res = json.loads(out.read_text())
    assert res["videos"] == 6 and res["method"] == "motion-oracle" and res["accuracy"] >= 5 / 6
    assert set(res["validation"]) == {"0.1", "1.0", "10.0", "100.0"} and png.stat().st_size > 1000
    assert {v["clip_id"] for v in res["per_video"]} == {f"{g}/u0{u}_r1" for g in ("on-the-left", "on-the-right", "yes")
                                                         for u in (1, 2)}
    assert main(["gesture", "compare", str(out), str(out)]) == 0  # the shape of a `gesture eval` result
    capsys.readouterr()
    (sets / "b" / "generator.json").rename(sets / "b" / "g.json")
    try:
        rc = main(["gesture", "oracle", "--train", f"miburi:{sets / 'a'}", "--test", f"miburi:{sets / 'b'}", "--quiet"])
    finally:
        (sets / "b" / "g.json").rename(sets / "b" / "generator.json")
    assert rc == 2 and "generator.json: missing" in capsys.readouterr().err
