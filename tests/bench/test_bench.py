"""`miburi bench` end to end at toy settings: every installed section reports its keys."""

import json
from pathlib import Path

import pytest

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.flow.precision import cpu_has_bf16
from miburi.perf import sections as sec
from miburi.perf.timing import measure

REPO = Path(__file__).resolve().parents[2]

TINY = ["bench", "--models", "flownets@0.25", "--deployed", "flownets@0.25", "--zoo", "spynet@0.25", "--sizes", "96x64",
        "--configs", "fp32:eager,bf16:eager", "--classical", "dis-ultrafast", "--train-size", "96x64",
        "--train-steps", "1", "--repeats", "2", "--warmup", "1", "--matmul-n", "128", "--plot-size", "96x64"]


def test_tiny_bench_writes_json_markdown_and_plot(tmp_path, capsys):
    acc = tmp_path / "acc.json"
    acc.write_text(json.dumps({"metric": "EPE (px)", "values": {"flownets@0.25": 3.1, "dis-ultrafast": 4.0}}))
    out, md, png = tmp_path / "b.json", tmp_path / "b.md", tmp_path / "p.png"
    argv = TINY + ["--json", str(out), "--md", str(md), "--accuracy", str(acc), "--plot", str(png),
                   "--sections", "ceilings,flow,classical,training,profile"]  # recognition, live: tests below
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert {"fp32_gflops", "bf16_gflops", "copy_gbps"} <= set(doc["ceilings"])
    focus = [r for r in doc["flow"] if r["model"] == "flownets" and r["batch"] == 1]
    batched = [r for r in doc["flow"] if r["batch"] == 16]  # the deployed network, a clip's pairs at a time
    zoo = [r for r in doc["flow"] if r["model"] == "spynet"]
    n_configs = 2 if cpu_has_bf16() else 1  # without bf16 units the bf16 row is the fp32 one
    assert len(focus) == n_configs and len(batched) == n_configs and len(zoo) == 1  # the zoo network: one config only
    assert zoo[0]["backend"] == "eager" and zoo[0]["width"] == 0.25
    assert all(r["model"] == "flownets" and r["gflops"] == focus[0]["gflops"] for r in batched)  # per pair
    for row in doc["flow"]:
        assert {"model", "width", "size", "precision", "backend", "ms_median", "gflops", "ratio_to_ceiling",
                "params", "ms_p95", "fps", "rel_err_vs_fp32"} <= set(row), row
        assert row["ms_median"] > 0 and row["gflops"] > 0
    assert doc["classical"][0]["method"] == "dis-ultrafast"
    assert doc["training"]["pairs_per_s"] > 0
    assert doc["profile"]["layers"] and doc["profile"]["forward_ms"] > 0
    assert "recognition" not in doc and "live" not in doc  # not selected (their own tests are below)
    assert {p["method"] for p in doc["speed_accuracy"]["points"]} == {"flownets@0.25", "dis-ultrafast"}
    assert png.stat().st_size > 0
    text = md.read_text()
    assert "torch " in text and "threads" in text and "load " in text and "| flownets | 0.25 | 96x64 |" in text


def test_sections_select_with_dependencies_and_skip_missing_modules(monkeypatch):
    monkeypatch.setattr(sec, "SECTION_MODULES", sec.SECTION_MODULES + ("miburi.perf.not_written_yet",))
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


def _section_ctx(monkeypatch, tmp_path, **overrides):
    """A quick-config Context at toy sizes, with no shipped model (an untrained TSN is timed)."""
    from miburi.perf import recognition
    from miburi.perf.env import environment

    monkeypatch.setenv("MIBURI_MODELS", str(tmp_path / "no-models"))
    monkeypatch.setattr(recognition, "CLIP_SIZE", (160, 120))
    monkeypatch.setattr(recognition, "CLIP_FRAMES", 30)
    monkeypatch.setattr(recognition, "FLOW_SIZE", (80, 60))
    monkeypatch.setattr(recognition, "INPUT_SIZE", 32)
    monkeypatch.setattr(recognition, "SNIPPETS", 3)
    base = {"deployed": ("flownets", 0.25), "classical": ["dis-fast", "tvl1"], "repeats": 2, "warmup": 1,
            "max_seconds": 1.0}
    cfg = sec.BenchConfig.quick_config(**{**base, **overrides})
    return sec.Context(config=cfg, env=environment(), log=lambda msg: None)


def _positive(*values):
    import math

    return all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in values)


def test_recognition_times_clip_to_class_per_pipeline_with_tvl1_ratio(monkeypatch, tmp_path):
    from miburi.perf import recognition

    ctx = _section_ctx(monkeypatch, tmp_path, quick=False, models=[])
    rows = recognition.run(ctx)
    assert [r["pipeline"] for r in rows] == ["tsn/dis-fast", "tsn-bninception/dis-fast", "tsn/flownets@0.25", "tsn/tvl1"]
    for r in rows:
        assert "error" not in r, r
        assert {"pipeline", "seconds_per_clip", "flow_s", "tsn_s", "resize_s", "flow_size", "pool", "frames",
                "runs", "tsn", "speedup_vs_tvl1"} <= set(r), r
        assert _positive(r["seconds_per_clip"], r["flow_s"], r["tsn_s"], r["runs"], r["speedup_vs_tvl1"])
        assert r["resize_s"] >= 0 and r["frames"] == 30 and r["clip"] == "160x120"
        assert (r["tsn"], r["flow_size"], r["pool"]) == ("untrained", "80x60", 2)
    assert rows[-1]["runs"] == 1 and rows[-1]["speedup_vs_tvl1"] == 1.0  # TV-L1: one run, the baseline
    assert rows[2]["flow_weights"] == "untrained" and rows[0]["flow_weights"] is None
    assert rows[1]["backbone"] == "bninception" and rows[1]["input_size"] == 224  # the paper's backbone
    text = recognition.markdown(rows, ctx)
    assert "| tsn/dis-fast | untrained |" in text and "TV-L1" in text and "load " in text


def test_recognition_times_each_zoo_network_at_the_deployed_width_once(monkeypatch, tmp_path):
    from miburi.perf import recognition

    ctx = _section_ctx(monkeypatch, tmp_path, quick=False, models=[("flownets", 1.0)], classical=["dis-fast"],
                       zoo=[("spynet", 0.25), ("spynet", 1.0), ("flownets", 0.25)])
    methods, _ = recognition.plan(ctx.config)
    assert methods == [("dis-fast", None), ("flownets", 0.25), ("spynet", 0.25)]  # width 1: not at the deployed width
    rows = recognition.run(ctx)
    spy = next(r for r in rows if r["pipeline"] == "tsn/spynet@0.25")
    assert "error" not in spy and spy["runs"] == 1 and spy["warmup"] == 0
    assert next(r for r in rows if r["pipeline"] == "tsn/flownets@0.25")["runs"] >= 2  # the deployed one: repeated
    assert "zoo networks timed once" in recognition.markdown(rows, ctx)


def test_recognition_quick_skips_tvl1_and_says_so(monkeypatch, tmp_path):
    from miburi.perf import recognition

    ctx = _section_ctx(monkeypatch, tmp_path, classical=["dis-medium", "tvl1"], models=[("flownets", 1.0)])
    methods, notes = recognition.plan(ctx.config)
    assert methods == [("dis-medium", None), ("flownets", 0.25)]  # quick: the deployed network only
    assert any("tvl1 skipped in quick mode" in n for n in notes) and any("dis-fast not timed" in n for n in notes)
    clip = recognition.bench_clip()
    assert clip.shape == (30, 120, 160, 3) and clip.dtype.name == "uint8"
    rows = recognition.run(ctx)
    assert [r["pipeline"] for r in rows] == ["tsn/dis-medium", "tsn/flownets@0.25"]
    assert all("speedup_vs_tvl1" not in r for r in rows)
    text = recognition.markdown(rows, ctx)
    assert "skipped in quick mode" in text and "no speed ratio" in text


@pytest.mark.slow
def test_live_streams_a_scene_through_miburi_run(monkeypatch, tmp_path):
    from miburi.perf import live

    monkeypatch.setattr(live, "SIZE", (160, 120))
    ctx = _section_ctx(monkeypatch, tmp_path)
    r = live.run(ctx)
    assert {"fps", "latency_ms_p50", "latency_ms_p95", "cpu_cores_used", "frames", "seconds", "commands",
            "stage_ms", "model"} <= set(r)
    assert r["model"] == "untrained" and r["script"] == live.QUICK_SCRIPT and r["size"] == "160x120"
    assert r["frames"] > 10 and _positive(r["fps"], r["seconds"], r["cpu_cores_used"], r["cpu_share_of_all"])
    assert r["stage_ms"]["flow"] > 0 and r["stage_ms"]["decode"] > 0
    if r["commands"]:
        assert _positive(r["latency_ms_p50"], r["latency_ms_p95"]) and r["latency_ms_p95"] >= r["latency_ms_p50"]
    else:
        assert r["latency_ms_p50"] is None and r["latency_ms_p95"] is None
    text = live.markdown(r, ctx)
    assert "fps (sustained)" in text and "load " in text and ("not measured" in text) == (not r["commands"])


def test_recognition_uses_the_shipped_tsn_for_every_flow(monkeypatch, tmp_path):
    from miburi.gesture.tsn.model import TSN
    from miburi.gesture.tsn.modeldir import save_model_dir
    from miburi.perf import recognition

    ctx = _section_ctx(monkeypatch, tmp_path, classical=["dis-medium"], quick=False, models=[])
    card = {**recognition.untrained_card("dis-medium"), "flow": {"method": "dis-medium", "size": [64, 48], "pool": 1},
            "segments": 7, "length": 10}  # the shipped recipe's snippets, not the untrained stand-in's 5 fields
    save_model_dir(tmp_path / "models" / "gesture", TSN(len(card["classes"]), backbone="small", segments=7, length=10),
                   card)
    monkeypatch.setenv("MIBURI_MODELS", str(tmp_path / "models"))
    rows = recognition.run(ctx)
    assert [(r["pipeline"], r["tsn"], r["flow_weights"], r["flow_size"], r["pool"]) for r in rows] == [
        ("tsn/dis-medium", "shipped", None, "64x48", 1), ("tsn-bninception/dis-medium", "untrained", None, "64x48", 1),
        ("tsn/flownets@0.25", "shipped", "untrained", "64x48", 1)]
    assert not [r for r in rows if "error" in r]  # the paper's backbone reads the shipped model's 20-channel stacks
    assert "TSN untrained" not in recognition.markdown(rows, ctx)


def test_default_zoo_is_every_network_at_width_one_and_the_deployed_width():
    from miburi.cli.bench import build_config
    from miburi.cli.main import build_parser
    from miburi.flow.models import list_models

    cfg = build_config(build_parser().parse_args(["bench"]))
    assert set(cfg.zoo) == {(m, w) for m in list_models() for w in (1.0, 0.5)}
    assert cfg.zoo_configs == [("bf16", "eager")] and ("flownets", 1.0) in cfg.models
    assert build_config(build_parser().parse_args(["bench", "--quick"])).zoo == []
    assert build_config(build_parser().parse_args(["bench", "--zoo", "none"])).zoo == []


def test_networks_with_an_accuracy_value_are_timed_for_the_plot(tmp_path):
    from miburi.cli.bench import build_config
    from miburi.cli.main import build_parser

    acc = tmp_path / "acc.json"
    acc.write_text(json.dumps({"values": {"flownets@0.25": 3.0, "dis-medium": 2.3}}))
    cfg = build_config(build_parser().parse_args(["bench", "--zoo", "none", "--accuracy", str(acc)]))
    assert cfg.zoo == [("flownets", 0.25)]


def test_zoo_sizes_flag():
    from miburi.cli.bench import build_config
    from miburi.cli.main import build_parser

    parse = build_parser().parse_args
    assert build_config(parse(["bench"])).zoo_sizes == [(320, 240)]
    assert build_config(parse(["bench", "--zoo-sizes", "all"])).zoo_sizes == [(320, 240), (512, 384), (640, 480)]
    assert build_config(parse(["bench", "--sizes", "96x64", "--zoo-sizes", "all"])).zoo_sizes == [(96, 64)]
    assert build_config(parse(["bench", "--zoo-sizes", "640x480"])).zoo_sizes == [(640, 480)]


def test_bf16_rows_become_fp32_rows_on_a_cpu_without_bf16_units(monkeypatch):
    import miburi.flow.precision as precision
    from miburi.perf.flow_nets import _cpu_configs

    both = [("fp32", "eager"), ("bf16", "eager"), ("bf16", "compile")]
    monkeypatch.setattr(precision, "cpu_has_bf16", lambda: False)
    assert _cpu_configs(both) == [("fp32", "eager"), ("fp32", "compile")]
    monkeypatch.setattr(precision, "cpu_has_bf16", lambda: True)
    assert _cpu_configs(both) == both


def test_tsn_runtime_times_every_member_and_checks_each_runtime_against_torch(tmp_path, monkeypatch):
    models = tmp_path / "models"  # the fusion as the shipped model: every member must be timed
    models.mkdir()
    (models / "gesture").symlink_to(REPO / "models" / "gesture_fusion")
    monkeypatch.setenv("MIBURI_MODELS", str(models))
    out = tmp_path / "b.json"
    assert main(["bench", "--sections", "tsn_runtime", "--repeats", "1", "--warmup", "0", "--json", str(out),
                 "--md", str(tmp_path / "b.md")]) == 0
    rows = json.loads(out.read_text())["tsn_runtime"]
    timed = [r for r in rows if "ms_per_clip" in r]
    assert [r["backend"] for r in timed][:2] == ["torch (channels-last)", "onnxruntime"]
    assert timed[0]["members"] == 2 and timed[0]["vs_torch"] == 1.0  # the fusion's two members
    assert max(r["max_abs_diff"] for r in timed) < 1e-3
