"""The bench's sections, and the context they share.

A section module defines ``SECTION = Section(key, title, run, markdown, needs)``:
``run(ctx)`` returns a JSON-able result (stored at ``results[key]`` and in ``ctx.results`` for
later sections), ``markdown(result, ctx)`` renders it with its settings line. Modules listed in
``SECTION_MODULES`` that are not installed are skipped, so a section appears exactly when its
code exists. Expected shapes of the sections that land with their pipelines:
``recognition``: [{"pipeline", "seconds_per_clip", ...}]; ``live``: {"fps", "latency_ms_p95", ...}.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any, Callable

SECTION_MODULES = (
    "miburi.perf.ceilings",
    "miburi.perf.flow_nets",
    "miburi.perf.classical",
    "miburi.perf.training",
    "miburi.perf.layers",
    "miburi.perf.recognition",  # lands with the TSN pipeline
    "miburi.perf.tsn_runtime",
    "miburi.perf.live",  # lands with the live pipeline
)

Size = tuple[int, int]  # (W, H), as the CLI writes it
Net = tuple[str, float]  # (model name, width)


@dataclass
class BenchConfig:
    quick: bool = False
    models: list[Net] = field(default_factory=lambda: [("flownets", 1.0), ("flownets", 0.5),
                                                       ("attflownext32", 1.0), ("attflownext32", 0.5)])
    deployed: Net = ("attflownext32", 0.5)
    # every other network of the zoo, timed in one config only (all configs x all nets would
    # not fit the 15-minute budget; `models` and `deployed` get every config)
    zoo: list[Net] = field(default_factory=list)
    zoo_configs: list[tuple[str, str]] = field(default_factory=lambda: [("bf16", "eager")])
    zoo_sizes: list[Size] = field(default_factory=lambda: [(320, 240)])  # the deployed size
    deployed_batch: int = 16  # the deployed network is also timed this many pairs at a time (as a clip runs)
    sizes: list[Size] = field(default_factory=lambda: [(320, 240), (512, 384), (640, 480)])
    configs: list[tuple[str, str]] = field(default_factory=lambda: [
        ("fp32", "eager"), ("bf16", "eager"), ("bf16", "compile"), ("fp32", "onnxruntime")])
    classical: list[str] = field(default_factory=lambda: ["tvl1", "farneback", "dis-ultrafast", "dis-fast", "dis-medium"])
    classical_sizes: list[Size] | None = None  # default: `sizes`
    train: Net = ("attflownext32", 0.5)
    train_size: Size = (448, 320)
    train_batch: int = 8
    train_steps: int = 5
    repeats: int = 10
    warmup: int = 2
    max_seconds: float = 6.0  # per row: slow rows stop after >= 3 runs past this
    matmul_n: int = 2048
    matmul_repeats: int = 5
    profile_size: Size | None = None  # default: 320x240 if benchmarked, else the first size
    seed: int = 0
    sections: list[str] | None = None  # None: all installed

    @property
    def profiled_size(self) -> Size:
        """Where the deployed network is profiled and batch-timed: 320x240 if benchmarked."""
        return self.profile_size or ((320, 240) if (320, 240) in self.sizes else self.sizes[0])

    @classmethod
    def quick_config(cls, **overrides) -> "BenchConfig":
        """< 2 minutes: the deployed network only, at 320x240; compiled but not exported."""
        base = dict(quick=True, models=[], zoo=[], deployed_batch=1, sizes=[(320, 240)],
                    configs=[("fp32", "eager"), ("bf16", "eager"), ("bf16", "compile")],
                    train_steps=1, repeats=5, warmup=1, max_seconds=2.0, matmul_n=1536, matmul_repeats=3)
        base.update(overrides)
        return cls(**base)


@dataclass
class Context:
    config: BenchConfig
    env: dict
    results: dict[str, Any] = field(default_factory=dict)
    shared: dict[str, Any] = field(default_factory=dict)  # live objects between sections (not written)
    log: Callable[[str], None] = print


@dataclass(frozen=True)
class Section:
    key: str
    title: str
    run: Callable[[Context], Any]
    markdown: Callable[[Any, Context], str]
    needs: tuple[str, ...] = ()


def installed_sections() -> list[Section]:
    """Every section whose module exists, in registry order."""
    found = []
    for name in SECTION_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:
                continue
            raise
        found.append(module.SECTION)
    return found


def select(sections: list[Section], wanted: list[str] | None) -> list[Section]:
    """The wanted sections plus what they need, in registry order."""
    if wanted is None:
        return sections
    by_key = {s.key: s for s in sections}
    keep: set[str] = set()
    todo = list(wanted)
    while todo:
        key = todo.pop()
        if key not in by_key:
            from miburi.errors import MiburiError

            raise MiburiError(f"unknown bench section {key!r}; installed: {', '.join(by_key)}")
        if key not in keep:
            keep.add(key)
            todo.extend(by_key[key].needs)
    return [s for s in sections if s.key in keep]
