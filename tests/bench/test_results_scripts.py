"""The results scripts' pure parts: the equal-budget step and the paper-claim verdicts."""

import json
import types
from pathlib import Path

import pytest
from bench_scripts import load

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def flow():
    return load("results_flow")


@pytest.fixture(scope="module")
def gesture():
    """The command and its parts (bench/table4) in one namespace; `.run` and `.timing` are the
    modules to monkeypatch (a part looks its helpers up in its own module)."""
    command = load("results_gesture")
    import importlib

    parts = {m: importlib.import_module(f"table4.{m}") for m in
             ("catalog", "run", "records", "timing", "quality", "findings", "report")}
    names = {k: v for mod in parts.values() for k, v in vars(mod).items() if not k.startswith("_")}
    return types.SimpleNamespace(**{**names, "run": parts["run"], "timing": parts["timing"]},
                                 parse_args=command.parse_args, main=command.main)


def test_curves_and_the_deepest_shared_step(flow, tmp_path):
    for m, steps in {"flownets": [1000, 2000, 3000], "flownext32": [1000, 2000]}.items():
        (tmp_path / m).mkdir()
        lines = [{"step": s, "loss": 1.0} for s in steps] + [{"step": s, "val_epe": 7.0 - s / 1000} for s in steps]
        (tmp_path / m / "log.jsonl").write_text("\n".join(json.dumps(x) for x in lines))
    curve = flow.curves(tmp_path, ["flownets", "flownext32", "attflownext32"])
    assert set(curve) == {"flownets", "flownext32"} and curve["flownets"][3000] == 4.0
    assert flow.common_step(curve) == 2000
    assert flow.common_step({}) is None


def test_flow_claims_use_the_equal_budget_epe_and_the_plateau_rule(flow):
    rows = {k: {"method": k, "seconds": 0.01, "params": 1e6, "col": 9.0}
            for k in ("flownets", "flownext32", "attflownext32", "midflownext32")}
    rows["zero"] = {"method": "zero flow", "seconds": 0.0, "params": 0, "col": 6.0}
    at = {"flownets": 5.0, "flownext32": 4.0, "attflownext32": 5.9, "midflownext32": 5.95}
    out = "\n".join(flow.claims(rows, "col", at=at))
    assert "FlowNeXt32 beats FlowNetS on Chairs (paper 2.58 vs 2.71): here 4.00 vs 5.00 -> **holds**" in out
    # one network off the plateau (FlowNeXt32), one on it (within 5 % of zero flow 6.0)
    assert ("AttFlowNeXt32 beats FlowNeXt32 (paper 1.94 vs 2.58): here 5.90 vs 4.00 -> **does not hold at this "
            "budget** only in the sense that FlowNeXt32 left the initial plateau sooner") in out
    both = "\n".join(flow.claims(rows, "col", at={**at, "flownext32": 5.8}))
    assert "MidFlowNeXt32 beats FlowNeXt32 (paper 1.74 vs 2.58): here 5.95 vs 5.80 -> **not testable**" in both


def test_flow_cost_claims_compare_runtime_and_size_with_flownext32(flow):
    rows = {"flownext32": {"seconds": 0.020, "params": 1.19e6}, "attflownext32": {"seconds": 0.030, "params": 2.48e6},
            "midflownext32": {"seconds": 0.041, "params": 3.31e6}}
    out = "\n".join(flow.cost_claims(rows))
    assert "AttFlowNeXt32 lowers runtime vs FlowNeXt32 (paper 0.06 vs 0.066 s): here 30 vs 20 ms -> **does not hold**" in out
    assert "AttFlowNeXt32 lowers parameters vs FlowNeXt32 (paper 26.8 vs 33.8M): here 2.5 vs 1.2 M -> **does not hold**" in out
    assert "MidFlowNeXt32 raises parameters vs FlowNeXt32 (paper 51.2 vs 33.8M): here 3.3 vs 1.2 M -> **holds**" in out
    assert "MidFlowNeXt32 lowers runtime" in out and "AttMidFlowNeXt32" not in out  # not in rows: not claimed


def test_gesture_findings_quote_the_papers_table_iv(gesture):
    def row(name, acc):
        return {"row": name, "test": {"accuracy": acc, "seconds_per_video": 1.0}, "unseen": {"accuracy": acc}}

    assert gesture.PAPER["idt"] == (98.3, 27.1) and gesture.PAPER["tvl1"] == (96.9, 11.1)
    assert gesture.PAPER["flownets"] == (73.9, 1.7) and gesture.PAPER["flownets-e2e"] == (73.9, 1.7)
    out = "\n".join(gesture.findings([row("dis-medium", 0.8), row("dis-fast", 0.6), row("idt", 0.7),
                                      row("flownets", 0.2), row("flownets-e2e", 0.5)]))
    assert "TSN/DIS-medium beats TSN/DIS-fast" in out and "80.0 vs 60.0 % on unseen people -> **holds**" in out
    assert "iDT+FV+SVM is more accurate than TSN (TSN / DIS-medium) (paper, TSN/TV-L1: 98.3 vs 96.9): here 70.0 vs 80.0" in out
    assert "end-to-end training helps TSN / FlowNetS" in out and "50.0 vs 20.0" in out
    # an end-to-end row is compared with another network's only when that one has its end-to-end row too
    out = "\n".join(gesture.findings([row("flownext32", 0.3), row("flownext32-e2e", 0.1), row("midflownext32", 0.2)]))
    assert "TSN/MidFlowNeXt32 beats TSN/FlowNeXt32 (paper 96.9 vs 92.1): here 20.0 vs 30.0" in out
    out = "\n".join(gesture.findings([row("flownext32", 0.7), row("flownext32-bninception", 0.75)]))
    assert "small vs BN-Inception (the paper's) over the same FlowNeXt32 flow: 70.0 vs 75.0 %" in out
    small = {**row("flownext32", 0.7), "epochs": 80, "train_seconds": 1080}
    big = {**row("flownext32-bninception", 0.75), "epochs": 40, "train_seconds": 3300}
    small["test"]["breakdown"], big["test"]["breakdown"] = {"tsn": 0.15}, {"tsn": 0.6}
    out = "\n".join(gesture.findings([small, big]))
    assert "(TSN alone 0.15 vs 0.60 s; training 80 epochs 18 min vs 40 epochs 55 min)" in out
    assert gesture.LABEL["flownext32-bninception"] == "TSN (BN-Inception) / FlowNeXt32"


def test_gesture_findings_need_a_difference_beyond_noise(gesture):
    def row(name, right: list[int]):
        correct = {f"c{i}": r for i, r in enumerate(right)}
        return {"row": name, "test": {"accuracy": 0.5, "seconds_per_video": 1.0},
                "unseen": {"accuracy": sum(right) / len(right), "videos": len(right), "correct": correct}}

    # McNemar counts only the clips the two rows disagree on: 1 win and 0 losses is p = 1
    a, b = row("dis-medium", [1] * 50 + [0] * 50), row("dis-fast", [1] * 49 + [0] * 51)
    p, how = gesture.p_value(a, b)
    assert p == 1.0 and how == "McNemar over 100 clips"
    out = "\n".join(gesture.findings([a, b]))
    assert "50.0 vs 49.0 % on unseen people -> **not shown**: the difference is within noise" in out
    # 12 wins, 0 losses: p = 2 / 2**12
    b = row("dis-fast", [1] * 38 + [0] * 62)
    assert abs(gesture.p_value(a, b)[0] - 2 / 2 ** 12) < 1e-12
    assert "-> **holds** (McNemar over 100 clips, p = 0.000)" in "\n".join(gesture.findings([a, b]))
    assert "**does not hold**: the reverse is significant" in "\n".join(gesture.findings([row("dis-medium", [1] * 38 + [0] * 62),
                                                                                            row("dis-fast", [1] * 50 + [0] * 50)]))
    # records without per-clip results: an unpaired two-proportion test on the counts
    a["unseen"].pop("correct"), b["unseen"].pop("correct")
    p, how = gesture.p_value(a, b)
    assert how == "two-proportion z over 100 + 100 clips" and 0.05 < p < 0.15  # 50 vs 38 of 100: z = 1.70


def test_per_clip_results_from_either_evaluation(gesture):
    tsn = {"per_video": [{"clip_id": "a/u1", "label": "a", "predicted": "a"}, {"clip_id": "b/u1", "label": "b", "predicted": "a"}]}
    idt = {"predictions": [{"clip": "a/u1", "label": "a", "pred": "b"}, {"clip": "none/u1", "label": None, "pred": "a"}]}
    assert gesture.per_clip(tsn) == {"a/u1": 1, "b/u1": 0} and gesture.per_clip(idt) == {"a/u1": 0}


def test_flow_epe_on_the_gestures_is_a_column_and_a_rank_finding(gesture, tmp_path):
    def row(name, acc, person):
        return {"row": name, "test": {"accuracy": acc, "seconds_per_video": 1.0}, "unseen": {"accuracy": acc},
                "flow_epe": {"epe": person / 4, "epe_person": person}}

    rows = [row("dis-medium", 0.8, 0.5), row("dis-fast", 0.6, 0.9), row("flownets", 0.2, 2.0),
            row("flownext32", 0.3, 1.5), row("midflownext32", 0.25, 1.8)]
    md, csv_text = gesture.table(rows, ["tvl1"])
    assert "| TSN / DIS-medium | 80.0 | 80.0 | 1.00 | 0.50 / 0.12 | – |" in md and "| TSN / TV-L1 | not run yet |" in md
    assert csv_text.splitlines()[0].split(",")[4:6] == ["flow_epe_person", "flow_epe"]
    out = "\n".join(gesture.findings(rows))
    assert "across all 5 small-backbone K=3 TSN rows with a flow EPE: Spearman's rho between the flow's EPE on the person and " \
           "unseen accuracy = -1.00 (p = 0.000) -> **holds**" in out
    # which flow a row reads: its model folder's own network first (end-to-end rows changed it)
    runs = tmp_path / "runs"
    (runs / "tsn" / "flownext32-e2e").mkdir(parents=True)
    a = gesture.parse_args([])
    assert gesture.flow_eval_args("flownext32-e2e", a, runs) is None
    (runs / "tsn" / "flownext32-e2e" / "flow.safetensors").write_bytes(b"")
    assert gesture.flow_eval_args("flownext32-e2e", a, runs) == ["--weights", str(runs / "tsn" / "flownext32-e2e" / "flow.safetensors")]
    assert gesture.flow_eval_args("dis-fast", a, runs) == ["--model", "dis-fast"] and gesture.flow_eval_args("idt", a, runs) is None
    assert gesture.flow_eval_args("tvl1", a, runs) == ["--model", "tvl1-fast", "--size", "160x120"]  # what its TSN reads
    assert gesture.flow_eval_args("tvl1", gesture.parse_args(["--tvl1", "tvl1"]), runs)[1] == "tvl1"


def test_flow_records_keep_the_study_when_the_runs_are_gone(flow, tmp_path):
    runs, records = tmp_path / "runs", tmp_path / "records"
    (runs / "flownets").mkdir(parents=True)
    log = [{"step": 1000, "loss": 1.0}, {"step": 1000, "val_epe": 5.0}]
    (runs / "flownets" / "log.jsonl").write_text("\n".join(json.dumps(x) for x in log))
    (runs / "flownets" / "model.json").write_text(json.dumps({"model": "flownets", "steps": 1000}))
    flow.sync_records(runs, records, ["flownets", "flownext32"])
    assert flow.curves(records, ["flownets"]) == {"flownets": {1000: 5.0}}
    assert json.loads((records / "flownets" / "card.json").read_text())["steps"] == 1000
    # a shallower run (a new machine restarting the schedule) does not overwrite a deeper record
    (runs / "flownets" / "log.jsonl").write_text(json.dumps({"step": 50, "loss": 2.0}))
    flow.sync_records(runs, records, ["flownets"])
    assert flow.curves(records, ["flownets"]) == {"flownets": {1000: 5.0}}
    # with the weights gone, the recorded evaluation stands in
    (records / "eval").mkdir()
    (records / "eval" / "flownets.json").write_text(json.dumps({"method": "FlowNetS", "col": 4.0}))
    assert flow.evaluate_cached(f"flownets@{runs / 'gone.safetensors'}", None, records, (8, 8))["col"] == 4.0
    assert flow.evaluate_cached(f"flownext32@{runs / 'gone.safetensors'}", None, records, (8, 8)) is None


def test_gesture_rows_are_recorded_and_read_back_before_the_runs_cache(gesture, tmp_path):
    import argparse

    records, runs = tmp_path / "records", tmp_path / "runs"
    a = argparse.Namespace(data="data/x", unseen="data/y")
    gesture.save_row({"row": "dis-fast", "test": {"accuracy": 0.5}, "unseen": {"accuracy": 0.4}}, a, records)
    rec = json.loads((records / "dis-fast.json").read_text())
    assert rec["date"] and rec["machine"] and rec["unseen_data"] == "data/y"
    assert gesture.load_row("dis-fast", records, runs)["unseen"]["accuracy"] == 0.4
    assert gesture.load_row("dis-fast", records, runs, use_cache=False) is None
    assert gesture.load_row("tvl1", records, runs) is None
    (records / "tvl1.json").write_text("{not json")
    with pytest.raises(SystemExit, match="tvl1.json: not a row record"):
        gesture.load_row("tvl1", records, runs)


def test_study_weights_are_kept_in_half_precision_and_found_by_the_gesture_study(flow, gesture, tmp_path):
    import argparse

    import torch

    from miburi.flow.weights import load_state, read_card, save_state

    runs, keep = tmp_path / "runs", tmp_path / "keep"
    (runs / "flownext32").mkdir(parents=True)
    state = {"w": torch.randn(4, 3), "n": torch.tensor(7)}
    save_state(state, runs / "flownext32" / "model.safetensors", {"model": "flownext32", "width": 0.25, "steps": 5000})
    assert flow.keep_weights(runs, keep, ["flownets", "flownext32"]) == [keep / "flownext32.safetensors"]
    kept = load_state(keep / "flownext32.safetensors")
    assert kept["w"].dtype == torch.float16 and kept["n"].dtype == torch.int64
    assert torch.allclose(kept["w"].float(), state["w"], rtol=1e-3, atol=1e-4)
    assert read_card(keep / "flownext32.safetensors")["steps"] == 5000
    assert flow.keep_weights(runs, keep, ["flownext32"]) == []  # same steps: not copied again
    a = argparse.Namespace(flow_runs=str(tmp_path / "gone"), flow_kept=str(keep))
    assert gesture.study_weights("flownext32", a) == keep / "flownext32.safetensors"
    assert gesture.study_weights("midflownext32", a) is None


def test_flow_claims_compare_each_pair_at_its_deepest_shared_step(flow):
    rows = {"zero": {"method": "zero flow", "seconds": 0.0, "params": 0, "col": 6.0}}
    curve = {"flownets": {1000: 6.0, 2000: 5.0, 3000: 4.0}, "flownext32": {1000: 6.0, 2000: 5.5, 3000: 4.5},
             "attflownext32": {1000: 5.9, 2000: 5.2}}
    out = "\n".join(flow.claims(rows, "col", curve=curve))
    assert "FlowNeXt32 beats FlowNetS on Chairs (paper 2.58 vs 2.71): here 4.50 vs 4.00 at step 3000 -> **does not hold**" in out
    assert "AttFlowNeXt32 beats FlowNeXt32 (paper 1.94 vs 2.58): here 5.20 vs 5.50 at step 2000 -> **holds**" in out
    assert "MidFlowNeXt32 beats FlowNeXt32: not measured" in out


def test_a_bn_inception_row_trains_the_papers_backbone_on_its_flow_rows_cache(gesture, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(gesture.run, "miburi_side_by_side", lambda cmds, log: calls.extend(cmds))
    monkeypatch.setattr(gesture.run, "evaluate", lambda model, a, runs, row: {"test": {}, "unseen": {}})
    a = gesture.parse_args(["--flow-runs", str(tmp_path / "gone"), "--bni-epochs", "20"])
    res = gesture.tsn_row("dis-fast-bninception", a, tmp_path)
    extract, train = calls
    assert extract[extract.index("--out") + 1] == str(tmp_path / "cache" / "dis-fast")  # the small row's cache
    assert train[train.index("--flow") + 1] == f"cache:{tmp_path / 'cache' / 'dis-fast'}"
    assert train[train.index("--backbone") + 1] == "bninception" and train[train.index("--input-size") + 1] == "112"
    assert train[train.index("--out") + 1] == str(tmp_path / "tsn" / "dis-fast-bninception")
    assert res["backbone"] == "bninception" and res["epochs"] == 20


def test_workers_shard_the_extraction_and_run_both_evaluations_at_once(gesture, tmp_path, monkeypatch):
    batches = []

    def run(cmds, log):
        batches.append(cmds)
        for c in cmds:
            if c[1] == "eval":  # what `gesture eval --json` writes
                Path(c[c.index("--json") + 1]).write_text(json.dumps({"accuracy": 0.5, "seconds_per_video": 1.0, "videos": 3}))

    monkeypatch.setattr(gesture.run, "miburi_side_by_side", run)
    (tmp_path / "eval").mkdir()
    a = gesture.parse_args(["--workers", "2"])
    res = gesture.tsn_row("tvl1", a, tmp_path)
    extract, train, evals = batches
    assert [c[c.index("--shard") + 1] for c in extract] == ["0/2", "1/2"]
    assert {c[c.index("--out") + 1] for c in extract} == {str(tmp_path / "cache" / "tvl1")}  # one cache
    assert len(train) == 1 and [c[c.index("--dataset") + 1].split(":")[-1] for c in evals] == ["test", "all"]
    assert res["unseen"]["accuracy"] == 0.5 and res["flow_method"] == "tvl1-fast"
    assert extract[0][extract[0].index("--flow") + 1] == "tvl1-fast"
    batches.clear()
    gesture.evaluate(tmp_path / "tsn" / "tvl1", a, tmp_path, "tvl1")  # cached: nothing reruns
    assert batches == []


@pytest.mark.slow
def test_side_by_side_commands_all_run_and_a_failure_names_its_command(gesture, tmp_path):
    ok = ["--version"]
    gesture.miburi_side_by_side([ok, ok], log=tmp_path / "log")
    assert (tmp_path / "log").read_text().count("miburi ") == 2  # both ran, both outputs reached the log
    with pytest.raises(RuntimeError, match="gesture eval failed"):
        gesture.miburi_side_by_side([ok, ["gesture", "eval", "--dataset", f"folder:{tmp_path / 'none'}"]],
                                    log=tmp_path / "log")


def test_a_network_still_predicting_no_motion_makes_its_findings_not_testable(gesture, tmp_path):
    for name, epe in (("zero", 6.23), ("flownext32", 5.40), ("attflownext32", 6.25)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"Chairs-synth test": epe}))
    stuck = gesture.predicts_no_motion(tmp_path)
    assert stuck == {"attflownext32": 6.25}  # 5.40 is > 5 % better than zero flow: it learnt motion

    def row(name, acc):
        return {"row": name, "test": {"accuracy": acc, "seconds_per_video": 1.0}, "unseen": {"accuracy": acc}}

    rows = [row("flownets", 0.2), row("flownext32", 0.3), row("attflownext32", 0.1), row("midflownext32", 0.4)]
    out = "\n".join(gesture.findings(rows, stuck=stuck))
    assert "attention helps: TSN/AttFlowNeXt32 beats TSN/FlowNeXt32 (paper 96.9 vs 92.1): here 10.0 vs 30.0 % " \
           "on unseen people -> **not testable**: the flow network predicts almost no motion (Chairs-synth EPE " \
           "AttFlowNeXt32 6.25" in out
    assert "midway helps: TSN/MidFlowNeXt32 beats TSN/FlowNeXt32 (paper 96.9 vs 92.1): here 40.0 vs 30.0 % on unseen " \
           "people -> **holds**" in out


def test_retime_times_every_row_with_a_model_in_one_sitting_and_marks_the_rest(gesture, tmp_path, monkeypatch):
    calls = []

    def run(cmds, log):
        for c in cmds:
            calls.append(c)
            Path(c[c.index("--json") + 1]).write_text(json.dumps({"seconds_per_video": 2.5, "videos": 22,
                                                                   "seconds_breakdown": {"flow": 2.0, "tsn": 0.5}}))

    monkeypatch.setattr(gesture.run, "miburi_side_by_side", run)
    monkeypatch.setattr(gesture.timing, "REPO", tmp_path)
    (tmp_path / "tsn" / "a").mkdir(parents=True)
    (tmp_path / "tsn" / "a" / "card.json").write_text("{}")
    (tmp_path / "idt" / "model").mkdir(parents=True)
    (tmp_path / "retime").mkdir()
    (tmp_path / "retime" / "flownets.json.partial.jsonl").write_text("{}\n")  # an older sitting's journal
    records = tmp_path / "records"
    records.mkdir()

    def row(name, model, sec):
        return {"row": name, "model": model, "test": {"accuracy": 0.5, "seconds_per_video": sec},
                "unseen": {"accuracy": 0.5}}

    rows = [row("flownets", str(tmp_path / "tsn" / "a"), 9.0), row("idt", "idt", 7.0), row("dis-fast", "tsn/gone", 1.0)]
    a = gesture.parse_args(["--retime", "6"])
    out = gesture.retime(rows, a, tmp_path, records)
    eval_cmd, idt_cmd = calls
    assert eval_cmd[:2] == ["gesture", "eval"] and eval_cmd[eval_cmd.index("--every") + 1] == "6"
    assert eval_cmd[eval_cmd.index("--dataset") + 1] == f"miburi:{a.unseen}:all"
    assert idt_cmd[:2] == ["gesture", "idt"] and idt_cmd[idt_cmd.index("--model") + 1] == str(tmp_path / "idt")
    assert not (tmp_path / "retime" / "flownets.json.partial.jsonl").exists()  # no resuming into another sitting
    assert [r.get("retimed", {}).get("seconds_per_video") for r in out] == [2.5, 2.5, None]
    assert json.loads((records / "flownets.json").read_text())["retimed"]["videos"] == 22
    md, _ = gesture.table(out, [])
    assert "| TSN / FlowNetS | 50.0 | 50.0 | 2.50 |" in md and "| TSN / DIS-fast | 50.0 | 50.0 | 1.00 † |" in md
    assert "one sitting" in gesture.timing_note(out) and "row's run" in gesture.timing_note(rows)
    calls.clear()
    assert gesture.retime(out, a, tmp_path, records) == out and calls == []  # this sitting's rows are not timed twice


def test_a_ft_row_fine_tunes_the_study_network_on_gestures_then_builds_a_fixed_flow_row(gesture, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(gesture.run, "miburi_side_by_side", lambda cmds, log: calls.extend(cmds))
    monkeypatch.setattr(gesture.run, "evaluate", lambda model, a, runs, row: {"test": {}, "unseen": {}})
    a = gesture.parse_args(["--ft-steps", "300", "--flow-runs", str(tmp_path / "gone")])
    gesture.tsn_row("flownext32-ft", a, tmp_path)
    tune, extract, train = calls
    assert tune[:2] == ["flow", "train"] and tune[tune.index("--init") + 1].endswith("flownext32.safetensors")
    assert tune[tune.index("--dataset") + 1] == f"gestures:{a.data}:train" and tune[tune.index("--steps") + 1] == "300"
    assert tune[tune.index("--val") + 1] == f"gestures:{a.data}:test"  # the unseen people stay unseen
    weights = str(tmp_path / "flow_ft" / "flownext32" / "model.safetensors")
    assert extract[extract.index("--weights") + 1] == weights and extract[extract.index("--flow") + 1] == "flownext32"
    assert extract[extract.index("--out") + 1] == str(tmp_path / "cache" / "flownext32-ft")
    assert train[train.index("--flow-weights") + 1] == weights
    assert gesture.flow_eval_args("flownext32-ft", a, tmp_path) is None  # until its model folder holds its flow
    assert gesture.LABEL["flownext32-ft"] == "TSN / FlowNeXt32, flow fine-tuned on gestures"


def test_a_ft_row_of_the_shipped_gesture_network_reads_it_and_trains_no_flow(gesture, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(gesture.run, "miburi_side_by_side", lambda cmds, log: calls.extend(cmds))
    monkeypatch.setattr(gesture.run, "evaluate", lambda model, a, runs, row: {"test": {}, "unseen": {}})
    monkeypatch.setattr(gesture.run, "SHIPPED", tmp_path / "models")
    shipped = tmp_path / "models" / "flownets_w0.25_gestures.safetensors"
    shipped.parent.mkdir()
    shipped.write_bytes(b"")
    a = gesture.parse_args(["--flow-runs", str(tmp_path / "gone")])
    gesture.tsn_row("flownets-ft-k7l10", a, tmp_path)
    extract, train = calls  # no `flow train`: the shipped network is the row's flow
    assert extract[extract.index("--weights") + 1] == str(shipped)
    assert extract[extract.index("--out") + 1] == str(tmp_path / "cache" / "flownets-ft")
    assert train[train.index("--flow-weights") + 1] == str(shipped) and train[train.index("--segments") + 1] == "7"
    assert gesture.LABEL["flownets-ft-k7l10"] == "TSN / FlowNetS, flow fine-tuned on gestures, K=7 x 10 fields"
    assert "flownets-ft-k7l10" in gesture.DEFAULT_ROWS
    from table4.quality import flow_eval_args  # its flow EPE is that network's too

    assert flow_eval_args("flownets-ft", a, tmp_path) == ["--weights", str(shipped)]


def test_a_run_of_some_rows_reports_every_recorded_row_in_the_tables_order(gesture, tmp_path):
    import argparse

    records = tmp_path / "records"
    a = argparse.Namespace(data="data/x", unseen="data/y")
    for row in ("dis-medium", "idt"):
        gesture.save_row({"row": row, "test": {"accuracy": 0.5}, "unseen": {"accuracy": 0.4}}, a, records)
    ran = {"row": "tvl1", "test": {"accuracy": 0.6}, "unseen": {"accuracy": 0.5}}
    rows, missing = gesture.with_recorded_rows([ran], [], a, records, tmp_path / "runs")
    assert [r["row"] for r in rows] == ["dis-medium", "tvl1", "idt"]  # DEFAULT_ROWS' order
    assert "dis-fast" in missing and "tvl1" not in missing


def test_an_e2e_row_starts_from_its_fixed_rows_tsn_and_says_how_to_rebuild_it(gesture, tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(gesture.run, "miburi_side_by_side", lambda cmds, log: calls.extend(cmds))
    monkeypatch.setattr(gesture.run, "evaluate", lambda model, a, runs, row: {"test": {}, "unseen": {}})
    a = gesture.parse_args(["--flow-runs", str(tmp_path / "gone")])
    assert gesture.tsn_row("attflownext32-e2e", a, tmp_path) is None and calls == []
    assert "--rows attflownext32,attflownext32-e2e --rerun attflownext32" in capsys.readouterr().out
    (tmp_path / "tsn" / "attflownext32").mkdir(parents=True)
    (tmp_path / "tsn" / "attflownext32" / "card.json").write_text("{}")
    res = gesture.tsn_row("attflownext32-e2e", a, tmp_path)
    (train,) = calls
    assert train[:2] == ["gesture", "train"] and "--end-to-end" in train
    assert train[train.index("--init") + 1] == str(tmp_path / "tsn" / "attflownext32")
    assert train[train.index("--flow-weights") + 1].endswith("attflownext32.safetensors")  # the study's, kept in git
    assert res["row"] == "attflownext32-e2e" and res["epochs"] == a.e2e_epochs


def test_the_learned_flow_e2e_row_trains_the_gesture_network_with_the_shipped_recipe(gesture, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(gesture.run, "miburi_side_by_side", lambda cmds, log: calls.extend(cmds))
    monkeypatch.setattr(gesture.run, "evaluate", lambda model, a, runs, row: {"test": {}, "unseen": {}})
    a = gesture.parse_args([])
    (tmp_path / "tsn" / "flownets-ft-k7l10").mkdir(parents=True)
    (tmp_path / "tsn" / "flownets-ft-k7l10" / "card.json").write_text("{}")
    assert "flownets-ft-k7l10-e2e" in gesture.DEFAULT_ROWS
    res = gesture.tsn_row("flownets-ft-k7l10-e2e", a, tmp_path)
    (train,) = calls
    assert train[train.index("--flow") + 1] == "flownets" and "--end-to-end" in train
    assert train[train.index("--init") + 1] == str(tmp_path / "tsn" / "flownets-ft-k7l10")
    assert train[train.index("--flow-weights") + 1].endswith("flownets_w0.25_gestures.safetensors")  # the shipped one
    assert train[train.index("--segments") + 1] == "7" and train[train.index("--length") + 1] == "10"
    assert res["row"] == "flownets-ft-k7l10-e2e"


def test_reevaluate_measures_a_finished_row_again_with_its_model_here(gesture, tmp_path, monkeypatch):
    calls = []

    def run(cmds, log):  # what `gesture eval --json` writes, per-clip results included
        for c in cmds:
            calls.append(c)
            Path(c[c.index("--json") + 1]).write_text(json.dumps(
                {"accuracy": 0.5, "seconds_per_video": 1.5, "videos": 2, "per_video": [
                    {"clip_id": "a/u1", "label": 0, "predicted": 0}, {"clip_id": "b/u1", "label": 1, "predicted": 0}]}))

    monkeypatch.setattr(gesture.run, "miburi_side_by_side", run)
    monkeypatch.setattr(gesture.timing, "REPO", tmp_path)
    (tmp_path / "models" / "gesture").mkdir(parents=True)
    (tmp_path / "models" / "gesture" / "card.json").write_text("{}")
    (tmp_path / "eval").mkdir()
    records = tmp_path / "records"
    records.mkdir()
    old = {"row": "dis-medium", "model": "models/gesture (the shipped model)", "test": {"accuracy": 0.74},
           "unseen": {"accuracy": 0.8, "seconds_per_video": None}}
    a = gesture.parse_args([])
    r = gesture.reevaluate(old, a, tmp_path, records)
    assert [c[c.index("--checkpoint") + 1] for c in calls] == [str(tmp_path / "models" / "gesture")] * 2
    assert r["unseen"]["correct"] == {"a/u1": 1, "b/u1": 0} and r["unseen"]["seconds_per_video"] == 1.5
    assert r["reevaluated"]["was"] == {"test": 0.74, "unseen": 0.8}
    assert json.loads((records / "dis-medium.json").read_text())["unseen"]["accuracy"] == 0.5
    with pytest.raises(SystemExit, match="--rerun idt"):
        gesture.reevaluate({**old, "row": "idt"}, a, tmp_path, records)
    with pytest.raises(SystemExit, match="not on this machine"):
        gesture.reevaluate({**old, "model": "tsn/gone"}, a, tmp_path, records)


def test_a_tv_l1_row_on_the_fast_solver_says_so_in_the_table_and_the_speed_finding(gesture):
    def row(name, acc, sec, **kw):
        return {"row": name, "test": {"accuracy": acc, "seconds_per_video": sec}, "unseen": {"accuracy": acc}, **kw}

    rows = [row("tvl1", 0.7, 12.0, flow_method="tvl1-fast"), row("dis-medium", 0.8, 2.0), row("idt", 0.9, 24.0)]
    md, csv_text = gesture.table(rows, [])
    assert "| TSN / TV-L1 (tvl1-fast) | 70.0 |" in md and "TSN / TV-L1 (tvl1-fast)" in csv_text
    out = "\n".join(gesture.findings(rows))
    assert "TSN/TV-L1 12.00 s per video; speed-up over it: TSN / DIS-medium 6.0x, iDT + FV + SVM 0.5x" in out
    assert "against the defaults every ratio would be larger" in out
    assert "would be larger" not in "\n".join(gesture.findings([{**rows[0], "flow_method": "tvl1"}, *rows[1:]]))
    assert "FlowNetS falls well short of TSN/TV-L1: not measured yet (flownets not run)" in out
