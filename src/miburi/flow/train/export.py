"""Checkpoint -> safetensors + JSON model card, the only thing inference ever needs."""

from __future__ import annotations

import datetime as _dt
import platform
from pathlib import Path

import torch

from miburi import __version__
from miburi.errors import MiburiError
from miburi.flow.models import create_model
from miburi.flow.profile import count_params
from miburi.flow.weights import save_weights
from miburi.utils.cores import usable_cores

from .checkpoint import load_checkpoint


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_description(*, threads: int | None = None) -> str:
    """One line naming where numbers came from: CPU/GPU, cores, bf16 units (a CPU name such as
    "AMD EPYC" covers machines with and without them, and they change every network's time),
    threads (`threads` when the numbers came from runs with their own count, else this process's),
    torch build."""
    from miburi.flow.precision import cpu_bf16_units, cpu_has_bf16

    cores = usable_cores()
    gpu = f", GPU {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else ""
    units = "no bf16 units" if not cpu_bf16_units() else "bf16 units" if cpu_has_bf16() else "bf16 units unused (MIBURI_NO_BF16)"
    return f"{cpu_name()} ({cores} cores, {units}, {threads or torch.get_num_threads()} torch threads){gpu}, torch {torch.__version__}"


def make_card(ckpt: dict, *, model: torch.nn.Module, epe: float | None, epe_dataset: str | None) -> dict:
    cfg = ckpt.get("config", {})
    crop = cfg.get("crop") or [None, None]
    card = {
        "model": ckpt["model"], "width": float(ckpt["width"]), "dataset": cfg.get("dataset"), "init": cfg.get("init"),
        "steps": int(ckpt["step"]), "epe": epe, "epe_dataset": epe_dataset,
        "crop": f"{crop[0]}x{crop[1]}", "batch": cfg.get("batch"), "lr": cfg.get("lr"),
        "schedule": cfg.get("schedule"), "augment": cfg.get("augment"), "seed": cfg.get("seed"),
        "weight_init": cfg.get("weight_init", "torch"), "loss_reduction": cfg.get("loss_reduction", "sum"),
        "loss_weight": cfg.get("loss_weight", "uniform"),
        "precision": cfg.get("extra", {}).get("precision", cfg.get("precision")),
        "params": count_params(model), "train_seconds": round(float(ckpt.get("train_seconds", 0.0)), 1),
        "pairs_per_s": ckpt.get("pairs_per_s"), "skipped_samples": int(ckpt.get("skipped", 0)),
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "machine": machine_description(), "miburi": __version__,
    }
    if ckpt.get("arch"):
        card["arch"] = dict(ckpt["arch"])
    return card


def model_from_checkpoint(ckpt: dict, path: Path) -> torch.nn.Module:
    model = create_model(ckpt["model"], width=float(ckpt["width"]), **ckpt.get("arch", {}))
    missing, unexpected = model.load_state_dict(ckpt["state_dict"], strict=False)
    if missing or unexpected:
        raise MiburiError(f"{path}: checkpoint weights do not fit {ckpt['model']} width {ckpt['width']}")
    return model.eval()


def export_checkpoint(ckpt_path: str | Path, out: str | Path, *, epe: float | None = None,
                      epe_dataset: str | None = None) -> dict:
    """Write `out` (.safetensors) and its card; EPE defaults to the checkpoint's last validation."""
    ckpt_path, out = Path(ckpt_path), Path(out)
    if out.suffix != ".safetensors":
        raise MiburiError(f"{out}: export writes safetensors; name the file *.safetensors")
    ckpt = load_checkpoint(ckpt_path)
    model = model_from_checkpoint(ckpt, ckpt_path)
    if epe is None and ckpt.get("val"):
        last = ckpt["val"][-1]
        epe, epe_dataset = last.get("epe"), ckpt.get("config", {}).get("val")
    card = make_card(ckpt, model=model, epe=epe, epe_dataset=epe_dataset)
    card["source"] = str(ckpt_path)
    save_weights(model, out, card)
    return card
