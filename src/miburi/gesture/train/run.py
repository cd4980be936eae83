"""One TSN training run, from start (or DIR/train/last.ckpt) to an exported model folder."""

from __future__ import annotations

import dataclasses
import json
import sys
import warnings
from pathlib import Path

import lightning as L
import torch

from miburi.errors import MiburiError
from miburi.flow.profile import count_params
from miburi.flow.train.config import accelerator, resolve_precision
from miburi.gesture.tsn.model import TSN
from miburi.gesture.tsn.rgb import RGB, field_channels, load_input
from miburi.utils.atomic import atomic_write_text
from miburi.utils.training import clean_stale_temps, quiet_lightning

from .config import FIXED_ON_RESUME, TSNTrainConfig
from .data import CachedClips, ClipDataModule, FrameClips, check_labels, gesture_spans, scan_cache
from .export import export_model, flow_record
from .module import NonFiniteLoss, TSNTrainModule
from .monitor import LAST, LOG, TSNMonitor, load_checkpoint

RUN_DIR = "train"


def _merge_resumed(cfg: TSNTrainConfig, ckpt: dict, path: Path, explicit: set[str] | None) -> TSNTrainConfig:
    """The checkpoint's run, with what may change (steps, logging, devices...) taken from `cfg`."""
    saved = TSNTrainConfig.from_dict(ckpt["config"])
    for f in dataclasses.fields(TSNTrainConfig):
        if f.name in ("extra", "out") or (explicit is not None and f.name not in explicit):
            continue
        new, old = getattr(cfg, f.name), getattr(saved, f.name)
        if f.name in FIXED_ON_RESUME and new != old:
            raise MiburiError(f"{path}: run was started with {f.name}={old!r}; it cannot change to {new!r} on --resume")
        setattr(saved, f.name, new)
    saved.out = cfg.out
    return saved


def _flow_setup(cfg: TSNTrainConfig, dataset):
    """(training clips, flow network or None, flow card record, flow weights' card)."""
    from miburi.flow.weights import read_card

    flow_card = read_card(cfg.flow_weights) if cfg.flow_weights else {}
    if cfg.uses_cache:
        items, lengths, marker = scan_cache(dataset, cfg.cache_dir)
        method = str(marker.get("method"))
        if flow_card.get("model") and flow_card["model"] != method:
            raise MiburiError(f"{cfg.flow_weights}: weights are for {flow_card['model']!r}, "
                              f"but {cfg.cache_dir} was extracted with {method!r}")
        from miburi.flow.classical import list_classical

        if method not in list_classical() + [RGB] and not cfg.flow_weights:
            print(f"miburi: warning: {cfg.cache_dir} holds {method} flow; without --flow-weights the exported "
                  "model cannot compute that flow itself (not deployable)", file=sys.stderr)
        clips = CachedClips(items, lengths, cfg.cache_dir, classes=dataset.classes, segments=cfg.segments, length=cfg.length,
                            input_size=cfg.input_size, seed=cfg.seed, partial_none=cfg.partial_none,
                            spans=gesture_spans(dataset, items) if cfg.partial_none > 0 else None, rgb=method == RGB)
        size = (int(marker["width"]), int(marker["height"]))
        record = flow_record(cfg, method=method, width=flow_card.get("width"), size=size, pool=int(marker.get("pool") or 1))
        return clips, None, record, flow_card
    net = load_input(cfg.flow, weights=cfg.flow_weights, pool=cfg.flow_pool)
    method = getattr(net, "model_name", None) or cfg.flow.lower()
    trainable = any(True for _ in net.parameters())
    if cfg.end_to_end and not trainable:
        raise MiburiError(f"--end-to-end needs a flow network; {cfg.flow!r} has no weights to train")
    if trainable and not cfg.flow_weights:
        print(f"miburi: warning: {method} starts from random weights (no --flow-weights)", file=sys.stderr)
    if cfg.partial_none > 0:
        raise MiburiError("--partial-none reads flow from a cache (--flow cache:DIR)")
    check_labels(dataset)
    clips = FrameClips(dataset.items, size=cfg.frames_size, segments=cfg.segments, length=cfg.length,
                       seed=cfg.seed, with_gt=cfg.end_to_end and cfg.flow_loss > 0)
    record = flow_record(cfg, method=method, width=getattr(net, "width", None), size=cfg.frames_size, pool=cfg.flow_pool)
    return clips, net, record, flow_card


def _init_from(tsn: TSN, cfg: TSNTrainConfig, classes) -> bool:
    """Start from a trained model's TSN (e.g. end-to-end fine-tuning of a fixed-flow model).
    A model of other classes gives its backbone and leaves a fresh classifier: a team's own
    vocabulary starts from motion features learnt on many people. Returns whether it did that."""
    from miburi.gesture.tsn.modeldir import load_tsn, read_card

    card = read_card(cfg.init)
    transfer = list(card["classes"]) != list(classes)
    have = (card["backbone"], int(card["length"]), card.get("consensus", "avg"))
    # an average-consensus model starts an order-consensus one: each segment's classifier begins
    # as the shared one, the same function, and fine-tuning lets them differ
    widen = have[2] == "avg" and cfg.consensus == "order"
    same_head = have[2] == cfg.consensus and (cfg.consensus == "avg" or int(card["segments"]) == cfg.segments)
    same_input = have[:2] == (cfg.backbone, cfg.length) and field_channels(card["flow"]["method"]) == tsn.channels
    if not same_input or not (transfer or same_head or widen):  # a new classifier takes any head
        raise MiburiError(f"{cfg.init}: --init model is a {have[0]} TSN of {have[1]}-field stacks (of "
                          f"{card['flow']['method']}) with {have[2]} consensus over {card['segments']} segments, this "
                          f"run trains a {cfg.backbone} TSN of {cfg.length} with {cfg.consensus} consensus over "
                          f"{cfg.segments}")
    state = load_tsn(cfg.init, card).state_dict()
    if transfer:  # the same backbone (checked above): everything but the classifier
        tsn.load_state_dict({k: v for k, v in state.items() if not k.startswith("fc.")}, strict=False)
        return True
    if widen:
        state["fc.weight"] = state["fc.weight"].repeat(cfg.segments, 1)
        state["fc.bias"] = state["fc.bias"].repeat(cfg.segments)
    tsn.load_state_dict(state)
    return False


def _drop_redone_lines(log: Path, step: int) -> None:
    """A run killed after its checkpoint logged steps it will now redo: their lines go, so the
    log reads as one uninterrupted run."""
    if not log.exists():
        return
    keep = []
    for line in log.read_text(encoding="utf-8").splitlines():
        try:
            if int(json.loads(line)["step"]) <= step:
                keep.append(line)
        except (ValueError, KeyError, TypeError):
            continue  # a line cut by the kill
    atomic_write_text(log, "".join(f"{line}\n" for line in keep))


def train(cfg: TSNTrainConfig, *, resume: bool = False, explicit: set[str] | None = None,
          stop_at: int | None = None) -> dict:
    """Train (or continue) a run in DIR/train/ and export DIR; returns the model card.

    `stop_at`: pause after this step (checkpointed and exported, the schedule unchanged), so a
    later `--resume` finishes exactly the run an uninterrupted one would have been."""
    if stop_at is not None and stop_at < 1:
        raise MiburiError(f"--stop-at must be at least 1, got {stop_at}")
    from miburi.flow.weights import load_state
    from miburi.gesture.data.spec import parse_gesture_spec

    out = Path(cfg.out)
    run_dir = out / RUN_DIR
    run_dir.mkdir(parents=True, exist_ok=True)
    clean_stale_temps(run_dir)
    last = run_dir / LAST
    ckpt = None
    if resume and last.exists():
        ckpt = load_checkpoint(last)
        cfg = _merge_resumed(cfg, ckpt, last, explicit)
    elif resume and not (cfg.dataset and cfg.flow):
        raise MiburiError(f"{last}: no checkpoint to resume; a new run needs --dataset and --flow")
    elif not resume and last.exists():
        raise MiburiError(f"{last}: a run exists here; pass --resume to continue it or choose another --out")
    dataset = parse_gesture_spec(cfg.dataset)
    check_labels(dataset)
    if ckpt and list(ckpt["classes"]) != list(dataset.classes):
        raise MiburiError(f"{last}: run was trained on classes {ckpt['classes']}, {cfg.dataset} has {dataset.classes}")
    clips, flow_net, flow, flow_card = _flow_setup(cfg, dataset)
    total = cfg.total_steps(len(clips))
    start = int(ckpt["step"]) if ckpt else 0
    stop = min(stop_at, total) if stop_at else total
    if ckpt:
        _drop_redone_lines(run_dir / LOG, start)
    accel = accelerator()
    precision = resolve_precision(cfg.precision, accelerator=accel)
    cfg.extra = {**cfg.extra, "precision": precision}

    torch.manual_seed(cfg.seed)  # the initial weights
    tsn = TSN(len(dataset.classes), backbone=cfg.backbone, segments=cfg.segments, length=cfg.length,
              channels=field_channels(flow["method"]),
              dropout=cfg.dropout, consensus=cfg.consensus)
    if cfg.rgb_weights and not ckpt:
        tsn.init_from_rgb(load_state(cfg.rgb_weights))
    if cfg.init and not ckpt and _init_from(tsn, cfg, dataset.classes) and cfg.progress:
        print(f"--init {cfg.init}: other classes, so its backbone and a new classifier for {len(dataset.classes)} "
              "classes", flush=True)
    tsn.set_partial_bn(cfg.use_partial_bn())
    if ckpt:
        tsn.load_state_dict(ckpt["tsn"])
        if ckpt.get("flow") is not None and flow_net is not None:
            flow_net.load_state_dict(ckpt["flow"])
    module = TSNTrainModule(cfg, tsn, flow_net=flow_net, total_steps=total, classes=dataset.classes)
    if ckpt:
        module.optimizer_states, module.next_step = ckpt["optimizers"], start
    if start < stop:
        data = ClipDataModule(clips, batch=cfg.batch, seed=cfg.seed, start=start, stop=stop, workers=cfg.workers)
        monitor = TSNMonitor(run_dir, cfg_dict=cfg.as_dict(), classes=dataset.classes, stop=stop,
                             log_every=cfg.log_every, ckpt_every=cfg.ckpt_every, prior=ckpt or {})
        print(f"{'resuming' if ckpt else 'training'} TSN/{cfg.backbone} ({count_params(tsn) / 1e6:.2f}M params, "
              f"K={cfg.segments}, {cfg.input_size}px) on {cfg.dataset} ({len(clips)} videos, "
              f"{len(dataset.classes)} classes), flow {flow['method']} "
              f"{'end-to-end' if cfg.end_to_end else '(fixed)'}: steps {start}..{stop}"
              f"{f' (of {total})' if stop < total else ''}, batch {cfg.batch}, "
              f"{cfg.optimizer} lr {cfg.lr:g}, {precision}, {accel}, out {out}", file=sys.stderr)
        quiet_lightning()
        warnings.filterwarnings("ignore", message=r".*module\(s\) in eval mode.*")  # ours, on purpose
        trainer = L.Trainer(accelerator=accel, devices=cfg.devices, precision=precision, max_epochs=1, max_steps=-1,
                            logger=False, enable_checkpointing=False, enable_model_summary=False,
                            num_sanity_val_steps=0, limit_val_batches=0, use_distributed_sampler=False,
                            enable_progress_bar=cfg.progress, callbacks=[monitor])
        try:
            trainer.fit(module, datamodule=data)
        except NonFiniteLoss as exc:
            raise MiburiError(f"{exc}: training stopped; the last good checkpoint {last} is kept; "
                              "try a lower --lr") from None
        if not trainer.is_global_zero:
            return {}
        if module.next_step < stop:
            raise MiburiError(f"training stopped at step {module.next_step} of {total}; continue with --resume")
        if stop < total:
            print(f"{out}: paused at step {stop} of {total} (exported); --resume finishes the run", file=sys.stderr)
    else:
        print(f"{out}: already trained for {start} steps; re-exporting", file=sys.stderr)
    return export_model(out, cfg=cfg, ckpt=load_checkpoint(last), classes=dataset.classes, flow=flow,
                        flow_net=flow_net, flow_card=flow_card)
