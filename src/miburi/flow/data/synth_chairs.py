"""Write a synthetic FlyingChairs data set: resumable, parallel, and byte-for-byte reproducible.

The output uses the published layout (``data/00001_img1.ppm``, ``_img2.ppm``, ``_flow.flo`` and
``FlyingChairs_train_val.txt``) so ``chairs:DIR`` reads generated and real data alike. Pair i
is drawn from a generator seeded by (seed, i) alone, so the bytes do not depend on the worker
count or on which pairs a resumed run had already written.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import struct
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from miburi.errors import MiburiError
from miburi.flow.data.synth_render import RenderedPair, pair_rng, render_pair
from miburi.flow.io import FLO_MAGIC, write_flo, write_image
from miburi.utils.atomic import atomic_write_text
from miburi.utils.cores import usable_cores

__all__ = ["generate_chairs", "pair_paths", "pair_done", "split_labels", "render_pair",
           "pair_rng", "RenderedPair", "CHAIRS_TEST_FRACTION", "SPLIT_FILE"]

CHAIRS_TEST_FRACTION = 640 / 22872  # the real set's share of test pairs
SPLIT_FILE = "FlyingChairs_train_val.txt"  # the name chairs.py reads
MANIFEST = "miburi_chairs.json"  # the options a set was drawn with, checked on resume
IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".ppm", ".bmp", ".webp", ".tif", ".tiff")


def pair_paths(out: str | os.PathLike, index: int) -> tuple[Path, Path, Path]:
    """(img1, img2, flo) paths of 0-based pair `index`; names are 1-based like the real set."""
    stem = Path(out) / "data" / f"{index + 1:05d}"
    return (stem.with_name(stem.name + "_img1.ppm"), stem.with_name(stem.name + "_img2.ppm"),
            stem.with_name(stem.name + "_flow.flo"))


def pair_done(out: str | os.PathLike, index: int, *, width: int, height: int) -> bool:
    """A pair counts as written only if its .flo (written last) is complete and the frames exist."""
    img1, img2, flo = pair_paths(out, index)
    try:
        if flo.stat().st_size != 12 + 8 * width * height:
            return False
        with open(flo, "rb") as fh:
            magic, w, h = struct.unpack("<fii", fh.read(12))
        if magic != np.float32(FLO_MAGIC) or (w, h) != (width, height):
            return False
        return all(p.stat().st_size > 3 * width * height for p in (img1, img2))
    except OSError:
        return False


def split_labels(n: int, *, test_fraction: float, seed: int) -> list[int]:
    """One label per pair, 1 = train, 2 = test, drawn from the seed only (reproducible)."""
    n_test = int(round(test_fraction * n))
    if test_fraction > 0 and n_test == 0 and n > 1:
        n_test = 1  # a tiny set still gets something to evaluate on
    labels = np.ones(n, np.int64)
    labels[np.random.default_rng([int(seed), n, 0x5D17]).permutation(n)[:n_test]] = 2
    return labels.tolist()


@dataclass(frozen=True)
class _Job:
    out: Path
    seed: int
    width: int
    height: int
    photometric: bool
    images: tuple[str, ...]


def _write_pair(job: _Job, index: int) -> int:
    pair = render_pair(pair_rng(job.seed, index), width=job.width, height=job.height,
                       photometric=job.photometric, images=job.images)
    img1, img2, flo = pair_paths(job.out, index)
    write_image(img1, pair.img1)  # each write is atomic (temp name, then rename) ...
    write_image(img2, pair.img2)
    write_flo(flo, pair.flow)  # ... and the .flo goes last: it marks the pair complete
    return index


def _init_worker() -> None:
    import cv2

    cv2.setNumThreads(1)  # one process per core; OpenCV's own threads would oversubscribe


def list_images(folder: str | os.PathLike) -> tuple[str, ...]:
    """Image files under `folder` (recursive, sorted so a seed picks the same crops)."""
    root = Path(folder)
    if not root.is_dir():
        raise MiburiError(f"{root}: --images must be a folder of images")
    files = sorted(str(p) for p in root.rglob("*") if p.suffix.lower() in IMAGE_EXTS)
    if not files:
        raise MiburiError(f"{root}: no images ({', '.join(IMAGE_EXTS)}) found for --images")
    return tuple(files)


def _clean_stale_temps(data_dir: Path) -> None:
    """Remove temp files a killed run left behind (atomic writes name them '.<name>.tmp*')."""
    if data_dir.is_dir():
        for p in data_dir.glob(".*.tmp*"):
            p.unlink(missing_ok=True)


def _digest(images: Sequence[str]) -> str:
    """Which photos, by file name: the folder may be named differently on a resumed run."""
    return hashlib.sha1("\n".join(Path(p).name for p in images).encode()).hexdigest()


def _check_manifest(out: Path, job: _Job) -> None:
    """Refuse to resume with other options: the set would silently mix two distributions."""
    want = {"generator": "miburi chairs", "seed": job.seed, "width": job.width,
            "height": job.height, "photometric": job.photometric,
            "images": _digest(job.images) if job.images else None}
    path = out / MANIFEST
    if path.exists():
        try:
            have = json.loads(path.read_text())
        except (OSError, ValueError):
            have = None
        if have != want:
            diff = ", ".join(f"{k} {have.get(k)!r} (now {v!r})" for k, v in want.items()
                             if have.get(k) != v) if isinstance(have, dict) else "unreadable"
            raise MiburiError(f"{path}: {out} was generated with other options: {diff}; "
                              f"rerun with the same options or use a new --out")
    else:
        atomic_write_text(path, json.dumps(want, indent=1) + "\n")


def generate_chairs(out: str | os.PathLike, *, pairs: int, width: int = 512, height: int = 384,
                    seed: int = 0, workers: int | None = None, images: Sequence[str] = (),
                    test_fraction: float = CHAIRS_TEST_FRACTION, photometric: bool = False,
                    progress: bool = True) -> dict:
    """Write `pairs` pairs into `out`, skipping complete ones; returns counts and the rate."""
    if pairs < 1:
        raise MiburiError(f"--pairs must be at least 1, got {pairs}")
    if width < 16 or height < 16:
        raise MiburiError(f"--size must be at least 16x16, got {width}x{height}")
    if not 0.0 <= test_fraction <= 1.0:
        raise MiburiError(f"--test-fraction must be in [0, 1], got {test_fraction}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise MiburiError(f"{out}: --out exists and is not a folder")
    job = _Job(out, int(seed), int(width), int(height), bool(photometric), tuple(map(str, images)))
    (out / "data").mkdir(parents=True, exist_ok=True)
    _check_manifest(out, job)
    _clean_stale_temps(out / "data")
    todo = [i for i in range(pairs) if not pair_done(out, i, width=width, height=height)]
    cores = usable_cores()
    workers = max(1, min(workers or cores, len(todo) or 1))
    start = time.perf_counter()
    bar = partial(tqdm, total=len(todo), unit="pair", disable=not progress or not todo,
                  desc=f"chairs {width}x{height}", dynamic_ncols=True)
    if workers == 1:
        for _ in bar(map(partial(_write_pair, job), todo)):
            pass
    else:  # spawn, not fork: a parent that already ran threaded OpenCV/torch code can
        # deadlock a forked child; spawned workers import only numpy/cv2 (no torch)
        with mp.get_context("spawn").Pool(workers, initializer=_init_worker) as pool:
            for _ in bar(pool.imap_unordered(partial(_write_pair, job), todo, chunksize=2)):
                pass
    seconds = time.perf_counter() - start
    labels = split_labels(pairs, test_fraction=test_fraction, seed=seed)
    atomic_write_text(out / SPLIT_FILE, "".join(f"{v}\n" for v in labels))
    return {"generated": len(todo), "skipped": pairs - len(todo), "seconds": seconds,
            "pairs_per_s": len(todo) / seconds if todo and seconds > 0 else 0.0,
            "test": labels.count(2), "train": labels.count(1), "workers": workers}
