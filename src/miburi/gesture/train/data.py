"""Training clips for TSN, from a flow cache or from decoded frames, in an order fixed by
(seed, step) so a resumed run sees exactly what the uninterrupted one would have.

The step-keyed sampler is the flow trainer's (`miburi.flow.train.data`); samples here are keyed
by (step, index) too, so segment offsets and crops are drawn from (seed, step, index) whatever
the worker count. Cache mode returns network-ready stacks; frame mode returns the frame pairs,
and the module computes their flow (with gradients when training end-to-end) and crops it.
A clip that cannot be read is skipped for that step and reported, never fatal.
"""

from __future__ import annotations

import sys

import cv2
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from miburi.errors import DataError, MiburiError
from miburi.gesture.data.base import GestureDataset, VideoItem
from miburi.gesture.data.video import TruncatedVideo, read_video
from miburi.gesture.flowcache import clip_dir, read_flow_stacks, read_marker
from miburi.gesture.tsn.sampling import snippet_fields, train_offsets
from miburi.gesture.tsn.transforms import mirror_labels, train_transform
from miburi.utils.training import step_loader


def sample_rng(seed: int, step: int, index: int, tag: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(step), int(index), int(tag)])


def check_labels(dataset: GestureDataset) -> None:
    if len(dataset) == 0:
        raise MiburiError(f"{dataset.name}: the split has no videos")
    unlabelled = [it for it in dataset.items if not 0 <= it.label < len(dataset.classes)]
    if unlabelled:
        raise MiburiError(f"{dataset.name}: {len(unlabelled)} videos have no label (e.g. {unlabelled[0].path}); "
                          "training and evaluation need a labelled split")


def scan_cache(dataset: GestureDataset, cache, *, warn=None) -> tuple[list[VideoItem], list[int], dict]:
    """Items that have extracted flow, their field counts, and the cache's (method, size) marker.
    Clips whose extraction failed are dropped with a warning; mixed extractions are an error."""
    warn = warn or (lambda m: print(f"miburi: warning: {m}", file=sys.stderr))
    items, lengths, missing, first = [], [], [], None
    for it in dataset.items:
        m = read_marker(clip_dir(cache, it.clip_id))
        if m is None or int(m.get("pairs", 0)) < 1:
            missing.append(it.clip_id)
            continue
        key = {k: m.get(k) for k in ("method", "size", "format", "pool")}
        if first is None:
            first = dict(m)
        elif key != {k: first.get(k) for k in key}:
            raise MiburiError(f"{clip_dir(cache, it.clip_id)}: extracted with {key}, other clips with "
                              f"{ {k: first.get(k) for k in key} }; one cache must hold one extraction")
        items.append(it)
        lengths.append(int(m["pairs"]))
    if not items:
        raise MiburiError(f"{cache}: none of the {len(dataset)} clips of {dataset.name} has extracted flow "
                          f"(run `miburi gesture extract-flow --dataset ... --out {cache}`)")
    if missing:
        warn(f"{cache}: {len(missing)} of {len(dataset)} clips have no extracted flow and are left out "
             f"(e.g. {missing[0]})")
    return items, lengths, first


def gesture_spans(dataset: GestureDataset, items, *, none: str = "none") -> list[tuple[int, int] | None]:
    """Each clip's gesture as a field range [first, last] (annotated start/end frames), or None
    for a clip without one (no annotation, or a `none` clip)."""
    none_label = dataset.classes.index(none) if none in dataset.classes else -1
    out = []
    for it in items:
        m = dataset.meta.get(it.clip_id) or {}
        a, b = m.get("start_frame"), m.get("end_frame")
        ok = it.label != none_label and a is not None and b is not None and int(b) - int(a) >= 4
        out.append((int(a) - 1, int(b) - 2) if ok else None)  # 1-based inclusive frames -> fields
    return out


def partial_window(span: tuple[int, int], num_fields: int, rng: np.random.Generator) -> tuple[int, int]:
    """A [start, stop) field window holding only part of the gesture in `span`: the rest before
    it and the gesture's first 10-60 % (a live window before the gesture ends), or its last
    10-50 % and the rest after (a window after the command). 1-3 s long at 30 fps."""
    first, last = span
    g = last - first + 1
    width = int(rng.integers(30, 91))
    if rng.random() < 0.5:
        stop = first + max(1, int(round(rng.uniform(0.1, 0.6) * g)))
        return max(0, stop - width), min(stop, num_fields)
    start = last + 1 - max(1, int(round(rng.uniform(0.1, 0.5) * g)))
    return max(0, start), min(num_fields, start + width)


class CachedClips(Dataset):
    """(step, i) -> dict(x=(K, 2L, S, S) network input, label) from cached flow.

    With `partial_none` > 0 that share of the gesture clips (those with a span) is cut to a
    window that holds only part of the gesture and labelled `none`: a live classifier sliding
    over the stream must not name a gesture it has seen half of (the spotter would command it
    early, then again), and whole clips never teach that."""

    def __init__(self, items, lengths, cache, *, classes, segments: int, length: int, input_size: int, seed: int,
                 spans: list | None = None, partial_none: float = 0.0, rgb: bool = False):
        self.items, self.lengths, self.cache, self.rgb = items, lengths, cache, rgb
        self.mirror = mirror_labels(classes)
        self.segments, self.length, self.size, self.seed = segments, length, input_size, seed
        self.names = [it.clip_id for it in items]
        self.partial_none, self.spans = float(partial_none), spans or [None] * len(items)
        if self.partial_none > 0:
            if "none" not in classes:
                raise MiburiError(f"--partial-none labels part-gestures `none`, but the classes {list(classes)} "
                                  "have no `none`")
            if not any(self.spans):
                raise MiburiError("--partial-none needs gesture start/end frames (annotations.csv of a miburi "
                                  "set); no training clip has them")
            self.none_label = list(classes).index("none")

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, key):
        step, i = key
        it = self.items[i]
        rng = sample_rng(self.seed, step, i, 1)
        n, label, start = self.lengths[i], it.label, 0
        if self.partial_none > 0 and self.spans[i] is not None:
            cut = sample_rng(self.seed, step, i, 2)  # its own stream: clips not cut sample as without
            if cut.random() < self.partial_none:
                start, stop = partial_window(self.spans[i], n, cut)
                n, label = max(stop - start, 1), self.none_label
        offsets = start + train_offsets(n, self.segments, length=self.length, rng=rng)
        stacks = torch.from_numpy(read_flow_stacks(self.cache, offsets, length=self.length, clip_id=it.clip_id))
        x, flipped = train_transform(stacks, self.size, rng, rgb=self.rgb)
        return {"x": x, "label": self.mirror[label] if flipped else label}


def _gt_source(item: VideoItem):
    """(root, clip) of a generated clip's exact flow, or None (real recordings have none)."""
    from miburi.gesture.layout import parse_clip_id
    from miburi.gesture.synth.gt import gt_path

    try:
        clip = parse_clip_id(item.clip_id)
    except MiburiError:
        return None
    root = item.path.parent.parent.parent
    return (root, clip) if gt_path(root, clip).is_file() else None


def _gt_fields(src, fields: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Exact flow of the given 0-based fields, resized to `size` (W, H) with values rescaled."""
    from miburi.gesture.synth.gt import load_flow, resize_flow

    out = []
    for f in fields:
        out.append(resize_flow(load_flow(src[0], src[1], int(f) + 1), size).transpose(2, 0, 1))
    return np.stack(out).astype(np.float32)


class FrameClips(Dataset):
    """(step, i) -> dict(img1, img2: (K*L, H, W, 3) uint8 frame pairs, label, gt (K*L,2,H,W) or None)."""

    def __init__(self, items, *, size: tuple[int, int], segments: int, length: int, seed: int, with_gt: bool):
        self.items, self.size, self.segments, self.length, self.seed = items, tuple(size), segments, length, seed
        self.gt = [_gt_source(it) if with_gt else None for it in items]
        self.names = [it.clip_id for it in items]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, key):
        step, i = key
        it = self.items[i]
        try:
            frames = read_video(it.path, size=self.size)
        except TruncatedVideo as exc:  # train on what decoded, as extraction would have
            if exc.partial is None or len(exc.partial) < 2:
                raise
            frames = exc.partial
        n = len(frames) - 1
        if n < 1:
            raise DataError(f"{it.path}: {len(frames)} frame(s); flow needs at least 2")
        rng = sample_rng(self.seed, step, i, 1)
        fields = snippet_fields(train_offsets(n, self.segments, length=self.length, rng=rng), n,
                                length=self.length).reshape(-1)
        gt = _gt_fields(self.gt[i], fields, self.size) if self.gt[i] is not None else None
        return {"img1": torch.from_numpy(frames[fields]), "img2": torch.from_numpy(frames[fields + 1]),
                "label": it.label, "gt": None if gt is None else torch.from_numpy(gt)}


class Keyed(Dataset):
    """Catches a sample's DataError so one bad clip costs one sample, not the run."""

    def __init__(self, dataset):
        self.dataset, self.names = dataset, dataset.names

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key):
        try:
            return key, self.dataset[key], None
        except DataError as exc:
            return key, None, str(exc)


def collate(items):
    step = items[0][0][0]
    good = [(k[1], s) for k, s, err in items if err is None]
    batch = {"step": step, "bad": [(k[1], err) for k, s, err in items if err is not None], "size": len(good),
             "index": torch.tensor([i for i, _ in good], dtype=torch.long)}
    if not good:
        return batch
    samples = [s for _, s in good]
    batch["label"] = torch.tensor([s["label"] for s in samples], dtype=torch.long)
    for key in ("x", "img1", "img2"):
        if key in samples[0]:
            batch[key] = torch.stack([s[key] for s in samples])
    if "gt" in samples[0]:
        shape = next((s["gt"].shape for s in samples if s["gt"] is not None), None)
        batch["gt_valid"] = torch.tensor([s["gt"] is not None for s in samples])
        if shape is not None:
            batch["gt"] = torch.stack([s["gt"] if s["gt"] is not None else torch.zeros(shape) for s in samples])
    return batch


def _worker_init(_: int) -> None:
    torch.set_num_threads(1)
    cv2.setNumThreads(1)


class ClipDataModule(L.LightningDataModule):
    """The train loader for steps [start, stop); each rank takes its share of every step."""

    def __init__(self, dataset: Dataset, *, batch: int, seed: int, start: int, stop: int, workers: int):
        super().__init__()
        self.dataset = Keyed(dataset)
        self.batch, self.seed, self.start, self.stop, self.workers = batch, seed, start, stop, workers

    def train_dataloader(self) -> DataLoader:
        return step_loader(self.dataset, batch=self.batch, seed=self.seed, start=self.start, stop=self.stop,
                           trainer=self.trainer, collate=lambda share: collate, workers=self.workers,
                           worker_init=_worker_init)
