"""Which precision to run in on this machine; kept apart from training so inference code can
ask without importing Lightning (10 s on this CPU)."""

from __future__ import annotations

import functools
import os
from pathlib import Path

import torch

from miburi.errors import MiburiError

PRECISIONS = ("auto", "bf16", "fp32", "16-mixed")


@functools.cache
def cpu_flags() -> frozenset[str]:
    """The CPU feature flags of /proc/cpuinfo (empty where there is none)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return frozenset()
    for line in text.splitlines():
        if line.startswith("flags"):
            return frozenset(line.split(":", 1)[1].split())
    return frozenset()


NO_BF16 = "MIBURI_NO_BF16"  # set (to anything but 0 or empty): behave as a CPU without bf16 units


def cpu_has_bf16() -> bool:
    """AMX or AVX512-BF16: bf16 runs ~3x faster than fp32 convolutions; elsewhere it is emulated (slower).
    MIBURI_NO_BF16=1 answers no, so every `auto` (training, extraction, evaluation, live) runs in fp32
    as on the robot's CPU: figures measured on a bf16 host then stay comparable with fp32 ones."""
    return cpu_bf16_units() and os.environ.get(NO_BF16, "") in ("", "0")


def cpu_bf16_units() -> bool:
    """Whether the CPU has AMX or AVX512-BF16, whatever MIBURI_NO_BF16 says (a machine's description)."""
    return bool({"amx_bf16", "avx512_bf16"} & cpu_flags())


def resolve_precision(name: str, *, accelerator: str) -> str:
    """`auto|bf16|fp32|16-mixed` -> a Lightning precision string for this machine."""
    if name not in PRECISIONS:
        raise MiburiError(f"--precision must be one of {', '.join(PRECISIONS)}, got {name!r}")
    if name == "fp32":
        return "32-true"
    if name == "bf16":
        return "bf16-mixed"
    if name == "16-mixed":
        if accelerator == "cpu":
            raise MiburiError("--precision 16-mixed needs a GPU; use bf16 or fp32 on a CPU")
        return "16-mixed"
    if accelerator == "gpu":
        return "bf16-mixed" if torch.cuda.is_bf16_supported() else "32-true"
    return "bf16-mixed" if cpu_has_bf16() else "32-true"


def accelerator() -> str:
    return "gpu" if torch.cuda.is_available() else "cpu"
