"""The LightningModule: TSN (+ the flow network for on-the-fly / end-to-end flow), TSN's loss
and optimiser, the lr keyed by our own step counter.

Optimisation is manual, as in the flow trainer, so the step is the sampler's step: skipped
batches and resumes never shift data, schedule or random numbers. End-to-end, the flow network
gets its own Adam at a small lr (it was trained with Adam; TSN's SGD lr would wreck it) and,
where the clip has exact ground truth, an EPE term keeps its output a flow field.
"""

from __future__ import annotations

import math

import lightning as L
import numpy as np
import torch
import torch.nn.functional as F

from miburi.flow.convguard import guard_bf16_strided_convs
from miburi.flow.metrics import epe_map
from miburi.flow.pooled import pool_flow
from miburi.gesture.tsn.flowstack import compute_flow, frames_tensor
from miburi.gesture.tsn.model import TSN
from miburi.gesture.tsn.rgb import RGB
from miburi.gesture.tsn.transforms import mirror_labels, train_transform

from .config import CLIP_GRAD, TSNTrainConfig, lr_at
from .data import sample_rng


class NonFiniteLoss(RuntimeError):
    def __init__(self, step: int, value: float):
        super().__init__(f"loss is {value} at step {step}")


def tsn_param_groups(tsn: TSN, *, weight_decay: float) -> list[dict]:
    """TSN's policy for flow: first conv at 5x lr (its bias 10x, no decay), BN and biases
    without decay; frozen (partial-BN) parameters are left out."""
    first = tsn.base.first_conv
    special = {id(first.weight)} | ({id(first.bias)} if first.bias is not None else set())
    decay, no_decay = [], []
    for p in tsn.parameters():
        if id(p) in special or not p.requires_grad:
            continue
        (decay if p.ndim > 1 else no_decay).append(p)
    groups = [{"params": [first.weight], "weight_decay": weight_decay, "lr_mult": 5.0},
              {"params": decay, "weight_decay": weight_decay, "lr_mult": 1.0},
              {"params": no_decay, "weight_decay": 0.0, "lr_mult": 1.0}]
    if first.bias is not None:
        groups.insert(1, {"params": [first.bias], "weight_decay": 0.0, "lr_mult": 10.0})
    return [g for g in groups if g["params"]]


class TSNTrainModule(L.LightningModule):
    def __init__(self, cfg: TSNTrainConfig, tsn: TSN, *, flow_net: torch.nn.Module | None, total_steps: int,
                 classes):
        super().__init__()
        self.cfg, self.tsn, self.flow_net, self.total_steps = cfg, tsn, flow_net, int(total_steps)
        for net in (tsn, flow_net):  # a 16 px crop's last stage is one pixel wide (miburi.flow.convguard)
            if net is not None:
                guard_bf16_strided_convs(net)
        self.mirror = torch.tensor(mirror_labels(classes), dtype=torch.long)
        self.automatic_optimization = False
        self.next_step = 0
        self.in_step = False
        self.stats = {"loss": 0.0, "correct": 0, "videos": 0, "flow_epe": 0.0, "flow_n": 0, "n": 0}
        self.bad_log: list[str] = []
        self.optimizer_states: list[dict] | None = None  # from a checkpoint, applied in on_fit_start
        if flow_net is not None and not cfg.end_to_end:
            for p in flow_net.parameters():
                p.requires_grad_(False)

    def configure_optimizers(self):
        groups = tsn_param_groups(self.tsn, weight_decay=self.cfg.weight_decay)
        if self.cfg.optimizer == "sgd":
            opts = [torch.optim.SGD(groups, lr=self.cfg.lr, momentum=0.9)]
        else:
            opts = [torch.optim.AdamW(groups, lr=self.cfg.lr)]
        if self.cfg.end_to_end:
            opts.append(torch.optim.Adam(self.flow_net.parameters(), lr=self.cfg.flow_lr))
        return opts

    def on_fit_start(self) -> None:
        if self.optimizer_states is not None:
            for opt, state in zip(self._opts(), self.optimizer_states):
                getattr(opt, "optimizer", opt).load_state_dict(state)
            self.optimizer_states = None

    def on_train_epoch_start(self) -> None:
        self.tsn.train()  # partial BN re-applied by TSN.train
        if self.flow_net is not None:
            # fixed or fine-tuned, the flow network keeps its BN statistics: batches of a few
            # clips' frame pairs would re-estimate them badly (the partial-BN argument again)
            self.flow_net.eval()

    def _opts(self) -> list:
        """Lightning's optimizer wrappers (they step through the precision plugin)."""
        opts = self.optimizers()
        return list(opts) if isinstance(opts, (list, tuple)) else [opts]

    def _inputs(self, batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """Network input (B,K,2L,S,S), labels (swapped where a flip mirrored the gesture) and,
        end-to-end with ground truth, the flow EPE."""
        if "x" in batch:
            return batch["x"], batch["label"], None
        b, kl = batch["img1"].shape[:2]
        k, length = self.cfg.segments, self.cfg.length
        img1 = frames_tensor(batch["img1"].flatten(0, 1), self.device)
        img2 = frames_tensor(batch["img2"].flatten(0, 1), self.device)
        with torch.set_grad_enabled(self.cfg.end_to_end):
            flow = compute_flow(self.flow_net, img1, img2, batch=max(1, kl))  # (B*K*L, 2, H, W)
        epe = None
        if self.cfg.end_to_end and self.cfg.flow_loss > 0 and "gt" in batch and batch["gt_valid"].any():
            pred = flow.reshape(b, kl, *flow.shape[1:])[batch["gt_valid"]]
            gt = batch["gt"][batch["gt_valid"]].to(pred.device)
            # the flow is pooled for the TSN (--flow-pool): compare on the pooled grid
            gt = pool_flow(gt.flatten(0, 1), self.cfg.flow_pool)
            epe = epe_map(pred.flatten(0, 1), gt).mean()
        stacks = flow.reshape(b, k, flow.shape[1] * length, *flow.shape[-2:])
        step = int(batch["step"])
        rgb = getattr(self.flow_net, "model_name", None) == RGB
        out = [train_transform(stacks[j], self.cfg.input_size, sample_rng(self.cfg.seed, step, int(i), 2), rgb=rgb)
               for j, i in enumerate(batch["index"])]
        flipped = torch.tensor([f for _, f in out], device=batch["label"].device)
        labels = torch.where(flipped, self.mirror.to(batch["label"].device)[batch["label"]], batch["label"])
        return torch.stack([x for x, _ in out]), labels, epe

    def training_step(self, batch, batch_idx):
        step = int(batch["step"])
        for index, err in batch["bad"]:
            self.bad_log.append(f"step {step}: skipped clip #{index}: {err}")
        if batch["size"] == 0:
            self.next_step = step + 1
            return None
        self.in_step = True
        opts = self._opts()
        lr = lr_at(self.cfg.lr, step, self.total_steps)
        for group in opts[0].param_groups:
            group["lr"] = lr * group.get("lr_mult", 1.0)
        x, labels, epe = self._inputs(batch)
        # dropout draws from torch's global generator: keyed by the step, as the data is, so a
        # resumed run draws what the uninterrupted one would have (the generator is not checkpointed)
        torch.manual_seed(int(np.random.SeedSequence([self.cfg.seed, step, 3]).generate_state(1)[0]))
        logits = self.tsn(x)
        loss = F.cross_entropy(logits.float(), labels)
        if epe is not None:
            loss = loss + self.cfg.flow_loss * epe
        value = float(loss.detach())
        if not math.isfinite(value):
            raise NonFiniteLoss(step, value)
        for opt in opts:
            opt.zero_grad(set_to_none=True)
        self.manual_backward(loss)
        self.clip_gradients(opts[0], gradient_clip_val=CLIP_GRAD, gradient_clip_algorithm="norm")
        for opt in opts:
            opt.step()
        self.next_step = step + 1
        self.in_step = False
        correct = int((logits.detach().argmax(-1) == labels).sum())
        s = self.stats
        s["loss"] += value
        s["n"] += 1
        s["correct"] += correct
        s["videos"] += int(batch["size"])
        if epe is not None:
            s["flow_epe"] += float(epe.detach())
            s["flow_n"] += 1
        self.log("loss", value, prog_bar=True, on_step=True, batch_size=int(batch["size"]))
        self.log("acc", correct / int(batch["size"]), prog_bar=True, on_step=True, batch_size=int(batch["size"]))
        return None

    def optimizers_lr(self, step: int) -> float:
        return lr_at(self.cfg.lr, step, self.total_steps)

    def params_finite(self) -> bool:
        mods = [self.tsn] + ([self.flow_net] if self.cfg.end_to_end else [])
        return all(bool(torch.isfinite(p).all()) for m in mods for p in m.parameters())
