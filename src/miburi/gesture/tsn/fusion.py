"""Late fusion of several TSN models: TSN's own way of combining streams (a weighted average of
the class scores), here over models that read the same flow, e.g. two consensus types or two
training sets. Independent errors average out; the flow, the costly part, is computed once.

A fusion folder holds its members, each a complete TSN folder::

    DIR/card.json        {"format": "miburi-fusion/1", "members": ["members/0", ...], "weights": [...]}
    DIR/members/0/ ...   a `miburi gesture train` folder, copied

`opening.open_recognizer` opens either kind, so eval, live spotting and `gesture familiar` take both.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import torch

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_write_text

from .familiar import Familiarity
from .flowstack import SnippetFields
from .modeldir import CARD, read_card
from .recognizer import ClipScorer, Recognizer

FORMAT = "miburi-fusion/1"


def is_fusion(path: str | Path) -> bool:
    card = Path(path) / CARD
    try:
        return card.is_file() and json.loads(card.read_text()).get("format") == FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def _flow_key(card: dict) -> dict:
    f = card["flow"]
    return {"method": f.get("method"), "size": list(f.get("size") or []), "pool": int(f.get("pool") or 1)}


def fusion_weights(weights: list[float] | None, count: int, *, what: str = "member") -> list[float]:
    """One positive weight per fused part (equal when None); at least two parts."""
    if count < 2:
        raise MiburiError(f"a fusion needs at least 2 {what}s, got {count}")
    weights = [1.0] * count if weights is None else [float(w) for w in weights]
    if len(weights) != count or any(not w > 0 for w in weights):
        raise MiburiError(f"--weights: one positive weight per {what} ({count}), got {weights}")
    return weights


def save_fusion(out: str | Path, members: list[str | Path], weights: list[float] | None = None, *,
                snippets: int | None = None) -> dict:
    """Copy the member folders into OUT/members/ and write the fusion card (last). Members must
    read the same snippets of the same flow: one flow computation feeds them all. `snippets`:
    the fusion's snippets per clip at test (default: the members')."""
    weights = fusion_weights(weights, len(members))
    if snippets is not None and not 1 <= int(snippets) <= 1000:
        raise MiburiError(f"--snippets must be in 1..1000, got {snippets}")
    cards = [read_card(m) for m in members]
    for m, c in zip(members[1:], cards[1:]):
        for key, want, have in (("classes", cards[0]["classes"], c["classes"]), ("length", cards[0]["length"], c["length"]),
                                ("flow", _flow_key(cards[0]), _flow_key(c))):
            if want != have:
                raise MiburiError(f"{m}: {key} {have} differs from {members[0]}'s {want}; fused members read one flow")
    out = Path(out)
    if (out / CARD).exists():
        raise MiburiError(f"{out}: already a model folder; choose another --out")
    names = []
    for i, m in enumerate(members):
        dst = out / "members" / str(i)
        if dst.exists():
            shutil.rmtree(dst)  # a half-copied member of an earlier, interrupted run
        shutil.copytree(m, dst, ignore=shutil.ignore_patterns("train", "eval"))  # the model, not its training state
        names.append(f"members/{i}")
    card = {"format": FORMAT, "members": names, "weights": weights, "classes": cards[0]["classes"],
            "sources": [str(m) for m in members]}
    if snippets is not None:
        card["test_snippets"] = int(snippets)
    atomic_write_text(out / CARD, json.dumps(card, indent=2) + "\n")
    return card


class FusedRecognizer(ClipScorer):
    """The `Recognizer` interface over several members: per-snippet scores averaged with the
    weights, then TSN's consensus and softmax; features concatenated (familiarity reads them)."""

    def __init__(self, members: list, weights: list[float], card: dict, *, familiarity: Familiarity | None = None):
        self.members, self.weights = members, np.asarray(weights, np.float64) / float(np.sum(weights))
        first = members[0]
        self.card = {**first.card, **card}  # backbone, input size, flow: the members'; members, weights: its own
        self.classes, self.flow, self.flow_size = first.classes, first.flow, first.flow_size
        self.length, self.snippets, self.crops = first.length, first.snippets, first.crops
        self.in_channels, self.rgb, self.input_size = first.in_channels, first.rgb, first.input_size
        self.bf16, self.device = first.bf16, first.device
        self.familiarity = familiarity
        self.last_timing: dict[str, float] = {}
        self.last_distance: float | None = None
        self.last_feature: np.ndarray | None = None

    @classmethod
    def from_dir(cls, path: str | Path, *, with_flow: bool = True, **kw) -> "FusedRecognizer":
        d = Path(path)
        try:
            card = json.loads((d / CARD).read_text())
            names, weights = list(card["members"]), [float(w) for w in card["weights"]]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise MiburiError(f"{d / CARD}: not a fusion card ({exc})") from None
        for n in names:
            if not (d / n).resolve().is_relative_to(d.resolve()):
                raise MiburiError(f"{d / CARD}: member {n!r} points outside the folder")
        if len(names) != len(weights) or len(names) < 2:
            raise MiburiError(f"{d / CARD}: {len(names)} members, {len(weights)} weights")
        own = card.get("test_snippets")
        if own is not None:
            if isinstance(own, bool) or not isinstance(own, int) or not 1 <= own <= 1000:
                raise MiburiError(f"{d / CARD}: test_snippets must be a whole number in 1..1000, got {own!r}")
            if kw.get("snippets") is None:
                kw = {**kw, "snippets": own}
        members = [Recognizer.from_dir(d / n, with_flow=with_flow and i == 0, **kw) for i, n in enumerate(names)]
        for n, m in zip(names, members):
            if m.classes != members[0].classes or m.length != members[0].length:
                raise MiburiError(f"{d / n}: classes or snippet length differ from {d / names[0]}'s")
            m.familiarity = None  # the fusion has its own, over all members' features
        return cls(members, weights, card, familiarity=Familiarity.load(d, card))

    @property
    def input_key(self) -> tuple[int, int] | None:
        """The members' shared input size and crops, or None where they differ."""
        keys = {m.input_key for m in self.members}
        return keys.pop() if len(keys) == 1 else None

    def test_input(self, stacks: torch.Tensor) -> torch.Tensor:
        if self.input_key is None:
            raise MiburiError("the fused members crop differently: no one test input; use window_scores")
        return self.members[0].test_input(stacks)

    def window_scores(self, stacks: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
        inputs: dict[tuple, torch.Tensor] = {}  # members of one input size and crops see the same crops
        for m in self.members:
            if m.input_key not in inputs:
                inputs[m.input_key] = m.test_input(stacks)
        return self._fuse([m.crop_scores(inputs[m.input_key]) for m in self.members])

    def crop_scores(self, x: torch.Tensor) -> tuple[torch.Tensor, np.ndarray]:
        return self._fuse([m.crop_scores(x) for m in self.members])

    def _fuse(self, parts: list[tuple[torch.Tensor, np.ndarray]]) -> tuple[torch.Tensor, np.ndarray]:
        scores = sum(float(w) * s for w, (s, _) in zip(self.weights, parts))
        return scores, np.concatenate([f for _, f in parts])

    def flow_columns(self) -> tuple[int, int] | None:
        """The columns any member's test crop reads (None: some member reads the whole frame)."""
        spans = [m.flow_columns() for m in self.members]
        return None if None in spans else (min(c0 for c0, _ in spans), max(c1 for _, c1 in spans))

    def frame_stacks(self, frames: np.ndarray) -> tuple[SnippetFields, dict[str, float]]:
        # the flow, once, by the first member, where any member reads
        return self.members[0].frame_stacks(frames, columns=self.flow_columns())
