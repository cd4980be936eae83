"""A trained iDT + FV + SVM classifier, saved as plain arrays (model.npz) and a card (model.json).

No pickles: the npz holds only float arrays (loaded with allow_pickle=False) and the card says
what produced them (classes, frame size, iDT parameters, descriptor kinds), so a model can be
used, inspected or rejected without running anyone's code.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from miburi.errors import DataError, MiburiError
from miburi.utils.atomic import atomic_write_bytes, atomic_write_text

from .fisher import Codebook
from .trajectories import FEATURES, IDTParams

FORMAT = "miburi-idt-fv-svm/1"
MODEL_NPZ, MODEL_JSON = "model.npz", "model.json"


@dataclass
class IDTModel:
    classes: list[str]
    kinds: tuple[str, ...]  # descriptor kinds encoded, in concatenation order
    size: tuple[int, int]  # (w, h) frames are resized to before extraction
    params: IDTParams
    codebooks: dict[str, Codebook]
    coef: np.ndarray  # (S, F) one-vs-rest hyperplanes (S = 1 for two classes, as LinearSVC)
    intercept: np.ndarray  # (S,)
    svm_labels: list[int]  # class indices the SVM was trained on (its classes_)
    meta: dict = field(default_factory=dict)  # C, gmm k, sample counts: for the record

    def encode(self, feats: dict[str, np.ndarray]) -> np.ndarray:
        """The video's concatenated, per-kind normalised Fisher vector."""
        return np.concatenate([self.codebooks[k].encode(feats[k]) for k in self.kinds])

    def scores(self, fv: np.ndarray) -> np.ndarray:
        """SVM scores, one per entry of `svm_labels`."""
        s = self.coef @ fv + self.intercept
        return np.concatenate([-s, s]) if len(self.svm_labels) == 2 and len(s) == 1 else s

    def predict(self, fv: np.ndarray) -> int:
        return int(self.svm_labels[int(np.argmax(self.scores(fv)))])

    def save(self, folder: str | os.PathLike) -> Path:
        folder = Path(folder)
        arrays: dict[str, np.ndarray] = {"svm.coef": self.coef.astype(np.float32),
                                         "svm.intercept": self.intercept.astype(np.float32)}
        for k in self.kinds:
            arrays.update(self.codebooks[k].arrays(k))
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        atomic_write_bytes(folder / MODEL_NPZ, buf.getvalue())
        card = {"format": FORMAT, "classes": self.classes, "kinds": list(self.kinds), "size": list(self.size),
                "params": self.params.to_dict(), "svm_labels": self.svm_labels, "meta": self.meta}
        atomic_write_text(folder / MODEL_JSON, json.dumps(card, indent=2) + "\n")
        return folder

    @classmethod
    def load(cls, folder: str | os.PathLike) -> "IDTModel":
        """From a model folder, or a `gesture idt --out` folder holding one in model/."""
        folder = Path(folder)
        if not (folder / MODEL_JSON).is_file() and (folder / "model" / MODEL_JSON).is_file():
            folder = folder / "model"
        card_path, npz_path = folder / MODEL_JSON, folder / MODEL_NPZ
        if not card_path.is_file() or not npz_path.is_file():
            raise MiburiError(f"{folder}: no iDT model here (expected {MODEL_JSON} and {MODEL_NPZ})")
        try:
            card = json.loads(card_path.read_text(encoding="utf-8"))
            if card.get("format") != FORMAT:
                raise DataError(f"{card_path}: not an iDT model card (format {card.get('format')!r})")
            kinds = tuple(card["kinds"])
            if not kinds or any(k not in FEATURES for k in kinds):
                raise DataError(f"{card_path}: unknown descriptor kinds {list(kinds)}")
            with np.load(npz_path, allow_pickle=False) as z:
                books = {k: Codebook.from_arrays(z, k) for k in kinds}
                coef, intercept = np.asarray(z["svm.coef"], np.float64), np.asarray(z["svm.intercept"], np.float64)
            model = cls(list(card["classes"]), kinds, tuple(card["size"]), IDTParams(**card["params"]), books,
                        coef, intercept, [int(v) for v in card["svm_labels"]], card.get("meta", {}))
        except DataError:
            raise
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise DataError(f"{folder}: unreadable iDT model ({type(exc).__name__}: {exc})") from None
        if coef.shape[1] != sum(model.codebooks[k].size for k in kinds):
            raise DataError(f"{npz_path}: SVM has {coef.shape[1]} weights per class, codebooks give "
                            f"{sum(model.codebooks[k].size for k in kinds)}")
        return model
