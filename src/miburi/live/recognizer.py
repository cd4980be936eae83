"""The recogniser seen by the live pipeline: a window of flow fields in, class probabilities out.

Flow is computed once per frame pair as frames arrive, so the recogniser takes *flow*, not
frames: ``predict(flows (T,2,h,w) float32 px) -> probs (C,)`` plus `classes`, `flow_size`
(W,H) and, optionally, the `flow` method it was trained on. `SnippetRecognizer` implements it
TSN-style (evenly spaced snippets of `length` fields stacked x1,y1,x2,y2..., per-snippet scores
averaged), around any scoring network; `load_recognizer(DIR)` reads either a TSN model folder
(`card.json`, miburi.gesture.tsn) or an exported window model (`recognizer.json` + `model.onnx`).

A window model is an ONNX graph run by onnxruntime: loading it runs no code from the folder. The
earlier torch.export archives (`model.pt2`) unpickle on load, so a crafted folder could run
anything before an error; they are refused, never opened.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Protocol, Sequence

import numpy as np
import torch

from miburi.errors import MiburiError

WINDOW_FORMAT = "miburi-window/2"
WINDOW_CARD, WINDOW_MODEL = "recognizer.json", "model.onnx"
PICKLED = ("miburi-window/1", "model.pt2")  # the torch.export format: refused


class WindowRecognizer(Protocol):
    classes: Sequence[str]
    flow_size: tuple[int, int]  # (W, H) the flow resolution it expects
    flow: torch.nn.Module | None  # the flow method it was trained with, if it carries one

    def predict(self, flows: np.ndarray) -> np.ndarray: ...


def snippet_index(num_fields: int, snippets: int, length: int) -> np.ndarray:
    """(snippets, length) field indices: TSN's test sampling (centres of equal segments),
    clamped so a window shorter than a snippet repeats its edge fields."""
    span = max(num_fields - length + 1, 1)
    tick = span / float(snippets)
    starts = np.array([int(tick / 2.0 + tick * i) for i in range(snippets)], np.int64)
    return np.clip(starts[:, None] + np.arange(length)[None, :], 0, num_fields - 1)


class SnippetRecognizer:
    """`score`: (N, 2L, H, W) flow stacks in px -> (N, C) logits, one row per snippet; or
    (logits, window feature (D,)) with `familiarity`: a window unlike the training clips
    (gesture.tsn.familiar) names no gesture, whatever its softmax says."""

    def __init__(self, score: Callable[[torch.Tensor], torch.Tensor | tuple], classes: Sequence[str], *,
                 flow_size: tuple[int, int], length: int = 5, snippets: int = 5,
                 flow: torch.nn.Module | None = None, spotting: dict | None = None, familiarity=None,
                 fields: Callable[[np.ndarray], np.ndarray] | None = None,
                 score_fields: Callable[[torch.Tensor], torch.Tensor | tuple] | None = None) -> None:
        """`fields`, with `score_fields`: the scorer's per-field input work, (T,2,h,w) -> (T, ...),
        split off so a stream does it once per field; `score_fields` takes (N, L, ...) of those."""
        if length < 1 or snippets < 1:
            raise MiburiError(f"length and snippets must be >= 1, got {length} and {snippets}")
        if (fields is None) != (score_fields is None):
            raise MiburiError("fields and score_fields go together")
        self.score, self.classes = score, tuple(classes)
        self._fields, self._score_fields = fields, score_fields
        self.flow_size, self.length, self.snippets, self.flow = tuple(flow_size), length, snippets, flow
        self.spotting = dict(spotting or {})  # the model's operating point for live spotting (robot.app)
        self.familiarity = familiarity
        self.last_distance: float | None = None
        self.last_unfamiliar = False

    def prepare(self, flows: np.ndarray) -> np.ndarray:
        """(T,2,h,w) px -> what `predict_prepared` reads per field (the flow itself, or its crops)."""
        _check_window(flows)
        if self._fields is None:
            return np.asarray(flows, np.float32)
        with torch.inference_mode():
            return np.ascontiguousarray(self._fields(flows), np.float32)

    def predict(self, flows: np.ndarray) -> np.ndarray:
        return self.predict_prepared(self.prepare(flows))

    def predict_prepared(self, fields: np.ndarray) -> np.ndarray:
        """Probabilities of a window of `prepare`d fields (T, ...): the live pipeline's call."""
        if fields.ndim < 2 or fields.shape[0] < 1:
            raise MiburiError(f"a window of prepared fields must be (T>=1, ...), got {tuple(fields.shape)}")
        index = snippet_index(fields.shape[0], self.snippets, self.length)
        x = torch.from_numpy(np.ascontiguousarray(fields[index.reshape(-1)], np.float32))
        x = x.reshape(self.snippets, self.length, *fields.shape[1:])
        with torch.inference_mode():
            if self._score_fields is not None:
                out = self._score_fields(x)
            else:  # raw flow: (N, 2L, H, W) stacks, x/y interleaved
                out = self.score(x.reshape(self.snippets, -1, *x.shape[-2:]))
        logits, feature = out if isinstance(out, tuple) else (out, None)
        logits = logits.float().cpu()
        if logits.ndim != 2 or logits.shape[1] != len(self.classes):
            raise MiburiError(f"recogniser returned scores {tuple(logits.shape)} for {len(self.classes)} classes")
        probs = torch.softmax(logits.mean(dim=0), dim=-1).numpy().astype(np.float32)
        self.last_distance, self.last_unfamiliar = None, False
        if self.familiarity is not None and feature is not None:
            from miburi.gesture.tsn.familiar import unfamiliar_probs

            self.last_distance = self.familiarity.distance(feature)
            if self.familiarity.beyond(self.last_distance):
                self.last_unfamiliar = True
                return unfamiliar_probs(self.classes)
        return probs

    @classmethod
    def from_tsn(cls, rec) -> "SnippetRecognizer":
        """Wrap a `miburi.gesture.tsn.recognizer.Recognizer` (or a fusion): its TSN, crops, snippet
        count, flow size and flow method, with its own test transform — the live path feeds it
        exactly what `miburi gesture eval` does, only from flow computed incrementally. The
        transform (camera motion, rescale, crops) is per field, so a stream does it once per field."""
        def score(x: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
            return rec.window_scores(x.to(rec.device))  # (N, C): each crop's snippets in order, bf16 inside; (D,)

        def fields(flows: np.ndarray) -> np.ndarray:  # (T,C,h,w) -> (T, crops, C, S, S); C: 2 flow, 3 RGB
            return rec.test_input(torch.from_numpy(np.asarray(flows, np.float32)).to(rec.device)).transpose(0, 1).cpu().numpy()

        def score_fields(x: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:  # (N, L, crops, C, S, S)
            n, length, crops, c = x.shape[:4]
            return rec.crop_scores(x.permute(2, 0, 1, 3, 4, 5).reshape(crops, n, c * length, *x.shape[-2:]).to(rec.device))

        split = getattr(rec, "input_key", None) is not None
        return cls(score, rec.classes, flow_size=rec.flow_size, length=rec.length, snippets=rec.snippets,
                   flow=rec.flow, spotting=rec.card.get("spotting"), familiarity=rec.familiarity,
                   fields=fields if split else None, score_fields=score_fields if split else None)


def _check_window(flows: np.ndarray) -> None:
    if flows.ndim != 4 or flows.shape[1] != 2 or flows.shape[0] < 1:
        raise MiburiError(f"a flow window must be (T>=1,2,H,W), got {tuple(flows.shape)}")


def prepared(recognizer) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], np.ndarray]]:
    """(prepare, predict) for a stream: a `SnippetRecognizer`'s per-field split, or, for any
    other `WindowRecognizer`, the flow as it is and its `predict`."""
    if isinstance(recognizer, SnippetRecognizer):
        return recognizer.prepare, recognizer.predict_prepared
    return (lambda flows: flows), recognizer.predict


def save_window_model(out: str | Path, net: torch.nn.Module, *, classes: Sequence[str],
                      flow_size: tuple[int, int], length: int = 5, snippets: int = 5,
                      flow_method: str | None = None, flow_weights: str | None = None) -> Path:
    """Export `net` ((snippets, 2L, H, W) px -> (snippets, C) logits) as ONNX, so any scoring
    network — not only the project's TSN — can be deployed without its Python class, and a
    robot loads it without trusting the folder (onnxruntime runs operators, not code)."""
    from miburi.flow.onnx_export import OPSET, _quiet, _require
    from miburi.utils.atomic import atomic_path, atomic_write_text

    _require()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    w, h = flow_size
    example = torch.zeros(snippets, 2 * length, h, w)
    with _quiet(), torch.no_grad():
        program = torch.onnx.export(net.eval(), (example,), None, input_names=["flows"], output_names=["logits"],
                                    opset_version=OPSET, dynamo=True, external_data=False, verbose=False)
    with atomic_path(out / WINDOW_MODEL) as tmp:
        tmp.write_bytes(program.model_proto.SerializeToString())
    card = {"format": WINDOW_FORMAT, "classes": list(classes), "flow_size": [w, h], "length": length,
            "snippets": snippets, "flow": {"method": flow_method, "weights": flow_weights}}
    atomic_write_text(out / WINDOW_CARD, json.dumps(card, indent=2) + "\n")
    return out


def _onnx_scorer(path: Path, card: dict, where: Path) -> Callable[[torch.Tensor], torch.Tensor]:
    from miburi.flow.onnx_export import session as onnx_session

    try:
        session = onnx_session(path)
    except MiburiError:
        raise
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own types for a bad file
        raise MiburiError(f"{path}: not a loadable ONNX model ({type(exc).__name__})") from None
    problem = _graph_problem(session, card)
    if problem:  # the graph's shapes are static: a card that disagrees fails in onnxruntime, on every window
        raise MiburiError(f"{where}: {problem}")
    name, snippets = session.get_inputs()[0].name, card["snippets"]

    def score(x: torch.Tensor) -> torch.Tensor:
        if x.shape[0] != snippets:
            raise MiburiError(f"{path}: exported for {snippets} snippets, given {x.shape[0]}")
        return torch.from_numpy(session.run(None, {name: x.numpy().astype(np.float32, copy=False)})[0])

    return score


def _graph_problem(session, card: dict) -> str | None:
    """Where the card's snippets, length, flow_size or classes contradict the graph's own shapes."""
    (w, h), size = card["flow_size"], "x".join(map(str, card["flow_size"]))
    expected = [("snippets", card["snippets"], card["snippets"]), ("length", card["length"], 2 * card["length"]),
                ("flow_size", size, h), ("flow_size", size, w)]  # (field, its value, the input dimension it sets)
    shape = list(session.get_inputs()[0].shape)
    if len(shape) != 4:
        return f"{WINDOW_MODEL} takes {shape}, not (snippets, 2 x length, H, W) flow stacks"
    for (key, value, dim), got in zip(expected, shape):
        if isinstance(got, int) and got != dim:  # a symbolic (dynamic) dimension fits any
            return f"{key} {value} does not fit {WINDOW_MODEL}, whose input is {shape}"
    out = session.get_outputs()[0].shape
    if len(out) == 2 and isinstance(out[1], int) and out[1] != len(card["classes"]):
        return f"classes has {len(card['classes'])} names, but {WINDOW_MODEL} scores {out[1]} classes"
    return None


def window_card_problem(card: dict) -> str | None:
    """What makes a window card unusable, said before anything is built from it: the TSN card's
    rule (miburi.gesture.tsn.modeldir.card_problem), so a hand-edited card is a line naming its
    field, not a traceback, an OpenCV assertion or gigabytes allocated for a flow size."""
    from miburi.gesture.tsn.modeldir import classes_problem, whole

    if said := classes_problem(card["classes"]):
        return said
    size = card["flow_size"]
    if not (isinstance(size, list) and len(size) == 2 and all(whole(v, 8, 4096) for v in size)):
        return f"flow_size must be [W, H] of 8..4096 px, got {size!r}"
    for key, high in (("length", 64), ("snippets", 1000)):
        if not whole(card[key], 1, high):
            return f"{key} must be a whole number in 1..{high}, got {card[key]!r}"
    flow = card.get("flow")
    if flow is not None and not isinstance(flow, dict):
        return f"flow must be an object (method, weights) or null, got {flow!r}"
    for key in ("method", "weights"):
        if (flow or {}).get(key) is not None and not isinstance(flow[key], str):
            return f"flow.{key} must be a name, got {flow[key]!r}"
    return None


def read_window_card(path: Path) -> dict:
    """DIR/recognizer.json, checked whole (`window_card_problem`) before the graph is opened."""
    p = path / WINDOW_CARD
    try:
        card = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise MiburiError(f"{p}: not a window-recogniser card ({exc})") from None
    if not isinstance(card, dict):
        raise MiburiError(f"{p}: not a window-recogniser card (a JSON object)")
    if card.get("format") == PICKLED[0] or (path / PICKLED[1]).exists():
        raise MiburiError(f"{path}: a torch.export window model ({PICKLED[1]}), which unpickles when loaded and so "
                          f"could run code from the folder; not loaded. Export it again (save_window_model writes ONNX)")
    if card.get("format") != WINDOW_FORMAT:
        raise MiburiError(f"{p}: format {card.get('format')!r}, expected {WINDOW_FORMAT!r}")
    from miburi.gesture.tsn.modeldir import checked

    return checked(p, card, ("classes", "flow_size", "length", "snippets"), window_card_problem)


def _window_flow(path: Path, card: dict) -> torch.nn.Module | None:
    """The card's flow method, with weights from the folder itself (never a file elsewhere on the
    disk: the rule of a TSN folder, miburi.gesture.tsn.modeldir.load_flow)."""
    from miburi.flow.methods import load_method

    flow = card.get("flow") or {}
    if not flow.get("method"):
        return None
    from miburi.gesture.tsn.modeldir import own_file

    weights = own_file(path, flow["weights"], path / WINDOW_CARD) if flow.get("weights") else None
    try:
        return load_method(flow["method"], weights=str(weights) if weights else None)
    except MiburiError as exc:
        raise MiburiError(f"{path / WINDOW_CARD}: flow: {exc}") from None


def _load_window(path: Path) -> SnippetRecognizer:
    card = read_window_card(path)
    score = _onnx_scorer(path / WINDOW_MODEL, card, path / WINDOW_CARD)
    w, h = card["flow_size"]
    return SnippetRecognizer(score, card["classes"], flow_size=(w, h), length=card["length"],
                             snippets=card["snippets"], flow=_window_flow(path, card))


def check_model_dir(path: str | Path) -> Path:
    """`path` if it holds a card `load_recognizer` reads, else the error it would give."""
    path = Path(path)
    if not ((path / WINDOW_CARD).is_file() or (path / "card.json").is_file()):
        raise MiburiError(f"{path}: not a gesture model folder (no card.json or {WINDOW_CARD})")
    return path


def load_recognizer(path: str | Path, **tsn_kw) -> SnippetRecognizer:
    """A TSN model folder (card.json) or an exported window model (recognizer.json)."""
    path = check_model_dir(path)
    if (path / WINDOW_CARD).is_file():
        return _load_window(path)
    from miburi.gesture.tsn.opening import open_recognizer

    return SnippetRecognizer.from_tsn(open_recognizer(path, **tsn_kw))
