"""Sprites of a person's body parts: shaded, textured polygons and capsules in each part's local
frame (origin at the joint, the bone along +y; the torso grows upwards from the pelvis)."""

from __future__ import annotations

import numpy as np

from miburi.gesture.synth.body import SIDES, BodyDims
from miburi.gesture.synth.hands import draw_hand
from miburi.gesture.synth.people import Person
from miburi.gesture.synth.sprite import Builder, Sprite
from miburi.gesture.synth.textures import fabric, skin_texture


class _Tex:
    """Garment textures with fixed pattern parameters per person, sampled at any size."""

    def __init__(self, person: Person, unit: float):
        self.p, self.unit = person, unit

    def shirt(self, b: Builder) -> np.ndarray:
        rng = np.random.default_rng(self.p.texture_seed)
        return fabric(rng, b.h, b.w, base=self.p.shirt, unit=self.unit, kind=self.p.shirt_kind)

    def pants(self, b: Builder) -> np.ndarray:
        rng = np.random.default_rng(self.p.texture_seed + 1)
        return fabric(rng, b.h, b.w, base=self.p.pants, unit=self.unit * 0.6,
                      kind="noise" if self.p.texture_seed % 3 else "plain")

    def skin(self, b: Builder) -> np.ndarray:
        return skin_texture(np.random.default_rng(self.p.texture_seed + 2), b.h, b.w, self.p.skin, self.unit / 3)

    def hair(self, b: Builder) -> np.ndarray:
        rng = np.random.default_rng(self.p.texture_seed + 3)
        return fabric(rng, b.h, b.w, base=self.p.hair, unit=max(2.0, self.unit / 4), kind="noise")


def _limb(length: float, r0: float, r1: float, fill, *, sleeve: tuple | None = None,
          mirror: bool = False) -> Sprite:
    r = max(r0, r1)
    b = Builder((-r, -r, r, length + r))
    b.add(b.shape("capsule", (0, 0), (0, length), r0, r1), fill(b))
    if sleeve is not None:  # (fraction of the length covered, fill)
        frac, sfill = sleeve
        b.add(b.shape("capsule", (0, 0), (0, frac * length), r0 * 1.08, r0 * 1.02), sfill(b))
    return b.finish(mirror=mirror, ambient=0.45)


def build_person(person: Person, dims: BodyDims, hand_shapes: dict[str, str], *,
                 rng: np.random.Generator) -> dict[str, Sprite]:
    """All PERSON_PARTS sprites; `hand_shapes` maps 'r'/'l' to a hands.HAND_SHAPES name."""
    H = dims.H
    tex = _Tex(person, unit=0.035 * H)
    sp: dict[str, Sprite] = {}
    # torso: waist at the pelvis (origin), shoulders at -torso
    T, w = dims.torso, dims.waist
    sh = dims.shoulder_span / 2 + 0.5 * dims.arm_r
    top = -T + 0.4 * dims.shoulder_drop
    b = Builder((-sh - dims.arm_r, top - dims.arm_r, sh + dims.arm_r, 0.03 * H))
    shirt = tex.shirt(b)
    b.add(b.shape("poly", [(-w, 0.03 * H), (w, 0.03 * H), (1.12 * w, -0.55 * T), (sh, top + 0.3 * dims.arm_r),
                           (0.6 * sh, top), (-0.6 * sh, top), (-sh, top + 0.3 * dims.arm_r), (-1.12 * w, -0.55 * T)]), shirt)
    for s in (-1, 1):
        b.add(b.shape("ellipse", (s * (sh - 0.2 * dims.arm_r), top + 1.1 * dims.arm_r), (1.15 * dims.arm_r, 1.2 * dims.arm_r)), shirt)
    b.add(b.shape("ellipse", (0, top), (0.55 * dims.head_rx, 0.5 * dims.head_rx), 0, 0, 180), tex.skin(b))
    sp["torso"] = b.finish(ambient=0.5)
    # hips: belt line to the hip joints
    hw = dims.hip_span / 2 + dims.leg_r
    b = Builder((-hw, -0.04 * H, hw, dims.hip_drop + 0.03 * H))
    b.add(b.shape("poly", [(-1.02 * w, -0.035 * H), (1.02 * w, -0.035 * H), (hw, dims.hip_drop + 0.02 * H),
                           (-hw, dims.hip_drop + 0.02 * H)]), tex.pants(b))
    b.darken(b.shape("line", (-w, -0.028 * H), (w, -0.028 * H), max(1.0, 0.012 * H)), 0.5)
    sp["hips"] = b.finish(ambient=0.5)
    # neck, head, face, hair
    nr = 0.5 * dims.head_rx
    b = Builder((-nr, -dims.neck - nr, nr, nr))
    b.add(b.shape("capsule", (0, 0.3 * nr), (0, -dims.neck), nr, nr), tex.skin(b))
    sp["neck"] = b.finish(ambient=0.4)
    rx, ry = dims.head_rx, dims.head_ry
    cy = -0.95 * ry
    box = (-1.3 * rx, cy - 1.25 * ry, 1.3 * rx, cy + 1.1 * ry)
    b = Builder(box)
    skin = tex.skin(b)
    for s in (-1, 1):
        b.add(b.shape("ellipse", (s * 0.97 * rx, cy + 0.05 * ry), (0.2 * rx, 0.3 * ry)), skin)
    b.add(b.shape("ellipse", (0, cy), (rx, ry)), skin)
    sp["head"] = b.finish(ambient=0.5)
    sp["face"] = _face(box, rx, ry, cy, person)
    sp["hair"], sp["hair_back"] = _hair(box, rx, ry, cy, person, tex)
    # arms and legs, mirrored per side so lighting stays consistent
    for side, s in SIDES.items():
        m = s < 0
        fore_fill = tex.shirt if person.long_sleeves else tex.skin
        sp[f"upper_arm_{side}"] = _limb(dims.upper, dims.arm_r, 0.88 * dims.arm_r,
                                        tex.skin if not person.long_sleeves else tex.shirt,
                                        sleeve=None if person.long_sleeves else (0.55, tex.shirt), mirror=m)
        sp[f"forearm_{side}"] = _limb(dims.fore, dims.fore_r, 0.78 * dims.fore_r, fore_fill, mirror=m)
        sp[f"thigh_{side}"] = _limb(dims.thigh, dims.leg_r, 0.8 * dims.leg_r, tex.pants, mirror=m)
        sp[f"shin_{side}"] = _limb(dims.shin, 0.8 * dims.leg_r, 0.62 * dims.leg_r, tex.pants, mirror=m)
        fr = 0.62 * dims.leg_r
        b = Builder((-1.2 * fr, -0.5 * fr, 2.0 * fr, dims.foot_h + 1))
        b.add(b.shape("ellipse", (0.45 * fr, 0.45 * dims.foot_h), (1.45 * fr, 0.6 * dims.foot_h + 0.3 * fr)),
              np.asarray(person.shoes, np.float32))
        sp[f"foot_{side}"] = b.finish(mirror=m, ambient=0.55)
        sp[f"hand_{side}"] = draw_hand(hand_shapes[side], dims.hand, person.skin, rng, mirror=m)
    return sp


def _face(box, rx: float, ry: float, cy: float, person: Person) -> Sprite:
    """Eyes, brows, nose and mouth on a transparent layer, so a head turn can slide them."""
    b = Builder(box)
    dark = np.asarray(person.hair, np.float32) * 0.6
    lw = max(1.0, 0.06 * rx)
    for s in (-1, 1):
        ex, ey = s * 0.38 * rx, cy - 0.05 * ry
        b.add(b.shape("ellipse", (ex, ey), (0.17 * rx, 0.09 * ry)), (235, 232, 225))
        b.add(b.shape("ellipse", (ex, ey), (0.085 * rx, 0.085 * rx)), (40, 30, 25))
        b.add(b.shape("line", (ex - s * 0.18 * rx, ey - 0.2 * ry), (ex + s * 0.2 * rx, ey - 0.24 * ry), lw * 1.3), dark)
    skin = np.asarray(person.skin, np.float32)
    b.add(b.shape("poly", [(0.0, cy + 0.05 * ry), (0.1 * rx, cy + 0.35 * ry), (-0.06 * rx, cy + 0.37 * ry)]), skin * 0.75)
    b.add(b.shape("ellipse", (0, cy + 0.62 * ry), (0.3 * rx, 0.09 * ry)), skin * np.array([0.7, 0.45, 0.45]))
    return b.finish()


def _hair(box, rx: float, ry: float, cy: float, person: Person, tex: _Tex) -> tuple[Sprite, Sprite]:
    front, back = Builder(box), Builder(box)
    style = person.hair_style
    if style != "bald":
        f = tex.hair(front)
        cap = front.shape("ellipse", (0, cy - 0.08 * ry), (1.06 * rx, 1.02 * ry), 0, 180, 360)
        cap2 = front.shape("poly", [(-1.06 * rx, cy - 0.1 * ry), (-0.9 * rx, cy + 0.25 * ry), (-0.75 * rx, cy - 0.3 * ry),
                                    (0.4 * rx, cy - 0.45 * ry), (0.9 * rx, cy - 0.2 * ry), (1.0 * rx, cy + 0.2 * ry),
                                    (1.06 * rx, cy - 0.1 * ry)])
        front.add(np.maximum(cap, cap2), f)
        if style == "bun":
            front.add(front.shape("ellipse", (0.1 * rx, cy - 1.05 * ry), (0.42 * rx, 0.3 * ry)), f)
        if style == "long":
            back.add(back.shape("poly", [(-1.2 * rx, cy), (1.2 * rx, cy), (1.25 * rx, cy + 1.1 * ry),
                                         (-1.25 * rx, cy + 1.1 * ry)]), tex.hair(back) * 0.85)
    return front.finish(ambient=0.55), back.finish(ambient=0.5)
