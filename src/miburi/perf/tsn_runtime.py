"""The shipped TSN's own time per clip under each CPU runtime: torch (the recognizer's path,
channels-last oneDNN), ONNX Runtime and OpenVINO (when installed: it is not a dependency).

The clip's 25 snippets through every member of the shipped fusion, from the same random flow
stacks. Each runtime is timed in a fresh process: in one process, ONNX Runtime ran 1.2-1.4x
slower after torch's channels-last convolutions had run, which would rank the runtimes by their
order, not their speed. Outputs are checked against torch's so a fast wrong runtime cannot win."""

from __future__ import annotations

import json
import multiprocessing
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

from .sections import Context, Section
from .timing import measure

SNIPPETS = 25
BACKENDS = ("torch (channels-last)", "onnxruntime", "openvino")


def _members() -> list[Path]:
    from miburi.assets import shipped_gesture_model
    from miburi.gesture.tsn.fusion import is_fusion

    d = shipped_gesture_model()
    if d is None or not (d / "card.json").is_file():
        return []
    if is_fusion(d):
        return [d / m for m in json.loads((d / "card.json").read_text())["members"]]
    return [d]


def _scorer(member: Path, seed: int) -> tuple[torch.nn.Module, torch.Tensor]:
    """A member's snippet scorer (backbone + classifier) and a clip's worth of flow stacks for it."""
    from miburi.gesture.tsn.modeldir import load_tsn, read_card

    card = read_card(member)
    tsn = load_tsn(member, card).eval()
    size = int(card["input_size"])
    x = torch.randn(SNIPPETS, tsn.in_channels, size, size, generator=torch.Generator().manual_seed(seed))
    return torch.nn.Sequential(tsn.base, tsn.fc).eval(), x


def _runner(backend: str, nets, xs, threads: int, tmp: Path):
    """(callable running the whole clip, its logits per member)."""
    if backend.startswith("torch"):
        cl = [n.to(memory_format=torch.channels_last) for n in nets]
        xcl = [x.contiguous(memory_format=torch.channels_last) for x in xs]

        def run():
            with torch.inference_mode():
                return [n(x).numpy() for n, x in zip(cl, xcl)]

        return run, run()
    from miburi.flow.onnx_export import OPSET, _quiet

    paths = [tmp / f"m{i}.onnx" for i in range(len(nets))]
    for n, x, p in zip(nets, xs, paths):
        with _quiet():
            torch.onnx.export(n, (x,), str(p), input_names=["x"], output_names=["logits"], opset_version=OPSET,
                              dynamo=False)
    feeds = [x.numpy() for x in xs]
    if backend == "onnxruntime":
        import onnxruntime as ort

        so = ort.SessionOptions()
        so.intra_op_num_threads = threads
        sessions = [ort.InferenceSession(str(p), so, providers=["CPUExecutionProvider"]) for p in paths]

        def run():
            return [s.run(None, {"x": f})[0] for s, f in zip(sessions, feeds)]

        return run, run()
    import openvino as ov

    core = ov.Core()
    requests = [core.compile_model(ov.convert_model(str(p)), "CPU", {"INFERENCE_NUM_THREADS": threads,
                                                                     "INFERENCE_PRECISION_HINT": "f32"}).create_infer_request()
                for p in paths]

    def run():
        return [np.asarray(r.infer({0: f})[0]) for r, f in zip(requests, feeds)]

    return run, run()


def time_backend(backend: str, members: list[str], seed: int, threads: int, warmup: int, repeats: int,
                 max_seconds: float) -> dict:
    """One runtime, timed in the calling (fresh) process."""
    torch.set_num_threads(threads)
    scorers = [_scorer(Path(m), seed) for m in members]
    nets, xs = [s[0] for s in scorers], [s[1] for s in scorers]
    try:
        with tempfile.TemporaryDirectory() as tmp:
            fn, out = _runner(backend, nets, xs, threads, Path(tmp))
            t = measure(fn, warmup=warmup, repeats=repeats, max_seconds=max_seconds)
    except ImportError:
        return {"backend": backend, "error": "not installed" + (" (pip install openvino)" if backend == "openvino" else "")}
    with torch.inference_mode():  # the reference after the timing: torch's busy pools would slow the others
        ref = [n.to(memory_format=torch.contiguous_format)(x).numpy() for n, x in zip(nets, xs)]
    diff = max(float(np.abs(o - r).max()) for o, r in zip(out, ref))
    return {"backend": backend, "members": len(members), "snippets": SNIPPETS, "threads": threads,
            "ms_per_clip": round(t["ms_median"], 1), "ms_p95": round(t["ms_p95"], 1), "max_abs_diff": diff,
            "repeats": t["repeats"]}


def run(ctx: Context) -> list[dict]:
    cfg = ctx.config
    members = [str(m) for m in _members()]
    if not members:
        return [{"backend": "-", "error": "no shipped TSN model"}]
    rows = []
    spawn = multiprocessing.get_context("spawn")
    for backend in BACKENDS:
        with ProcessPoolExecutor(max_workers=1, mp_context=spawn) as pool:
            row = pool.submit(time_backend, backend, members, cfg.seed, torch.get_num_threads(), cfg.warmup,
                              cfg.repeats, cfg.max_seconds).result()
        rows.append(row)
        if "ms_per_clip" in row:
            ctx.log(f"  TSN via {backend}: {row['ms_per_clip']:.1f} ms per clip")
    base = rows[0].get("ms_per_clip")
    for r in rows:
        if "ms_per_clip" in r and base:
            r["vs_torch"] = round(r["ms_per_clip"] / base, 2)
    return rows


def markdown(rows: list[dict], ctx: Context) -> str:
    from .env import header

    lines = ["| TSN runtime | ms per clip (all members, 25 snippets) | p95 | vs torch | max abs diff of the logits |",
             "|---|---:|---:|---:|---:|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['backend']} | {r['error']} | | | |")
        else:
            lines.append(f"| {r['backend']} | {r['ms_per_clip']:.1f} | {r['ms_p95']:.1f} | {r.get('vs_torch', 1.0):.2f}x | "
                         f"{r['max_abs_diff']:.1e} |")
    return "\n".join(lines) + "\n\n" + header(ctx.env, precision="fp32", threads=torch.get_num_threads(),
                                             processes="one fresh process per runtime")


SECTION = Section("tsn_runtime", "The shipped TSN under each CPU runtime", run, markdown)
