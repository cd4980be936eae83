"""Users: body proportions, clothes, skin, handedness and motion style, drawn from (seed, user).

A user's look and style depend only on the data-set seed and the user number, so every clip of
one user shows the same person, and a new seed gives people never seen before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from miburi.gesture.layout import CLASSES
from miburi.gesture.synth.textures import random_color

_USER_TAG, _CLIP_TAG, _ROOM_TAG = 0x05E4, 0xC11B, 0x400F

SKIN_TONES = np.array([
    [255, 224, 196], [241, 194, 158], [224, 172, 130], [198, 134, 96], [161, 102, 66],
    [120, 75, 48], [92, 56, 36], [233, 190, 160], [210, 160, 120],
], np.float32)
HAIR_COLORS = np.array([
    [20, 16, 14], [60, 40, 28], [110, 72, 40], [170, 130, 80], [215, 190, 140],
    [140, 60, 30], [120, 120, 120], [40, 36, 40],
], np.float32)


def user_rng(seed: int, user: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(user), _USER_TAG]))


def room_rng(seed: int, user: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(user), _ROOM_TAG]))


def clip_streams(seed: int, gesture: str, user: int, rep: int, n: int) -> list[np.random.Generator]:
    """Independent streams for one clip, from integers only (no Python hash()), so runs are
    reproducible; separate streams keep e.g. the motion unchanged when --clean drops the noise."""
    ss = np.random.SeedSequence([int(seed), CLASSES.index(gesture), int(user), int(rep), _CLIP_TAG])
    return [np.random.default_rng(s) for s in ss.spawn(n)]


@dataclass(frozen=True)
class Person:
    """Everything that makes one user look and move like themselves."""

    height: float        # standing height as a fraction of the frame height
    x: float             # pelvis position, fraction of the frame width
    floor: float         # feet line, fraction of the frame height
    prop: dict           # multipliers of the standard proportions (see body.BodyDims)
    skin: np.ndarray
    hair: np.ndarray
    hair_style: str      # short | long | bald | bun
    shirt: np.ndarray
    shirt_kind: str
    pants: np.ndarray
    shoes: np.ndarray
    long_sleeves: bool
    dominant: int        # image side of the dominant hand: -1 = person's right (image left)
    speed: float         # > 1 moves faster
    amp: float           # gesture amplitude multiplier
    texture_seed: int


def sample_person(rng: np.random.Generator, *, background: bool = False) -> Person:
    """Draw a user; `background=True` gives a smaller far-away passer-by."""
    prop = {
        "torso": rng.uniform(0.92, 1.08), "legs": rng.uniform(0.93, 1.07),
        "arms": rng.uniform(0.93, 1.07), "head": rng.uniform(0.9, 1.1),
        "shoulders": rng.uniform(0.88, 1.15), "hips": rng.uniform(0.88, 1.15),
        "girth": rng.uniform(0.85, 1.25),
    }
    shirt = random_color(rng, sat=(0.15, 0.85), val=(50, 235))
    pants = random_color(rng, sat=(0.05, 0.5), val=(30, 150))
    shoes = random_color(rng, sat=(0.0, 0.3), val=(15, 90))
    skin = SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.95, 1.05)
    hair = HAIR_COLORS[rng.integers(len(HAIR_COLORS))] * rng.uniform(0.9, 1.1)
    return Person(
        height=rng.uniform(0.36, 0.46) if background else rng.uniform(0.70, 0.82),
        x=rng.uniform(0.1, 0.9) if background else rng.uniform(0.38, 0.62),
        floor=rng.uniform(0.6, 0.7) if background else rng.uniform(0.9, 0.95),
        prop=prop, skin=np.clip(skin, 0, 255), hair=np.clip(hair, 0, 255),
        hair_style=str(rng.choice(["short", "long", "bald", "bun"], p=[0.45, 0.3, 0.1, 0.15])),
        shirt=shirt, shirt_kind=str(rng.choice(["plain", "stripes", "checks", "noise"])),
        pants=pants, shoes=shoes, long_sleeves=bool(rng.random() < 0.5),
        dominant=-1 if rng.random() < 0.8 else 1,
        speed=float(np.exp(rng.uniform(np.log(0.8), np.log(1.25)))),
        amp=float(rng.uniform(0.85, 1.15)),
        texture_seed=int(rng.integers(2**31)),
    )


def person_for_user(seed: int, user: int) -> Person:
    return sample_person(user_rng(seed, user))
