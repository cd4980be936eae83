"""What a study keeps in git (docs/records/): runs/ may not survive a session, the records do."""

from __future__ import annotations

import json
import shutil
from pathlib import Path


def last_step(log: Path) -> int:
    lines = log.read_text().splitlines() if log.exists() else []
    return int(json.loads(lines[-1])["step"]) if lines else -1


def val_curve(log: Path) -> dict[int, float]:
    """Validation EPE by step from a training run's log.jsonl (empty when there is no log)."""
    if not log.exists():
        return {}
    rows = [json.loads(x) for x in log.read_text().splitlines() if '"val_epe"' in x]
    return {int(r["step"]): float(r["val_epe"]) for r in rows}


def keep_run(run: Path, record: Path) -> bool:
    """Copy a training run's log (and card, once exported) into its record when the run is at least
    as far as the record: a run resumed elsewhere never overwrites a deeper record."""
    log, card = run / "log.jsonl", run / "model.json"
    if not log.exists() or last_step(log) < last_step(record / "log.jsonl"):
        return False
    record.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(log, record / "log.jsonl")
    if card.exists():
        shutil.copyfile(card, record / "card.json")
    return True


def write_record(path: Path, record: dict) -> None:
    from miburi.utils.atomic import atomic_write_text

    atomic_write_text(path, json.dumps(record, indent=1) + "\n")
