"""The shipped TSN's own time per clip under each CPU runtime: torch (the recognizer's path,
channels-last oneDNN), ONNX Runtime and OpenVINO (when installed: it is not a dependency).

The clip's 25 snippets through every member of the shipped fusion, from the same random flow
stacks; the outputs are checked against torch's so a fast wrong runtime cannot win."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import torch

from .sections import Context, Section
from .timing import measure

SNIPPETS = 25


def _members() -> list[Path]:
    from miburi.assets import shipped_gesture_model
    from miburi.gesture.tsn.fusion import is_fusion

    d = shipped_gesture_model()
    if d is None or not (d / "card.json").is_file():
        return []
    if is_fusion(d):
        return [d / m for m in json.loads((d / "card.json").read_text())["members"]]
    return [d]


def _backbone(member: Path) -> tuple[torch.nn.Module, int, int]:
    """A member's snippet scorer (backbone + classifier), its input channels and crop side."""
    from miburi.gesture.tsn.modeldir import load_tsn, read_card

    card = read_card(member)
    tsn = load_tsn(member, card).eval()
    return torch.nn.Sequential(tsn.base, tsn.fc), tsn.in_channels, int(card["input_size"])


def _export(net: torch.nn.Module, x: torch.Tensor, path: Path) -> None:
    from miburi.flow.onnx_export import OPSET, _quiet

    with _quiet():
        torch.onnx.export(net, (x,), str(path), input_names=["x"], output_names=["logits"], opset_version=OPSET,
                          dynamo=False)


def run(ctx: Context) -> list[dict]:
    cfg = ctx.config
    members = _members()
    if not members:
        return [{"backend": "-", "error": "no shipped TSN model"}]
    threads = torch.get_num_threads()
    nets, xs = [], []
    for m in members:
        net, channels, size = _backbone(m)
        nets.append(net)
        xs.append(torch.randn(SNIPPETS, channels, size, size, generator=torch.Generator().manual_seed(cfg.seed)))
    rows = []
    with torch.inference_mode():
        ref = [n(x).numpy() for n, x in zip(nets, xs)]
    cl = [n.to(memory_format=torch.channels_last) for n in nets]
    xcl = [x.contiguous(memory_format=torch.channels_last) for x in xs]

    def eager():
        with torch.inference_mode():
            for n, x in zip(cl, xcl):
                n(x)

    runners = {"torch (channels-last)": eager}
    with tempfile.TemporaryDirectory() as tmp:
        paths = [Path(tmp) / f"m{i}.onnx" for i in range(len(nets))]
        for n, x, p in zip(nets, xs, paths):
            _export(n, x, p)
        outputs: dict[str, list[np.ndarray]] = {}
        try:
            import onnxruntime as ort

            so = ort.SessionOptions()
            so.intra_op_num_threads = threads
            sessions = [ort.InferenceSession(str(p), so, providers=["CPUExecutionProvider"]) for p in paths]
            feeds = [x.numpy() for x in xs]
            runners["onnxruntime"] = lambda: [s.run(None, {"x": f}) for s, f in zip(sessions, feeds)]
            outputs["onnxruntime"] = [s.run(None, {"x": f})[0] for s, f in zip(sessions, feeds)]
        except ImportError:
            rows.append({"backend": "onnxruntime", "error": "not installed"})
        try:
            import openvino as ov

            core = ov.Core()
            compiled = [core.compile_model(ov.convert_model(str(p)), "CPU",
                                           {"INFERENCE_NUM_THREADS": threads, "INFERENCE_PRECISION_HINT": "f32"})
                        for p in paths]
            requests = [c.create_infer_request() for c in compiled]
            feeds = [x.numpy() for x in xs]
            runners["openvino"] = lambda: [r.infer({0: f}) for r, f in zip(requests, feeds)]
            outputs["openvino"] = [np.asarray(r.infer({0: f})[0]) for r, f in zip(requests, feeds)]
        except ImportError:
            rows.append({"backend": "openvino", "error": "not installed (pip install openvino)"})
        base = None
        for name, fn in runners.items():
            t = measure(fn, warmup=cfg.warmup, repeats=cfg.repeats, max_seconds=cfg.max_seconds)
            base = base or t["ms_median"]
            diff = max(float(np.abs(o - r).max()) for o, r in zip(outputs[name], ref)) if name in outputs else 0.0
            rows.append({"backend": name, "members": len(nets), "snippets": SNIPPETS, "threads": threads,
                         "ms_per_clip": round(t["ms_median"], 1), "ms_p95": round(t["ms_p95"], 1),
                         "vs_torch": round(t["ms_median"] / base, 2), "max_abs_diff": diff, "repeats": t["repeats"]})
            ctx.log(f"  TSN via {name}: {t['ms_median']:.1f} ms per clip")
    return rows


def markdown(rows: list[dict], ctx: Context) -> str:
    from .env import header

    lines = ["| TSN runtime | ms per clip (all members, 25 snippets) | p95 | vs torch | max abs diff of the logits |",
             "|---|---:|---:|---:|---:|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['backend']} | {r['error']} | | | |")
        else:
            lines.append(f"| {r['backend']} | {r['ms_per_clip']:.1f} | {r['ms_p95']:.1f} | {r['vs_torch']:.2f}x | "
                         f"{r['max_abs_diff']:.1e} |")
    return "\n".join(lines) + "\n\n" + header(ctx.env, precision="fp32", threads=torch.get_num_threads())


SECTION = Section("tsn_runtime", "The shipped TSN under each CPU runtime", run, markdown)
