"""The LightningModule: one network, FlowNet's loss, Adam, the schedule keyed by global step.

Optimisation is manual so that the step counter is ours (the sampler's step), not Lightning's
count of optimizer calls: a skipped all-bad batch or a resume never shifts data, schedule or
random numbers. The photometric half of augmentation runs here, batched on the device.
"""

from __future__ import annotations

import math

import lightning as L
import torch

from miburi.flow.augment import AugmentConfig, photometric
from miburi.flow.convguard import guard_bf16_strided_convs
from miburi.flow.losses import multiscale_loss
from miburi.flow.metrics import epe_map
from miburi.flow.models import create_model

from .data import step_generator
from .schedule import Schedule


class NonFiniteLoss(RuntimeError):
    def __init__(self, step: int, value: float):
        super().__init__(f"loss is {value} at step {step}")
        self.step, self.value = step, value


class FlowTrainModule(L.LightningModule):
    def __init__(self, *, model: str, width: float, schedule: Schedule, augment: AugmentConfig, seed: int,
                 weight_decay: float = 4e-4, weight_init: str = "flownet", loss_reduction: str = "sum",
                 loss_weight: str = "uniform", arch: dict | None = None):
        super().__init__()
        self.model = create_model(model, width=width, init=weight_init, **(arch or {}))
        guard_bf16_strided_convs(self.model)
        self.schedule, self.augment, self.seed, self.weight_decay = schedule, augment, seed, weight_decay
        self.loss_reduction, self.loss_weight = loss_reduction, loss_weight
        self.automatic_optimization = False
        self.next_step = 0  # the step the next batch trains (= steps done)
        self.in_step = False
        self.stats = {"loss": 0.0, "epe": 0.0, "n": 0, "pairs": 0, "skipped": 0}
        self.bad_log: list[str] = []
        self.optimizer_state: dict | None = None  # loaded on resume, applied in on_fit_start

    def configure_optimizers(self):
        decay = [p for p in self.model.parameters() if p.ndim > 1]
        rest = [p for p in self.model.parameters() if p.ndim <= 1]  # biases, BatchNorm: no decay
        groups = [{"params": decay, "weight_decay": self.weight_decay}, {"params": rest, "weight_decay": 0.0}]
        return torch.optim.Adam(groups, lr=self.schedule.lr, betas=(0.9, 0.999))

    def on_fit_start(self) -> None:
        if self.optimizer_state is not None:
            opt = self.optimizers()
            getattr(opt, "optimizer", opt).load_state_dict(self.optimizer_state)
            self.optimizer_state = None

    def training_step(self, batch, batch_idx):
        step = int(batch["step"])
        for name, err in batch["bad"]:
            self.stats["skipped"] += 1
            self.bad_log.append(f"step {step}: skipped bad sample {name}: {err}")
        if batch["size"] == 0:
            self.next_step = step + 1
            return None
        self.in_step = True
        opt = self.optimizers()
        lr = self.schedule.lr_at(step)
        for group in opt.param_groups:
            group["lr"] = lr
        share = (self.global_rank, self.trainer.world_size) if self._trainer is not None else (0, 1)
        img1, img2 = photometric(batch["img1"], batch["img2"], generator=step_generator(self.seed, step, 2), cfg=self.augment,
                                 share=share)
        out = self.model(img1, img2)
        loss, logs = multiscale_loss(out, batch["flow"], batch["valid"], reduction=self.loss_reduction,
                                     loss_weight=self.loss_weight)
        value = float(loss.detach())
        if not math.isfinite(value):
            raise NonFiniteLoss(step, value)
        opt.zero_grad(set_to_none=True)
        self.manual_backward(loss)
        opt.step()
        self.next_step = step + 1
        self.in_step = False
        with torch.no_grad():
            v = batch["valid"].bool()
            err = epe_map(out["flow"].detach(), batch["flow"])
            epe = float(err[v].mean()) if v.any() else float("nan")
        self.stats["loss"] += value
        self.stats["epe"] += 0.0 if math.isnan(epe) else epe
        self.stats["n"] += 1
        self.stats["pairs"] += int(batch["size"])
        self.log("loss", value, prog_bar=True, on_step=True, batch_size=int(batch["size"]))
        self.log("epe", epe, prog_bar=True, on_step=True, batch_size=int(batch["size"]))
        self.log("lr", lr, prog_bar=False, on_step=True, batch_size=int(batch["size"]))
        return None

    def params_finite(self) -> bool:
        """Weights and BatchNorm statistics: a NaN in either must never reach a checkpoint."""
        tensors = list(self.model.parameters()) + [b for b in self.model.buffers() if b.is_floating_point()]
        return all(bool(torch.isfinite(t).all()) for t in tensors)
