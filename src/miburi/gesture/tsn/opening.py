"""Open any recognizer model folder: one TSN (recognizer.py) or a fusion of several (fusion.py).
The choice lives here, above both, so neither imports the other back."""

from __future__ import annotations

from pathlib import Path

from .fusion import FusedRecognizer, is_fusion
from .recognizer import ClipScorer, Recognizer


def open_recognizer(path: str | Path, *, with_flow: bool = True, **kw) -> ClipScorer:
    """`with_flow=False`: for flow read from a cache (`predict_stacks`), e.g. a model trained on
    exact flow, which no method computes from frames."""
    if is_fusion(path):
        return FusedRecognizer.from_dir(path, with_flow=with_flow, **kw)
    return Recognizer.from_dir(path, with_flow=with_flow, **kw)
