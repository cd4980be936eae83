"""One clip, end to end: user, performance, room, distractors and camera from the clip's seed;
then frames (RGB + labels) one at a time, and the ground-truth arrays."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from miburi.gesture.layout import ClipId
from miburi.gesture.synth import camera as cam
from miburi.gesture.synth.figure import person_layers
from miburi.gesture.synth.motion import perform
from miburi.gesture.synth.people import room_rng
from miburi.gesture.synth.render import Compositor
from miburi.gesture.synth.scene import build_room, moving_objects, passerby

VERSION = 2  # bump whenever the same seed would render different pixels
PERSON_LABELS = tuple(range(1, 20))


@dataclass(frozen=True)
class ClipSpec:
    gesture: str
    user: int
    rep: int
    seed: int = 0
    size: tuple[int, int] = (640, 480)
    fps: float = 30.0
    clean: bool = False
    negative: str | None = None  # force this kind of `none` clip (default: drawn from the seed)

    @property
    def clip(self) -> ClipId:
        return ClipId(self.gesture, self.user, self.rep)


class ClipScene:
    """Builds everything a clip needs (cheap: sprites and matrices); `frames()` renders."""

    def __init__(self, spec: ClipSpec):
        self.spec = spec
        W, H = spec.size
        perf = perform(spec)
        self.performance = perf
        act, negative, scene, photo = perf.act, perf.negative, perf.scene_rng, perf.photo_rng
        self.act = act
        self.times = perf.times
        T = len(self.times)
        margin = int(0.04 * W) + 4
        room, line = build_room(room_rng(spec.seed, spec.user), W, H, margin)
        layers = []
        distract = negative == "distractor"
        if distract or (not spec.clean and scene.random() < 0.25):
            layers += passerby(scene, self.times, frame=(W, H), line=line, fps=spec.fps)
        if distract or (not spec.clean and scene.random() < 0.25):
            n = int(scene.integers(2, 6)) if distract else int(scene.integers(1, 3))
            layers += moving_objects(scene, self.times, frame=(W, H), line=line, n=n)
        layers += person_layers(perf.person, perf.dims, act, self.times, frame=(W, H), label0=1, rng=perf.looks_rng,
                                fps=spec.fps, tracks=perf.tracks)
        bg_affine = np.array([[1.0, 0, -margin], [0, 1.0, -margin]])
        self.comp = Compositor(room, bg_affine, layers, (W, H))
        if spec.clean:
            self.camera, self.photo = cam.still(T), None
        else:
            self.camera = cam.shake(photo, self.times, (W, H), amount=float(photo.uniform(0.3, 1.2)))
            self.photo = cam.Photometric.sample(photo, self.times, (W, H))
        used = [l for l in self.comp.layers]
        self.label_ids = np.array([0] + [l.label for l in used], np.uint8)
        order = np.argsort(self.label_ids, kind="stable")
        self.label_ids = self.label_ids[order]
        aff = np.stack([np.repeat(bg_affine[None], T, 0)] + [l.affines for l in used], 1)
        self.affines = aff[:, order]
        self.names = {0: "background", **{l.label: l.name for l in used}}
        self.negative = negative

    @property
    def frames_total(self) -> int:
        return len(self.times)

    @property
    def interval(self) -> tuple[int, int]:
        """1-based first and last frame of the gesture (of the action, for `none` clips)."""
        t = self.times
        start = int(np.searchsorted(t, self.act.start)) + 1
        end = int(np.searchsorted(t, self.act.end, side="right"))
        return min(start, len(t)), int(np.clip(end, start, len(t)))

    def frames(self) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """(RGB uint8 (H,W,3), labels uint8 (H,W)) for every frame."""
        for t in range(self.frames_total):
            img, labels = self.comp.render(t, self.camera[t])
            yield (cam.to_uint8(img) if self.photo is None else self.photo.apply(img, t)), labels

    def meta(self) -> dict:
        s = self.spec
        start, end = self.interval
        return {"clip": str(s.clip), "fps": s.fps, "width": s.size[0], "height": s.size[1],
                "frames": self.frames_total, "start_frame": start, "end_frame": end, "seed": s.seed,
                "clean": s.clean, "negative": self.negative, "version": VERSION,
                "parts": {str(k): v for k, v in sorted(self.names.items())}}

    def person_labels(self) -> np.ndarray:
        return np.array([l for l in self.label_ids if l in PERSON_LABELS], np.uint8)
