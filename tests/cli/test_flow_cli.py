"""The flow commands end to end, and every bad input as a one-line error with status 2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from miburi.cli.main import main
from miburi.flow import io
from miburi.flow.data.synth_render import pair_rng, render_pair


@pytest.fixture(scope="module")
def pairs_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("pairs")
    for i in range(2):
        pair = render_pair(pair_rng(7, i), width=96, height=64)
        d = root / f"sample{i}"
        io.write_image(d / "frame1.png", pair.img1)
        io.write_image(d / "frame2.png", pair.img2)
        io.write_flo(d / "flow.flo", pair.flow)
    return root


def run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_eval_tvl1_on_pairs_writes_json(pairs_root, tmp_path, capsys):
    js = tmp_path / "r.json"
    code, out, _ = run(["flow", "eval", "--model", "tvl1", "--dataset", f"pairs:{pairs_root}", "--json", str(js)], capsys)
    assert code == 0 and "mean EPE" in out
    data = json.loads(js.read_text())
    assert data["model"] == "tvl1"
    assert [s["name"] for s in data["samples"]] == ["sample0", "sample1"]
    assert data["mean_epe"] == pytest.approx(np.mean([s["epe"] for s in data["samples"]]))
    assert all(s["seconds"] > 0 for s in data["samples"])


def test_zero_method_epe_is_mean_flow_magnitude(pairs_root, tmp_path, capsys):
    js = tmp_path / "z.json"
    assert run(["flow", "eval", "--model", "zero", "--dataset", f"pairs:{pairs_root}", "--json", str(js)], capsys)[0] == 0
    flow = io.read_flo(pairs_root / "sample0" / "flow.flo")
    assert json.loads(js.read_text())["samples"][0]["epe"] == pytest.approx(np.linalg.norm(flow, axis=-1).mean(), rel=1e-4)


def test_infer_writes_flo_and_png(pairs_root, tmp_path, capsys):
    d = pairs_root / "sample0"
    flo, png = tmp_path / "f.flo", tmp_path / "f.png"
    code, out, _ = run(["flow", "infer", "--model", "dis-fast", str(d / "frame1.png"), str(d / "frame2.png"), "--out", str(flo), "--viz", str(png)], capsys)
    assert code == 0
    assert io.read_flo(flo).shape == (64, 96, 2)
    assert io.read_image(png).shape == (64, 96, 3)


def test_models_lists_all_with_params(capsys):
    code, out, _ = run(["flow", "models", "--width", "0.25", "--size", "64x64", "--json"], capsys)
    rows = json.loads(out)
    assert code == 0 and len(rows) == 19
    assert all(r["params"] > 0 and r["gflops"] > 0 for r in rows)


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["flow", "infer", "--model", "zero", "/nonexistent/a.png", "/nonexistent/b.png"], "/nonexistent/a.png"),
        (["flow", "infer", "--model", "flownetz", "a.png", "b.png"], "unknown flow method 'flownetz'"),
        (["flow", "eval", "--model", "zero", "--dataset", "pairs:/nonexistent/root"], "/nonexistent/root"),
        (["flow", "infer", "--model", "flownets", "--width", "-1", "a", "b"], None),
    ],
)
def test_bad_input_is_one_line_status_2(argv, needle, capsys):
    with pytest.raises(SystemExit) if "-1" in argv else _nullcontext():
        code, _, err = run(argv, capsys)
        assert code == 2
        assert err.strip().count("\n") == 0 and needle in err


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_width_zero_is_rejected_by_argparse_with_status_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["flow", "models", "--width", "0"])
    assert exc.value.code == 2
    assert "must be > 0" in capsys.readouterr().err


def test_images_of_different_sizes(tmp_path, capsys):
    io.write_image(tmp_path / "a.png", np.zeros((40, 50, 3), np.uint8))
    io.write_image(tmp_path / "b.png", np.zeros((40, 60, 3), np.uint8))
    code, _, err = run(["flow", "infer", "--model", "zero", str(tmp_path / "a.png"), str(tmp_path / "b.png")], capsys)
    assert code == 2 and "b.png" in err and "differs" in err


def test_truncated_flo_in_dataset_names_file(pairs_root, tmp_path, capsys):
    import shutil

    root = tmp_path / "bad"
    shutil.copytree(pairs_root, root)
    flo = root / "sample1" / "flow.flo"
    flo.write_bytes(flo.read_bytes()[:100])
    code, _, err = run(["flow", "eval", "--model", "zero", "--dataset", f"pairs:{root}"], capsys)
    assert code == 2 and str(flo) in err


def test_wrong_magic_flo_names_file(pairs_root, tmp_path, capsys):
    import shutil

    root = tmp_path / "bad"
    shutil.copytree(pairs_root, root)
    flo = root / "sample0" / "flow.flo"
    flo.write_bytes(b"HEIP" + flo.read_bytes()[4:])  # the real magic reads "PIEH"
    code, _, err = run(["flow", "eval", "--model", "zero", "--dataset", f"pairs:{root}"], capsys)
    assert code == 2 and str(flo) in err and "magic" in err


def test_weights_that_are_a_pickle_are_refused(tmp_path, capsys):
    evil = tmp_path / "w.pt"
    import pickle

    evil.write_bytes(pickle.dumps({"x": object()}))
    code, _, err = run(["flow", "infer", "--model", "flownets", "--weights", str(evil), "a", "b"], capsys)
    assert code == 2 and "w.pt" in err


def test_finite_weights_whose_flow_is_not_finite_are_refused(pairs_root, tmp_path, capsys):
    """Every weight finite, but so large that the activations overflow: the command wrote NaN flow
    and exited 0; the output is checked (one isfinite) and the weights named."""
    import torch

    from miburi.flow.models import create_model
    from miburi.flow.weights import save_weights

    torch.manual_seed(0)
    net = create_model("flownets", width=0.25)
    with torch.no_grad():
        for p in net.parameters():
            p.mul_(1e4)
    weights = tmp_path / "huge.safetensors"
    save_weights(net, weights, {"model": "flownets", "width": 0.25})
    d, flo = pairs_root / "sample0", tmp_path / "f.flo"
    code, _, err = run(["flow", "infer", "--weights", str(weights), str(d / "frame1.png"), str(d / "frame2.png"),
                        "--out", str(flo)], capsys)
    assert code == 2 and err.strip().count("\n") == 0, err
    assert err.startswith(f"miburi: error: {weights}: the network's output is not finite (NaN/inf)"), err
    assert not flo.exists()


@pytest.mark.slow
def test_no_traceback_from_the_real_command(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "miburi", "flow", "infer", "--model", "zero", str(tmp_path / "missing.png"), "x.png"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "missing.png" in proc.stderr


def test_eval_at_a_smaller_size_scores_the_upsampled_field(pairs_root, tmp_path, capsys):
    full, half = tmp_path / "full.json", tmp_path / "half.json"
    base = ["flow", "eval", "--model", "dis-fast", "--dataset", f"pairs:{pairs_root}", "--quiet"]
    assert run([*base, "--json", str(full)], capsys)[0] == 0
    assert run([*base, "--size", "48x32", "--json", str(half)], capsys)[0] == 0
    f, h = json.loads(full.read_text()), json.loads(half.read_text())
    assert h["size"] == "48x32" and f["size"] is None
    assert len(h["samples"]) == 2 and h["mean_epe"] != f["mean_epe"]
    code, _, err = run([*base, "--size", "48"], capsys)
    assert code == 2 and "48" in err
