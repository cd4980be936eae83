"""The prepared inference path keeps the flow contract and the numbers: BN folding is exact,
bf16 stays within a stated error of fp32, compile equals eager, streaming never re-allocates."""

import numpy as np
import pytest
import torch

from miburi.errors import MiburiError
from miburi.flow.classical import create_classical
from miburi.flow.inference import fold_batchnorm, relative_error
from miburi.flow.models import create_model
from miburi.flow.precision import cpu_has_bf16
from miburi.flow.profile import count_flops
from miburi.flow.runtime import StreamingFlow, prepare

BF16_REL_ERR = 3e-2  # max |bf16 - fp32| / max |fp32| for these random-weight nets (measured 0.5-2.4%)


def _pair(h=64, w=96, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(1, 3, h, w, generator=g), torch.rand(1, 3, h, w, generator=g)


def _with_bn_stats(model):
    """Non-trivial running statistics, so folding BatchNorm has something to get wrong."""
    g = torch.Generator().manual_seed(1)
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.copy_(torch.rand(m.num_features, generator=g) * 0.2 - 0.1)
            m.running_var.copy_(torch.rand(m.num_features, generator=g) + 0.5)
            m.weight.data.copy_(torch.rand(m.num_features, generator=g) + 0.5)
    return model.eval()


@torch.inference_mode()
def _ref(model, x1, x2):
    return model(x1, x2)["flow"]


def test_fp32_eager_is_exact_and_folds_batchnorm():
    model = _with_bn_stats(create_model("flownext32", width=0.25))
    x1, x2 = _pair()
    prepared = prepare(model, precision="fp32", backend="eager")
    out = prepared(x1, x2)
    assert set(out) == {"flow"} and out["flow"].shape == (1, 2, 64, 96) and out["flow"].dtype == torch.float32
    assert prepared.info["bn_folded"] > 0
    assert relative_error(out["flow"], _ref(model, x1, x2)) < 1e-5
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules()), "caller's model must be untouched"
    assert fold_batchnorm(create_model("flownets", width=0.25)) == 0  # FlowNetS has no BN


@pytest.mark.parametrize("name", ["flownets", "attflownext32", "spynet"])
def test_bf16_within_stated_error_of_fp32(name):
    model = _with_bn_stats(create_model(name, width=0.25))
    x1, x2 = _pair()
    prepared = prepare(model, precision="bf16", backend="eager")
    flow = prepared(x1, x2)["flow"]
    assert flow.dtype == torch.float32 and prepared.precision == "bf16"
    assert relative_error(flow, _ref(model, x1, x2)) < BF16_REL_ERR


def test_auto_picks_bf16_only_where_the_cpu_has_it():
    prepared = prepare(create_model("flownets", width=0.25), backend="eager")
    assert prepared.precision == ("bf16" if cpu_has_bf16() else "fp32")


def test_flownets_flops_at_384x512_are_31_6_gflop():
    assert abs(count_flops(create_model("flownets"), height=384, width=512) / 1e9 - 31.6) < 0.02 * 31.6


@pytest.mark.slow
def test_compiled_path_equals_eager():
    model = create_model("flownets", width=0.25).eval()
    x1, x2 = _pair()
    prepared = prepare(model, precision="fp32", backend="compile", size=(64, 96))
    assert prepared.backend == "compile" and (1, 3, 64, 96) in prepared.first_call_s
    assert relative_error(prepared(x1, x2)["flow"], _ref(model, x1, x2)) < 1e-4


def test_auto_falls_back_to_eager_when_compile_fails(monkeypatch):
    def broken(*args, **kwargs):
        def run(*a, **k):
            raise RuntimeError("no C++ compiler\nmore detail")
        return run

    monkeypatch.setattr(torch, "compile", broken)
    model = create_model("flownets", width=0.25)
    x1, x2 = _pair()
    auto = prepare(model, precision="fp32")
    assert relative_error(auto(x1, x2)["flow"], _ref(model, x1, x2)) < 1e-5
    assert auto.backend == "eager" and "no C++ compiler" in auto.info["fallback"]
    with pytest.raises(RuntimeError):
        prepare(model, precision="fp32", backend="compile")(x1, x2)


def test_a_compile_that_silently_runs_eager_is_caught(monkeypatch):
    """Past dynamo's recompile limit torch.compile returns eager results without a word."""
    monkeypatch.setattr(torch, "compile", lambda fn, **kw: fn)
    model = create_model("flownets", width=0.25)
    x1, x2 = _pair()
    with pytest.raises(RuntimeError, match="did not compile"):
        prepare(model, precision="fp32", backend="compile")(x1, x2)
    auto = prepare(model, precision="fp32")
    auto(x1, x2)
    assert auto.backend == "eager" and "did not compile" in auto.info["fallback"]


def test_bad_options_and_shapes_are_one_line_errors():
    model = create_model("flownets", width=0.25)
    for kw in ({"precision": "fp16"}, {"backend": "tensorrt"}, {"precision": "bf16", "backend": "onnxruntime"},
               {"threads": 0}):
        with pytest.raises(MiburiError):
            prepare(model, **kw)
    with pytest.raises(ValueError):
        prepare(model, precision="fp32", backend="eager")(torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 96))


def test_classical_methods_pass_through():
    method = create_classical("dis-ultrafast")
    assert prepare(method) is method


def test_streaming_reuses_buffers_and_matches_pairwise():
    prepared = prepare(create_model("flownets", width=0.25), precision="fp32", backend="eager")
    stream = StreamingFlow(prepared)
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 256, (64, 96, 3), dtype=np.uint8) for _ in range(4)]
    assert stream.push(frames[0]) is None
    for prev, cur in zip(frames, frames[1:]):
        flow = stream.push(cur)
        a, b = (torch.from_numpy(f).permute(2, 0, 1)[None].float() / 255 for f in (prev, cur))
        assert flow.shape == (2, 64, 96)
        assert relative_error(flow, prepared(a, b)["flow"][0]) < 1e-6
    assert stream.allocations == 1
    assert stream.push(rng.integers(0, 256, (32, 64, 3), dtype=np.uint8)) is None  # new resolution: restart
    assert stream.allocations == 2
    with pytest.raises(ValueError):
        stream.push(np.zeros((32, 64), np.float32))
