"""Is one gesture model better than another, or is the difference noise?

A test set of ~130 clips moves 0.8 points per clip, so two accuracies alone say little. Both
models classified the same clips, so the exact McNemar test over the clips where exactly one of
them is right is the fair (paired) test; a two-proportion z-test is the fallback when only
accuracies and clip counts are known.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from miburi.errors import MiburiError

# a result's list of clips -> (the keys each row must have: clip id, label, prediction), per tool
ROWS = {"predictions": ("clip", "label", "pred"), "per_video": ("clip_id", "label", "predicted")}


def per_clip(result: dict, *, where: str = "result") -> dict[str, bool]:
    """clip id -> classified right, from a `gesture eval` JSON (`per_video`) or a `gesture idt` one
    (`predictions`); unlabelled clips are left out."""
    for key, (clip, label, pred) in ROWS.items():
        if key in result:
            rows = result[key]
            problem = rows_problem(rows, (clip, label, pred))
            if problem:
                raise MiburiError(f"{where}: '{key}' {problem}")
            return {v[clip]: v[label] == v[pred] for v in rows if v.get(label) is not None}
    raise MiburiError(f"{where}: no per-clip results (neither 'per_video' of `gesture eval` nor 'predictions' "
                      "of `gesture idt`)")


def rows_problem(rows, keys: tuple[str, ...]) -> str | None:
    """What keeps `rows` from being a list of clip objects with `keys` (the first a clip id),
    said before a hand-edited or foreign JSON surfaces as a TypeError."""
    if not isinstance(rows, list):
        return f"must be a list of clip objects, got {type(rows).__name__}"
    for i, v in enumerate(rows):
        if not isinstance(v, dict):
            return f"must be a list of clip objects, item {i} is {type(v).__name__} {str(v)[:40]}"
        missing = [k for k in keys if k not in v]
        if missing:
            return f"item {i} lacks {', '.join(map(repr, missing))}"
        if not isinstance(v[keys[0]], str):
            return f"item {i}: {keys[0]!r} must be a clip id (text), got {v[keys[0]]!r}"
    return None


def mcnemar_p(wins: int, losses: int) -> float:
    """Exact two-sided McNemar p: under equal accuracy each discordant clip is a fair coin."""
    if wins < 0 or losses < 0:
        raise ValueError(f"counts must be >= 0, got {wins}, {losses}")
    n = wins + losses
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(wins, losses) + 1))
    return min(1.0, 2 * tail / 2 ** n)


def two_proportion_p(acc_a: float, n_a: int, acc_b: float, n_b: int) -> float:
    """Two-sided p of a pooled two-proportion z-test (unpaired: use McNemar when clips are known)."""
    if n_a < 1 or n_b < 1:
        raise ValueError(f"clip counts must be >= 1, got {n_a}, {n_b}")
    pool = (acc_a * n_a + acc_b * n_b) / (n_a + n_b)
    se = math.sqrt(pool * (1 - pool) * (1 / n_a + 1 / n_b))
    return math.erfc(abs(acc_a - acc_b) / se / math.sqrt(2)) if se else 1.0


@dataclass(frozen=True)
class Comparison:
    """A against B on the clips both classified."""

    clips: int
    accuracy_a: float
    accuracy_b: float
    wins: int  # A right, B wrong
    losses: int  # B right, A wrong
    p: float
    alpha: float = 0.05

    @property
    def verdict(self) -> str:
        if self.p >= self.alpha:
            return "no difference shown"
        return "A is better" if self.wins > self.losses else "B is better"

    def as_dict(self) -> dict:
        return {**asdict(self), "verdict": self.verdict, "test": "exact McNemar"}


def compare(a: dict[str, bool], b: dict[str, bool], *, alpha: float = 0.05) -> Comparison:
    """Paired comparison of two per-clip results; raises when they share no clip."""
    if not 0 < alpha < 1:
        raise ValueError(f"alpha must be in (0, 1), got {alpha}")
    common = sorted(a.keys() & b.keys())
    if not common:
        raise MiburiError("the two results share no clip: were they evaluated on the same data set?")
    wins = sum(1 for k in common if a[k] and not b[k])
    losses = sum(1 for k in common if b[k] and not a[k])
    return Comparison(clips=len(common), accuracy_a=sum(a[k] for k in common) / len(common),
                      accuracy_b=sum(b[k] for k in common) / len(common), wins=wins, losses=losses,
                      p=mcnemar_p(wins, losses), alpha=alpha)


def load_per_clip(path: str | Path) -> tuple[dict[str, bool], str | None]:
    """(per-clip results, the data set spec it names or None): clip ids repeat across generated
    sets (u01_r1 exists in every seed), so the spec is what tells two sets apart."""
    p = Path(path)
    try:
        result = json.loads(p.read_text())
    except FileNotFoundError:
        raise MiburiError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MiburiError(f"{p}: not a readable JSON result ({exc})") from None
    if not isinstance(result, dict):
        raise MiburiError(f"{p}: expected a JSON object from `gesture eval --json` or `gesture idt --json`")
    return per_clip(result, where=str(p)), result.get("dataset") or result.get("test")  # eval's or idt's key
