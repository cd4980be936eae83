"""What happens between steps: logging, validation, checkpoints, bad-sample reports."""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from pathlib import Path

import lightning as L
import torch

from miburi.errors import MiburiError
from miburi.flow.evaluate import evaluate, summarize

from .checkpoint import LAST, save_checkpoint
from .config import TrainConfig


def validate(model: torch.nn.Module, dataset, *, limit: int | None, bf16: bool) -> float:
    """Mean EPE on `dataset` (full frames, batch 1), the model left in its previous mode."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device.type
    ctx = torch.autocast(device, dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()
    try:
        with ctx:
            return summarize(evaluate(model, dataset, limit=limit, progress=False))["mean_epe"]
    finally:
        model.train(was_training)


def append_jsonl(path: Path, record: dict) -> None:
    with open(path, "a") as fh:
        fh.write(json.dumps(record) + "\n")
        fh.flush()


def truncate_log(path: Path, *, before_step: int) -> None:
    """A resumed run redoes steps after its checkpoint: drop their stale log lines."""
    if not path.exists():
        return
    keep = []
    for line in path.read_text().splitlines():
        with contextlib.suppress(ValueError):
            if json.loads(line).get("step", 0) <= before_step:
                keep.append(line)
    from miburi.utils.atomic import atomic_write_text

    atomic_write_text(path, "".join(k + "\n" for k in keep))


class TrainMonitor(L.Callback):
    def __init__(self, cfg: TrainConfig, *, val_set, stop: int, prior: dict, bf16: bool):
        self.cfg, self.val_set, self.stop, self.bf16 = cfg, val_set, stop, bf16
        self.out = cfg.out_dir
        self.val_history: list[dict] = list(prior.get("val", []))
        self.prior_seconds = float(prior.get("train_seconds", 0.0))
        self.prior_pairs = int(prior.get("pairs", 0))
        self.skipped = int(prior.get("skipped", 0))
        self.seconds = 0.0  # training time in this session, validation and saving excluded
        self.pairs = 0
        self._t = None
        self._window = (0.0, 0, 0.0, 0)  # loss sum, steps, epe sum, pairs since the last log line

    # -- timing ------------------------------------------------------------------------------
    def on_train_batch_start(self, trainer, module, batch, batch_idx):
        self._t = time.perf_counter()

    def _rate(self) -> float:
        return self.pairs / self.seconds if self.seconds > 0 else float("nan")

    # -- the step boundary -------------------------------------------------------------------
    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        if self._t is not None:
            self.seconds += time.perf_counter() - self._t
        s = module.stats
        self.pairs += s["pairs"]
        loss, steps, epe, pairs = self._window
        self._window = (loss + s["loss"], steps + s["n"], epe + s["epe"], pairs + s["pairs"])
        self.skipped += s["skipped"]
        module.stats = {"loss": 0.0, "epe": 0.0, "n": 0, "pairs": 0, "skipped": 0}
        for line in module.bad_log:
            print(f"miburi: warning: {line}", file=sys.stderr)
            self.last_bad = line
        module.bad_log.clear()
        seen = self.prior_pairs + self.pairs + self.skipped
        if self.prior_pairs + self.pairs == 0 and self.skipped >= 16:  # not one sample trained on
            raise MiburiError(f"{self.cfg.dataset}: the first {self.skipped} samples were all unusable, none trained "
                              f"on (last: {getattr(self, 'last_bad', '?')}); nothing is exported")
        if self.skipped > max(100, 0.2 * seen):
            raise MiburiError(f"{self.cfg.dataset}: {self.skipped} of {seen} samples were unreadable; fix the data set")
        step = module.next_step
        last = step >= self.stop
        if trainer.is_global_zero and (step % self.cfg.log_every == 0 or last):
            self._log_line(step, module)
        if self.val_set is not None and (step % self.cfg.val_every == 0 or last):
            if trainer.is_global_zero:
                epe = validate(module.model, self.val_set, limit=self.cfg.val_limit, bf16=self.bf16)
                self.val_history.append({"step": step, "epe": epe})
                append_jsonl(self.out / "log.jsonl", {"step": step, "val_epe": epe})
                print(f"step {step}: validation EPE {epe:.3f} on {self.cfg.val}", file=sys.stderr)
            trainer.strategy.barrier()
        if step % self.cfg.ckpt_every == 0 or step % self.cfg.val_every == 0 or last:
            self.save(trainer, module)

    def _log_line(self, step: int, module) -> None:
        loss, steps, epe, pairs = self._window
        self._window = (0.0, 0, 0.0, 0)
        if not steps:
            return
        append_jsonl(self.out / "log.jsonl", {
            "step": step, "loss": loss / steps, "epe": epe / steps, "lr": module.schedule.lr_at(step - 1),
            "pairs_per_s": round(self._rate(), 3), "seconds": round(self.prior_seconds + self.seconds, 1),
        })

    def save(self, trainer, module) -> None:
        if not trainer.is_global_zero:
            trainer.strategy.barrier()
            return
        if not module.params_finite():
            raise MiburiError(f"weights became non-finite before step {module.next_step}; "
                              f"the last good checkpoint {self.out / LAST} is kept (try a lower --lr)")
        opt = module.optimizers()
        save_checkpoint(self.out / LAST, self.payload(module, getattr(opt, "optimizer", opt)))
        trainer.strategy.barrier()

    def payload(self, module, optimizer) -> dict:
        return {
            "model": module.model.model_name, "width": float(module.model.width), "arch": dict(module.model.arch),
            "step": int(module.next_step),
            "state_dict": {k: v.detach().cpu() for k, v in module.model.state_dict().items()},
            "optimizer": optimizer.state_dict(), "config": self.cfg.as_dict(), "val": self.val_history,
            "skipped": self.skipped, "train_seconds": self.prior_seconds + self.seconds,
            "pairs": self.prior_pairs + self.pairs, "pairs_per_s": self._rate() if self.pairs else None,
        }

    def on_exception(self, trainer, module, exception):
        # Ctrl-C between two steps: keep the progress (a kill mid-step just loses that step)
        if isinstance(exception, KeyboardInterrupt) and not module.in_step and module.params_finite():
            self.save(trainer, module)
            print(f"interrupted at step {module.next_step}; continue with --resume --out {self.out}", file=sys.stderr)

    @property
    def last_val(self) -> float | None:
        if not self.val_history:
            return None
        v = self.val_history[-1]["epe"]
        return None if v is None or math.isnan(v) else v
