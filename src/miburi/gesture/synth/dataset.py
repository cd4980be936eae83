"""Writing a whole synthetic MIBURI set: plan the clips, render them in worker processes, and
keep the run resumable (each clip's video and ground truth are written atomically, then a
``.done`` marker holding its annotation row; a rerun skips clips whose marker exists)."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from miburi.errors import MiburiError
from miburi.gesture.layout import (
    GESTURES,
    NEGATIVE,
    Annotation,
    check_paper_gesture,
    video_path,
    write_annotations,
    write_tsn_lists,
)
from miburi.gesture.synth.clip import VERSION, ClipScene, ClipSpec
from miburi.gesture.synth.gestures import KINDS
from miburi.gesture.synth.gt import gt_path, save_gt
from miburi.gesture.synth.video import VideoWriter, pick_codec
from miburi.utils.atomic import atomic_path, atomic_write_text

SETTINGS = "generator.json"


@dataclass(frozen=True)
class GenOptions:
    out: str
    users: int = 15
    reps: int = 4
    size: tuple[int, int] = (640, 480)
    fps: float = 30.0
    seed: int = 0
    negatives: int = 0
    workers: int = 2
    clean: bool = False
    gestures: tuple[str, ...] = GESTURES
    first_rep: int = 1  # repetitions are numbered from here: more clips of the same people, new ids
    negative_kinds: tuple[str, ...] | None = None  # None: each `none` clip's kind drawn by chance

    def fingerprint(self) -> dict:
        """What changes a clip's content; counts may grow between runs, these may not."""
        kinds = {"negative_kinds": list(self.negative_kinds)} if self.negative_kinds else {}  # older sets have none
        return {"version": VERSION, "seed": self.seed, "size": list(self.size), "fps": self.fps,
                "clean": self.clean, "codec": pick_codec(), **kinds}


def plan(opts: GenOptions) -> list[ClipSpec]:
    """Every clip: users x reps x gestures, then `negatives` `none` clips spread over the users
    (clip i -> user i % users + 1, repetition i // users + first_rep). With `negative_kinds` the
    kinds take turns, shifted by one each round so every user performs each of them: a set drawn
    by chance can miss one (seed 0's 48 have 6 scratches and 17 walks)."""
    for g in opts.gestures:
        check_paper_gesture(g, where="--gestures")
    for k in opts.negative_kinds or ():
        if k not in KINDS:
            raise MiburiError(f"unknown kind of none clip {k!r} in --negative-kinds; expected one of {', '.join(KINDS)}")
    if opts.first_rep < 1:
        raise MiburiError(f"--first-rep must be >= 1, got {opts.first_rep}")
    common = dict(seed=opts.seed, size=opts.size, fps=opts.fps, clean=opts.clean)
    r0, kinds = opts.first_rep, opts.negative_kinds
    specs = [ClipSpec(g, u, r, **common) for g in opts.gestures
             for u in range(1, opts.users + 1) for r in range(r0, r0 + opts.reps)]
    specs += [ClipSpec(NEGATIVE, i % opts.users + 1, r0 + i // opts.users, **common,
                       negative=kinds[(i + i // opts.users) % len(kinds)] if kinds else None)
              for i in range(opts.negatives)]
    return specs


def _marker(root: Path, spec: ClipSpec) -> Path:
    return gt_path(root, spec.clip).with_suffix(".done")


def done_annotation(root: Path, spec: ClipSpec) -> Annotation | None:
    m = _marker(root, spec)
    if not (m.is_file() and video_path(root, spec.clip).is_file() and gt_path(root, spec.clip).is_file()):
        return None
    try:
        return Annotation(**json.loads(m.read_text()))
    except (ValueError, TypeError):
        return None  # a damaged marker: render the clip again


def write_clip(root: str | os.PathLike, spec: ClipSpec) -> tuple[Annotation, int]:
    """Render one clip to ROOT/videos and ROOT/gt; returns (annotation, frames rendered)."""
    root = Path(root)
    scene = ClipScene(spec)
    W, H = spec.size
    T = scene.frames_total
    labels = np.empty((T, H, W), np.uint8)
    vpath = video_path(root, spec.clip)
    with atomic_path(vpath) as tmp:
        with VideoWriter(tmp, fps=spec.fps, size=spec.size) as vw:
            for t, (img, lab) in enumerate(scene.frames()):
                vw.write(img)
                labels[t] = lab
    save_gt(gt_path(root, spec.clip), labels=labels, label_ids=scene.label_ids, affines=scene.affines,
            camera=scene.camera, person_labels=scene.person_labels(), meta=scene.meta())
    start, end = scene.interval
    ann = Annotation(path=vpath.relative_to(root).as_posix(), gesture=spec.gesture, user=spec.user,
                     repetition=spec.rep, frames=T, fps=spec.fps, width=W, height=H,
                     start_frame=start, end_frame=end)
    atomic_write_text(_marker(root, spec), json.dumps(asdict(ann), sort_keys=True))
    return ann, T


def _job(args: tuple[str, ClipSpec]) -> tuple[Annotation, int]:
    return write_clip(*args)


def _init_worker() -> None:
    import cv2

    cv2.setNumThreads(1)


def read_settings(root: str | os.PathLike) -> dict | None:
    """ROOT/generator.json (what fixes the set's content), or None where there is none."""
    path = Path(root) / SETTINGS
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        raise MiburiError(f"{path}: unreadable generator settings; delete it or use a new --out") from None


def _check_settings(root: Path, opts: GenOptions) -> None:
    if root.exists() and not root.is_dir():
        raise MiburiError(f"--out {root}: is a file, not a folder for a data set")
    path = root / SETTINGS
    want = opts.fingerprint()
    have = read_settings(root)
    if have is not None:
        diff = [k for k in want if have.get(k) != want[k]]
        if diff:
            raise MiburiError(f"{root} was generated with other settings ({', '.join(f'{k}={have.get(k)}' for k in diff)}); "
                              f"use a new --out or delete it")
    else:
        root.mkdir(parents=True, exist_ok=True)
        atomic_write_text(path, json.dumps(want, indent=1, sort_keys=True) + "\n")


def generate(opts: GenOptions, *, progress: bool = True) -> dict:
    """Write (or finish) the set; returns counts and timing of this run."""
    root = Path(opts.out)
    specs = plan(opts)  # validates the gesture names before anything is written
    _check_settings(root, opts)
    anns: dict[str, Annotation] = {}
    todo = []
    for s in specs:
        a = done_annotation(root, s)
        if a is None:
            todo.append(s)
        else:
            anns[str(s.clip)] = a
    t0, frames = time.perf_counter(), 0
    bar = tqdm(total=len(todo), unit="clip", disable=not progress, desc="gestures", dynamic_ncols=True)
    workers = max(1, min(opts.workers, len(todo)))
    if workers == 1:
        results = map(_job, ((str(root), s) for s in todo))
        pool = None
    else:
        # spawn, not fork: a forked child can deadlock on thread pools (OpenCV, OpenMP) that
        # the parent already started, e.g. inside a test run or a notebook
        pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker)
        results = pool.imap_unordered(_job, [(str(root), s) for s in todo], chunksize=1)
    try:
        for ann, n in results:
            anns[str(ann.clip)] = ann
            frames += n
            bar.update(1)
            bar.set_postfix(fps=f"{frames / max(time.perf_counter() - t0, 1e-9):.0f}")
    finally:
        bar.close()
        if pool is not None:
            pool.terminate()
            pool.join()
    rows = list(anns.values())
    write_annotations(root, rows)
    write_tsn_lists(root, rows, include_none=opts.negatives > 0 or None)
    dt = time.perf_counter() - t0
    return {"clips": len(specs), "rendered": len(todo), "skipped": len(specs) - len(todo),
            "frames": frames, "seconds": dt, "fps": frames / dt if dt > 0 else 0.0}
