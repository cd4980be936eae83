"""The facts every bench table is printed with: versions, CPU, threads, and how loaded it was."""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

import torch

from miburi.flow.precision import cpu_flags, cpu_has_bf16
from miburi.utils.cores import usable_cores


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def loadavg() -> list[float] | None:
    """1/5/15-minute load averages: a bench on a shared machine is only as good as this."""
    try:
        return [float(v) for v in Path("/proc/loadavg").read_text().split()[:3]]
    except (OSError, ValueError):
        return None


def _version(module: str) -> str | None:
    try:
        return __import__(module).__version__
    except ImportError:
        return None


def environment() -> dict:
    flags = cpu_flags()
    cores = usable_cores()
    return {
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "cpu": cpu_model(),
        "cores": cores,
        "threads": torch.get_num_threads(),
        "bf16_native": cpu_has_bf16(),
        "isa": sorted(f for f in flags if f in {"avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile", "avx512_vnni"}),
        "torch": torch.__version__,
        "onnxruntime": _version("onnxruntime"),
        "opencv": _version("cv2"),
        "python": platform.python_version(),
        "nice": os.nice(0) if hasattr(os, "nice") else None,
        "loadavg_before": loadavg(),
    }


def header(env: dict, **settings) -> str:
    """One italic line under every table: what ran, where, and how busy the machine was."""
    load = env.get("loadavg_before")
    after = env.get("loadavg_after")
    load_text = "load " + (" ".join(f"{v:.2f}" for v in load) if load else "?")
    if after:
        load_text += " → " + " ".join(f"{v:.2f}" for v in after)
    isa = "AMX/AVX512-BF16" if env.get("bf16_native") else "no native bf16"
    parts = [f"torch {env['torch']}", f"{env['cpu']} ({env['cores']} cores, {isa})"]
    parts += [f"{k.replace('_', ' ')} {v}" for k, v in settings.items() if v is not None]
    parts.append(f"{load_text} ({env['cores']} cores)")
    return "_" + " · ".join(parts) + "_"
