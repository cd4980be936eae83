"""EPE evaluation of any flow method on any flow dataset, and honest runtime measurement."""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn as nn
from tqdm import tqdm

from .metrics import epe_map, masked_mean


@dataclass
class SampleResult:
    name: str
    epe: float
    seconds: float
    regions: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"name": self.name, "epe": self.epe, "seconds": self.seconds, **self.regions}


def _region_masks(dataset, i: int, valid: torch.Tensor) -> dict[str, torch.Tensor]:
    """Named sub-masks of the valid pixels: occluded / non-occluded, moving, boundary."""
    extra = dataset.masks(i) if hasattr(dataset, "masks") else {}
    out = {}
    for key, mask in (extra or {}).items():
        m = torch.as_tensor(np.asarray(mask)).bool() & valid
        if key == "occ":
            out["epe_occ"] = m
            out["epe_noc"] = valid & ~m
        else:
            out[f"epe_{key}"] = m
    return out


def _device(method: nn.Module) -> torch.device:
    """Where a method's weights live (classical methods have none: the CPU)."""
    return next((p.device for p in method.parameters()), torch.device("cpu"))


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


@torch.inference_mode()
def evaluate(method: nn.Module, dataset, *, limit: int | None = None, progress: bool = True) -> list[SampleResult]:
    n = len(dataset) if limit is None else min(limit, len(dataset))
    results = []
    device = _device(method)
    names = getattr(dataset, "names", None)
    for i in tqdm(range(n), desc="eval", unit="pair", disable=not progress, leave=False):
        img1, img2, gt, valid = dataset[i]
        valid = valid.bool()
        a, b = img1[None].to(device), img2[None].to(device)
        _sync(device)
        t0 = time.perf_counter()
        pred = method(a, b)["flow"][0].float()
        _sync(device)
        seconds = time.perf_counter() - t0
        pred = pred.cpu()
        err = epe_map(pred[None], gt[None])[0]
        regions = {k: masked_mean(err, m) for k, m in _region_masks(dataset, i, valid).items()}
        name = names[i] if names is not None else str(i)
        results.append(SampleResult(name, masked_mean(err, valid), seconds, regions))
    return results


def summarize(results: list[SampleResult]) -> dict[str, float]:
    """Mean over pairs of each metric, ignoring pairs where a region is empty (NaN)."""
    if not results:
        return {"mean_epe": float("nan")}
    summary = {"mean_epe": float(np.mean([r.epe for r in results]))}
    for key in sorted({k for r in results for k in r.regions}):
        vals = [r.regions[key] for r in results if key in r.regions and not np.isnan(r.regions[key])]
        summary[f"mean_{key}"] = float(np.mean(vals)) if vals else float("nan")
    summary["median_seconds"] = float(statistics.median(r.seconds for r in results))
    return summary


@torch.inference_mode()
def measure_runtime(method: nn.Module, *, height: int, width: int, repeats: int = 10, warmup: int = 2) -> dict:
    """Median / p95 seconds of repeated forwards on one random pair after warm-up."""
    device = _device(method)
    x1, x2 = torch.rand(1, 3, height, width, device=device), torch.rand(1, 3, height, width, device=device)
    for _ in range(warmup):
        method(x1, x2)
    times = []
    for _ in range(repeats):
        _sync(device)
        t0 = time.perf_counter()
        method(x1, x2)
        _sync(device)
        times.append(time.perf_counter() - t0)
    times.sort()
    return {
        "median_s": statistics.median(times),
        "p95_s": times[min(len(times) - 1, int(round(0.95 * (len(times) - 1))))],
        "repeats": repeats,
        "threads": torch.get_num_threads(),
    }
