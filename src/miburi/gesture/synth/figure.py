"""A person (and the bag) as render layers: sprites + FK matrices for every frame of a clip."""

from __future__ import annotations

import numpy as np

from miburi.gesture.synth.body import PERSON_PARTS, SIDES, BodyDims, forward, mats
from miburi.gesture.synth.choreo import Seq
from miburi.gesture.synth.gestures import Act
from miburi.gesture.synth.hands import draw_bag
from miburi.gesture.synth.parts import build_person
from miburi.gesture.synth.people import Person
from miburi.gesture.synth.render import Layer

BAG_LABEL = 20


def _depth_order(dominant: int) -> list[str]:
    """Back to front; the dominant arm (which gestures, and holds the bag) comes last."""
    d = "r" if dominant == SIDES["r"] else "l"
    n = "l" if d == "r" else "r"
    body = ["hair_back", "thigh_r", "shin_r", "foot_r", "thigh_l", "shin_l", "foot_l", "hips", "torso",
            "neck", "head", "face", "hair"]
    arm = lambda s: [f"upper_arm_{s}", f"forearm_{s}", f"hand_{s}"]  # noqa: E731
    return body + arm(n) + ["bag"] + arm(d)


def idle(times: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Breathing and a slight sway, so 'still' frames look like a person standing."""
    f1, f2 = rng.uniform(0.15, 0.3), rng.uniform(0.2, 0.35)
    p1, p2 = rng.uniform(0, 2 * np.pi, 2)
    return {"px": 0.0015 * np.sin(2 * np.pi * f1 * times + p1),
            "lean": 0.004 * np.sin(2 * np.pi * f2 * times + p2),
            "bend": 0.004 * (1 + np.sin(2 * np.pi * 0.3 * times + p1))}


def person_tracks(seq: Seq, times: np.ndarray, rng: np.random.Generator) -> dict[str, np.ndarray]:
    k = seq.evaluate(times)
    for name, v in idle(times, rng).items():
        k[name] = k[name] + v
    return k


def person_layers(person: Person, dims: BodyDims, act: Act, times: np.ndarray, *, frame: tuple[int, int],
                  label0: int, rng: np.random.Generator, fps: float,
                  tracks: dict[str, np.ndarray] | None = None) -> list[Layer]:
    """Layers back to front, labels label0 + PERSON_PARTS.index(part); the bag is BAG_LABEL.
    `tracks`: the pose keys when already drawn from `rng` (`motion.perform`)."""
    W, Hf = frame
    k = person_tracks(act.seq, times, rng) if tracks is None else tracks
    pelvis0 = dims.pelvis_at(person.x * W, person.floor * Hf)
    rig = forward(dims, pelvis0, person.dominant, k)
    d = "r" if person.dominant == SIDES["r"] else "l"
    shapes = {d: act.hand, ("l" if d == "r" else "r"): "relaxed"}
    sprites = build_person(person, dims, shapes, rng=rng)
    layers = []
    for name in _depth_order(person.dominant):
        if name == "bag":
            if act.bag:
                layers.append(_bag_layer(act, rig.points[f"grip_{d}"], times, dims, person.floor * Hf, rng, fps))
            continue
        layers.append(Layer.of(label0 + PERSON_PARTS.index(name), name, sprites[name], rig.frames[name]))
    return layers


def _bag_layer(act: Act, grip: np.ndarray, times: np.ndarray, dims: BodyDims, floor: float,
               rng: np.random.Generator, fps: float) -> Layer:
    """The bag hangs from the hand (pendulum-lagging its motion) or rests on the floor."""
    pos, held = bag_track(act, grip, times)
    te = _event_frame(act, times)
    total = float(np.clip(floor - grip[te, 1] + 0.01 * dims.H, 0.1 * dims.H, 0.3 * dims.H))
    sprite = draw_bag(rng, width=rng.uniform(0.15, 0.22) * dims.H, height=0.7 * total, handle=0.3 * total,
                      unit=0.03 * dims.H)
    vx = np.gradient(grip[:, 0]) * fps / dims.H  # body heights per second
    ramp = np.clip(np.abs(times - times[te]) / 0.3, 0, 1)
    swing = 0.25 * np.tanh(vx / 0.6) * ramp
    return Layer.of(BAG_LABEL, "bag", sprite, mats(pos, np.where(held, swing, 0.0)))


def _event_frame(act: Act, times: np.ndarray) -> int:
    event = act.seq.events["grasp" if act.bag == "pick" else "release"]
    return int(np.clip(np.searchsorted(times, event), 0, len(times) - 1))


def bag_track(act: Act, grip: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the bag hangs from in every frame, and whether the hand holds it: it rests where
    it is grasped (pick) or released (drop) and follows the hand otherwise."""
    te = _event_frame(act, times)
    held = times >= times[te] if act.bag == "pick" else times <= times[te]
    return np.where(held[:, None], grip, grip[te][None, :]), held
