"""The fastest honest CPU inference path for a flow method: ``prepare(model) -> callable``.

Training-time modules waste CPU time at inference: BatchNorm is a separate pass over every
activation, NCHW convs are reordered by oneDNN on each call, fp32 leaves AMX idle, autograd
bookkeeping runs for nothing and every op is a Python dispatch. ``prepare`` removes each of
these and keeps the method's contract, ``fn(img1, img2) -> {"flow": (B,2,H,W) float32 px}``:

- eval + BatchNorm folded into the conv before it (exact in fp32);
- channels-last weights and inputs (oneDNN's native layout);
- bf16 where the CPU multiplies bf16 natively (``amx_bf16`` / ``avx512_bf16`` in /proc/cpuinfo):
  conv weights stored in bf16 once, activations under autocast, flow returned as fp32 —
  ``relative_error`` measures what that costs against fp32;
- ``torch.compile`` with inductor freezing (weights become constants, conv+activation fused,
  weights pre-packed); compile is lazy per input shape and its one-off time is in
  ``first_call_s``. Inductor's cache lives in ``$TORCHINDUCTOR_CACHE_DIR`` (default
  ``~/.cache/miburi/inductor``), so a rerun compiles from cache;
- ``onnxruntime``: the network exported once per input shape (fp32 only).

Replicate padding to a multiple of 64 happens inside the network; compiled, it is one fused
kernel per resolution. The streaming case (one new frame per call) is :class:`StreamingFlow`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import torch
import torch.nn as nn

from miburi.errors import MiburiError
from miburi.flow.inference import FlowOnly, inference_copy, take_prior
from miburi.flow.pooled import pool_flow
from miburi.flow.precision import cpu_has_bf16

PRECISIONS = ("auto", "fp32", "bf16")
BACKENDS = ("auto", "eager", "compile", "onnxruntime")
def use_inductor_cache() -> str:
    """Point inductor at a persistent cache (unless the user chose one) so reruns skip compiling."""
    default = Path(os.environ.get("MIBURI_CACHE", Path.home() / ".cache" / "miburi")) / "inductor"
    return os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(default))


RECOMPILE_LIMIT = 64


def _compile(flow: FlowOnly):
    """torch.compile with inductor freezing, as a function of (img1, img2).

    Inductor reads `freezing` from its global config when a graph compiles (lazily, on a call;
    torch.compile's options= does not reach it), so each call runs under the patch. Dynamo keys
    its cache on the code object, so every prepared network x input shape is one more entry for
    FlowOnly.forward; past dynamo's limit (8) it would silently run eager, hence a higher one.
    """
    import torch._dynamo.config as dynamo_config
    import torch._inductor.config as inductor_config

    use_inductor_cache()
    dynamo_config.recompile_limit = max(dynamo_config.recompile_limit, RECOMPILE_LIMIT)
    compiled = torch.compile(flow, dynamic=False)

    def run(*tensors: torch.Tensor) -> torch.Tensor:
        with inductor_config.patch(freezing=True):
            return compiled(*tensors)

    return run


class PreparedFlow(nn.Module):
    """The prepared method; ``info`` says what was chosen and why, ``first_call_s`` per shape."""

    def __init__(self, flow: FlowOnly, *, backend: str, fallback: bool, info: dict,
                 prior: nn.Module | None = None, prior_pool: int = 1) -> None:
        super().__init__()
        self.flow = flow
        self.prior, self.prior_pool = prior, prior_pool  # a refining network's classical stage, run eager
        self.backend, self.precision = backend, "bf16" if flow.bf16 else "fp32"
        self.channels_last = backend != "onnxruntime"
        self.fallback = fallback  # "auto": a compile failure falls back to eager instead of raising
        self.info = {**info, "backend": backend, "precision": self.precision}
        self.first_call_s: dict[tuple[int, ...], float] = {}
        run = flow
        if backend == "compile":
            run = _compile(flow)
        elif backend == "onnxruntime":
            from .onnx_export import OnnxFlow

            run = OnnxFlow(flow, threads=info.get("threads"))
        object.__setattr__(self, "_run", run)  # a plain attribute: not a second child module

    @property
    def memory_format(self) -> torch.memory_format:
        return torch.channels_last if self.channels_last else torch.contiguous_format

    def forward(self, img1: torch.Tensor, img2: torch.Tensor) -> dict[str, torch.Tensor]:
        fmt = self.memory_format
        img1, img2 = img1.contiguous(memory_format=fmt), img2.contiguous(memory_format=fmt)
        shape = tuple(img1.shape)
        with torch.inference_mode():
            if self.prior is None:
                return {"flow": self._network(shape, img1, img2)}
            prior, warped, extra = self.prior(img1, img2)
            residual = self._network(shape, img1, warped.contiguous(memory_format=fmt),
                                     extra.contiguous(memory_format=fmt))
            return {"flow": pool_flow(residual + prior, self.prior_pool)}

    def _network(self, shape: tuple[int, ...], *tensors: torch.Tensor) -> torch.Tensor:
        """The network's flow; its first call per input shape is timed (and may fall back)."""
        if shape in self.first_call_s:
            return self._run(*tensors)
        t0 = time.perf_counter()
        try:
            flow = self._first_call(*tensors)
        except Exception as exc:  # noqa: BLE001 - inductor/ORT failures have many types
            if not self.fallback or isinstance(exc, (ValueError, MiburiError)):
                raise
            self._fall_back(exc)
            flow = self._run(*tensors)
        self.first_call_s[shape] = time.perf_counter() - t0
        return flow

    def _first_call(self, *tensors: torch.Tensor) -> torch.Tensor:
        if self.backend != "compile":
            return self._run(*tensors)
        from torch._dynamo.utils import counters

        graphs = counters["stats"]["unique_graphs"]
        flow = self._run(*tensors)
        if counters["stats"]["unique_graphs"] == graphs:  # dynamo gave up and ran eager
            raise RuntimeError(f"torch.compile did not compile shape {tuple(tensors[0].shape)} "
                               f"(dynamo's recompile limit of {torch._dynamo.config.recompile_limit} reached?)")
        return flow

    def _fall_back(self, exc: Exception) -> None:
        reason = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
        self.info.update(backend="eager", fallback=f"{self.backend} failed ({reason[:200]})")
        self.backend = "eager"
        object.__setattr__(self, "_run", self.flow)


def _resolve(model: nn.Module, precision: str, backend: str) -> tuple[str, str]:
    if precision not in PRECISIONS:
        raise MiburiError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if backend not in BACKENDS:
        raise MiburiError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "onnxruntime" and precision == "bf16":
        raise MiburiError("the onnxruntime backend runs fp32 only on CPU; use --precision fp32 or another backend")
    if precision == "auto":
        precision = "bf16" if cpu_has_bf16() and backend != "onnxruntime" else "fp32"
    if backend == "auto":
        backend = "compile"
    return precision, backend


def prepare(model: nn.Module, *, precision: str = "auto", backend: str = "auto",
            size: tuple[int, int] | None = None, threads: int | None = None) -> nn.Module:
    """The method ready for fast inference, same call and output contract (``{"flow"}`` only).

    ``size=(H, W)`` compiles / exports for that input now (batch 1) instead of on the first call.
    ``threads`` sets torch's (process-wide) intra-op thread count. ``backend="auto"`` compiles and
    falls back to eager if compiling fails (``info["fallback"]`` says why). Methods without
    parameters (the classical ones run in OpenCV) come back unchanged.
    """
    if threads is not None:
        if threads < 1:
            raise MiburiError(f"threads must be >= 1, got {threads}")
        torch.set_num_threads(threads)
    if not any(True for _ in model.parameters()):
        return model.eval()
    explicit = backend
    precision, backend = _resolve(model, precision, backend)
    flow, folded = inference_copy(model, bf16=precision == "bf16", channels_last=backend != "onnxruntime")
    prior, prior_pool = take_prior(flow)
    info = {"model": getattr(model, "model_name", type(model).__name__), "width": getattr(model, "width", None),
            "bn_folded": folded, "threads": torch.get_num_threads(), "bf16_native": cpu_has_bf16()}
    if prior is not None:
        info["prior"] = prior.name
    prepared = PreparedFlow(flow, backend=backend, fallback=explicit == "auto", info=info, prior=prior,
                            prior_pool=prior_pool)
    if size is not None:
        h, w = size
        x = torch.rand(1, 3, int(h), int(w))
        prepared(x, x)
    return prepared


class StreamingFlow:
    """Flow between consecutive frames of one camera stream.

    Each frame is converted (uint8 HWC -> float [0,1], in the method's memory layout) straight
    into one of two buffers allocated once per resolution; the previous frame's buffer is kept,
    so a new frame costs one conversion and one forward, with no re-allocation and no
    re-normalising of the previous frame. Buffers alternate, so the tensor handed to the method
    as "previous" is never overwritten while in use.
    """

    def __init__(self, method: nn.Module) -> None:
        self.method = method
        self._fmt = getattr(method, "memory_format", torch.contiguous_format)
        self._bufs: list[torch.Tensor] = []
        self._prev: int | None = None  # index of the buffer holding the previous frame
        self.allocations = 0  # times the buffers were (re)allocated: once per resolution

    def reset(self) -> None:
        """Forget the previous frame (a cut in the stream)."""
        self._prev = None

    def _load(self, frame) -> int:
        src = torch.as_tensor(frame)
        if src.dtype != torch.uint8 or src.dim() != 3 or src.shape[2] != 3:
            raise ValueError(f"need a uint8 (H,W,3) RGB frame, got {src.dtype} {tuple(src.shape)}")
        h, w = src.shape[:2]
        if not self._bufs or self._bufs[0].shape[-2:] != (h, w):
            self._bufs = [torch.empty(1, 3, h, w).contiguous(memory_format=self._fmt) for _ in range(2)]
            self._prev = None
            self.allocations += 1
        i = 0 if self._prev is None else 1 - self._prev
        torch.mul(src.permute(2, 0, 1).unsqueeze(0), 1.0 / 255.0, out=self._bufs[i])
        return i

    def push(self, frame) -> torch.Tensor | None:
        """Flow (2,H,W) float32 px from the previous frame to `frame`; None for the first frame."""
        i = self._load(frame)
        prev, self._prev = self._prev, i
        if prev is None:
            return None
        with torch.inference_mode():
            return self.method(self._bufs[prev], self._bufs[i])["flow"][0]
