"""Rooms and distractors: a textured wall and floor with furniture and a window (the static
background layer), a passer-by walking in the back, and moving objects (balls, boxes)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from miburi.gesture.synth.body import BodyDims, mats
from miburi.gesture.synth.choreo import Seq
from miburi.gesture.synth.figure import person_layers
from miburi.gesture.synth.gestures import Act, walk
from miburi.gesture.synth.people import sample_person
from miburi.gesture.synth.render import Layer
from miburi.gesture.synth.sprite import Builder
from miburi.gesture.synth.textures import checks, fabric, random_color, smooth_noise, stripes, vertical_gradient

PASSERBY_LABEL0 = 21
OBJECT_LABEL0 = 40
MAX_OBJECTS = 8


def _box(img, x0, y0, x1, y1, color, *, shade=(1.1, 0.8), edge=0.6):
    x0, y0, x1, y1 = (int(round(v)) for v in (x0, y0, x1, y1))
    h, w = img.shape[:2]
    x0, x1, y0, y1 = max(x0, 0), min(x1, w), max(y0, 0), min(y1, h)
    if x1 - x0 < 2 or y1 - y0 < 2:
        return
    g = vertical_gradient(y1 - y0, x1 - x0, *shade)[..., None]
    img[y0:y1, x0:x1] = np.asarray(color, np.float32) * g
    cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), tuple(float(c) * edge for c in color), 1)


def build_room(rng: np.random.Generator, W: int, H: int, margin: int) -> tuple[np.ndarray, float]:
    """The background image (H+2m, W+2m, 3) uint8 and the wall/floor line (frame y, pixels)."""
    h, w, m = H + 2 * margin, W + 2 * margin, margin
    u = W / 64  # one "unit" of texture scale
    wall_c = random_color(rng, sat=(0.05, 0.35), val=(150, 235))
    kind = rng.choice(["plain", "stripes", "noise"])
    if kind == "stripes":
        wall = stripes(h, w, period=u * rng.uniform(2, 5), angle=np.pi / 2, c1=wall_c, c2=wall_c * 0.9)
    else:
        wall = np.broadcast_to(wall_c, (h, w, 3)).astype(np.float32).copy()
    wall *= (1 + 0.06 * smooth_noise(rng, h, w, u * 6)[..., None])
    wall *= vertical_gradient(h, w, 0.85, 1.05)[..., None]
    line = H * rng.uniform(0.55, 0.68)
    fy = int(line + m)
    fh = h - fy
    floor_c = random_color(rng, sat=(0.15, 0.55), val=(70, 170))
    if rng.random() < 0.5:  # wooden planks, thinner towards the back
        floor = np.empty((fh, w, 3), np.float32)
        y = 0.0
        while y < fh:
            ph = max(2.0, u * (0.6 + 2.0 * y / fh))
            band = floor_c * rng.uniform(0.85, 1.12)
            floor[int(y):int(y + ph)] = band
            for x in rng.uniform(0, w, 2):
                floor[int(y):int(y + ph), int(x):int(x) + 1] *= 0.7
            floor[int(y):int(y) + 1] *= 0.75
            y += ph
    else:  # tiles seen in perspective
        tiles = checks(fh * 4, w * 2, cell=u * 6, c1=floor_c, c2=floor_c * 0.75)
        src = np.float32([[0, 0], [w * 2, 0], [w * 2, fh * 4], [0, fh * 4]])
        dst = np.float32([[-w * 0.1, 0], [w * 1.1, 0], [w * 2.2, fh], [-w * 1.2, fh]])
        floor = cv2.warpPerspective(tiles, cv2.getPerspectiveTransform(src, dst), (w, fh),
                                    flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REFLECT)
    floor *= (1 + 0.08 * smooth_noise(rng, fh, w, u * 3)[..., None])
    img = np.concatenate([wall[:fy], floor], 0)
    img[fy - max(2, int(u)):fy] = wall_c * 0.6  # skirting board
    # a window, a door or a picture, and furniture standing on the floor
    for _ in range(int(rng.integers(1, 3))):
        wx, ww, wy, wh = rng.uniform(0, w * 0.85), rng.uniform(0.12, 0.25) * W, m + rng.uniform(0.05, 0.15) * H, rng.uniform(0.2, 0.3) * H
        frame_c = random_color(rng, sat=(0, 0.3), val=(180, 250))
        _box(img, wx - 3, wy - 3, wx + ww + 3, wy + wh + 3, frame_c, shade=(1, 0.9))
        sky = np.stack([vertical_gradient(int(wh), int(ww), 0, 1)] * 3, -1)
        top, bot = np.array([110, 160, 230], np.float32), np.array([210, 230, 250], np.float32)
        glass = top + (bot - top) * sky
        glass *= (1 + 0.05 * smooth_noise(rng, int(wh), int(ww), u * 4)[..., None])
        y0, x0 = int(wy), int(wx)
        sub = img[y0:y0 + glass.shape[0], x0:x0 + glass.shape[1]]
        sub[:] = glass[:sub.shape[0], :sub.shape[1]]
        cv2.line(img, (x0 + int(ww / 2), y0), (x0 + int(ww / 2), y0 + int(wh)), tuple(float(c) for c in frame_c), max(1, int(u / 2)))
        cv2.line(img, (x0, y0 + int(wh / 2)), (x0 + int(ww), y0 + int(wh / 2)), tuple(float(c) for c in frame_c), max(1, int(u / 2)))
    for _ in range(int(rng.integers(1, 4))):
        c = random_color(rng, sat=(0.1, 0.6), val=(60, 200))
        fw, fhh = rng.uniform(0.1, 0.3) * W, rng.uniform(0.12, 0.35) * H
        fx = rng.uniform(-0.05, 0.95) * w
        base = fy + rng.uniform(0.0, 0.05) * H
        kind = rng.choice(["cabinet", "shelf", "table"])
        if kind == "table":
            _box(img, fx, base - fhh, fx + fw, base - fhh + 0.03 * H, c)
            for lx in (fx + 2, fx + fw - 0.02 * W):
                _box(img, lx, base - fhh, lx + 0.015 * W, base, c * 0.8)
            continue
        _box(img, fx, base - fhh, fx + fw, base, c)
        if kind == "shelf":
            nb = int(fw / max(2.0, u * 0.9))
            for row in range(2):
                y1 = base - fhh * (0.1 + 0.45 * row)
                for i in range(nb):
                    bh = fhh * rng.uniform(0.25, 0.38)
                    _box(img, fx + 2 + i * fw / nb, y1 - bh, fx + 2 + (i + 0.8) * fw / nb, y1, random_color(rng), shade=(1, 0.85))
        else:
            cv2.line(img, (int(fx + fw / 2), int(base - fhh)), (int(fx + fw / 2), int(base)), tuple(float(v) * 0.6 for v in c), 1)
    img *= (1 + 0.03 * smooth_noise(rng, h, w, u * 20)[..., None])
    return np.clip(img, 0, 255).astype(np.uint8), line


def passerby(rng: np.random.Generator, times: np.ndarray, *, frame: tuple[int, int], line: float,
             fps: float) -> list[Layer]:
    """A smaller person walking across the back of the room (labels from PASSERBY_LABEL0)."""
    W, Hf = frame
    p = sample_person(rng, background=True)
    direction = rng.choice([-1, 1])
    x0 = 0.5 - direction * rng.uniform(0.55, 0.75)
    floor = (line + rng.uniform(0.02, 0.12) * Hf) / Hf
    p = dataclasses.replace(p, x=float(x0), floor=float(floor))
    dims = BodyDims.of(p, Hf)
    q = Seq(dims.rest_keys(), t=rng.uniform(-0.5, 0.8))
    dur = float(times[-1] - q.t) * rng.uniform(0.9, 1.3)
    dist = float(direction * (rng.uniform(1.2, 1.6) - 0.5 + abs(x0 - 0.5)) * W / dims.H)
    walk(q, dur, dist, step=0.07)
    act = Act(q, "relaxed", 0.0, 0.0, float(times[-1]))
    return person_layers(p, dims, act, times, frame=frame, label0=PASSERBY_LABEL0, rng=rng, fps=fps)


def moving_objects(rng: np.random.Generator, times: np.ndarray, *, frame: tuple[int, int], line: float,
                   n: int) -> list[Layer]:
    """Balls rolling or bouncing and boxes sliding/rotating (labels from OBJECT_LABEL0)."""
    W, H = frame
    layers = []
    for i in range(min(n, MAX_OBJECTS)):
        r = rng.uniform(0.03, 0.08) * H
        b = Builder((-r, -r, r, r))
        tex = fabric(rng, b.h, b.w, unit=r / 2)
        if rng.random() < 0.6:
            b.add(b.shape("ellipse", (0, 0), (r, r)), tex)
        else:
            b.add(b.shape("poly", [(-r, -0.7 * r), (r, -0.7 * r), (r, 0.7 * r), (-r, 0.7 * r)]), tex)
        sprite = b.finish(ambient=0.55)
        t = times - times[0]
        t0, dur = rng.uniform(-0.5, 0.6) * t[-1], rng.uniform(0.6, 1.4) * t[-1]
        u = (t - t0) / dur
        d = rng.choice([-1, 1])
        x = W * (0.5 + d * (1.3 * u - 0.65))
        if rng.random() < 0.5:  # rolls on the floor
            y = np.full_like(t, rng.uniform(line + r, H - r))
            ang = (x - x[0]) / r
        else:  # bounces
            y0 = rng.uniform(0.2, 0.6) * H
            hop = rng.uniform(0.5, 1.2)
            y = y0 + (line - y0) * np.abs(np.sin(np.pi * t / hop))
            ang = rng.uniform(-2, 2) * t
        layers.append(Layer.of(OBJECT_LABEL0 + i, f"object{i}", sprite, mats(np.stack([x, y], 1), ang)))
    return layers
