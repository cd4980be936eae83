"""Is a window like anything the model was trained on? Open-set rejection for a closed classifier.

A softmax over the known classes must name one of them, and on motion unlike any training clip
(real people walking, signing, talking on a phone) it often does so at p 0.9-1.0. The TSN's own
features tell those windows apart: class-conditional Gaussians with one shared covariance
(Lee et al., NeurIPS 2018, "a simple unified framework for detecting out-of-distribution
samples") fitted on the training clips' snippet-averaged features; a window's familiarity is its
squared Mahalanobis distance to the nearest class mean. The threshold comes from people the
model never trained on (a validation set), times a margin: a window further than that is
unfamiliar and names no gesture.

Stored beside the model: DIR/familiar.safetensors (means, precision) and the card's
"familiarity" entry (threshold, how it was chosen).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from miburi.errors import MiburiError

FILE = "familiar.safetensors"
SHRINK = 0.01  # of the covariance towards its mean variance: 256 features from a few hundred clips


class Familiarity:
    def __init__(self, means: np.ndarray, precision: np.ndarray, *, threshold: float | None = None) -> None:
        means, precision = np.asarray(means, np.float64), np.asarray(precision, np.float64)
        if means.ndim != 2 or precision.shape != (means.shape[1], means.shape[1]):
            raise MiburiError(f"familiarity: means {means.shape} and precision {precision.shape} do not fit")
        self.means, self.precision, self.threshold = means, precision, threshold

    @classmethod
    def fit(cls, features: np.ndarray, labels: np.ndarray, *, shrink: float = SHRINK) -> "Familiarity":
        """Class means and the shared, shrunk covariance's inverse from (N, D) features."""
        f, y = np.asarray(features, np.float64), np.asarray(labels)
        classes = np.unique(y)
        if f.ndim != 2 or len(f) != len(y) or len(classes) < 2:
            raise MiburiError(f"familiarity needs (N, D) features of >= 2 classes, got {f.shape} of {len(classes)}")
        means = np.stack([f[y == c].mean(0) for c in classes])
        centred = f - means[np.searchsorted(classes, y)]
        cov = centred.T @ centred / len(f)
        d = cov.shape[0]
        cov = (1 - shrink) * cov + shrink * np.trace(cov) / d * np.eye(d)
        return cls(means, np.linalg.inv(cov))

    def distance(self, features: np.ndarray) -> np.ndarray | float:
        """Squared Mahalanobis distance of (D,) or (N, D) features to the nearest class mean."""
        f = np.asarray(features, np.float64)
        one = f.ndim == 1
        diff = np.atleast_2d(f)[:, None, :] - self.means[None]  # (N, C, D)
        d = np.einsum("ncd,de,nce->nc", diff, self.precision, diff).min(axis=1)
        return float(d[0]) if one else d

    def beyond(self, distance: float) -> bool:
        """Is a window this far unfamiliar? Never without a threshold (fitted, not calibrated)."""
        return self.threshold is not None and distance > self.threshold

    def familiar(self, features: np.ndarray) -> bool:
        return not self.beyond(self.distance(features))

    def save(self, folder: str | Path) -> Path:
        from safetensors.torch import save_file

        from miburi.utils.atomic import atomic_path

        path = Path(folder) / FILE
        with atomic_path(path) as tmp:
            save_file({"means": torch.from_numpy(self.means.astype(np.float32)),
                       "precision": torch.from_numpy(self.precision.astype(np.float32))}, str(tmp))
        return path

    @classmethod
    def load(cls, folder: str | Path, card: dict) -> "Familiarity | None":
        """The folder's familiarity, or None for a model without one."""
        entry = card.get("familiarity")
        if not entry:
            return None
        from miburi.flow.weights import load_state

        path = Path(folder) / FILE
        try:
            state, threshold = load_state(path), float(entry["threshold"])
        except (KeyError, TypeError, ValueError) as exc:
            raise MiburiError(f"{Path(folder) / 'card.json'}: bad familiarity entry ({exc})") from None
        if set(state) != {"means", "precision"}:
            raise MiburiError(f"{path}: not a familiarity file (keys {sorted(state)})")
        return cls(state["means"].double().numpy(), state["precision"].double().numpy(), threshold=threshold)


def unfamiliar_probs(classes: list[str] | tuple[str, ...]) -> np.ndarray:
    """What an unfamiliar window says: `none` where the model has it, else nothing above chance."""
    c = list(classes)
    if "none" in c:
        out = np.zeros(len(c), np.float32)
        out[c.index("none")] = 1.0
        return out
    return np.full(len(c), 1.0 / len(c), np.float32)
