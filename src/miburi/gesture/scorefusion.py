"""Late fusion of saved evaluations, as TSN fuses its two streams (its eval_scores.py): each
clip's class scores from several `gesture eval --json` results, averaged with weights. It
measures a fusion of models that read different inputs (RGB frames and flow) before any of it
is built into one model; the result reads like an evaluation (`gesture compare` takes it)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from miburi.errors import MiburiError
from miburi.gesture.compare import rows_problem
from miburi.gesture.train.evaluate import confusion_metrics
from miburi.gesture.tsn.fusion import fusion_weights


def _load(path: str | Path) -> dict:
    p = Path(path)
    try:
        r = json.loads(p.read_text())
    except FileNotFoundError:
        raise MiburiError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise MiburiError(f"{p}: not a readable JSON result ({exc})") from None
    videos = r.get("per_video") if isinstance(r, dict) else None
    if videos is None or videos == []:
        raise MiburiError(f"{p}: no per-clip class scores (a `miburi gesture eval --json` result has them)")
    problem = _shape_problem(r)
    if problem:
        raise MiburiError(f"{p}: {problem} (a `miburi gesture eval --json` result has them)")
    return r


def _shape_problem(r: dict) -> str | None:
    """What keeps `r` from being read as scores: a hand-edited or foreign JSON must not surface
    as a TypeError (whether they fit its classes is `_classes_problem`'s, once all are read)."""
    problem = rows_problem(r["per_video"], ("clip_id", "label", "probs"))
    if problem:
        return f"'per_video' {problem}"
    classes = r.get("classes")
    if not (isinstance(classes, list) and len(classes) >= 2 and all(isinstance(c, str) for c in classes)):
        return f"'classes' must be a list of class names, got {str(classes)[:60]}"
    for i, v in enumerate(r["per_video"]):
        probs = v["probs"]
        if not (isinstance(probs, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in probs)):
            return f"'per_video' item {i}: 'probs' must be a list of numbers, got {str(probs)[:60]}"
    return None


def _classes_problem(r: dict) -> str | None:
    """Whether the scores fit their classes: asked once the results' classes are compared, so
    results of two vocabularies read as that."""
    classes = r["classes"]
    for i, v in enumerate(r["per_video"]):
        if len(v["probs"]) != len(classes):
            return f"'per_video' item {i}: {len(v['probs'])} probs for {len(classes)} classes"
        if v["label"] not in classes:
            return f"'per_video' item {i}: label {v['label']!r} is not one of its classes"
    return None


def fuse_scores(paths: list[str | Path], weights: list[float] | None = None) -> dict:
    """The fused evaluation over the clips every result scored."""
    weights = fusion_weights(weights, len(paths), what="result")
    results = [_load(p) for p in paths]
    first = results[0]
    for p, r in zip(paths[1:], results[1:]):
        if r.get("classes") != first.get("classes"):
            raise MiburiError(f"{p}: classes {r.get('classes')} differ from {paths[0]}'s {first.get('classes')}")
        if r.get("dataset") != first.get("dataset"):
            raise MiburiError(f"{p}: scored {r.get('dataset')}, {paths[0]} scored {first.get('dataset')}")
    for p, r in zip(paths, results):
        problem = _classes_problem(r)
        if problem:
            raise MiburiError(f"{p}: {problem}")
    tables = [{v["clip_id"]: v for v in r["per_video"]} for r in results]
    shared = [c for c in tables[0] if all(c in t for t in tables[1:])]
    if not shared:
        raise MiburiError(f"{', '.join(map(str, paths))}: no clip scored by all of them")
    classes = list(first["classes"])
    w = np.asarray(weights) / np.sum(weights)
    videos = []
    for clip in shared:
        probs = sum(wi * np.asarray(t[clip]["probs"], np.float64) for wi, t in zip(w, tables))
        videos.append({"clip_id": clip, "label": tables[0][clip]["label"], "predicted": classes[int(np.argmax(probs))],
                       "confidence": float(probs.max()), "probs": [round(float(v), 5) for v in probs]})
    scores = confusion_metrics(classes, [(classes.index(v["label"]), classes.index(v["predicted"])) for v in videos])
    return {**scores, "dataset": first.get("dataset"), "fused": [str(p) for p in paths], "weights": list(map(float, weights)),
            "left_out": sum(len(t) for t in tables) - len(shared) * len(tables), "per_video": videos}
