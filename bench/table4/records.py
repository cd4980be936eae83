"""Finished rows live in git (docs/records/gesture/<row>.json): runs/ may not survive a session."""

from __future__ import annotations

import datetime as dt
import json
import os
from pathlib import Path

from studylib.records import write_record


def load_row(row: str, records: Path, runs: Path, *, use_cache: bool = True) -> dict | None:
    """A finished row: its tracked record first, then this machine's cache (older runs wrote only there)."""
    if not use_cache:
        return None
    for f in (records / f"{row}.json", runs / "rows" / f"{row}.json"):
        if f.exists():
            try:
                return json.loads(f.read_text())
            except json.JSONDecodeError as exc:
                raise SystemExit(f"{f}: not a row record ({exc}); delete it or pass --rerun {row}") from None
    return None


def add_to_record(result: dict, records: Path) -> None:
    """A later measurement of a finished row (its flow EPE): the row keeps its own date and machine."""
    write_record(records / f"{result['row']}.json", result)


def save_row(result: dict, a, records: Path) -> dict:
    result = {**result, "date": dt.date.today().isoformat(), "machine": this_machine(),
              "data": a.data, "unseen_data": a.unseen}
    add_to_record(result, records)
    return result


def this_machine() -> str:
    from miburi.flow.train.export import cpu_name

    return f"{cpu_name()}, {os.cpu_count()} cores"
