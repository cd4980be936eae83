"""The scaffold both trainers (flow/train, gesture/train) stand on, so a run of either is kept,
resumed and fed the same way: checkpoints saved atomically and read without unpickling code,
stale temp files of a killed save removed, an order of samples fixed by (seed, global step), and
Lightning's chatter off. Each trainer keeps its own module, data and export."""

from __future__ import annotations

import dataclasses
import logging
import sys
import warnings
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from torch.utils.data import DataLoader, Sampler

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path


class StoredConfig:
    """A run's config dataclass as stored in its checkpoints: JSON-plain out, and read back keeping only
    the fields this version knows, so a checkpoint of an older or newer miburi still resumes."""

    def as_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, d: dict):
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


def save_checkpoint(path: str | Path, payload: dict, *, fmt: str) -> None:
    with atomic_path(path) as tmp:
        torch.save({"format": fmt, **payload}, tmp)


def load_checkpoint(path: str | Path, *, fmt: str, what: str = "training") -> dict:
    """A checkpoint of format `fmt`, read with weights_only (a crafted file runs no code)."""
    path = Path(path)
    if not path.is_file():
        raise MiburiError(f"{path}: checkpoint not found")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any decoder failure means "not a checkpoint"
        raise MiburiError(f"{path}: cannot read checkpoint ({type(exc).__name__}: {str(exc)[:120]})") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != fmt:
        raise MiburiError(f"{path}: not a miburi {what} checkpoint (expected format {fmt})")
    return ckpt


def clean_stale_temps(out: Path) -> None:
    """Temp files of a save that a kill interrupted (atomic_path names them '.<stem>.tmp<pid>')."""
    for p in Path(out).glob(".*.tmp*"):
        p.unlink(missing_ok=True)


def quiet_lightning() -> None:
    for name in ("lightning", "lightning.pytorch", "lightning.fabric"):
        logging.getLogger(name).setLevel(logging.WARNING)
    warnings.filterwarnings("ignore", message=r".*does not have many workers.*")
    warnings.filterwarnings("ignore", message=r".*smaller than the logging interval.*")
    warnings.filterwarnings("ignore", message=r".*`training_step` returned `None`.*")


class StepBatchSampler(Sampler):
    """Yields, for steps start..stop-1, the list of (step, index) keys of this rank's share."""

    def __init__(self, n: int, *, batch: int, seed: int, start: int, stop: int, rank: int = 0, world: int = 1):
        if n < 1:
            raise MiburiError("the training set is empty")
        self.n, self.batch, self.seed = n, batch, seed
        self.start, self.stop, self.rank, self.world = start, stop, rank, world

    @lru_cache(maxsize=4)
    def _perm(self, epoch: int) -> np.ndarray:
        return np.random.default_rng([self.seed, epoch, 0xC4A1]).permutation(self.n)

    def indices(self, step: int) -> list[int]:
        ks = range(step * self.batch, (step + 1) * self.batch)
        return [int(self._perm(k // self.n)[k % self.n]) for k in ks][self.rank :: self.world]

    def __iter__(self):
        for step in range(self.start, self.stop):
            yield [(step, i) for i in self.indices(step)]

    def __len__(self) -> int:
        return max(0, self.stop - self.start)


def step_loader(dataset, *, batch: int, seed: int, start: int, stop: int, trainer, collate: Callable,
                workers: int, worker_init: Callable | None = None) -> DataLoader:
    """The loader for steps [start, stop); each rank (of `trainer`, if any) takes its share of
    every step. `collate((rank, world))` gives the batch collate function of that share."""
    rank, world = (trainer.global_rank, trainer.world_size) if trainer is not None else (0, 1)
    if batch % world:
        raise MiburiError(f"--batch {batch} must be a multiple of the device count {world}")
    sampler = StepBatchSampler(len(dataset), batch=batch, seed=seed, start=start, stop=stop, rank=rank, world=world)
    return DataLoader(dataset, batch_sampler=sampler, collate_fn=collate((rank, world)), num_workers=workers,
                      worker_init_fn=worker_init if workers else None,
                      multiprocessing_context="fork" if workers and sys.platform == "linux" else None)
