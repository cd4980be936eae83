"""Commands against a script: was each scripted gesture commanded, once, correctly?

A command belongs to the scripted action its gesture window overlaps most (the spotter's
window brackets the motion it saw); a `none` entry (a distractor, a walk) must draw no command.
Delay is on the video's timeline, from the scripted action's end to the decision, so it is the
same whether the video was paced in real time or not.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Outcome:
    expected: str  # scripted gesture, or "none"
    start: float
    end: float
    got: list[str]  # gestures commanded during it, in order
    delay: float | None  # s from the scripted end to the first command's decision

    @property
    def correct(self) -> bool:
        return self.got == ([self.expected] if self.expected != "none" else [])

    @property
    def verdict(self) -> str:
        if self.correct:
            return "ok"
        if not self.got:
            return "missed"
        if self.expected == "none":
            return "false command"
        return "wrong" if self.expected not in self.got else "repeated"


def _overlap(a0: float, a1: float, b0: float, b1: float) -> float:
    return max(0.0, min(a1, b1) - max(a0, b0))


def score(script, messages: list[dict], *, lookback: float = 0.0) -> tuple[list[Outcome], list[dict]]:
    """(one Outcome per scripted entry, commands that overlap no scripted action). `lookback`:
    how far before its window's start a command's evidence reaches (classifier spotting
    reports the windows' end times, each window covering `lookback` s before it)."""
    got: list[list[dict]] = [[] for _ in script]
    stray = []
    for m in sorted(messages, key=lambda m: m["t"]):
        w0, w1 = m["window"]
        w0 -= lookback
        best = max(range(len(script)), key=lambda i: _overlap(w0, w1, script[i].start, script[i].end), default=None)
        if best is None or _overlap(w0, w1, script[best].start, script[best].end) <= 0:
            stray.append(m)
        else:
            got[best].append(m)
    outcomes = [Outcome(s.gesture, s.start, s.end, [m["gesture"] for m in g], g[0]["t"] - s.end if g else None)
                for s, g in zip(script, got)]
    return outcomes, stray
