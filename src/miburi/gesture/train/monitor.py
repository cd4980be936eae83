"""Between steps: the log line, the checkpoint, bad-clip reports.

``DIR/train/last.ckpt`` is a plain ``torch.save`` dict of tensors, numbers and strings
(readable with ``weights_only``), replaced atomically, so a run killed at any instant keeps the
previous one; training state lives under ``train/`` so the model folder itself stays small.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import lightning as L

from miburi.errors import MiburiError
from miburi.utils import training

FORMAT = "miburi-tsn-train/1"
LAST = "last.ckpt"
LOG = "log.jsonl"


def save_checkpoint(path: Path, payload: dict) -> None:
    training.save_checkpoint(path, payload, fmt=FORMAT)


def load_checkpoint(path: str | Path) -> dict:
    return training.load_checkpoint(path, fmt=FORMAT, what="TSN training")


def append_jsonl(path: Path, record: dict) -> None:
    with open(path, "a", encoding="utf-8") as fh:
        fh.write(json.dumps(record) + "\n")


class TSNMonitor(L.Callback):
    def __init__(self, run_dir: Path, *, cfg_dict: dict, classes: list[str], stop: int, log_every: int,
                 ckpt_every: int, prior: dict):
        self.run_dir, self.cfg_dict, self.classes, self.stop = run_dir, cfg_dict, classes, stop
        self.log_every, self.ckpt_every = log_every, ckpt_every
        self.prior_seconds = float(prior.get("train_seconds", 0.0))
        self.prior_videos = int(prior.get("videos", 0))
        self.seconds, self.videos, self._t = 0.0, 0, None
        self.window = {"loss": 0.0, "n": 0, "correct": 0, "videos": 0, "flow_epe": 0.0, "flow_n": 0}
        self.last_accuracy = prior.get("train_accuracy")

    def on_train_batch_start(self, trainer, module, batch, batch_idx):
        self._t = time.perf_counter()

    def on_train_batch_end(self, trainer, module, outputs, batch, batch_idx):
        if self._t is not None:
            self.seconds += time.perf_counter() - self._t
        for k, v in module.stats.items():
            self.window[k] += v
        self.videos += module.stats["videos"]
        module.stats = {k: 0 if isinstance(v, int) else 0.0 for k, v in module.stats.items()}
        for line in module.bad_log:
            print(f"miburi: warning: {line}", file=sys.stderr)
        module.bad_log.clear()
        step = module.next_step
        last = step >= self.stop
        if trainer.is_global_zero and (step % self.log_every == 0 or last):
            self._log_line(step, module)
        if step % self.ckpt_every == 0 or last:
            self.save(trainer, module)

    def _log_line(self, step: int, module) -> None:
        w = self.window
        if not w["n"]:
            return
        self.last_accuracy = w["correct"] / max(1, w["videos"])
        rec = {"step": step, "loss": w["loss"] / w["n"], "train_acc": self.last_accuracy,
               "lr": module.optimizers_lr(step - 1), "seconds": round(self.prior_seconds + self.seconds, 1),
               "videos_per_s": round(self.videos / self.seconds, 3) if self.seconds else None}
        if w["flow_n"]:
            rec["flow_epe"] = w["flow_epe"] / w["flow_n"]
        append_jsonl(self.run_dir / LOG, rec)
        self.window = {k: 0 if isinstance(v, int) else 0.0 for k, v in w.items()}

    def save(self, trainer, module) -> None:
        if trainer.is_global_zero:
            if not module.params_finite():
                raise MiburiError(f"weights became non-finite before step {module.next_step}; the last good "
                                  f"checkpoint {self.run_dir / LAST} is kept (try a lower --lr)")
            save_checkpoint(self.run_dir / LAST, self.payload(module))
        trainer.strategy.barrier()

    def payload(self, module) -> dict:
        flow = module.flow_net.state_dict() if module.cfg.end_to_end else None
        return {
            "step": int(module.next_step), "classes": list(self.classes), "config": self.cfg_dict,
            "tsn": {k: v.detach().cpu() for k, v in module.tsn.state_dict().items()},
            "flow": None if flow is None else {k: v.detach().cpu() for k, v in flow.items()},
            "optimizers": [getattr(o, "optimizer", o).state_dict() for o in module._opts()],
            "train_seconds": self.prior_seconds + self.seconds, "videos": self.prior_videos + self.videos,
            "train_accuracy": self.last_accuracy,
        }

    def on_exception(self, trainer, module, exception):
        # Ctrl-C between two steps keeps the progress (a kill mid-step only loses that step)
        if isinstance(exception, KeyboardInterrupt) and not module.in_step and module.params_finite():
            self.save(trainer, module)
