"""The study's runs and records: throughput probes, cached evaluations, kept weights, curves."""

from __future__ import annotations

import datetime as dt
import json
import os
from pathlib import Path

from studylib.records import keep_run, val_curve, write_record
from studylib.runner import miburi


def probe(model: str, a, runs: Path) -> float | None:
    """Training pairs/s of `model` from a short real run (warm-up steps excluded)."""
    out = runs / "probe" / model
    log = out / "log.jsonl"
    if not log.exists() or len(log.read_text().splitlines()) < a.measure_steps:
        if out.exists():
            for f in out.iterdir():
                f.unlink()
        miburi("flow", "train", "--model", model, "--width", str(a.width), "--norm", "batch",
               "--dataset", f"chairs:{a.data}:train", "--steps", str(a.measure_steps), "--batch", str(a.batch), "--crop", a.crop, "--log-every", "1",
               "--ckpt-every", str(a.measure_steps), "--seed", str(a.seed), "--out", str(out), "--quiet",
               log=runs / "probe.log")
    rows = [json.loads(x) for x in log.read_text().splitlines() if '"loss"' in x]
    warm = min(3, len(rows) - 2)
    if len(rows) < 2:
        return None
    dt_s = rows[-1]["seconds"] - rows[warm]["seconds"]
    return a.batch * (len(rows) - 1 - warm) / dt_s if dt_s > 0 else None


def evaluate_cached(spec: str, a, records: Path, runtime_hw) -> dict | None:
    """Table III columns of one method, cached in the records; a network is evaluated again when
    its weights have trained further than the cached row (the card's steps), and its record stands
    in when this machine no longer has the weights."""
    from miburi.flow.report import build_report
    from miburi.flow.train.export import machine_description
    from miburi.flow.weights import read_card

    key = spec.split("@")[0]
    cache = records / "eval" / f"{key}.json"
    weights = Path(spec.split("@")[1]) if "@" in spec else None
    row = json.loads(cache.read_text()) if cache.exists() else None
    if weights is not None and not weights.exists():
        return row
    stamp = read_card(weights).get("steps", 0) if weights else 0
    if row is not None and (stamp < row.get("_stamp", 0) or
                            (stamp == row.get("_stamp") and row.get("_machine") == machine_description())):
        return row  # a deeper recorded run wins; a row timed on another machine is timed again here
    rep = build_report([spec], [f"Chairs-synth test=chairs:{a.data}:test"], runtime_hw=runtime_hw,
                       repeats=a.repeats, warmup=2, progress=False)
    row = rep["rows"][0]
    row.update(_stamp=stamp, _machine=rep["machine"], _load=os.getloadavg()[0], _threads=rep["runtime"]["threads"],
               _date=dt.date.today().isoformat())
    write_record(cache, row)
    return row


def keep_weights(runs: Path, keep: Path, models: list[str]) -> list[Path]:
    """fp16 copy of each run's exported weights (with its card) where the copy is older or missing,
    so a machine without runs/ still has the study's networks (Table IV's rows use them)."""
    import torch

    from miburi.flow.weights import load_state, read_card, save_state

    kept = []
    for m in models:
        src = runs / m / "model.safetensors"
        dst = keep / f"{m}.safetensors"
        if not src.exists():
            continue
        card = read_card(src)
        if dst.exists() and read_card(dst).get("steps", 0) >= card.get("steps", 0):
            continue  # the kept copy is as deep or deeper (e.g. from a longer run on another machine)
        keep.mkdir(parents=True, exist_ok=True)
        save_state(load_state(src), dst, {**card, "dtype": "float16", "kept_from": str(src)}, dtype=torch.float16)
        kept.append(dst)
    return kept


def sync_records(runs: Path, records: Path, models: list[str]) -> None:
    """Each run's log and card into the records when the run is at least as far as they are."""
    for m in models:
        keep_run(runs / m, records / m)


def curves(runs: Path, models: list[str]) -> dict[str, dict[int, float]]:
    """Validation EPE by step of each run (the whole test split, logged during training)."""
    return {m: val_curve(runs / m / "log.jsonl") for m in models if (runs / m / "log.jsonl").exists()}


def run_clock(runs: Path, models: list[str]) -> dict[str, tuple[float, int]]:
    """(training minutes, last step) of each run, from its log's cumulative clock."""
    out = {}
    for m in models:
        log = runs / m / "log.jsonl"
        rows = [json.loads(x) for x in log.read_text().splitlines() if '"seconds"' in x] if log.exists() else []
        if rows:
            out[m] = (rows[-1]["seconds"] / 60, int(rows[-1]["step"]))
    return out


def add_time(runs: Path, stage: str, seconds: float) -> dict:
    """Wall seconds per stage summed over every invocation (reruns skip finished work)."""
    from miburi.utils.atomic import atomic_write_text

    path = runs / "study_times.json"
    times = json.loads(path.read_text()) if path.exists() else {}
    times[stage] = times.get(stage, 0.0) + seconds
    atomic_write_text(path, json.dumps(times, indent=1))
    return times
