"""A deployable gesture model is one folder, self-contained::

    DIR/card.json           classes (any vocabulary), backbone, segments, input size, flow
                            method/size/width (method `rgb`: TSN's RGB stream, 3 channels a field)
    DIR/model.safetensors   the TSN (backbone + classifier)
    DIR/flow.safetensors    the flow network that produced its training flow (+ flow.json, the
                            flow model card), absent for a classical method

Copying DIR is enough to run it on a robot: nothing refers outside it. The card is written last
so a folder with a card has its weights.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path, atomic_write_text

from .model import BACKBONES, TSN
from .rgb import RGB, field_channels, load_input

FORMAT = "miburi-tsn/2"  # /2: camera-compensated input (transforms.compensate_camera); /1 models lack it
OLD_FORMATS = ("miburi-tsn/1",)
CARD = "card.json"
MODEL = "model.safetensors"
FLOW = "flow.safetensors"


def save_model_dir(out: str | Path, tsn: TSN, card: dict, *, flow_net: torch.nn.Module | None = None,
                   flow_card: dict | None = None, flow_weights: str | Path | None = None) -> dict:
    """Write DIR. The flow network comes as a module (trained end-to-end) or a weights file to copy."""
    from safetensors.torch import save_file

    from miburi.flow.weights import card_path, save_weights

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().float().contiguous().cpu() for k, v in tsn.state_dict().items()}
    with atomic_path(out / MODEL) as tmp:
        save_file(state, str(tmp))
    flow = dict(card["flow"])
    if flow_net is not None:
        from miburi.flow.pooled import unpooled

        flow_net, _ = unpooled(flow_net)  # the network's own weights; the card's flow.pool re-wraps it
        save_weights(flow_net, out / FLOW, dict(flow_card or {}))
        flow["weights"] = FLOW
    elif flow_weights is not None:
        src = Path(flow_weights)
        with atomic_path(out / FLOW) as tmp:
            shutil.copyfile(src, tmp)
        fc = dict(flow_card) if flow_card is not None else json.loads(card_path(src).read_text()) if card_path(src).exists() else {}
        atomic_write_text(card_path(out / FLOW), json.dumps(fc, indent=2, sort_keys=True) + "\n")
        flow["weights"] = FLOW
    else:
        flow["weights"] = None
    card = {**card, "format": FORMAT, "flow": flow}
    atomic_write_text(out / CARD, json.dumps(card, indent=2, sort_keys=True) + "\n")
    return card


def read_card(path: str | Path) -> dict:
    d = Path(path)
    p = d / CARD
    if not p.is_file():
        raise MiburiError(f"{d}: not a gesture model folder (no {CARD}; train one with `miburi gesture train`)")
    try:
        card = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise MiburiError(f"{p}: unreadable model card ({exc})") from None
    if isinstance(card, dict) and card.get("format") in OLD_FORMATS:
        raise MiburiError(f"{p}: a {card['format']} model, trained without camera-motion compensation; today's "
                          f"input pipeline would feed it other inputs (retrain it)")
    if not isinstance(card, dict) or card.get("format") != FORMAT:
        raise MiburiError(f"{p}: not a {FORMAT} model card")
    return checked(p, card, ("classes", "backbone", "segments", "length", "input_size", "flow"), card_problem)


def checked(p: Path, card: dict, required: tuple[str, ...], problem) -> dict:
    """`card` read from `p`, with every `required` key and no `problem(card)`: one line naming
    the file and the field otherwise (window cards follow the same rule, live/recognizer.py)."""
    for key in required:
        if key not in card:
            raise MiburiError(f"{p}: model card lacks {key!r}")
    said = problem(card)
    if said:
        raise MiburiError(f"{p}: {said}")
    return card


def whole(v, low: int, high: int) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and low <= v <= high


def classes_problem(classes) -> str | None:
    if not isinstance(classes, list) or not all(isinstance(c, str) and c for c in classes):
        return f"classes must be a list of names, got {classes!r}"
    if len(classes) < 2 or len(set(classes)) != len(classes):
        return f"classes must be 2 or more distinct names, got {classes}"
    return None


def own_file(d: Path, name: str, card: Path) -> Path:
    """A file a card names, inside its own folder: a card never points elsewhere on the disk."""
    f = (d / str(name)).resolve()
    if d.resolve() not in f.parents:
        raise MiburiError(f"{card}: flow.weights {name!r} points outside the model folder")
    return f


def card_problem(card: dict) -> str | None:
    """What makes a card unusable, said before anything is built from it (a hand-edited or
    corrupted card must not surface as a shape error deep in torch or OpenCV)."""
    if said := classes_problem(card["classes"]):
        return said
    if not isinstance(card["backbone"], str) or card["backbone"] not in BACKBONES:
        return f"backbone must be one of {', '.join(BACKBONES)}, got {card['backbone']!r}"
    for key, high in (("segments", 64), ("length", 64), ("input_size", 1024)):
        if not whole(card[key], 1, high):
            return f"{key} must be a whole number in 1..{high}, got {card[key]!r}"
    if "test_snippets" in card and not whole(card["test_snippets"], 1, 1000):
        return f"test_snippets must be a whole number in 1..1000, got {card['test_snippets']!r}"
    flow = card["flow"]
    if not isinstance(flow, dict) or not isinstance(flow.get("method"), str):
        return f"flow must be an object naming its method, got {flow!r}"
    size = flow.get("size")
    if not (isinstance(size, list) and len(size) == 2 and all(whole(v, 8, 4096) for v in size)):
        return f"flow.size must be [W, H] of 8..4096 px, got {size!r}"
    pool = flow.get("pool", 1)
    if not (pool is None or whole(pool, 1, 16)) or size[0] % (pool or 1) or size[1] % (pool or 1):
        return f"flow.pool must be a whole number in 1..16 dividing flow.size {size}, got {pool!r}"
    return None


def load_tsn(path: str | Path, card: dict | None = None) -> TSN:
    from miburi.flow.weights import load_state

    d = Path(path)
    card = card or read_card(d)
    tsn = TSN(len(card["classes"]), backbone=card["backbone"], segments=int(card["segments"]),
              length=int(card["length"]), consensus=card.get("consensus", "avg"),
              channels=field_channels(card["flow"]["method"]))
    try:
        missing, unexpected = tsn.load_state_dict(load_state(d / MODEL), strict=False)
    except RuntimeError as exc:  # a tensor of another shape: the card's classes, length or backbone are not the weights'
        first = str(exc).split("\n\t")[1] if "\n\t" in str(exc) else str(exc)
        raise MiburiError(f"{d / MODEL}: weights do not fit a {card['backbone']} TSN with {len(card['classes'])} "
                          f"classes and length {card['length']} ({first.strip()[:200]})") from None
    if missing or unexpected:
        raise MiburiError(f"{d / MODEL}: weights do not fit a {card['backbone']} TSN with {len(card['classes'])} "
                          f"classes ({len(missing)} missing, {len(unexpected)} unexpected keys)")
    return tsn.eval()


def load_flow(path: str | Path, card: dict | None = None) -> torch.nn.Module:
    """The card's flow method (or `rgb`), with the folder's own weights for a network."""
    d = Path(path)
    card = card or read_card(d)
    flow = card["flow"]
    pool = int(flow.get("pool") or 1)
    if flow.get("weights"):
        weights = own_file(d, flow["weights"], d / CARD)
        return load_input(flow["method"], weights=str(weights), pool=pool)
    check_deployable(d, card)  # never an untrained network in place of the trained one
    return load_input(flow["method"], pool=pool)


def check_deployable(path: str | Path, card: dict) -> None:
    """A network method without its weights cannot compute the flow the TSN was trained on."""
    from miburi.flow.classical import list_classical

    flow = card["flow"]
    if flow["method"] == RGB:
        return
    if flow["method"] == "exact":
        raise MiburiError(f"{path}: trained on exact (ground-truth) flow, which no method computes from frames; "
                          "score it on a cache of exact flow (`miburi gesture eval --flow-cache DIR`)")
    if not flow.get("weights") and flow["method"] not in list_classical():
        raise MiburiError(f"{path}: trained on {flow['method']} flow, but its weights are not in the folder "
                          f"(retrain or re-export with --flow-weights)")
