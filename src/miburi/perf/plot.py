"""Speed-accuracy plot: each method's measured latency against an EPE / accuracy it was given.

Accuracy comes from evaluation runs (``miburi flow eval``, gesture results), never from the
bench itself: ``--accuracy F.json`` is ``{method: value}`` or ``{"metric": "...", "values":
{method: value}}``; a network at a width other than 1 is written ``name@width``.
"""

from __future__ import annotations

import json
from pathlib import Path

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path


def read_accuracy(path: str | Path) -> tuple[str, dict[str, float]]:
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise MiburiError(f"{path}: cannot read accuracy JSON ({exc})") from None
    metric = "EPE (px)"
    if isinstance(data, dict) and "values" in data:
        metric, data = str(data.get("metric", metric)), data["values"]
    if not isinstance(data, dict) or not all(isinstance(v, (int, float)) for v in data.values()):
        raise MiburiError(f"{path}: expected {{method: number}} or {{'metric': ..., 'values': {{method: number}}}}")
    return metric, {str(k).lower(): float(v) for k, v in data.items()}


def _key(row: dict) -> str:
    if "method" in row:
        return row["method"]
    return row["model"] if float(row["width"]) == 1.0 else f"{row['model']}@{row['width']:g}"


def points(results: dict, values: dict[str, float], *, size: str) -> list[dict]:
    """The fastest successful row of each method at `size` that has a value."""
    best: dict[str, dict] = {}
    for row in [*(results.get("flow") or []), *(results.get("classical") or [])]:
        if row.get("size") != size or "ms_median" not in row or _key(row) not in values or row.get("batch", 1) != 1:
            continue
        k = _key(row)
        if k not in best or row["ms_median"] < best[k]["ms_median"]:
            best[k] = row
    return [{"method": k, "ms": r["ms_median"], "value": values[k], "precision": r["precision"], "backend": r["backend"]}
            for k, r in sorted(best.items())]


def write_plot(pts: list[dict], path: str | Path, *, metric: str, size: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for p in pts:
        ax.scatter(p["ms"], p["value"], s=30)
        ax.annotate(f"{p['method']} ({p['precision']}/{p['backend']})", (p["ms"], p["value"]), fontsize=7,
                    xytext=(4, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel(f"latency per pair at {size}, ms (median; log scale)")
    ax.set_ylabel(metric)
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp)
    plt.close(fig)
