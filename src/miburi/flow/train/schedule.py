"""Learning-rate schedules of FlowNet 2.0 (Ilg et al. 2017, Fig. 3), and a compressed one.

S_short: 1e-4, halved at 300k, 400k and 500k steps, 600k in all. S_long: halved at 400k, 600k,
800k and 1M, 1.2M in all. `scaled` puts S_short's halvings at the same fractions (1/2, 2/3, 5/6)
of however many steps a run has: a CPU run of a few thousand steps still anneals, where
S_short's absolute milestones would never be reached.
"""

from __future__ import annotations

from dataclasses import dataclass

from miburi.errors import MiburiError

SCHEDULES: dict[str, tuple[int, tuple[int, ...]]] = {
    "short": (600_000, (300_000, 400_000, 500_000)),
    "long": (1_200_000, (400_000, 600_000, 800_000, 1_000_000)),
}
SCALED_FRACTIONS = (1 / 2, 2 / 3, 5 / 6)
DEFAULT_SCALED_STEPS = 2000


@dataclass(frozen=True)
class Schedule:
    name: str
    steps: int
    milestones: tuple[int, ...]
    lr: float

    def lr_at(self, step: int) -> float:
        """Learning rate for the update made at `step` (0-based)."""
        return self.lr * 0.5 ** sum(step >= m for m in self.milestones)


def make_schedule(name: str, *, lr: float, steps: int | None = None) -> Schedule:
    if name == "scaled":
        total = DEFAULT_SCALED_STEPS if steps is None else steps
        miles = tuple(sorted({max(1, round(f * total)) for f in SCALED_FRACTIONS}))
    elif name in SCHEDULES:
        full, miles = SCHEDULES[name]
        total = full if steps is None else steps  # fewer steps: the same milestones, cut short
    else:
        raise MiburiError(f"unknown schedule {name!r}; known: short, long, scaled")
    if total < 1:
        raise MiburiError(f"--steps must be at least 1, got {total}")
    if not lr > 0:
        raise MiburiError(f"--lr must be > 0, got {lr}")
    return Schedule(name, int(total), miles, float(lr))
