"""Finished rows live in git (docs/records/gesture/<row>.json): runs/ may not survive a session."""

from __future__ import annotations

import datetime as dt
import json
import os
from pathlib import Path

from studylib.records import write_record

from .catalog import DEFAULT_ROWS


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


def with_recorded_rows(rows: list[dict], missing: list[str], a, records, runs) -> tuple[list[dict], list[str]]:
    """The docs show every row with a record, not only the `--rows` of this run (their order: the
    table's, then any other asked for)."""
    done = {r["row"]: r for r in rows}
    order = [*DEFAULT_ROWS, *(r for r in [*done, *missing] if r not in DEFAULT_ROWS)]
    out_rows, out_missing = [], []
    for row in order:
        result = done.get(row) or (None if row in missing else load_row(row, records, runs, use_cache=True))
        (out_rows if result is not None else out_missing).append(result if result is not None else row)
    return out_rows, out_missing
