"""A generated set's sampled frame pairs, decoded once, for training's random access.

Training draws pairs in random order and every draw would decode its whole clip: several times
the network's own training step (`bench/pair_cache.py` measures both paths). The pairs' frames are
decoded clip by clip into one uint8 array (.npy, memory-mapped), keyed on the videos and the pairs
it holds, so a changed set is rebuilt rather than read stale. The exact flow is not kept: it is
computed from the ground truth's affines in a few ms, exactly as without the cache.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
from tqdm import tqdm

from miburi.errors import DataError, MiburiError
from miburi.utils.atomic import atomic_path, atomic_write_text

from .video import read_video


class _MixedSizes(Exception):
    """Clips of different frame sizes: no one array holds them (the cache is skipped)."""


def cache_key(videos: list[Path], samples: list[tuple[int, int]]) -> str:
    h = hashlib.sha1()
    for p in videos:
        st = Path(p).stat()
        h.update(f"{Path(p).name}:{st.st_size}:{st.st_mtime_ns}\n".encode())
    h.update(repr(samples).encode())
    return h.hexdigest()


def is_current(path: Path, key: str) -> bool:
    """Whether the cache at `path` holds `key`'s pairs (its .json is written after the array)."""
    try:
        return path.is_file() and json.loads(path.with_suffix(".json").read_text()).get("key") == key
    except (OSError, ValueError):
        return False


def build_pairs(path: Path, videos: list[Path], samples: list[tuple[int, int]], *, progress: bool = True) -> Path | None:
    """Write the (N, 2, H, W, 3) frames of `samples` ((clip index, first frame) each) to `path`;
    None (and a note) when it cannot: clips of mixed sizes, or a folder it may not write."""
    key = cache_key(videos, samples)
    if is_current(path, key):
        return path
    by_clip: dict[int, list[tuple[int, int]]] = {}
    for i, (k, t) in enumerate(samples):
        by_clip.setdefault(k, []).append((i, t))
    try:
        with atomic_path(path) as tmp:
            out = None
            for k in tqdm(sorted(by_clip), desc=f"pair cache {path.name}", unit="clip", disable=not progress, leave=False):
                frames = read_video(videos[k])
                if out is None:
                    out = np.lib.format.open_memmap(tmp, mode="w+", dtype=np.uint8, shape=(len(samples), 2, *frames.shape[1:]))
                if frames.shape[1:] != out.shape[2:]:
                    raise _MixedSizes(f"{videos[k]}: frames of {frames.shape[2]}x{frames.shape[1]}, others "
                                      f"{out.shape[3]}x{out.shape[2]}")
                for i, t in by_clip[k]:
                    if t + 1 >= len(frames):
                        raise DataError(f"{videos[k]}: {len(frames)} frames decoded, the ground truth has more")
                    out[i] = frames[t: t + 2]
            out.flush()
            del out
        atomic_write_text(path.with_suffix(".json"), json.dumps({"key": key, "pairs": len(samples)}) + "\n")
    except _MixedSizes as exc:
        print(f"note: no pair cache ({exc}); pairs are decoded per draw", flush=True)
        return None
    except DataError:
        raise
    except (OSError, MiburiError) as exc:
        print(f"note: no pair cache at {path} ({exc}); pairs are decoded per draw", flush=True)
        return None
    return path
