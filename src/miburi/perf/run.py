"""One bench run: environment, then every selected section in order, then the optional plot."""

from __future__ import annotations

import time
from pathlib import Path

import torch

from .env import environment, loadavg
from .plot import points, read_accuracy, write_plot
from .sections import BenchConfig, Context, installed_sections, select


def run_bench(config: BenchConfig, *, accuracy: str | None = None, plot_path: str | Path | None = None,
              plot_size: str = "320x240", log=print) -> tuple[Context, list]:
    sections = select(installed_sections(), config.sections)
    metric, values = read_accuracy(accuracy) if accuracy else (None, None)  # fail before an hour of timing
    ctx = Context(config=config, env=environment(), log=log)
    for s in sections:
        log(f"[{s.key}] {s.title}")
        t0 = time.perf_counter()
        ctx.results[s.key] = s.run(ctx)
        ctx.env.setdefault("section_seconds", {})[s.key] = round(time.perf_counter() - t0, 1)
    ctx.env["loadavg_after"] = loadavg()
    ctx.env["threads"] = torch.get_num_threads()
    if values is not None:
        pts = points(ctx.results, values, size=plot_size)
        if pts and plot_path:
            write_plot(pts, plot_path, metric=metric, size=plot_size,
                       title=f"{ctx.env['cpu']}, {ctx.env['threads']} threads, torch {ctx.env['torch']}")
        ctx.results["speed_accuracy"] = {"metric": metric, "size": plot_size, "points": pts,
                                         "png": str(plot_path) if pts and plot_path else None}
        if not pts:
            log(f"  no method of {accuracy} was timed at {plot_size}: no plot")
    return ctx, sections
