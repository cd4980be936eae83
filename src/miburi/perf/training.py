"""Training throughput: pairs/s of one network, bf16 autocast + Adam, batch 8 at 320x448.

Random images and flow suffice — the step's cost does not depend on the values. The first step
(allocation, oneDNN kernel choice) is a warm-up and not counted.
"""

from __future__ import annotations

import time

import torch
from torch.utils.flop_counter import FlopCounterMode

from miburi.flow.losses import multiscale_loss
from miburi.flow.models import create_model
from miburi.flow.precision import cpu_has_bf16

from .sections import Context, Section


def _step(model, opt, batch, bf16: bool) -> float:
    img1, img2, flow, valid = batch
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        out = model(img1, img2)
    loss, _ = multiscale_loss(out, flow, valid)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return float(loss.detach())


def run(ctx: Context) -> dict:
    cfg = ctx.config
    (name, width), (w, h), b = cfg.train, cfg.train_size, cfg.train_batch
    bf16 = cpu_has_bf16()
    torch.manual_seed(cfg.seed)
    model = create_model(name, width=width).train().to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    cl = torch.channels_last

    def batch(n: int):
        return (torch.rand(n, 3, h, w).contiguous(memory_format=cl), torch.rand(n, 3, h, w).contiguous(memory_format=cl),
                torch.randn(n, 2, h, w) * 5, torch.ones(n, h, w))

    with FlopCounterMode(display=False) as counter:  # one pair, forward + backward (no optimizer)
        one = batch(1)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            out = model(one[0], one[1])
        multiscale_loss(out, one[2], one[3])[0].backward()
    model.zero_grad(set_to_none=True)
    data = batch(b)
    _step(model, opt, data, bf16)  # warm-up
    times = []
    for _ in range(cfg.train_steps):
        t0 = time.perf_counter()
        _step(model, opt, data, bf16)
        times.append(time.perf_counter() - t0)
    per_step = sum(times) / len(times)
    res = {"model": name, "width": width, "size": f"{w}x{h}", "batch": b, "precision": "bf16" if bf16 else "fp32",
           "backend": "eager", "optimizer": "Adam", "steps": len(times), "s_per_step": round(per_step, 3),
           "pairs_per_s": round(b / per_step, 2), "gflops_per_pair": round(counter.get_total_flops() / 1e9, 2)}
    res["achieved_gflops"] = round(res["gflops_per_pair"] * res["pairs_per_s"], 1)
    ctx.log(f"  train {name}@{width:g} {w}x{h} batch {b}: {res['pairs_per_s']:.1f} pairs/s")
    return res


def markdown(r: dict, ctx: Context) -> str:
    from .env import header

    lines = ["| model | width | size | batch | precision | s/step | pairs/s | GFLOP/pair (fwd+bwd) | GFLOP/s |",
             "|---|---:|---|---:|---|---:|---:|---:|---:|",
             f"| {r['model']} | {r['width']:g} | {r['size']} | {r['batch']} | {r['precision']} autocast | "
             f"{r['s_per_step']:.2f} | {r['pairs_per_s']:.1f} | {r['gflops_per_pair']:.1f} | {r['achieved_gflops']:.0f} |"]
    return "\n".join(lines) + "\n\n" + header(ctx.env, steps=f"{r['steps']} after 1 warm-up", backend="eager",
                                              optimizer="Adam lr 1e-4", threads=torch.get_num_threads())


SECTION = Section("training", "Training throughput", run, markdown)
