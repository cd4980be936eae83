"""ONNX export of a flow network, checked against PyTorch, and an onnxruntime runner.

Robots that cannot ship PyTorch run the exported graph with onnxruntime. An export is only
useful if it computes the same flow, so :func:`export_onnx` runs the file in onnxruntime on a
random pair and reports the max relative difference to PyTorch's fp32 eager result; a file over
the tolerance is not written. Shapes are static (the network pads to a multiple of 64, and a
fixed shape lets onnxruntime plan every buffer); :class:`OnnxFlow` exports once per new shape.

Needs the ``onnx`` extra: onnx + onnxscript (torch's exporter) and onnxruntime.
"""

from __future__ import annotations

import contextlib
import logging
import time
import warnings
from pathlib import Path

import torch
import torch.nn as nn

from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_path

from .inference import FlowOnly, inference_copy, relative_error, take_prior

OPSET = 18
OUTPUT = "flow"


def _require():
    try:
        import onnx  # noqa: F401
        import onnxruntime
        import onnxscript  # noqa: F401
    except ImportError as exc:
        raise MiburiError(f"ONNX needs the onnx extra ({exc.name} is missing): pip install 'miburi[onnx]'") from None
    return onnxruntime


@contextlib.contextmanager
def _quiet():
    """torch.onnx logs a line per pass and warns about optional ops (torchvision): not news."""
    loggers = [logging.getLogger(n) for n in ("torch.onnx", "onnxscript", "torch.export")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(None):
            warnings.simplefilter("ignore")
            yield
    finally:
        for lg, lvl in zip(loggers, levels):
            lg.setLevel(lvl)


def _as_flow_only(model: nn.Module) -> FlowOnly:
    """The traceable graph: a refining network's OpenCV stage is left out (FlowOnly.prior_name)."""
    if isinstance(model, FlowOnly):
        return model.eval()
    flow = inference_copy(model, bf16=False, channels_last=False)[0]
    take_prior(flow)
    return flow


def onnx_bytes(model: nn.Module, *, height: int, width: int, batch: int = 1, opset: int = OPSET) -> bytes:
    """The fp32 graph of `model` for (batch,3,H,W) pairs, serialised (weights inlined)."""
    _require()
    flow = _as_flow_only(model)
    # distinct tensors: the same one twice would be traced as one aliased input
    xs = tuple(torch.rand(batch, channels, height, width) for _, channels in flow.inputs)
    with _quiet(), torch.no_grad():
        program = torch.onnx.export(flow, xs, None, input_names=[n for n, _ in flow.inputs], output_names=[OUTPUT],
                                    opset_version=opset, dynamo=True, external_data=False, verbose=False)
    return program.model_proto.SerializeToString()


def session(model: bytes | str | Path, *, threads: int | None = None):
    """An onnxruntime CPU session with all graph optimisations and torch's thread count."""
    ort = _require()
    opts = ort.SessionOptions()
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    opts.intra_op_num_threads = int(threads or torch.get_num_threads())
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    src = model if isinstance(model, bytes) else str(model)
    return ort.InferenceSession(src, sess_options=opts, providers=["CPUExecutionProvider"])


def run_session(sess, *tensors: torch.Tensor) -> torch.Tensor:
    """The graph's flow for its inputs in order (img1, img2; a refining network's img1, warped, prior)."""
    names = [i.name for i in sess.get_inputs()]
    if len(names) != len(tensors):
        raise ValueError(f"the graph takes {len(names)} inputs ({', '.join(names)}), got {len(tensors)}")
    feeds = {n: t.detach().float().contiguous().numpy() for n, t in zip(names, tensors)}
    return torch.from_numpy(sess.run([OUTPUT], feeds)[0])


class OnnxFlow:
    """fp32 flow through onnxruntime; one export + session per input shape, made on first use."""

    def __init__(self, flow: FlowOnly, *, threads: int | None = None) -> None:
        self.flow, self.threads = flow, threads
        self.sessions: dict[tuple[int, ...], object] = {}

    def __call__(self, *tensors: torch.Tensor) -> torch.Tensor:
        shape = tuple(tensors[0].shape)
        if shape not in self.sessions:
            want, got = self.flow.inputs, [tuple(t.shape) for t in tensors]
            if len(got) != len(want) or any(len(g) != 4 or g[0] != shape[0] or g[2:] != shape[2:] or g[1] != c
                                            for g, (_, c) in zip(got, want)):
                raise ValueError(f"need {', '.join(f'{n} (B,{c},H,W)' for n, c in want)} of one B,H,W; got {got}")
            b, _, h, w = shape
            self.sessions[shape] = session(onnx_bytes(self.flow, height=h, width=w, batch=b), threads=self.threads)
        return run_session(self.sessions[shape], *tensors)


def export_onnx(model: nn.Module, path: str | Path, *, height: int, width: int, opset: int = OPSET,
                tolerance: float = 1e-3, seed: int = 0) -> dict:
    """Write `model` as ONNX for (1,3,H,W) pairs after checking onnxruntime against PyTorch."""
    path = Path(path)
    t0 = time.perf_counter()
    flow = _as_flow_only(model)
    data = onnx_bytes(flow, height=height, width=width, opset=opset)
    export_s = time.perf_counter() - t0
    gen = torch.Generator().manual_seed(seed)
    xs = tuple(torch.rand(1, channels, height, width, generator=gen) for _, channels in flow.inputs)
    with torch.inference_mode():
        ref = flow(*xs)
    diff = relative_error(run_session(session(data), *xs), ref)
    if not diff <= tolerance:
        raise MiburiError(f"{path}: onnxruntime differs from PyTorch by {diff:.2e} (max relative) > "
                          f"tolerance {tolerance:g}; not written")
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return {"path": str(path), "bytes": len(data), "opset": opset, "input": [1, 3, height, width],
            "max_rel_diff": diff, "export_s": round(export_s, 2), "flow_max_px": ref.abs().max().item(),
            "prior": flow.prior_name, "inputs": [n for n, _ in flow.inputs]}
