"""`miburi gesture eval`: accuracy, per-class accuracy, confusion and recognition runtime.

Every video goes through `Recognizer.predict` from its decoded frames, so the accuracy and the
seconds per video are those of the deployed pipeline (flow included), not of a cache.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from miburi.errors import DataError, MiburiError
from miburi.gesture.data.base import GestureDataset
from miburi.gesture.data.video import read_video
from miburi.gesture.tsn.recognizer import Recognizer

from .data import check_labels
from .journal import EvalJournal, fingerprint, journal_for


def check_classes(recognizer: Recognizer, dataset: GestureDataset, where: str) -> list[int]:
    """Each data set class's index among the model's: a test set may hold a subset of the model's
    classes (e.g. a set generated without `none`), never a class the model does not know."""
    unknown = [c for c in dataset.classes if c not in recognizer.classes]
    if unknown:
        raise MiburiError(f"{where}: {dataset.name} has classes {unknown} the model does not know (its classes: "
                          f"{recognizer.classes}); evaluate on the classes it was trained for")
    return [list(recognizer.classes).index(c) for c in dataset.classes]


def evaluate(recognizer: Recognizer, dataset: GestureDataset, *, where: str = "model",
             progress: bool = True, warn=None, journal: EvalJournal | None = None, cache=None) -> dict:
    """The metrics dict (`accuracy` in [0,1], `per_class`, `confusion`, `seconds_per_video`, ...),
    over the model's classes (a test set may hold a subset of them).

    With a journal, videos it holds are not evaluated again and each new one is added as it ends.
    With `cache` (a flow cache folder of the model's flow), flow is read, not computed.
    """
    warn = warn or (lambda m: print(f"miburi: warning: {m}", file=sys.stderr))
    check_labels(dataset)
    to_model = check_classes(recognizer, dataset, where)
    if cache is not None:
        check_cache(recognizer, dataset, cache)
    by_id = dict(journal.done) if journal is not None else {}
    todo = [it for it in dataset.items if it.clip_id not in by_id]
    resumed = len(dataset.items) - len(todo)
    for it in tqdm(todo, unit="video", desc="eval", disable=not progress, dynamic_ncols=True,
                   initial=resumed, total=len(dataset.items)):
        label = to_model[it.label]
        rec = _one_cached(recognizer, it, cache, label) if cache is not None else _one_video(recognizer, it, label, warn)
        by_id[it.clip_id] = rec
        if journal is not None:
            journal.add(rec)
    result = _metrics(recognizer, dataset, [by_id[it.clip_id] for it in dataset.items])
    result["resumed_videos"] = resumed
    # where flow was computed (columns of the flow grid the test crop reads), None: whole frame or a cache
    columns = None if cache is not None else recognizer.flow_columns()
    result["flow_columns"] = list(columns) if columns is not None else None
    return result


def open_journal(report: str | Path, recognizer: Recognizer, dataset: GestureDataset, model_dir: str | Path,
                 *, cache=None) -> EvalJournal:
    """The journal of the evaluation that writes `report`, resumed where one exists."""
    header = {"model": fingerprint(model_dir), "dataset": dataset.name, "videos": len(dataset.items),
              "classes": list(dataset.classes), "snippets": recognizer.snippets, "crops": recognizer.crops,
              "bf16": recognizer.bf16, "device": str(recognizer.device)}
    columns = recognizer.flow_columns()
    if cache is not None:  # flow read from a cache is another evaluation than flow computed
        header["flow_cache"] = str(cache)
    elif columns is not None:  # so is flow computed on the crop's columns only
        header["flow_columns"] = list(columns)
    return EvalJournal(journal_for(report), header)


def check_cache(recognizer: Recognizer, dataset: GestureDataset, cache) -> None:
    """The cache must hold the flow the model reads: same method, frame size and pool."""
    from miburi.gesture.flowcache import clip_dir, read_marker

    flow = recognizer.card["flow"]
    want = {"method": flow["method"], "size": "{}x{}".format(*flow["size"]), "pool": int(flow.get("pool") or 1)}
    for it in dataset.items:
        m = read_marker(clip_dir(cache, it.clip_id))
        if m is None:
            raise MiburiError(f"{clip_dir(cache, it.clip_id)}: no extracted flow for {it.clip_id} (extract it with "
                              f"`miburi gesture extract-flow --flow {want['method']} --out {cache}`)")
        have = {"method": m.get("method"), "size": m.get("size"), "pool": int(m.get("pool") or 1)}
        if have != want:
            raise MiburiError(f"{clip_dir(cache, it.clip_id)}: cache holds {have}, the model reads {want}")


def predict_cached(recognizer: Recognizer, it, cache) -> tuple[np.ndarray, float]:
    """One video from the cache: the snippets `predict` would take, their flow read, not computed."""
    from miburi.gesture.flowcache import flow_length, read_flow_stacks
    from miburi.gesture.tsn.sampling import eval_offsets

    n = flow_length(cache, it.clip_id)
    stacks = read_flow_stacks(cache, eval_offsets(n, recognizer.snippets, length=recognizer.length),
                              length=recognizer.length, clip_id=it.clip_id)
    return recognizer.predict_stacks(stacks)


def _one_cached(recognizer: Recognizer, it, cache, label: int) -> dict:
    probs, sec = predict_cached(recognizer, it, cache)
    return _scored(recognizer, it, label, probs, sec, 0.0)


def _scored(recognizer: Recognizer, it, label: int, probs, sec: float, decode: float) -> dict:
    """A video's journal line: its class probabilities and what they took."""
    pred = int(np.argmax(probs))
    rec = {"clip_id": it.clip_id, "label": label, "pred": pred, "confidence": float(probs[pred]),
           "probs": [round(float(v), 5) for v in probs], "seconds": sec, "decode": decode,
           "parts": dict(recognizer.last_timing)}
    if recognizer.last_distance is not None:
        rec["distance"] = round(float(recognizer.last_distance), 3)
    return rec


def _one_video(recognizer: Recognizer, it, label: int, warn) -> dict:
    """One video from its file to its class: a JSON-able record (a journal line); `label`
    indexes the model's classes."""
    t0 = time.perf_counter()
    try:
        frames = read_video(it.path)
    except DataError as exc:  # TruncatedVideo too: a part of a clip is another clip (as extract-flow counts it)
        warn(f"{exc}; counted as failed")
        return {"clip_id": it.clip_id, "path": str(it.path), "failed": str(exc)}
    decode = time.perf_counter() - t0
    probs, sec = recognizer.predict(frames)
    return _scored(recognizer, it, label, probs, sec, decode)


def confusion_metrics(classes: list[str], pairs) -> dict:
    """accuracy, per-class accuracy, support and confusion of (true, predicted) class indices."""
    confusion = np.zeros((len(classes), len(classes)), np.int64)
    for label, pred in pairs:
        confusion[label, pred] += 1
    done, support = int(confusion.sum()), confusion.sum(axis=1)
    return {"accuracy": float(np.trace(confusion) / done) if done else 0.0, "videos": done,
            "per_class": {c: (float(confusion[i, i] / support[i]) if support[i] else None) for i, c in enumerate(classes)},
            "support": {c: int(s) for c, s in zip(classes, support)}, "classes": list(classes),
            "confusion": confusion.tolist()}


def _metrics(recognizer: Recognizer, dataset: GestureDataset, records: list[dict]) -> dict:
    classes = list(recognizer.classes)  # labels and predictions index the model's classes
    failed = [r for r in records if "failed" in r]
    ok = [r for r in records if "failed" not in r]
    scores = confusion_metrics(classes, [(r["label"], r["pred"]) for r in ok])
    seconds, parts, decode = [r["seconds"] for r in ok], [r["parts"] for r in ok], [r["decode"] for r in ok]
    videos = [{"clip_id": r["clip_id"], "label": classes[r["label"]], "predicted": classes[r["pred"]],
               "confidence": r["confidence"], "probs": r.get("probs"), "seconds": r["seconds"],
               **({"distance": r["distance"]} if "distance" in r else {})} for r in ok]
    if not scores["videos"]:
        raise MiburiError(f"{dataset.name}: no video could be decoded ({len(failed)} failed)")
    mean = lambda key: float(np.mean([p[key] for p in parts]))  # noqa: E731
    card = recognizer.card
    return {
        "accuracy": scores["accuracy"], "videos": scores["videos"], "failed": [r["path"] for r in failed],
        **{k: scores[k] for k in ("per_class", "support", "classes", "confusion")},
        "seconds_per_video": float(np.mean(seconds)), "median_seconds_per_video": float(np.median(seconds)),
        "seconds_breakdown": {k: mean(k) for k in ("resize", "flow", "tsn")},
        "decode_seconds_per_video": float(np.mean(decode)),
        "dataset": dataset.name, "crops": recognizer.crops, "snippets": recognizer.snippets,
        "backbone": card["backbone"], "input_size": card["input_size"], "flow_method": card["flow"]["method"],
        "flow_size": card["flow"]["size"], "bf16": recognizer.bf16, "device": str(recognizer.device),
        "per_video": videos, **_familiarity(recognizer, ok),
    }


def _familiarity(recognizer: Recognizer, ok: list[dict]) -> dict:
    """How many clips live spotting would call unfamiliar (they name no gesture there); the
    accuracy above is the classifier's alone."""
    fam = recognizer.familiarity
    dist = [r["distance"] for r in ok if "distance" in r]
    if fam is None or fam.threshold is None or not dist:
        return {}
    return {"familiarity": {"threshold": fam.threshold, "unfamiliar": int(sum(fam.beyond(d) for d in dist)),
                            "max_distance": float(max(dist))}}


def save_confusion_png(path: str | Path, result: dict) -> Path:
    """Row-normalised confusion matrix (true rows, predicted columns), counts in the cells."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from miburi.utils.atomic import atomic_path

    cm = np.asarray(result["confusion"], np.float64)
    norm = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    names = result["classes"]
    side = max(4.0, 0.55 * len(names) + 2)
    fig, ax = plt.subplots(figsize=(side + 1, side))
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(f"accuracy {100 * result['accuracy']:.1f}% ({result['videos']} videos)")
    if len(names) <= 30:
        for i in range(len(names)):
            for j in range(len(names)):
                if cm[i, j]:
                    ax.text(j, i, int(cm[i, j]), ha="center", va="center", fontsize=7,
                            color="white" if norm[i, j] > 0.5 else "black")
    fig.colorbar(im, ax=ax, fraction=0.046)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
    return path
