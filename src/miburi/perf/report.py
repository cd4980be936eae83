"""The bench's outputs: one Markdown document (each table with its settings line) and JSON."""

from __future__ import annotations

import json
from pathlib import Path

from miburi.utils.atomic import atomic_write_text

from .sections import Context, Section


def markdown(sections: list[Section], ctx: Context) -> str:
    env = ctx.env
    parts = [f"# miburi bench ({'quick' if ctx.config.quick else 'full'})", "",
             f"{env['time_utc']} · {env['cpu']} · {env['cores']} cores · {env['threads']} torch threads · "
             f"torch {env['torch']} · onnxruntime {env['onnxruntime'] or 'not installed'} · OpenCV {env['opencv']} · "
             f"nice {env['nice']}"]
    for s in sections:
        if s.key in ctx.results:
            parts += ["", f"## {s.title}", "", s.markdown(ctx.results[s.key], ctx)]
    plot = ctx.results.get("speed_accuracy")
    if plot and plot.get("png"):
        parts += ["", "## Speed vs accuracy", "", f"![speed vs accuracy]({plot['png']}) ({len(plot['points'])} methods at "
                  f"{plot['size']}, {plot['metric']})"]
    return "\n".join(parts) + "\n"


def write_json(path: str | Path, ctx: Context) -> None:
    doc = {"env": ctx.env, "config": {k: v for k, v in vars(ctx.config).items()}, **ctx.results}
    atomic_write_text(path, json.dumps(doc, indent=1, default=str) + "\n")
