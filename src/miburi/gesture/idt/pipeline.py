"""The iDT + FV + SVM baseline end to end: cached features, codebooks, SVM, evaluation.

Extraction dominates the cost, so each video's trajectories are cached as one npz (written
atomically, with the seconds it took) and a rerun picks up where it stopped. The cache folder
records the frame size and iDT parameters it was made with and refuses to mix others.
Codebooks are fitted on a random sample spread evenly over the training videos, as Wang &
Schmid do (256k descriptors); the SVM is LinearSVC one-vs-rest with C=100, their setting.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from miburi.errors import DataError, MiburiError
from miburi.gesture.data import GestureDataset, TruncatedVideo, iter_frames
from miburi.utils.atomic import atomic_path, atomic_write_text

from .fisher import fit_codebook
from .model import IDTModel
from .trajectories import FEATURES, IDTParams, extract_trajectories

CACHE_VERSION = 1
Size = tuple[int, int]


class FeatureCache:
    """<root>/<clip_id>.npz per video, float16 descriptors, plus params.json for the whole folder."""

    def __init__(self, root: str | os.PathLike, *, size: Size, params: IDTParams):
        self.root = Path(root)
        key = {"version": CACHE_VERSION, "size": list(size), "params": params.to_dict()}
        card = self.root / "params.json"
        if card.is_file():
            try:
                old = json.loads(card.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                raise DataError(f"{card}: unreadable feature-cache card; delete the folder to rebuild") from None
            if old != key:
                diff = [f"{n}={old.get(n)}" for n in ("version", "size") if old.get(n) != key[n]]
                diff += [f"{n}={v}" for n, v in (old.get("params") or {}).items() if key["params"].get(n) != v]
                raise MiburiError(f"{self.root}: features there were extracted with other settings "
                                  f"({', '.join(diff) or old}); use another --out or delete that folder")
        else:
            atomic_write_text(card, json.dumps(key, indent=2) + "\n")
        self.size, self.params = size, params

    def path(self, clip_id: str) -> Path:
        return self.root / f"{clip_id}.npz"

    def has(self, clip_id: str) -> bool:
        return self.path(clip_id).is_file()

    def save(self, clip_id: str, feats: dict[str, np.ndarray], seconds: float, frames: int) -> None:
        arrays = {k: v.astype(np.float16) for k, v in feats.items() if k in FEATURES}
        arrays["info"] = feats["info"].astype(np.float32)
        with atomic_path(self.path(clip_id)) as tmp:
            np.savez(tmp, seconds=np.float64(seconds), frames=np.int64(frames), **arrays)

    def load(self, clip_id: str) -> tuple[dict[str, np.ndarray], float]:
        path = self.path(clip_id)
        try:
            with np.load(path, allow_pickle=False) as z:
                feats = {k: np.asarray(z[k], np.float32) for k in FEATURES + ("info",)}
                return feats, float(z["seconds"])
        except (OSError, ValueError, KeyError) as exc:
            raise DataError(f"{path}: unreadable feature file ({exc}); delete it to re-extract") from None


def extract_video(path: str | os.PathLike, *, size: Size, params: IDTParams) -> tuple[dict[str, np.ndarray], float, int, str]:
    """(features, seconds for decoding + iDT, frames, warning). A truncated video is used up to
    its last good frame, with a warning, rather than losing the clip."""
    t0 = time.perf_counter()
    count, note = [0], []

    def frames():
        try:
            for f in iter_frames(path, size=size):
                count[0] += 1
                yield f
        except TruncatedVideo as exc:
            note.append(str(exc))

    try:
        feats = extract_trajectories(frames(), params)
    except cv2.error as exc:
        raise DataError(f"{path}: iDT extraction failed ({str(exc).strip().splitlines()[-1]})") from None
    if count[0] == 0:
        raise DataError(f"{path}: no frames decoded")
    return feats, time.perf_counter() - t0, count[0], "; ".join(note)


def _work(job) -> tuple[str, float, int, str]:
    root, size, params, clip_id, path = job
    feats, seconds, frames, note = extract_video(path, size=size, params=params)
    FeatureCache(root, size=size, params=params).save(clip_id, feats, seconds, frames)
    return clip_id, seconds, len(feats["traj"]), note


def _init_worker() -> None:
    cv2.setNumThreads(1)  # W processes each with all cores' threads would thrash


def ensure_features(dataset: GestureDataset, cache: FeatureCache, *, workers: int = 1, progress: bool = True) -> int:
    """Extract every video not cached yet; returns how many were extracted now."""
    jobs = [(cache.root, cache.size, cache.params, it.clip_id, it.path) for it in dataset.items if not cache.has(it.clip_id)]
    if not jobs:
        return 0
    bar = tqdm(total=len(jobs), desc="iDT features", unit="video", disable=not progress)
    results = map(_work, jobs) if workers <= 1 else None
    pool = None
    if results is None:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_init_worker)
        results = pool.map(_work, jobs)
    try:
        for clip_id, seconds, n, note in results:
            if note:
                print(f"warning: {note}; used the decoded frames", file=sys.stderr)
            bar.set_postfix_str(f"{seconds:.1f} s, {n} traj")
            bar.update()
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return len(jobs)


def sample_descriptors(dataset: GestureDataset, cache: FeatureCache, kinds, *, total: int, seed: int = 0) -> dict[str, np.ndarray]:
    """About `total` trajectories drawn evenly over the videos (the same rows for every kind)."""
    per_video = max(1, math.ceil(total / max(1, len(dataset))))
    out: dict[str, list[np.ndarray]] = {k: [] for k in kinds}
    for i, it in enumerate(dataset.items):
        feats, _ = cache.load(it.clip_id)
        n = len(feats["traj"])
        rows = np.random.default_rng(seed + i).choice(n, min(n, per_video), replace=False) if n else np.zeros(0, int)
        for k in kinds:
            out[k].append(feats[k][rows])
    return {k: np.concatenate(v) for k, v in out.items()}


def train(dataset: GestureDataset, cache: FeatureCache, *, kinds=FEATURES, k: int = 256, samples: int = 256_000,
          C: float = 100.0, seed: int = 0, progress: bool = True) -> IDTModel:
    """Codebooks on a sample of training descriptors, Fisher vectors of every training video,
    then a linear SVM."""
    try:
        from sklearn.svm import LinearSVC
    except ImportError:
        raise MiburiError("training the iDT baseline needs scikit-learn (pip install 'miburi[train]')") from None
    labels = np.array([it.label for it in dataset.items])
    if (labels < 0).any() or len(set(labels.tolist())) < 2:
        raise MiburiError(f"{dataset.name}: training needs labelled videos of at least two classes")
    sample = sample_descriptors(dataset, cache, kinds, total=samples, seed=seed)
    books = {}
    for name in tqdm(kinds, desc="PCA + GMM", unit="kind", disable=not progress):
        books[name] = fit_codebook(sample[name], k=k, seed=seed, name=name)
    model = IDTModel(list(dataset.classes), tuple(kinds), cache.size, cache.params, books,
                     np.zeros((0, 0)), np.zeros(0), [], {})
    X = np.stack([model.encode(cache.load(it.clip_id)[0])
                  for it in tqdm(dataset.items, desc="Fisher vectors", unit="video", disable=not progress)])
    svm = LinearSVC(C=C, max_iter=10_000, random_state=seed).fit(X, labels)
    model.coef, model.intercept = svm.coef_.astype(np.float64), svm.intercept_.astype(np.float64)
    model.svm_labels = [int(v) for v in svm.classes_]
    model.meta = {"C": C, "gmm_k": k, "samples": {n: int(len(v)) for n, v in sample.items()},
                  "train_videos": len(dataset), "train_accuracy": float(svm.score(X, labels))}
    return model


def evaluate(model: IDTModel, dataset: GestureDataset, cache: FeatureCache, *, progress: bool = True) -> dict:
    """Accuracy, per-class accuracy, confusion and seconds per video (extraction + Fisher
    encoding + SVM) of `model` on the labelled videos of `dataset`."""
    index = {c: i for i, c in enumerate(model.classes)}
    unknown = sorted({dataset.classes[it.label] for it in dataset.items if it.label >= 0} - set(index))
    if unknown:
        raise MiburiError(f"{dataset.name}: classes {unknown} are not among the model's {model.classes}")
    n = len(model.classes)
    confusion = np.zeros((n, n), np.int64)
    rows, times = [], {"extract": [], "encode": [], "classify": []}
    for it in tqdm(dataset.items, desc="classify", unit="video", disable=not progress):
        feats, t_extract = cache.load(it.clip_id)
        t0 = time.perf_counter()
        fv = model.encode(feats)
        t1 = time.perf_counter()
        pred = model.predict(fv)
        t2 = time.perf_counter()
        truth = index[dataset.classes[it.label]] if it.label >= 0 else -1
        if truth >= 0:
            confusion[truth, pred] += 1
        times["extract"].append(t_extract)
        times["encode"].append(t1 - t0)
        times["classify"].append(t2 - t1)
        rows.append({"clip": it.clip_id, "label": model.classes[truth] if truth >= 0 else None,
                     "pred": model.classes[pred], "trajectories": int(len(feats["traj"]))})
    total = int(confusion.sum())
    per_class = {c: (float(confusion[i, i] / confusion[i].sum()) if confusion[i].sum() else None)
                 for i, c in enumerate(model.classes)}
    mean = {k: float(np.mean(v)) if v else 0.0 for k, v in times.items()}
    return {
        "accuracy": float(np.trace(confusion) / total) if total else None,
        "per_class": per_class,
        "seconds_per_video": mean["extract"] + mean["encode"] + mean["classify"],
        "seconds": mean,
        "videos": len(dataset), "labelled": total,
        "classes": model.classes, "confusion": confusion.tolist(),
        "trajectories_per_video": float(np.mean([r["trajectories"] for r in rows])) if rows else 0.0,
        "predictions": rows,
    }


def classify_video(model: IDTModel, path: str | os.PathLike) -> tuple[str, np.ndarray, float]:
    """(class name, SVM scores, seconds from file to class) for one new clip."""
    t0 = time.perf_counter()
    feats, _, _, note = extract_video(path, size=model.size, params=model.params)
    if note:
        print(f"warning: {note}; used the decoded frames", file=sys.stderr)
    fv = model.encode(feats)
    return model.classes[model.predict(fv)], model.scores(fv), time.perf_counter() - t0
