"""`miburi bench` end to end at toy settings: every installed section reports its keys."""

import importlib.util
import json

import pytest

from miburi.bench import sections as sec
from miburi.bench.timing import measure
from miburi.cli.main import main
from miburi.errors import MiburiError

TINY = ["bench", "--models", "flownets@0.25", "--deployed", "flownets@0.25", "--sizes", "96x64",
        "--configs", "fp32:eager,bf16:eager", "--classical", "dis-ultrafast", "--train-size", "96x64",
        "--train-steps", "1", "--repeats", "2", "--warmup", "1", "--matmul-n", "128", "--plot-size", "96x64"]


def test_tiny_bench_writes_json_markdown_and_plot(tmp_path, capsys):
    acc = tmp_path / "acc.json"
    acc.write_text(json.dumps({"metric": "EPE (px)", "values": {"flownets@0.25": 3.1, "dis-ultrafast": 4.0}}))
    out, md, png = tmp_path / "b.json", tmp_path / "b.md", tmp_path / "p.png"
    argv = TINY + ["--json", str(out), "--md", str(md), "--accuracy", str(acc), "--plot", str(png)]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert {"fp32_gflops", "bf16_gflops", "copy_gbps"} <= set(doc["ceilings"])
    assert len(doc["flow"]) == 2
    for row in doc["flow"]:
        assert {"model", "width", "size", "precision", "backend", "ms_median", "gflops", "ratio_to_ceiling",
                "params", "ms_p95", "fps", "rel_err_vs_fp32"} <= set(row), row
        assert row["ms_median"] > 0 and row["gflops"] > 0
    assert doc["classical"][0]["method"] == "dis-ultrafast"
    assert doc["training"]["pairs_per_s"] > 0
    assert doc["profile"]["layers"] and doc["profile"]["forward_ms"] > 0
    for key in ("recognition", "live"):  # present exactly when their code exists
        assert (key in doc) == (importlib.util.find_spec(f"miburi.bench.{key}") is not None)
    assert {p["method"] for p in doc["speed_accuracy"]["points"]} == {"flownets@0.25", "dis-ultrafast"}
    assert png.stat().st_size > 0
    text = md.read_text()
    assert "torch " in text and "threads" in text and "load " in text and "| flownets | 0.25 | 96x64 |" in text


def test_sections_select_with_dependencies_and_skip_missing_modules(monkeypatch):
    monkeypatch.setattr(sec, "SECTION_MODULES", sec.SECTION_MODULES + ("miburi.bench.not_written_yet",))
    installed = sec.installed_sections()
    assert [s.key for s in installed][:3] == ["ceilings", "flow", "classical"]
    assert [s.key for s in sec.select(installed, ["flow"])] == ["ceilings", "flow"]
    with pytest.raises(MiburiError):
        sec.select(installed, ["nope"])


def test_bad_flags_are_one_line_errors(capsys):
    for extra in (["--configs", "bf16:onnxruntime"], ["--models", "nonet"], ["--classical", "lk"],
                  ["--repeats", "0"], ["--deployed", "flownets@x"]):
        assert main(["bench", *extra]) == 2
    assert capsys.readouterr().err.count("miburi: error:") == 5


def test_measure_stops_slow_rows_after_min_repeats():
    import time

    r = measure(lambda: time.sleep(0.02), warmup=0, repeats=50, max_seconds=0.01, min_repeats=3)
    assert r["repeats"] == 3 and r["ms_median"] >= 20 and r["ms_p95"] >= r["ms_median"]
