"""A clip's motion as the generator performs it, without rendering a pixel.

`perform` draws what fixes a clip's motion (the user, the performance, the frame times and the
per-frame pose keys) exactly as `ClipScene` does, because ClipScene calls it; `trajectories`
turns that into joint tracks in body heights. A classifier over these tracks is the ceiling of
any flow-based recogniser: if two gestures cannot be told apart from the motion the renderer
draws, no flow and no TSN can tell them apart (`miburi gesture oracle`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from miburi.gesture.synth.body import SIDES, BodyDims, Rig, forward
from miburi.gesture.synth.figure import bag_track, person_tracks
from miburi.gesture.synth.gestures import KINDS, NEGATIVE_KINDS, Act, choreograph
from miburi.gesture.synth.people import Person, clip_streams, person_for_user

# the parts whose joint a track follows (their matrices' origins), then tracked points
TRACK_PARTS = ("torso", "neck", "head", "upper_arm_r", "forearm_r", "hand_r", "upper_arm_l", "forearm_l",
               "hand_l", "thigh_r", "shin_r", "foot_r", "thigh_l", "shin_l", "foot_l")
TRACK_POINTS = ("mouth", "grip_r", "grip_l")
TRACKS = TRACK_PARTS + TRACK_POINTS + ("bag", "face")


@dataclass
class Performance:
    """Everything of one clip that moves, and the streams the renderer goes on drawing from."""

    person: Person
    dims: BodyDims
    act: Act
    times: np.ndarray
    tracks: dict[str, np.ndarray]   # pose keys per frame (body.forward's input)
    negative: str | None
    scene_rng: np.random.Generator
    photo_rng: np.random.Generator
    looks_rng: np.random.Generator  # after the idle motion was drawn: next comes the sprites' look


def perform(spec) -> Performance:
    """The motion of `spec` (a `clip.ClipSpec`); the renderer's random streams come along."""
    motion, scene, photo, looks = clip_streams(spec.seed, spec.gesture, spec.user, spec.rep, 4)
    person = person_for_user(spec.seed, spec.user)
    dims = BodyDims.of(person, spec.size[1])
    negative = str(motion.choice(NEGATIVE_KINDS)) if spec.gesture == "none" else None
    if negative is not None and spec.negative is not None:  # drawn anyway: the rng stream stays put
        if spec.negative not in KINDS:
            raise ValueError(f"negative must be one of {KINDS}, got {spec.negative!r}")
        negative = spec.negative
    act = choreograph(spec.gesture, dims, person, motion, negative=negative)
    T = max(2, int(round(act.duration * spec.fps)))
    times = np.arange(T) / spec.fps
    tracks = person_tracks(act.seq, times, looks)
    return Performance(person, dims, act, times, tracks, negative, scene, photo, looks)


def rig_of(perf: Performance, frame: tuple[int, int]) -> tuple[Rig, np.ndarray]:
    """Forward kinematics of the performance in a (W, H) frame, and the rest pelvis."""
    W, H = frame
    pelvis0 = perf.dims.pelvis_at(perf.person.x * W, perf.person.floor * H)
    return forward(perf.dims, pelvis0, perf.person.dominant, perf.tracks), pelvis0


def trajectories(perf: Performance, frame: tuple[int, int]) -> np.ndarray:
    """(T, len(TRACKS), 2) positions in body heights relative to the rest pelvis (image axes).
    The bag's track is the pelvis's rest position (0, 0) in clips without a bag; "face" is the
    face layer's origin, which slides over the head when it turns or nods."""
    rig, pelvis0 = rig_of(perf, frame)
    pos = [rig.frames[p][:, :, 2] for p in TRACK_PARTS] + [rig.points[p] for p in TRACK_POINTS]
    d = "r" if perf.person.dominant == SIDES["r"] else "l"
    if perf.act.bag:
        pos.append(bag_track(perf.act, rig.points[f"grip_{d}"], perf.times)[0])
    else:
        pos.append(np.repeat(pelvis0[None], len(perf.times), 0))
    pos.append(rig.frames["face"][:, :, 2])
    return (np.stack(pos, 1) - pelvis0[None, None]) / perf.dims.H

