"""Where the deployed network's time goes: torch.profiler with one range per layer.

Eager bf16 (the prepared model before compile) gives per-layer times; each layer's FLOPs and
bytes moved (input + output + weights) place it on the roofline of the measured ceilings:
fewer FLOPs per byte than ceiling / bandwidth is memory-bound. ``roofline_ms`` is the time the
layer would take at whichever roof binds it; a layer far slower than that is bound by neither but
by per-op overhead (dispatch, oneDNN primitive setup, thread fork/join), the fate of many small
layers. The compiled path fuses layers, so for it only the op-level breakdown is reported.
"""

from __future__ import annotations

from collections import defaultdict

import torch
import torch.nn as nn
from torch.profiler import ProfilerActivity, profile, record_function

from miburi.flow.models import create_model
from miburi.flow.precision import cpu_has_bf16
from miburi.flow.runtime import prepare

from .ceilings import ceiling
from .inputs import bench_pair
from .sections import Context, Section

_KIND = {nn.Conv2d: "conv", nn.ConvTranspose2d: "deconv", nn.LeakyReLU: "activation", nn.ReLU: "activation",
         nn.AvgPool2d: "pool"}


def _leaves(net: nn.Module):
    return [(n, m) for n, m in net.named_modules() if not list(m.children()) and not isinstance(m, nn.Identity)]


def _nbytes(t) -> int:
    return t.numel() * t.element_size() if isinstance(t, torch.Tensor) else 0


def layer_costs(net: nn.Module, x1, x2) -> dict[str, dict]:
    """FLOPs (2 per MAC) and bytes of each leaf layer, from one forward with shape hooks."""
    costs: dict[str, dict] = defaultdict(lambda: {"flops": 0.0, "bytes": 0, "calls": 0})

    def hook(name):
        def fn(m, inp, out):
            x = inp[0]
            c = costs[name]
            if isinstance(m, nn.Conv2d):
                c["flops"] += 2.0 * out.numel() * (m.in_channels // m.groups) * m.kernel_size[0] * m.kernel_size[1]
            elif isinstance(m, nn.ConvTranspose2d):
                c["flops"] += 2.0 * x.numel() * (m.out_channels // m.groups) * m.kernel_size[0] * m.kernel_size[1]
            c["bytes"] += _nbytes(x) + _nbytes(out) + sum(_nbytes(p) for p in m.parameters())
            c["calls"] += 1
            c["kind"] = _KIND.get(type(m), type(m).__name__)
        return fn

    handles = [m.register_forward_hook(hook(n)) for n, m in _leaves(net)]
    try:
        with torch.inference_mode():
            net(x1, x2)
    finally:
        for h in handles:
            h.remove()
    return dict(costs)


def _ranges(net: nn.Module):
    """Hooks opening/closing a profiler range named after each leaf layer."""
    open_ranges: dict[int, list] = defaultdict(list)
    handles = []
    for name, m in _leaves(net):
        def pre(mod, inp, _n=name):
            rf = record_function(f"layer::{_n}")
            rf.__enter__()
            open_ranges[id(mod)].append(rf)

        def post(mod, inp, out):
            open_ranges[id(mod)].pop().__exit__(None, None, None)

        handles += [m.register_forward_pre_hook(pre), m.register_forward_hook(post)]
    return handles


def _profile(fn, n: int, hooks=()):
    fn()  # warm-up outside the trace
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(n):
            with record_function("forward"):
                fn()
    for h in hooks:
        h.remove()
    return prof.key_averages()


def _op_name(key: str) -> str:
    if key.startswith("## Call CompiledFxGraph"):  # inductor's own C++ kernels run inside this range
        return "inductor fused kernels (elementwise, pad, cat, resize)"
    return key


def _top_ops(events, n: int, k: int = 8) -> list[dict]:
    ops = [e for e in events if not e.key.startswith("layer::") and e.key != "forward"]
    total = sum(e.self_cpu_time_total for e in ops) or 1.0
    ops.sort(key=lambda e: e.self_cpu_time_total, reverse=True)
    return [{"op": _op_name(e.key), "self_ms": round(e.self_cpu_time_total / 1e3 / n, 2),
             "share": round(e.self_cpu_time_total / total, 3)} for e in ops[:k]]


def run(ctx: Context) -> dict:
    cfg = ctx.config
    name, width = cfg.deployed
    w, h = cfg.profiled_size
    precision = "bf16" if cpu_has_bf16() else "fp32"
    roof, bw = ceiling(ctx, precision), (ctx.results.get("ceilings") or {}).get("copy_gbps")
    torch.manual_seed(cfg.seed)
    model = create_model(name, width=width).eval()
    eager = prepare(model, precision=precision, backend="eager")
    x1, x2 = (t.contiguous(memory_format=torch.channels_last) for t in bench_pair(w, h, cfg.seed))
    net = eager.flow  # the folded, channels-last network behind the eager path
    costs = layer_costs(net, x1, x2)
    n = max(3, cfg.repeats // 2)
    with torch.inference_mode():
        events = _profile(lambda: net(x1, x2), n, _ranges(net))
    by_key = {e.key: e for e in events}
    forward_ms = by_key["forward"].cpu_time_total / 1e3 / n
    layers = []
    for lname, c in costs.items():
        ev = by_key.get(f"layer::{lname}")
        ms = ev.cpu_time_total / 1e3 / n if ev else 0.0
        ai = c["flops"] / c["bytes"] if c["bytes"] else 0.0
        bound = None if not (roof and bw) else ("compute" if ai > roof / bw else "memory")
        roof_ms = max(c["flops"] / (roof * 1e9), c["bytes"] / (bw * 1e9)) * 1e3 if roof and bw else None
        layers.append({"layer": lname, "kind": c["kind"], "ms": round(ms, 3), "share": round(ms / forward_ms, 3),
                       "gflop": round(c["flops"] / 1e9, 4), "mbytes": round(c["bytes"] / 1e6, 2),
                       "flop_per_byte": round(ai, 1), "bound": bound,
                       "roofline_ms": round(roof_ms, 3) if roof_ms is not None else None,
                       "of_roofline": round(roof_ms / ms, 3) if roof_ms is not None and ms > 0 else None})
    layers.sort(key=lambda r: r["ms"], reverse=True)
    kinds: dict[str, float] = defaultdict(float)
    for r in layers:
        kinds[r["kind"]] += r["ms"]
    kinds["other (pad, cat, resize, sigmoid, ... outside layers)"] = forward_ms - sum(kinds.values())
    out = {"model": name, "width": width, "size": f"{w}x{h}", "precision": precision, "backend": "eager",
           "forward_ms": round(forward_ms, 2), "profiled_runs": n, "n_layers": len(layers), "layers": layers,
           "by_kind": {k: round(v, 2) for k, v in sorted(kinds.items(), key=lambda kv: -kv[1])},
           "roofline_total_ms": round(sum(r["roofline_ms"] or 0 for r in layers), 2), "ops_eager": _top_ops(events, n)}
    if any(b == "compile" for _, b in cfg.configs):
        compiled = ctx.shared.get(f"deployed:{precision}:compile")
        if compiled is None:
            compiled = prepare(model, precision=precision, backend="compile")
        compiled(x1, x2)
        out["ops_compile"] = _top_ops(_profile(lambda: compiled(x1, x2), n), n)
    ctx.log(f"  profiled {name}@{width:g} {w}x{h}: {forward_ms:.1f} ms eager {precision} (with profiler ranges)")
    return out


def _num(v, spec: str) -> str:
    return "–" if v is None else format(v, spec)


def markdown(r: dict, ctx: Context) -> str:
    from .env import header

    lines = [f"{r['model']}@{r['width']:g} at {r['size']}, {r['precision']} eager: {r['forward_ms']:.1f} ms per forward "
             f"under the profiler, {r['n_layers']} layers; at the roofline (each layer at whichever of the measured "
             f"ceiling or copy bandwidth binds it) they would take {r['roofline_total_ms']:.1f} ms.", "",
             "| time by kind | ms | share |", "|---|---:|---:|"]
    lines += [f"| {k} | {v:.2f} | {v / r['forward_ms']:.0%} |" for k, v in r["by_kind"].items()]
    lines += ["", "| layer (top 12) | kind | ms | share | GFLOP | MB moved | FLOP/byte | bound | roofline ms | at roofline |",
              "|---|---|---:|---:|---:|---:|---:|---|---:|---:|"]
    for x in r["layers"][:12]:
        lines.append(f"| {x['layer']} | {x['kind']} | {x['ms']:.2f} | {x['share']:.0%} | {x['gflop']:.3f} | {x['mbytes']:.1f} "
                     f"| {x['flop_per_byte']:.0f} | {x['bound'] or '–'} | {_num(x['roofline_ms'], '.3f')} | {_num(x['of_roofline'], '.0%')} |")
    for key, label in (("ops_eager", "eager"), ("ops_compile", "compiled")):
        if key in r:
            lines += ["", f"| top ops, {label} | self ms | share |", "|---|---:|---:|"]
            lines += [f"| `{o['op']}` | {o['self_ms']:.2f} | {o['share']:.0%} |" for o in r[key]]
    return "\n".join(lines) + "\n\n" + header(ctx.env, profiled_runs=r["profiled_runs"], threads=torch.get_num_threads())


SECTION = Section("profile", "Where the deployed network's time goes", run, markdown, needs=("ceilings",))
