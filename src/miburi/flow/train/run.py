"""One training run from start (or from OUT/last.ckpt) to an exported safetensors file."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import lightning as L
import torch

from miburi.errors import MiburiError
from miburi.flow.augment import AugmentConfig
from miburi.flow.profile import count_params
from miburi.utils.training import clean_stale_temps, quiet_lightning

from .checkpoint import LAST, check_compatible, load_checkpoint
from .config import FIXED_ON_RESUME, TrainConfig, accelerator, resolve_precision
from .data import FlowDataModule
from .export import export_checkpoint
from .module import FlowTrainModule, NonFiniteLoss
from .monitor import TrainMonitor, truncate_log, validate
from .schedule import make_schedule

MODEL_FILE = "model.safetensors"


def _merge_resumed(cfg: TrainConfig, ckpt: dict, path: Path, explicit: set[str] | None) -> TrainConfig:
    """The checkpoint's run, with what may change (steps, logging, devices...) taken from `cfg`."""
    check_compatible(ckpt, path, model=cfg.model if explicit is None or "model" in explicit else None,
                     width=cfg.width if explicit is None or "width" in explicit else None)
    saved = TrainConfig.from_dict(ckpt["config"])
    for f in dataclasses.fields(TrainConfig):
        if f.name in ("extra", "out", "progress") or (explicit is not None and f.name not in explicit):
            continue
        new, old = getattr(cfg, f.name), getattr(saved, f.name)
        if f.name in FIXED_ON_RESUME and new != old:
            raise MiburiError(f"{path}: run was started with {f.name}={old!r}; it cannot change to {new!r} on --resume")
        setattr(saved, f.name, new)
    saved.out, saved.progress = cfg.out, cfg.progress
    return saved


def _datasets(cfg: TrainConfig):
    from miburi.flow.data import parse_dataset_spec
    from miburi.flow.data.spec import prepare_random_access

    train_set = parse_dataset_spec(cfg.dataset)
    if len(train_set) == 0:
        raise MiburiError(f"{cfg.dataset}: no training pairs")
    prepare_random_access(train_set, progress=cfg.progress)
    val_set = parse_dataset_spec(cfg.val) if cfg.val else None
    return train_set, val_set


def train(cfg: TrainConfig, *, resume: bool | str = False, explicit: set[str] | None = None,
          stop_at: int | None = None) -> dict:
    """Train (or continue) a run; returns the model card of the exported weights.

    `resume`: True continues OUT/last.ckpt if present, a path continues that checkpoint.
    `explicit`: the config fields the caller set (None: all); others come from the checkpoint.
    `stop_at`: pause after this step (checkpointed and exported, the schedule unchanged), so a
    long schedule can be spent in slices across sessions and compared at equal steps.
    """
    out = cfg.out_dir
    out.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(out)
    last = out / LAST
    ckpt_path = Path(resume) if isinstance(resume, (str, Path)) and resume not in ("", "auto") else last
    ckpt = None
    if resume and ckpt_path.exists():
        ckpt = load_checkpoint(ckpt_path)
        cfg = _merge_resumed(cfg, ckpt, ckpt_path, explicit)
    elif resume and ckpt_path != last:
        raise MiburiError(f"{ckpt_path}: checkpoint not found")
    elif not resume and last.exists():
        raise MiburiError(f"{last}: a run exists here; pass --resume to continue it or choose another --out")
    if ckpt is None and not (cfg.model and cfg.dataset):
        raise MiburiError(f"{last}: no checkpoint to resume; a new run needs --model and --dataset")
    schedule = make_schedule(cfg.schedule, lr=cfg.lr, steps=cfg.steps)
    start = int(ckpt["step"]) if ckpt else 0
    if stop_at is not None and stop_at < 1:
        raise MiburiError(f"--stop-at must be at least 1, got {stop_at}")
    if cfg.devices < 1 or cfg.batch % cfg.devices:  # each rank takes an equal share of the global batch
        raise MiburiError(f"--batch {cfg.batch} must be a multiple of the device count {cfg.devices}")
    stop = min(stop_at, schedule.steps) if stop_at else schedule.steps
    if start >= stop and stop < schedule.steps:
        print(f"{out}: already at step {start} (pause point {stop} of {schedule.steps}); nothing to do", file=sys.stderr)
        card = _card(out) if (out / MODEL_FILE).exists() else {}
        return card if card.get("steps") == start else _export_pause(out, last, cfg)  # killed before its export
    if start >= schedule.steps:
        if not (out / MODEL_FILE).exists():
            return export_checkpoint(ckpt_path, out / MODEL_FILE)
        print(f"{out}: already trained for {start} steps; nothing to do", file=sys.stderr)
        return _card(out)
    try:
        augment = AugmentConfig.preset(cfg.augment)
    except ValueError as exc:
        raise MiburiError(f"--augment: {exc}") from None
    accel = accelerator()
    precision = resolve_precision(cfg.precision, accelerator=accel)
    cfg.extra = {**cfg.extra, "precision": precision}
    train_set, val_set = _datasets(cfg)

    torch.manual_seed(cfg.seed)  # the initial weights
    module = FlowTrainModule(model=cfg.model, width=cfg.width, schedule=schedule, augment=augment, seed=cfg.seed,
                             weight_decay=cfg.weight_decay, weight_init=cfg.weight_init,
                             loss_reduction=cfg.loss_reduction,
                             loss_weight=cfg.loss_weight, arch=cfg.arch)
    if not ckpt and (out / "log.jsonl").exists():
        (out / "log.jsonl").unlink()  # a run killed before its first checkpoint starts over
    if cfg.init and not ckpt:
        start_from(module.model, cfg)
    if ckpt:
        module.model.load_state_dict(ckpt["state_dict"])
        module.optimizer_state = ckpt["optimizer"]
        module.next_step = start
        truncate_log(out / "log.jsonl", before_step=start)
    data = FlowDataModule(train_set, batch=cfg.batch, crop_hw=cfg.crop, augment=augment, seed=cfg.seed,
                          start=start, stop=stop, workers=cfg.workers)
    bf16 = precision.startswith("bf16")
    monitor = TrainMonitor(cfg, val_set=val_set, stop=stop, prior=ckpt or {}, bf16=bf16)
    arch = "".join(f", {k} {v}" for k, v in cfg.arch.items())
    print(f"{'resuming' if ckpt else 'training'} {cfg.model} (width {cfg.width:g}{arch}, {count_params(module.model) / 1e6:.2f}M params"
          f"{f', from {cfg.init}' if cfg.init and not ckpt else ''}) "
          f"on {cfg.dataset} ({len(train_set)} pairs): steps {start}..{stop}"
          f"{f' of {schedule.steps}' if stop < schedule.steps else ''} ({cfg.schedule}, lr {cfg.lr:g}, "
          f"halved at {list(schedule.milestones)}), batch {cfg.batch}, crop {cfg.crop[0]}x{cfg.crop[1]}, "
          f"{precision}, {accel}, out {out}", file=sys.stderr)
    quiet_lightning()
    callbacks: list[L.Callback] = [monitor]
    if cfg.progress:
        from lightning.pytorch.callbacks import TQDMProgressBar

        callbacks.append(TQDMProgressBar(refresh_rate=1 if sys.stderr.isatty() else max(1, cfg.log_every)))
    trainer = L.Trainer(
        accelerator=accel, devices=cfg.devices, precision=precision, max_epochs=1, max_steps=-1, logger=False,
        enable_checkpointing=False, enable_model_summary=False, num_sanity_val_steps=0, limit_val_batches=0,
        use_distributed_sampler=False, enable_progress_bar=cfg.progress, callbacks=callbacks,
    )
    try:
        trainer.fit(module, datamodule=data)
    except NonFiniteLoss as exc:
        raise MiburiError(f"{exc}: training stopped; the last good checkpoint {last} is kept "
                          f"(step {_saved_step(last)}); try a lower --lr or check the data") from None
    if not trainer.is_global_zero:
        return {}
    if stop < schedule.steps and module.next_step >= stop:
        print(f"{out}: paused at step {module.next_step} of {schedule.steps}; continue with --resume", file=sys.stderr)
        return _export_pause(out, last, cfg, val_set=val_set)
    if module.next_step < schedule.steps:
        raise MiburiError(f"training stopped at step {module.next_step} of {schedule.steps}; continue with --resume")
    if monitor.prior_pairs + monitor.pairs == 0:
        raise MiburiError(f"{cfg.dataset}: every sample was skipped ({monitor.skipped}), the model never trained; "
                          "nothing is exported (see the warnings above)")
    epe = None
    if val_set is not None:  # the card's EPE: full precision, the whole validation set
        epe = validate(module.model, val_set, limit=cfg.val_limit, bf16=False)
    card = export_checkpoint(last, out / MODEL_FILE, epe=epe, epe_dataset=cfg.val)
    if monitor.skipped:
        print(f"miburi: warning: {monitor.skipped} unreadable samples were skipped", file=sys.stderr)
    return card


def start_from(model: torch.nn.Module, cfg: TrainConfig) -> None:
    """Load `cfg.init` (fine-tuning): the weights' card must name this run's network and width.
    A refining run (--prior) may start from a plain network's weights (its first conv gets zero
    weights for the prior's channels) or from one that refined another prior, at any scale."""
    from miburi.flow.models.prior import widen_input
    from miburi.flow.weights import check_card, load_into, read_card

    card = read_card(cfg.init)
    theirs = dict(card.get("arch") or {})
    widen = bool(cfg.prior) and not theirs.get("prior")
    if cfg.prior:  # the prior and its scale add no weights of their own
        theirs.pop("prior_scale", None)
        theirs.update({k: v for k, v in cfg.arch.items() if k in ("prior", "prior_scale")})
    add_fine = cfg.fine > int(theirs.get("fine", 0))
    if add_fine:  # the stages they lack start at zero correction (head_fine)
        theirs["fine"] = cfg.fine
    check_card({**card, "arch": theirs}, model=cfg.model, width=cfg.width, arch=cfg.arch, where=cfg.init,
               what="--init weights")
    fresh = {k: v for k, v in model.state_dict().items() if k.startswith("head.fine.")} if add_fine else {}

    def adapt(state: dict) -> dict:
        return {**fresh, **(widen_input(state, model) if widen else state)}

    load_into(model, cfg.init, adapt=adapt)


def _card(out: Path) -> dict:
    from miburi.flow.weights import read_card

    return read_card(out / MODEL_FILE)


def _export_pause(out: Path, last: Path, cfg: TrainConfig, *, val_set=None) -> dict:
    """Weights of a paused run, usable by every command (the card's `steps` says how far it got)."""
    if val_set is None and cfg.val:
        _, val_set = _datasets(cfg)
    epe = validate(_model_of(last), val_set, limit=cfg.val_limit, bf16=False) if val_set is not None else None
    return export_checkpoint(last, out / MODEL_FILE, epe=epe, epe_dataset=cfg.val)


def _model_of(path: Path):
    from miburi.flow.train.export import model_from_checkpoint

    return model_from_checkpoint(load_checkpoint(path), path)


def _saved_step(path: Path) -> str:
    try:
        return str(load_checkpoint(path)["step"])
    except MiburiError:
        return "none"
