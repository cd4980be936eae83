"""The ten MIBURI gestures (and `none` clips) as pose timelines, performed as a person asks a
house robot. Confusable pairs share their coarse motion on purpose: drink/food both bring the
hand to the mouth (one slow tilt vs several small bites), left/right use the same arm with mirrored
direction, follow/stop both raise an open hand in front (repeated beckon vs one push and hold),
yes/no both oscillate the head with a raised hand (nod vs shake), pick/drop are near time-reverses.

Keys are those of body.py: arm targets in out/down units of body height relative to the shoulder.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from miburi.gesture.synth.body import BodyDims
from miburi.gesture.synth.choreo import Seq
from miburi.gesture.synth.people import Person

PI = np.pi
NEGATIVE_KINDS = ("still", "walk", "scratch", "distractor")  # what a `none` clip draws by chance
# only when asked for (--negative-kinds): adding it to the draw would change every existing set's clips
ASKED_KINDS = ("gesticulate",)
KINDS = NEGATIVE_KINDS + ASKED_KINDS  # every kind a `none` clip may be given
HAND_OF = {"pick-bag": "fist", "drop-bag": "fist", "follow-me": "open", "stop-follow-me": "open",
           "bring-drink": "cup", "bring-food": "pinch", "on-the-left": "point", "on-the-right": "point",
           "yes": "thumb", "no": "open", "none": "relaxed"}


@dataclass
class Act:
    """A clip's performance: the timeline, the dominant hand's shape and the gesture interval."""

    seq: Seq
    hand: str
    start: float
    end: float
    duration: float
    bag: str | None = None      # "pick" or "drop": the bag changes hands at event "grasp"/"release"
    negative: str | None = None


def _squat(q: Seq, s_d: int, dt: float, rng) -> Seq:
    return q.to(dt, py=0.17 + rng.uniform(-0.02, 0.02), tl=0.65, bend=0.3, lean=s_d * rng.uniform(0.12, 0.2),
                hpitch=0.5, d_x=0.1, d_y=0.33, d_lu=1.0, d_lf=1.0, n_x=0.1, n_y=0.24, n_e=1.0)


def _pick(q, L, s_d, rng):
    _squat(q, s_d, 0.9, rng).mark("grasp").hold(0.25)
    q.to(1.0, py=0.0, tl=1.0, bend=0.0, lean=0.0, hpitch=0.0, d_x=0.07, d_y=0.29, n_x=0.03, n_y=0.29, n_e=0.5)
    return q.hold(0.2)


def _drop(q, L, s_d, rng):
    q.to(0.2, d_x=0.07, d_y=0.29)
    _squat(q, s_d, 1.0, rng).mark("release").hold(0.2)
    return q.back(0.9)


def _follow(q, L, s_d, rng):
    q.to(0.6, d_x=0.03, d_y=0.17, d_lu=0.75, d_lf=0.6, d_hw=1.0, d_h=PI - 0.5, d_hs=1.05)
    c = int(rng.integers(2, 5))
    q.osc(0.5 * c, [("d.y", -0.06, c, "pulse"), ("d.lf", 0.3, c, "pulse"), ("d.h", 0.7, c, "pulse")])
    return q.back(0.6)


def _stop(q, L, s_d, rng):
    q.to(0.5, d_x=0.03, d_y=0.12, d_lu=0.8, d_lf=0.75, d_hw=1.0, d_h=PI, d_hs=1.05)
    q.to(0.35, d_lu=0.55, d_lf=0.55, d_y=0.07, d_hs=1.28)
    return q.hold(rng.uniform(0.6, 1.0)).back(0.6)


def _to_mouth(q, L, dt, h, shape_dy=0.0):
    mx, my = L["mouth"]
    q.to(dt, d_x=mx + 0.04, d_y=my + 0.075 + shape_dy, d_lu=0.8, d_lf=0.9, d_hw=1.0, d_h=h, d_e=0.2)


def _drink(q, L, s_d, rng):
    _to_mouth(q, L, 0.8, PI + 0.25)
    q.to(0.5, d_h=PI + 0.9, d_y=L["mouth"][1] + 0.05, hpitch=-0.7, hroll=0.05 * s_d)
    q.hold(rng.uniform(0.3, 0.7)).to(0.4, d_h=PI + 0.25, hpitch=0.0, hroll=0.0)
    return q.back(0.7)


def _food(q, L, s_d, rng):
    _to_mouth(q, L, 0.7, PI + 0.35)
    c = int(rng.integers(2, 5))
    q.osc(0.45 * c, [("d.y", 0.05, c, "pulse"), ("d.x", 0.015, c, "pulse"), ("d.h", -0.25, c, "pulse"),
                     ("hpitch", 0.25, c, "pulse")])
    return q.back(0.7)


def _point(q, L, s_d, rng, target: int):
    out = s_d == target
    pose = dict(d_x=0.3, d_y=-0.05, d_e=0.5) if out else dict(d_x=-0.25, d_y=0.03, d_e=0.0, lean=0.06 * target)
    q.to(0.7, hyaw=0.6 * target, d_lu=1.0, d_lf=1.0, d_hw=0.0, d_h=0.0, **pose)
    q.osc(rng.uniform(0.6, 0.9), [("d.x", 0.02 if out else -0.02, 1, "pulse")])
    return q.back(0.7)


def _yes(q, L, s_d, rng):
    q.to(0.6, d_x=-0.02, d_y=0.12, d_lu=0.8, d_lf=0.55, d_hw=1.0, d_h=PI / 2, d_hs=1.1)
    c = int(rng.integers(2, 4))
    q.osc(0.5 * c, [("hpitch", 0.8, c), ("d.y", -0.015, c, "pulse")])
    return q.back(0.6)


def _no(q, L, s_d, rng):
    q.to(0.6, d_x=0.04, d_y=-0.02, d_lu=0.85, d_lf=0.9, d_hw=1.0, d_h=PI, d_hs=1.05)
    c = int(rng.integers(2, 4))
    q.osc(0.55 * c, [("hyaw", 0.8, c), ("d.x", 0.06, c, "sin", 0.5), ("d.h", 0.35, c, "sin", 0.5)])
    return q.back(0.6)


def walk(q: Seq, dt: float, dist: float, *, step: float = 0.05) -> Seq:
    """Walk sideways by `dist` (body heights): feet follow the pelvis and alternate, arms swing."""
    n = max(1, int(round(abs(dist) / 0.12)))
    t0 = q.t
    q.to(dt, px=q.cur["px"] + dist, fl_x=q.cur["fl.x"] + dist, fr_x=q.cur["fr.x"] + dist)
    dur, q.t = q.t - t0, t0
    return q.osc(dur, [("fl.x", step, n), ("fr.x", -step, n), ("fl.y", -0.025, n, "pulse"),
                       ("fr.y", -0.025, n, "pulse", PI), ("d.x", 0.03, n), ("n.x", -0.03, n),
                       ("py", -0.008, 2 * n, "pulse")], speed_scaled=False)


def _negative(q, L, s_d, rng, kind):
    if kind == "walk":
        d = rng.choice([-1, 1]) * rng.uniform(0.25, 0.45)
        walk(q, rng.uniform(1.8, 2.6), float(d)).hold(0.3)
        return walk(q, rng.uniform(1.8, 2.6), float(-d * rng.uniform(0.3, 1.0)))
    if kind == "scratch":
        hx, hy = L["head_top"]
        q.to(0.7, d_x=hx + 0.02, d_y=hy + 0.1, d_lu=0.9, d_lf=0.9, d_e=1.0, d_hw=1.0, d_h=PI + 0.6, hroll=-0.1 * s_d)
        q.osc(rng.uniform(0.8, 1.4), [("d.x", 0.012, int(rng.integers(3, 6))), ("d.y", 0.008, 4)])
        return q.back(0.7)
    if kind == "gesticulate":  # talking with the hands: beats in front of the torso, never to the face or out
        (cx, cy), by = L["chest"], L["belly"][1]
        both = rng.random() < 0.5
        for _ in range(int(rng.integers(3, 7))):
            y = cy + rng.uniform(0.0, 1.0) * (by - cy)
            pose = dict(d_x=cx + rng.uniform(-0.03, 0.08), d_y=y + rng.uniform(-0.02, 0.03), d_lf=rng.uniform(0.6, 1.0),
                        hyaw=rng.uniform(-0.25, 0.25), hpitch=rng.uniform(-0.15, 0.15))
            if both:
                pose.update(n_x=cx + rng.uniform(-0.03, 0.08), n_y=y + rng.uniform(-0.02, 0.03), n_lf=rng.uniform(0.6, 1.0))
            q.to(rng.uniform(0.3, 0.6), **pose).hold(rng.uniform(0.05, 0.3))
        return q.back(0.6)
    return q.hold(rng.uniform(2.2, 3.2))  # still / distractor-only: the person just stands


_GESTURES = {"pick-bag": _pick, "drop-bag": _drop, "follow-me": _follow, "stop-follow-me": _stop,
             "bring-drink": _drink, "bring-food": _food, "yes": _yes, "no": _no,
             "on-the-left": lambda q, L, s, r: _point(q, L, s, r, +1),   # the user's left = image right
             "on-the-right": lambda q, L, s, r: _point(q, L, s, r, -1)}


def choreograph(gesture: str, dims: BodyDims, person: Person, rng: np.random.Generator, *,
                negative: str | None = None) -> Act:
    """The performance of one clip; `rng` is the clip's stream (timing and style of this rep)."""
    rest = dims.rest_keys()
    q = Seq(rest, t=rng.uniform(0.35, 0.8), speed=person.speed * rng.uniform(0.92, 1.08),
            amp=person.amp * rng.uniform(0.92, 1.08), rng=rng, jitter=0.12)
    L = {n: dims.landmark(n) for n in ("mouth", "head_top", "chest", "belly")}
    start = q.t
    if gesture == "none":
        negative = negative or NEGATIVE_KINDS[0]
        _negative(q, L, person.dominant, rng, negative)
    else:
        _GESTURES[gesture](q, L, person.dominant, rng)
    end = q.t
    bag = {"pick-bag": "pick", "drop-bag": "drop"}.get(gesture)
    return Act(q, HAND_OF[gesture], start, end, end + rng.uniform(0.35, 0.8), bag, negative)
