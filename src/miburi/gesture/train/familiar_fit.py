"""`miburi gesture familiar`: fit a model's familiarity (gesture.tsn.familiar) and choose its
threshold on people it never trained on, then store both in the model folder."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from miburi.errors import MiburiError
from miburi.gesture.data.base import GestureDataset
from miburi.gesture.tsn.familiar import SHRINK, Familiarity
from miburi.gesture.tsn.modeldir import CARD
from miburi.gesture.tsn.recognizer import Recognizer
from miburi.utils.atomic import atomic_write_text

from .evaluate import check_cache, check_classes, predict_cached


def clip_features(recognizer: Recognizer, dataset: GestureDataset, *, cache=None, progress: bool = True,
                  desc: str = "features") -> tuple[np.ndarray, np.ndarray]:
    """(N, D) window features of every clip (the snippets `predict` takes) and their labels
    among the model's classes; flow read from `cache` where given, else computed."""
    from miburi.gesture.data.video import read_video

    to_model = check_classes(recognizer, dataset, dataset.name)
    if cache is not None:
        check_cache(recognizer, dataset, cache)
    feats, labels = [], []
    for it in tqdm(dataset.items, unit="video", desc=desc, disable=not progress, dynamic_ncols=True):
        if cache is not None:
            predict_cached(recognizer, it, cache)
        else:
            recognizer.predict(read_video(it.path))
        feats.append(recognizer.last_feature)
        labels.append(to_model[it.label])
    return np.stack(feats), np.array(labels)


def fit_familiarity(model_dir: str | Path, recognizer: Recognizer, fit: list[tuple[GestureDataset, str | None]],
                    calibrate: list[tuple[GestureDataset, str | None]], *, margin: float = 2.0,
                    shrink: float = SHRINK, progress: bool = True) -> dict:
    """Fit on `fit`'s clips, threshold = `margin` x the largest distance among `calibrate`'s;
    writes DIR/familiar.safetensors and the card's "familiarity" entry, returns that entry."""
    if margin < 1:
        raise MiburiError(f"--margin must be >= 1 (a threshold below the calibration clips' own distances), got {margin}")
    parts = [clip_features(recognizer, ds, cache=c, progress=progress, desc=f"fit {ds.name}") for ds, c in fit]
    fam = Familiarity.fit(np.concatenate([f for f, _ in parts]), np.concatenate([y for _, y in parts]), shrink=shrink)
    cal = np.concatenate([fam.distance(clip_features(recognizer, ds, cache=c, progress=progress, desc=f"calibrate {ds.name}")[0])
                          for ds, c in calibrate])
    fit_d = np.concatenate([fam.distance(f) for f, _ in parts])
    fam.threshold = float(margin * cal.max())
    out = Path(model_dir)
    fam.save(out)
    q = lambda d: {k: round(float(np.percentile(d, p)), 2) for k, p in (("median", 50), ("p99", 99), ("max", 100))}  # noqa: E731
    entry = {"threshold": round(fam.threshold, 3), "margin": margin, "shrink": shrink, "snippets": recognizer.snippets,
             "fit_on": [ds.name for ds, _ in fit], "calibrated_on": [ds.name for ds, _ in calibrate],
             "distances": {"fit": q(fit_d), "calibration": q(cal)}, "date": dt.date.today().isoformat()}
    card = json.loads((out / CARD).read_text())
    card["familiarity"] = entry
    atomic_write_text(out / CARD, json.dumps(card, indent=2, sort_keys=True) + "\n")  # the card last: it names the file
    return entry
