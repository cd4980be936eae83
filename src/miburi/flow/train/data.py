"""Training data: an order fixed by (seed, global step), bad samples skipped, augmentation.

Step s always trains on the same pairs: the stream of sample indices is a fresh permutation per
pass over the data (seeded by (seed, pass)), and step s takes stream[s*B : (s+1)*B]. A run
resumed at step s therefore sees exactly what the uninterrupted run would have, whatever the
worker count. Geometric augmentation runs in the collate function (so loader workers carry it);
its random numbers are drawn from (seed, step) too.
"""

from __future__ import annotations

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from miburi.errors import DataError
from miburi.flow.augment import AugmentConfig, geometric
from miburi.utils.training import step_loader


def step_generator(seed: int, step: int, tag: int) -> torch.Generator:
    """A torch generator for (seed, step, purpose), well mixed (no seed+step collisions)."""
    state = np.random.SeedSequence([int(seed), int(step), int(tag)]).generate_state(2, np.uint64)
    return torch.Generator().manual_seed(int(state[0] % (2**63)))


class KeyedDataset(Dataset):
    """dataset[(step, i)] -> (step, i, sample or None, error message or None)."""

    def __init__(self, dataset):
        self.dataset = dataset
        self.names = getattr(dataset, "names", None)

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key):
        step, index = key
        try:
            return step, index, self.dataset[index], None
        except DataError as exc:
            return step, index, None, str(exc)


class AugmentCollate:
    """Stacks good samples, augments them geometrically to the crop, and lists the bad ones."""

    def __init__(self, *, crop_hw: tuple[int, int], augment: AugmentConfig, seed: int, names=None,
                 share: tuple[int, int] = (0, 1)):
        self.crop_hw, self.augment, self.seed, self.names, self.share = crop_hw, augment, seed, names, share

    def _name(self, index: int) -> str:
        return self.names[index] if self.names is not None else f"#{index}"

    def __call__(self, items):
        step = items[0][0]
        bad = [(self._name(i), err) for _, i, _, err in items if err is not None]
        good = [(i, s) for _, i, s, err in items if err is None]
        g = step_generator(self.seed, step, 1)
        groups: dict[tuple, list] = {}
        for i, s in good:  # mixed data sets: augment each frame size as its own batch
            groups.setdefault(tuple(s[0].shape), []).append((i, s))
        parts = []
        for _, members in groups.items():
            stacked = [torch.stack([s[k] for _, s in members]) for k in range(4)]
            try:
                parts.append(geometric(*stacked, crop_hw=self.crop_hw, generator=g, cfg=self.augment, share=self.share))
            except DataError as exc:
                bad += [(self._name(i), str(exc)) for i, _ in members]
        batch = {"step": step, "bad": bad, "size": sum(p[0].shape[0] for p in parts)}
        if parts:
            for k, key in enumerate(("img1", "img2", "flow", "valid")):
                batch[key] = torch.cat([p[k] for p in parts])
        return batch


def _worker_init(_: int) -> None:
    torch.set_num_threads(1)  # one core per loader process; the trainer owns the rest


class FlowDataModule(L.LightningDataModule):
    """The train loader for steps [start, stop); `start` comes from the checkpoint on resume."""

    def __init__(self, dataset, *, batch: int, crop_hw, augment: AugmentConfig, seed: int, start: int, stop: int, workers: int):
        super().__init__()
        self.dataset = KeyedDataset(dataset)
        self.batch, self.crop_hw, self.augment, self.seed = batch, crop_hw, augment, seed
        self.start, self.stop, self.workers = start, stop, workers

    def train_dataloader(self) -> DataLoader:
        def collate(share):
            return AugmentCollate(crop_hw=self.crop_hw, augment=self.augment, seed=self.seed,
                                  names=self.dataset.names, share=share)

        return step_loader(self.dataset, batch=self.batch, seed=self.seed, start=self.start, stop=self.stop,
                           trainer=self.trainer, collate=collate, workers=self.workers, worker_init=_worker_init)
