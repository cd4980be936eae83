"""Flow networks: params, GFLOPs per pair, latency, fps, achieved GFLOP/s and its share of the
measured ceiling, for every (network, width) x size x (precision, backend).

GFLOPs are counted on the padded input the network really processes (FlopCounterMode, 2 per
multiply-add). ``rel_err_vs_fp32`` compares each path with fp32 eager on the same pair. A path
that fails (e.g. compile without a C++ compiler) is a row with its error, not a crash.
"""

from __future__ import annotations

import importlib.util

import torch

from miburi.flow.inference import relative_error
from miburi.flow.models import create_model
from miburi.flow.profile import count_flops, count_params
from miburi.flow.runtime import prepare

from .ceilings import ceiling
from .inputs import bench_pair
from .sections import Context, Section
from .timing import measure


def available_configs(configs: list[tuple[str, str]], log) -> list[tuple[str, str]]:
    keep = []
    for precision, backend in configs:
        if backend == "onnxruntime" and importlib.util.find_spec("onnxruntime") is None:
            log("  skipping onnxruntime rows: onnxruntime is not installed (pip install 'miburi[onnx]')")
            continue
        keep.append((precision, backend))
    return keep


def _cpu_configs(configs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """bf16 rows become fp32 on a CPU without bf16 units (bf16 would be emulated, not fast)."""
    from miburi.flow.precision import cpu_has_bf16

    return configs if cpu_has_bf16() else list(dict.fromkeys(("fp32", b) for _, b in configs))


def _row(ctx: Context, model, name: str, width: float, size, flops: float, ref, prepared, precision, backend,
         batch: int = 1) -> dict:
    """One timed path. With batch > 1 the times, fps and GFLOPs are per pair (a clip's pairs go
    through the network `batch` at a time), so rows of any batch compare directly."""
    w, h = size
    x1, x2 = bench_pair(w, h, ctx.config.seed)
    if batch > 1:
        x1, x2, ref = x1.expand(batch, -1, -1, -1).contiguous(), x2.expand(batch, -1, -1, -1).contiguous(), None
    row = {"model": name, "width": width, "size": f"{w}x{h}", "precision": precision, "backend": backend,
           "batch": batch, "params": count_params(model), "gflops": round(flops / 1e9, 3)}
    try:
        out = prepared(x1, x2)["flow"]  # first call: compile / export happens here
        shape = tuple(x1.shape)
        first = getattr(prepared, "first_call_s", {}).get(shape)
        t = measure(lambda: prepared(x1, x2), warmup=ctx.config.warmup, repeats=ctx.config.repeats,
                    max_seconds=ctx.config.max_seconds)
    except Exception as exc:  # noqa: BLE001 - report the failing path, keep benchmarking the rest
        return {**row, "error": f"{type(exc).__name__}: {str(exc).strip().splitlines()[0][:200] if str(exc).strip() else ''}"}
    per = {k: t[k] / batch for k in ("ms_median", "ms_p95", "ms_min")}
    achieved = flops / 1e9 / (per["ms_median"] / 1e3)
    roof = ceiling(ctx, precision)
    info = getattr(prepared, "info", {})
    row.update(backend=info.get("backend", backend), ms_median=round(per["ms_median"], 2), ms_p95=round(per["ms_p95"], 2),
               ms_min=round(per["ms_min"], 2), fps=round(t["fps"] * batch, 2), achieved_gflops=round(achieved, 1),
               ratio_to_ceiling=round(achieved / roof, 3) if roof else None, repeats=t["repeats"],
               warmup=t["warmup"], first_call_s=round(first, 2) if first is not None else None,
               rel_err_vs_fp32=float(f"{relative_error(out[:1], ref):.3g}") if ref is not None else None)
    if info.get("fallback"):
        row["fallback"] = info["fallback"]
    return row


def run(ctx: Context) -> list[dict]:
    cfg = ctx.config
    cpu_configs = _cpu_configs(cfg.configs)
    if cpu_configs != cfg.configs:
        ctx.log("  bf16 rows timed as fp32: this CPU has no bf16 units (emulated bf16 is not a deployment)")
    configs = available_configs(cpu_configs, ctx.log)
    zoo_configs = available_configs(_cpu_configs(cfg.zoo_configs), ctx.log)
    # the zoo first (one config each), then the focus networks, the deployed one last: its
    # compiled graphs stay alive for the profile
    focus = [n for n in dict.fromkeys(cfg.models) if n != cfg.deployed] + [cfg.deployed]
    zoo = [n for n in dict.fromkeys(cfg.zoo) if n not in focus]
    rows = []
    for name, width in zoo + focus:
        torch._dynamo.reset()  # drop the previous network's compiled graphs (and their frozen weights)
        torch.manual_seed(cfg.seed)
        model = create_model(name, width=width).eval()
        sizes = cfg.sizes if (name, width) in focus else [z for z in cfg.zoo_sizes if z in cfg.sizes] or cfg.sizes[:1]
        flops, refs = {}, {}
        for w, h in sizes:
            flops[(w, h)] = count_flops(model, height=h, width=w)
            with torch.inference_mode():
                refs[(w, h)] = model(*bench_pair(w, h, cfg.seed))["flow"]
        for precision, backend in configs if (name, width) in focus else zoo_configs:
            prepared = prepare(model, precision=precision, backend=backend)
            for size in sizes:
                row = _row(ctx, model, name, width, size, flops[size], refs[size], prepared, precision, backend)
                rows.append(row)
                ctx.log(f"  {name}@{width:g} {row['size']} {precision}/{backend}: "
                        + (f"{row['ms_median']:.1f} ms, {row['ratio_to_ceiling'] or 0:.0%} of ceiling"
                           if "error" not in row else row["error"]))
            if (name, width) == cfg.deployed and cfg.deployed_batch > 1 and backend != "onnxruntime":
                size = cfg.profiled_size  # a clip's pairs in batches: how much of the ceiling that reaches
                row = _row(ctx, model, name, width, size, flops[size], None, prepared, precision, backend,
                           batch=cfg.deployed_batch)
                rows.append(row)
                ctx.log(f"  {name}@{width:g} {row['size']} x{cfg.deployed_batch} {precision}/{backend}: "
                        + (f"{row['ms_median']:.1f} ms per pair, {row['ratio_to_ceiling'] or 0:.0%} of ceiling"
                           if "error" not in row else row["error"]))
            if (name, width) == cfg.deployed:  # the profile reuses it instead of compiling again
                ctx.shared[f"deployed:{precision}:{backend}"] = prepared
            del prepared
    return rows


def _fmt(v, spec: str) -> str:
    return "–" if v is None else format(v, spec)


def markdown(rows: list[dict], ctx: Context) -> str:
    cfg = ctx.config
    lines = ["| model | width | size | batch | precision | backend | params | GFLOP | ms median | ms p95 | ms min | fps "
             "| GFLOP/s | of ceiling | rel. err vs fp32 | first call s |",
             "|---|---:|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['model']} | {r['width']:g} | {r['size']} | {r.get('batch', 1)} | {r['precision']} | "
                         f"{r['backend']} | {r['params'] / 1e6:.2f}M | {r['gflops']:.2f} | failed: {r['error']} ||||||||")
            continue
        lines.append(
            f"| {r['model']} | {r['width']:g} | {r['size']} | {r.get('batch', 1)} | {r['precision']} | {r['backend']} "
            f"| {r['params'] / 1e6:.2f}M | {r['gflops']:.2f} | {r['ms_median']:.1f} | {r['ms_p95']:.1f} | {r['ms_min']:.1f} "
            f"| {r['fps']:.1f} | {r['achieved_gflops']:.0f} | {_fmt(r['ratio_to_ceiling'], '.0%')} "
            f"| {_fmt(r['rel_err_vs_fp32'], '.1e')} | {_fmt(r['first_call_s'], '.1f')} |")
    from .env import header

    note = ("\nGFLOP: per pair on the padded input (multiple of 64). Ceiling: the measured matmul GFLOP/s of the "
            "row's precision at the same thread count. Weights: random init (speed does not depend on them). "
            "First call: one-off compile / export, then one forward. Batch > 1: a clip's pairs in one forward; "
            "times, fps and GFLOP per pair.")
    return "\n".join(lines) + "\n" + note + "\n\n" + header(
        ctx.env, repeats=f"{cfg.repeats} (max {cfg.max_seconds:g} s per row)", warm_up=cfg.warmup, threads=torch.get_num_threads())


SECTION = Section("flow", "Flow networks", run, markdown, needs=("ceilings",))
