"""A resumable evaluation: one JSON line per finished video, beside the report it will become.

Evaluating with TV-L1 flow takes ~40 s per clip on one core here (over 1.5 h for a 144-clip test
set); a killed evaluation continues from its journal instead of starting over. The first line pins
what is evaluated (model fingerprint, data set, snippets, crops, precision), so one journal never
mixes two models or settings.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from miburi.errors import MiburiError

KIND = "miburi-eval-journal/1"


def journal_for(report: str | Path) -> Path:
    return Path(f"{report}.partial.jsonl")


def fingerprint(model_dir: str | Path) -> str:
    """sha256 over the folder's card and weights (a fusion's members' too): a retrained model in
    the same folder is another model."""
    h = hashlib.sha256()
    d = Path(model_dir)
    for f in sorted([*d.glob("*"), *d.glob("members/*/*")]):
        if f.is_file() and f.suffix in (".json", ".safetensors"):
            h.update(str(f.relative_to(d)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


class EvalJournal:
    """Finished videos by clip id (`done`), appended to as the evaluation goes (`add`)."""

    def __init__(self, path: str | Path, header: dict) -> None:
        self.path, self.header = Path(path), {"kind": KIND, **header}
        self.done: dict[str, dict] = {}
        if self.path.exists():
            self._load()
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._append(self.header)

    def _load(self) -> None:
        raw = self.path.read_bytes()
        if raw and not raw.endswith(b"\n"):  # killed mid-write: drop the torn last line before appending
            raw = raw[: raw.rfind(b"\n") + 1]
            with open(self.path, "r+b") as fh:
                fh.truncate(len(raw))
        lines = raw.decode("utf-8", errors="replace").splitlines()
        try:
            records = [json.loads(line) for line in lines]
        except ValueError as exc:
            raise MiburiError(f"{self.path}: unreadable evaluation journal ({exc}); delete it to start over") from None
        if not records:
            self._append(self.header)
            return
        have = records[0]
        if have != self.header:
            diff = {k: (have.get(k), v) for k, v in self.header.items() if have.get(k) != v}
            raise MiburiError(f"{self.path}: journal of another evaluation (was, now: {diff}); "
                              "delete it to start over")
        self.done = {r["clip_id"]: r for r in records[1:]}

    def _append(self, record: dict) -> None:
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(record, sort_keys=True) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def add(self, record: dict) -> None:
        self.done[record["clip_id"]] = record
        self._append(record)

    def close(self) -> None:
        """The report is written: the journal has served."""
        self.path.unlink(missing_ok=True)
