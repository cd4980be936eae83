"""Training checkpoint -> the self-contained model folder `Recognizer.from_dir` loads."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import torch

from miburi import __version__
from miburi.flow.profile import count_params
from miburi.flow.train.export import machine_description
from miburi.gesture.tsn.model import TSN
from miburi.gesture.tsn.modeldir import save_model_dir
from miburi.gesture.tsn.rgb import RGB, field_channels
from miburi.gesture.tsn.sampling import TEST_SNIPPETS
from miburi.gesture.tsn.transforms import SCALES

from .config import TSNTrainConfig


def flow_record(cfg: TSNTrainConfig, *, method: str, width: float | None, size: tuple[int, int],
                pool: int = 1) -> dict:
    """`size`: the frames the flow is computed from; `pool`: the factor the field is pooled by."""
    return {"method": method, "width": width, "size": [int(size[0]), int(size[1])], "pool": int(pool),
            "source": cfg.flow if cfg.uses_cache else "on-the-fly", "end_to_end": bool(cfg.end_to_end),
            "init_weights": cfg.flow_weights}


def export_model(out: str | Path, *, cfg: TSNTrainConfig, ckpt: dict, classes: list[str], flow: dict,
                 flow_net: torch.nn.Module | None, flow_card: dict | None) -> dict:
    """Write DIR/model.safetensors, DIR/card.json and (for a network) DIR/flow.safetensors."""
    rgb = flow["method"] == RGB
    tsn = TSN(len(classes), backbone=cfg.backbone, segments=cfg.segments, length=cfg.length, consensus=cfg.consensus,
              channels=field_channels(flow["method"]))
    tsn.load_state_dict(ckpt["tsn"])
    card = {
        "classes": list(classes), "backbone": cfg.backbone, "segments": cfg.segments, "length": cfg.length,
        "consensus": cfg.consensus,
        "input_size": cfg.input_size, "test_snippets": TEST_SNIPPETS, "flow": flow,
        "modality": RGB if rgb else "flow",
        "input": {"camera": None if rgb else "affine", "train_scales": list(SCALES), "train_positions": "inner",
                  "values": "frame 0..255 - 127.5" if rgb else "clip(f, +-20 px) * 255/40, px of the flow size"},
        "dataset": cfg.dataset, "steps": int(ckpt["step"]), "train_accuracy": ckpt.get("train_accuracy"),
        "params": {"tsn": count_params(tsn), "flow": count_params(flow_net) if flow_net is not None else 0},
        "dropout": cfg.dropout, "partial_none": cfg.partial_none, "optimizer": cfg.optimizer, "lr": cfg.lr, "batch": cfg.batch, "seed": cfg.seed,
        "partial_bn": cfg.use_partial_bn(), "rgb_weights": cfg.rgb_weights, "init": cfg.init,
        "precision": cfg.extra.get("precision", cfg.precision),
        "train_seconds": round(float(ckpt.get("train_seconds", 0.0)), 1),
        "date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "machine": machine_description(), "miburi": __version__,
    }
    if flow_net is not None and any(True for _ in flow_net.parameters()):  # a network computed the flow
        fc = {**(flow_card or {}), "model": flow["method"], "width": flow["width"]}
        if ckpt.get("flow") is not None:  # trained end-to-end: its new weights
            flow_net.load_state_dict(ckpt["flow"])
            fc.update(trained="end-to-end with TSN", tsn_steps=int(ckpt["step"]))
        return save_model_dir(out, tsn, card, flow_net=flow_net, flow_card=fc)
    if cfg.flow_weights:
        return save_model_dir(out, tsn, card, flow_weights=cfg.flow_weights, flow_card=flow_card)
    return save_model_dir(out, tsn, card)
