"""The machine's ceilings, measured: matmul GFLOP/s (fp32, bf16; 1 and N threads) and copy GB/s.

A network's achieved GFLOP/s means little alone; against what the same cores reach on the
friendliest possible kernel (a large square matmul, best of several) it says how much headroom
is left. The copy bandwidth is the other roof: a layer doing fewer FLOPs per byte than
ceiling / bandwidth is memory-bound, whatever its precision.
"""

from __future__ import annotations

import time

import torch

from miburi.flow.precision import cpu_has_bf16

from .sections import Context, Section


def matmul_gflops(n: int, dtype: torch.dtype, *, repeats: int = 5) -> float:
    """Best GFLOP/s of an (n x n) @ (n x n) product (2 n^3 FLOPs) over `repeats` after a warm-up."""
    gen = torch.Generator().manual_seed(0)
    a, b = torch.randn(n, n, generator=gen).to(dtype), torch.randn(n, n, generator=gen).to(dtype)
    out = torch.empty(n, n, dtype=dtype)
    torch.mm(a, b, out=out)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        torch.mm(a, b, out=out)
        best = min(best, time.perf_counter() - t0)
    return 2.0 * n**3 / best / 1e9


def copy_gbps(*, mbytes: int = 256, repeats: int = 5) -> float:
    """Best read+write GB/s of a large fp32 copy: the memory roof (caches are far smaller)."""
    n = mbytes * 2**20 // 4
    src, dst = torch.rand(n), torch.empty(n)
    dst.copy_(src)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        dst.copy_(src)
        best = min(best, time.perf_counter() - t0)
    return 2 * n * 4 / best / 1e9


def run(ctx: Context) -> dict:
    cfg = ctx.config
    threads = torch.get_num_threads()
    sizes = {"fp32": cfg.matmul_n, "bf16": 2 * cfg.matmul_n}  # bf16 runs ~6x faster: a longer kernel
    out: dict = {"threads": threads, "matmul_n": sizes, "repeats": cfg.matmul_repeats}
    # without bf16 units (e.g. AVX2 only) bf16 is emulated: minutes per matmul, and no ceiling to speak of
    bf16 = cpu_has_bf16()
    kinds = [("fp32", torch.float32)] + ([("bf16", torch.bfloat16)] if bf16 else [])
    if not bf16:
        ctx.log("  matmul bf16: skipped (no AMX/AVX512-BF16 on this CPU: bf16 would be emulated)")
    for t in sorted({1, threads}):
        torch.set_num_threads(t)
        try:
            for name, dtype in kinds:
                value = matmul_gflops(sizes[name], dtype, repeats=cfg.matmul_repeats)
                out[f"{name}_gflops_{t}t"] = round(value, 1)
                ctx.log(f"  matmul {name} {sizes[name]}^2, {t} thread(s): {value:.0f} GFLOP/s")
        finally:
            torch.set_num_threads(threads)
    out["fp32_gflops"], out["bf16_gflops"] = out[f"fp32_gflops_{threads}t"], out.get(f"bf16_gflops_{threads}t")
    out["copy_gbps"] = round(copy_gbps(repeats=cfg.matmul_repeats), 1)
    ctx.log(f"  copy: {out['copy_gbps']:.1f} GB/s")
    return out


def ceiling(ctx: Context, precision: str) -> float | None:
    """The measured N-thread matmul ceiling of a precision, if the ceilings section ran."""
    return (ctx.results.get("ceilings") or {}).get(f"{precision}_gflops")


def markdown(res: dict, ctx: Context) -> str:
    from .env import header

    t = res["threads"]
    rows = ["| precision | matmul n | 1 thread GFLOP/s | %d threads GFLOP/s |" % t, "|---|---:|---:|---:|"]
    for p in ("fp32", "bf16"):
        if res.get(f"{p}_gflops_1t") is None:
            rows.append(f"| {p} | - | not measured: no bf16 units | - |")
            continue
        rows.append(f"| {p} | {res['matmul_n'][p]} | {res[f'{p}_gflops_1t']:.0f} | {res[f'{p}_gflops_{t}t']:.0f} |")
    balance = [f"{p} {res[f'{p}_gflops'] / res['copy_gbps']:.0f} FLOP/byte" for p in ("bf16", "fp32") if res.get(f"{p}_gflops")]
    rows.append(f"\nCopy bandwidth ({t} threads, 256 MiB fp32, read+write): {res['copy_gbps']:.1f} GB/s; "
                f"machine balance {', '.join(balance)}.")
    return "\n".join(rows) + "\n\n" + header(ctx.env, best_of=res["repeats"], threads=t)


SECTION = Section("ceilings", "Machine ceilings (measured)", run, markdown)
