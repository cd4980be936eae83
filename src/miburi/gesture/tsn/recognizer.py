"""Video in, gesture out: the one object the live pipeline and `miburi gesture eval` use.

`predict` times everything after decoding (resize to the flow size, flow of the fields the
snippets need, crops, TSN, consensus), because that is the paper's recognition runtime and what
a robot waits for between the end of a gesture and its command.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from miburi.errors import DataError, MiburiError

from .familiar import Familiarity
from .flowstack import SnippetFields, eval_stacks
from .model import TSN
from .modeldir import load_flow, load_tsn, read_card
from .rgb import RGB
from .sampling import TEST_SNIPPETS
from .transforms import crop_columns, test_transform

FLOW_MARGIN = 16  # px of the flow grid computed beyond what the test crop reads (DIS's patches see past it)
OWN = "own"  # frame_stacks(columns=OWN): the columns this recognizer's own test crop reads


def _bf16(precision: str, device: torch.device) -> bool:
    from miburi.flow.precision import resolve_precision

    accel = "gpu" if device.type == "cuda" else "cpu"
    return resolve_precision(precision, accelerator=accel).startswith("bf16")


class ClipScorer:
    """What a recogniser does with a clip, given `frame_stacks` (frames -> flow stacks) and
    `window_scores` (stacks -> per-snippet logits, window feature): a TSN or a fusion of TSNs."""

    classes: list[str]
    length: int
    device: torch.device
    familiarity: Familiarity | None
    last_timing: dict[str, float]
    last_distance: float | None
    last_feature: np.ndarray | None

    def predict(self, frames: np.ndarray) -> tuple[np.ndarray, float]:
        """uint8 (T,H,W,3) RGB frames -> (class probabilities (C,), seconds taken)."""
        stacks, timing = self.frame_stacks(frames)
        t0 = time.perf_counter()
        with torch.inference_mode():
            probs = self._classify(stacks)
        tsn = time.perf_counter() - t0
        self.last_timing = {**timing, "tsn": tsn, "total": timing["resize"] + timing["flow"] + tsn}
        return probs, self.last_timing["total"]

    def predict_stacks(self, stacks: torch.Tensor | np.ndarray) -> tuple[np.ndarray, float]:
        """(N, 2L, H, W) flow stacks in px of the card's flow grid -> (probabilities, seconds)."""
        x = torch.as_tensor(np.asarray(stacks, np.float32)).to(self.device)
        if x.ndim != 4 or x.shape[1] != self.in_channels:
            raise DataError(f"flow stacks must be (N, {self.in_channels}, H, W), got {tuple(x.shape)}")
        t0 = time.perf_counter()
        with torch.inference_mode():
            probs = self._classify(x)
        sec = time.perf_counter() - t0
        self.last_timing = {"resize": 0.0, "flow": 0.0, "tsn": sec, "total": sec}
        return probs, sec

    def _classify(self, stacks: torch.Tensor) -> np.ndarray:
        logits, self.last_feature = self.window_scores(stacks)
        probs = torch.softmax(logits.float().mean(dim=0), dim=-1).cpu().numpy().astype(np.float32)
        self.last_distance = None if self.familiarity is None else self.familiarity.distance(self.last_feature)
        return probs

    def label(self, probs: np.ndarray) -> str:
        return self.classes[int(np.argmax(probs))]


class Recognizer(ClipScorer):
    def __init__(self, tsn: TSN, flow: torch.nn.Module | None, card: dict, *, crops: int = 1, snippets: int | None = None,
                 device: str | torch.device = "cpu", precision: str = "auto", batch: int = 16,
                 familiarity: Familiarity | None = None, flow_margin: int | None = FLOW_MARGIN) -> None:
        if crops not in (1, 10):
            raise MiburiError(f"crops must be 1 or 10, got {crops}")
        self.card, self.crops = card, int(crops)
        self.snippets = int(snippets or card.get("test_snippets", TEST_SNIPPETS))
        if self.snippets < 1:
            raise MiburiError(f"snippets must be >= 1, got {self.snippets}")
        self.device = torch.device(device)
        self.tsn = tsn.to(self.device).eval()
        self.flow = flow.to(self.device).eval() if flow is not None else None
        if self.device.type == "cpu":  # oneDNN's convolutions in NHWC: half the TSN's time here
            self.tsn = self.tsn.to(memory_format=torch.channels_last)
        self.classes: list[str] = list(card["classes"])
        self.flow_size = tuple(int(v) for v in card["flow"]["size"])  # (W, H)
        self.pool = int(card["flow"].get("pool") or 1)  # the TSN reads the field pooled by this
        self.input_size, self.length = int(card["input_size"]), int(card["length"])
        self.rgb = card["flow"]["method"] == RGB  # TSN's RGB stream: frames, not flow (rgb.py)
        self.in_channels = self.tsn.in_channels
        self.bf16, self.batch = _bf16(precision, self.device), int(batch)
        self.last_timing: dict[str, float] = {}
        self.familiarity = familiarity  # how like the training clips a clip is (familiar.py); None: not fitted
        self.last_distance: float | None = None
        self.last_feature: np.ndarray | None = None  # the last clip's mean backbone feature
        if flow_margin is not None and not 0 <= int(flow_margin) <= 10_000:
            raise MiburiError(f"flow margin must be >= 0 px (or None: the whole frame), got {flow_margin}")
        self.flow_margin = flow_margin

    @classmethod
    def from_dir(cls, path: str | Path, *, with_flow: bool = True, **kw) -> "Recognizer":
        """One TSN model folder (`opening.open_recognizer` opens a fusion too). `with_flow=False`:
        for flow read from a cache (`predict_stacks`)."""
        card = read_card(path)
        return cls(load_tsn(path, card), load_flow(path, card) if with_flow else None, card,
                   familiarity=Familiarity.load(path, card), **kw)

    def _autocast(self):
        if not self.bf16:
            return contextlib.nullcontext()
        return torch.autocast(self.device.type, dtype=torch.bfloat16)

    def _resize(self, frames: np.ndarray) -> np.ndarray:
        from miburi.gesture.data.video import resize_frame

        if frames.shape[1:3] == (self.flow_size[1], self.flow_size[0]):
            return frames
        return np.stack([resize_frame(f, self.flow_size) for f in frames])

    def flow_columns(self) -> tuple[int, int] | None:
        """Columns [c0, c1) of the flow grid (card's flow size, px) that the centre test crop reads,
        `flow_margin` px wider on each side; None: the whole frame (10 crops, RGB, no margin set)."""
        if self.crops != 1 or self.rgb or self.flow_margin is None:
            return None
        pool = self.pool
        w, h = self.flow_size
        c0, c1 = crop_columns(w // pool, h // pool, self.input_size, margin=-(-int(self.flow_margin) // pool))
        return None if c1 - c0 >= w // pool else (c0 * pool, c1 * pool)

    def frame_stacks(self, frames: np.ndarray, *, columns: tuple[int, int] | None | str = OWN
                     ) -> tuple[SnippetFields, dict[str, float]]:
        """The clip's snippets `predict` classifies (as their distinct fields: `.stacks()` gives
        the (snippets, 2L, h, w) stacks), and the resize/flow seconds. Flow is computed only on
        `columns` (default `flow_columns()`; None: the whole frame; the rest NaN: never read)."""
        frames = np.asarray(frames)
        if frames.dtype != np.uint8 or frames.ndim != 4 or frames.shape[-1] != 3:
            raise DataError(f"frames must be uint8 (T,H,W,3) RGB, got {frames.dtype} {tuple(frames.shape)}")
        if self.flow is None:
            raise MiburiError("this recognizer was loaded without its flow method: give it flow stacks "
                              "(predict_stacks), not frames")
        t0 = time.perf_counter()
        small = self._resize(frames)
        columns = self.flow_columns() if columns == OWN else columns
        if columns is not None:
            small = small[:, :, columns[0]:columns[1]]
        t1 = time.perf_counter()
        with torch.inference_mode(), self._autocast():
            clip = eval_stacks(self.flow, small, snippets=self.snippets, length=self.length,
                               batch=self.batch, device=self.device, as_fields=True)
            if columns is not None:  # back on the full grid, NaN where not computed
                pad = (columns[0] // self.pool, (self.flow_size[0] - columns[1]) // self.pool)
                clip = SnippetFields(F.pad(clip.fields, pad, value=float("nan")), clip.index)
        return clip, {"resize": t1 - t0, "flow": time.perf_counter() - t1}

    @torch.no_grad()
    def window_scores(self, stacks: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
        """(N, 2L, H, W) stacks -> per-snippet logits (N, C), averaged over crops, and the
        window's mean backbone feature (D,): the classifier's input and what familiarity reads."""
        return self.crop_scores(self.test_input(stacks))

    def test_input(self, stacks: torch.Tensor | SnippetFields) -> torch.Tensor:
        """(crops, N, 2L, S, S): camera motion removed, rescaled, cropped; a fusion whose members
        share `input_key` computes it once (it is ~a third of a window's time on the CPU), and
        SnippetFields are transformed once per field, then stacked (the same numbers)."""
        if isinstance(stacks, SnippetFields):
            return stacks.gather(test_transform(stacks.fields, self.input_size, crops=self.crops, rgb=self.rgb))
        return test_transform(stacks, self.input_size, crops=self.crops, rgb=self.rgb)

    @property
    def input_key(self) -> tuple[int, int, bool]:
        return self.input_size, self.crops, self.rgb

    @torch.no_grad()
    def crop_scores(self, x: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
        with self._autocast():
            feats, scores = self.tsn.snippet_features_and_scores(x)  # each crop's N snippets in order
        return scores.float().mean(dim=0), feats.float().mean(dim=(0, 1)).cpu().numpy()

