"""ONNX export and the onnxruntime backend compute the flow PyTorch computes."""

import pytest
import torch

pytest.importorskip("onnxruntime", reason="onnxruntime not installed (pip install 'miburi[onnx]')")
pytest.importorskip("onnxscript", reason="onnxscript not installed (pip install 'miburi[onnx]')")

from miburi.cli.main import main  # noqa: E402
from miburi.flow.inference import relative_error  # noqa: E402
from miburi.flow.models import create_model  # noqa: E402
from miburi.flow.onnx_export import run_session, session  # noqa: E402
from miburi.flow.runtime import prepare  # noqa: E402
from miburi.flow.weights import save_weights  # noqa: E402


def _pair(h, w, seed):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(1, 3, h, w, generator=g), torch.rand(1, 3, h, w, generator=g)


def test_export_cli_writes_a_file_matching_pytorch_within_1e_4(tmp_path, capsys):
    torch.manual_seed(0)
    model = create_model("flownets", width=0.25).eval()
    weights = tmp_path / "net.safetensors"
    save_weights(model, weights, {"model": "flownets", "width": 0.25})
    out = tmp_path / "f.onnx"
    assert main(["export", "onnx", "--weights", str(weights), "--size", "96x64", "--out", str(out)]) == 0
    assert "max relative difference" in capsys.readouterr().out and out.exists()
    x1, x2 = _pair(64, 96, seed=5)  # a pair the exporter's own check never saw
    with torch.inference_mode():
        ref = model(x1, x2)["flow"]
    assert relative_error(run_session(session(out), x1, x2), ref) < 1e-4


@pytest.mark.slow
def test_onnxruntime_backend_matches_pytorch_within_1e_4():
    model = create_model("attflownext32", width=0.25).eval()
    x1, x2 = _pair(75, 100, seed=1)  # odd size: padding and attention resize are in the graph
    with torch.inference_mode():
        ref = model(x1, x2)["flow"]
    prepared = prepare(model, precision="auto", backend="onnxruntime")
    assert prepared.precision == "fp32"
    assert relative_error(prepared(x1, x2)["flow"], ref) < 1e-4


def test_export_refuses_classical_and_bad_names(tmp_path, capsys):
    assert main(["export", "onnx", "--model", "tvl1", "--size", "96x64", "--out", str(tmp_path / "a.onnx")]) == 2
    assert main(["export", "onnx", "--model", "flownets", "--size", "96x64", "--out", str(tmp_path / "a.txt")]) == 2
    err = capsys.readouterr().err
    assert err.count("miburi: error:") == 2 and not (tmp_path / "a.onnx").exists()
