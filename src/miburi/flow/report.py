"""Table III of the paper for any set of methods: EPE per data set, parameters, runtime.

Runtime is what `evaluate.measure_runtime` gives: the median of repeated forwards of one pair at
a stated size after warm-up, on this machine's device and torch thread count (stated in the
output), so rows are comparable with each other, not with the paper's TITAN X seconds.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
from pathlib import Path

import torch
from tqdm import tqdm

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_write_text

from .evaluate import evaluate, measure_runtime, summarize
from .methods import load_method
from .models import list_models, model_info
from .profile import count_params

CLASSICAL_LABELS = {"tvl1": "TV-L1", "tvl1-fast": "TV-L1 (tolerance 0.03)", "farneback": "Farneback", "dis-medium": "DIS-medium", "dis-fast": "DIS-fast",
                    "dis-ultrafast": "DIS-ultrafast", "zero": "zero flow"}
_OPTION_LABELS = {"train": "train", "test": "test", "all": "all", "clean": "clean", "final": "final"}


def parse_method(spec: str) -> tuple[str | None, str | None]:
    """'name', 'name@weights' or 'weights.safetensors' -> (name, weights)."""
    name, sep, weights = spec.partition("@")
    if sep:
        return (name or None), weights
    if name.endswith((".safetensors", ".pt", ".pth", ".ckpt")) or "/" in name:
        return None, name
    return name, None


def dataset_label(spec: str) -> tuple[str, str]:
    """'LABEL=spec' or a label made from the spec's kind and option (e.g. 'Chairs test')."""
    label, sep, rest = spec.partition("=")
    if sep and ":" not in label:
        return label, rest
    kind = spec.split(":", 1)[0]
    option = spec.rsplit(":", 1)[-1]
    pretty = {"chairs": "Chairs", "sintel": "Sintel", "kitti": "KITTI", "pairs": "pairs"}.get(kind, kind)
    return (f"{pretty} {_OPTION_LABELS[option]}" if option in _OPTION_LABELS else pretty), spec


def method_label(method: torch.nn.Module, name: str | None) -> str:
    key = getattr(method, "model_name", None) or (name or "").lower()
    if key in list_models():
        label = model_info(key).paper_name
        width = float(getattr(method, "width", 1.0))
        return label if width == 1.0 else f"{label} (width {width:g})"
    return CLASSICAL_LABELS.get(key, key)


def build_report(methods: list[str], datasets: list[str], *, runtime_hw=(384, 512), repeats: int = 10,
                 warmup: int = 2, limit: int | None = None, progress: bool = True) -> dict:
    from .data import parse_dataset_spec
    from .train.export import machine_description

    if not datasets:
        raise MiburiError("report needs at least one --dataset")
    sets = []
    for spec in datasets:
        label, real = dataset_label(spec)
        ds = parse_dataset_spec(real)
        if len(ds) == 0:
            raise MiburiError(f"{real}: no pairs found")
        sets.append((label, real, ds))
    rows = []
    for spec in tqdm(methods, desc="methods", unit="method", disable=not progress):
        name, weights = parse_method(spec)
        method = load_method(name, weights=weights)
        row = {"method": method_label(method, name), "spec": spec, "model": getattr(method, "model_name", name),
               "width": getattr(method, "width", None), "weights": weights, "params": count_params(method)}
        for label, real, ds in sets:
            summary = summarize(evaluate(method, ds, limit=limit, progress=progress))
            row[label] = summary["mean_epe"]
            for k, v in summary.items():
                if k.startswith("mean_epe_"):
                    row[f"{label} {k[len('mean_epe_'):]}"] = v
        rt = measure_runtime(method, height=runtime_hw[0], width=runtime_hw[1], repeats=repeats, warmup=warmup)
        row["seconds"], row["p95_seconds"] = rt["median_s"], rt["p95_s"]
        rows.append(row)
    device = "cuda" if torch.cuda.is_available() else "cpu"
    return {
        "rows": rows, "datasets": [s[0] for s in sets], "dataset_specs": [s[1] for s in sets],
        "runtime": {"height": runtime_hw[0], "width": runtime_hw[1], "repeats": repeats, "warmup": warmup,
                    "threads": torch.get_num_threads(), "device": device},
        "machine": machine_description(), "date": _dt.date.today().isoformat(), "limit": limit,
    }


def eval_report(method: torch.nn.Module, name: str | None, dataset_spec: str, summary: dict, *, limit=None) -> dict:
    """A one-row Table III from `miburi flow eval`'s results; s = median per-pair eval time."""
    from .train.export import machine_description

    label, _ = dataset_label(dataset_spec)
    row = {"method": method_label(method, name), "model": getattr(method, "model_name", name),
           "width": getattr(method, "width", None), "weights": None, "params": count_params(method),
           label: summary["mean_epe"], "seconds": summary.get("median_seconds"), "p95_seconds": None}
    row.update({f"{label} {k[len('mean_epe_'):]}": v for k, v in summary.items() if k.startswith("mean_epe_")})
    device = "cuda" if torch.cuda.is_available() else "cpu"
    return {"rows": [row], "datasets": [label], "dataset_specs": [dataset_spec], "limit": limit,
            "runtime": {"note": "median per-pair time of the evaluation itself, at the data set's frame size",
                        "threads": torch.get_num_threads(), "device": device},
            "machine": machine_description(), "date": _dt.date.today().isoformat()}


def _fmt(v, digits: int = 2) -> str:
    if v is None or v != v:  # None or NaN
        return "-"
    return f"{v:.{digits}f}"


def _params(n: int) -> str:
    return f"{n / 1e6:.2f}M" if n else "-"


def markdown(report: dict) -> str:
    rt = report["runtime"]
    cols = report["datasets"]
    lines = ["| Method | " + " | ".join(cols) + " | params | s |", "|---" * (len(cols) + 3) + "|"]
    for r in report["rows"]:
        cells = [_fmt(r.get(c)) for c in cols]
        lines.append(f"| {r['method']} | " + " | ".join(cells) + f" | {_params(r['params'])} | {_fmt(r['seconds'], 3)} |")
    timing = rt.get("note") or (f"median of {rt['repeats']} forwards of one {rt['width']}x{rt['height']} pair "
                                f"after {rt['warmup']} warm-up")
    note = (f"\nEPE in pixels on valid pixels (lower is better){'; first ' + str(report['limit']) + ' pairs per set' if report['limit'] else ''}. "
            f"s = {timing}, {rt['device']}, {rt['threads']} threads: {report['machine']}; {report['date']}.\n")
    regions = sorted({k for r in report["rows"] for k in r if any(k.startswith(c + " ") for c in cols)})
    text = "\n".join(lines) + "\n" + note
    if regions:
        head = ["| Method | " + " | ".join(regions) + " |", "|---" * (len(regions) + 1) + "|"]
        head += [f"| {r['method']} | " + " | ".join(_fmt(r.get(k)) for k in regions) + " |" for r in report["rows"]]
        text += "\nRegion EPE (occ/noc: occluded / non-occluded; boundary: near motion boundaries; person: on the person):\n\n"
        text += "\n".join(head) + "\n"
    return text


def write_report(report: dict, prefix: str | Path) -> dict:
    prefix = Path(prefix)
    md_path, csv_path = prefix.with_name(prefix.name + ".md"), prefix.with_name(prefix.name + ".csv")
    text = markdown(report)
    atomic_write_text(md_path, text)
    keys = ["method", "model", "width", "weights", "params"] + report["datasets"]
    keys += sorted({k for r in report["rows"] for k in r} - set(keys) - {"spec", "seconds", "p95_seconds"})
    keys += ["seconds", "p95_seconds"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, extrasaction="ignore")
    writer.writeheader()
    for r in report["rows"]:
        writer.writerow({k: r.get(k) for k in keys})
    atomic_write_text(csv_path, buf.getvalue())
    return {"md": md_path, "csv": csv_path, "markdown_text": text}
