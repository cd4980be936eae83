"""TSN's segment sampling, in flow-field indices (field i is the flow from frame i to i+1).

Training draws one snippet at a random offset inside each of K equal segments (sparse, but the
whole clip is seen across epochs); testing takes N evenly spaced snippets (TSN: 25). A clip too
short for K snippets of L fields is sampled with repetition: indices are clamped to the last
field, as TSN's loader does, so a 3-frame recording still yields an input and never an
IndexError.
"""

from __future__ import annotations

import numpy as np

from miburi.errors import DataError

LENGTH = 5
TEST_SNIPPETS = 25


def _check(num_fields: int, count: int) -> None:
    if num_fields < 1:
        raise DataError(f"a clip with {num_fields} flow fields cannot be sampled (needs >= 2 frames)")
    if count < 1:
        raise DataError(f"need at least one segment, got {count}")


def train_offsets(num_fields: int, segments: int, *, length: int = LENGTH,
                  rng: np.random.Generator | None = None) -> np.ndarray:
    """One random snippet start per segment (K,), sorted, each in [0, num_fields)."""
    _check(num_fields, segments)
    rng = rng if rng is not None else np.random.default_rng()
    span = max(num_fields - length + 1, 1)  # starts whose snippet fits in the clip
    avg = span // segments
    if avg > 0:
        return np.arange(segments) * avg + rng.integers(0, avg, size=segments)
    return np.sort(rng.integers(0, span, size=segments))


def eval_offsets(num_fields: int, snippets: int = TEST_SNIPPETS, *, length: int = LENGTH) -> np.ndarray:
    """N evenly spaced snippet starts (centres of N equal segments), as TSN tests."""
    _check(num_fields, snippets)
    span = max(num_fields - length + 1, 1)
    tick = span / float(snippets)
    return np.array([int(tick / 2.0 + tick * i) for i in range(snippets)], dtype=np.int64)


def snippet_fields(offsets: np.ndarray, num_fields: int, *, length: int = LENGTH) -> np.ndarray:
    """(N, length) field indices of each snippet, clamped into the clip."""
    idx = np.asarray(offsets, np.int64)[:, None] + np.arange(length)[None, :]
    return np.clip(idx, 0, num_fields - 1)


def frame_pairs(fields: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (first, second) frame indices whose flow is each field."""
    fields = np.asarray(fields, np.int64)
    return fields, fields + 1
