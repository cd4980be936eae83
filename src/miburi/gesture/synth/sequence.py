"""A scripted scene: one person doing several gestures in a row, as a robot would see them.

Each scripted gesture is its own generated clip (same user, room and camera, so the same
person; a new repetition each, so style and timing vary) and the clips are played back to back,
their still lead-in and lead-out frames giving the pauses. This is what `miburi demo` streams:
a seed and user that no training set used give a person no model has seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from miburi.gesture.layout import GESTURES
from miburi.gesture.synth.clip import ClipScene, ClipSpec
from miburi.gesture.synth.gestures import KINDS


@dataclass(frozen=True)
class Scripted:
    """One entry of a script: what was done and when, on the video's timeline (s)."""

    gesture: str  # a MIBURI gesture, or "none" for a non-gesture
    start: float  # the action (gesture or distractor) itself, without the still frames around it
    end: float
    kind: str | None = None  # the kind of non-gesture (walk, distractor, ...)


def parse_script(text: str) -> list[tuple[str, str | None]]:
    """"follow-me,none:distractor,yes" -> [("follow-me", None), ("none", "distractor"), ("yes", None)]."""
    out = []
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        name, _, kind = item.partition(":")
        if name != "none" and name not in GESTURES:
            raise ValueError(f"unknown gesture {name!r} in script; known: {', '.join(GESTURES)}, none[:kind]")
        if kind and (name != "none" or kind not in KINDS):
            raise ValueError(f"{item!r}: only none takes a kind ({', '.join(KINDS)})")
        out.append((name, kind or None))
    if not out:
        raise ValueError("empty script")
    return out


def render_sequence(script: list[tuple[str, str | None]], out: str | Path, *, seed: int, user: int,
                    size: tuple[int, int] = (640, 480), fps: float = 30.0, progress=None) -> list[Scripted]:
    """Render the script into the video `out` (written atomically); returns what happens when."""
    from miburi.gesture.synth.video import VideoWriter
    from miburi.utils.atomic import atomic_path

    timeline: list[Scripted] = []
    frames_done = 0
    with atomic_path(Path(out)) as tmp, VideoWriter(tmp, fps=fps, size=size) as writer:
        for rep, (gesture, kind) in enumerate(script, 1):
            scene = ClipScene(ClipSpec(gesture, user, rep, seed=seed, size=size, fps=fps, negative=kind))
            first, last = scene.interval  # 1-based frames of the action
            timeline.append(Scripted(gesture, (frames_done + first - 1) / fps, (frames_done + last) / fps,
                                     scene.negative))
            for img, _ in scene.frames():
                writer.write(img)
                frames_done += 1
            if progress is not None:
                progress(rep, len(script), frames_done / fps)
    return timeline
