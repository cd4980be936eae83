"""bench/gesture_flow.py: the training command each recipe gives, and the report's rows."""

import json

import pytest
from bench_scripts import load


def test_recipes_give_their_training_command_and_tag(tmp_path, monkeypatch):
    gf = load("gesture_flow")
    calls = []
    monkeypatch.setattr(gf, "miburi", lambda *args: calls.append(list(args)))
    monkeypatch.setattr(gf, "REPO", tmp_path)
    a = gf.parse_args(["--from-study", "--runs", "runs", "--records", "records"])
    gf.train(a, "flownets")
    cmd = calls[-1]
    assert gf.tag(a, "flownets") == "flownets-ft" and cmd[cmd.index("--out") + 1] == str(tmp_path / "runs" / "flownets-ft")
    assert cmd[cmd.index("--init") + 1] == str(tmp_path / "models" / "flow" / "study" / "flownets.safetensors")
    assert "--weight-init" not in cmd and cmd[cmd.index("--steps") + 1] == "20000"
    assert cmd[cmd.index("--dataset") + 1] == "gestures:data/miburi_v2_320:train+chairs:data/chairs_study:train"
    assert cmd[cmd.index("--val") + 1] == "gestures:data/miburi_v2_320_seed2:all"  # never the unseen people

    a = gf.parse_args(["--variant", "gest-decay", "--gestures-only", "--steps", "2000", "--lr", "1e-4"])
    gf.train(a, "flownext32")
    cmd = calls[-1]
    assert gf.tag(a, "flownext32") == "flownext32-gest-decay"
    assert cmd[cmd.index("--dataset") + 1] == "gestures:data/miburi_v2_320:train"
    assert (cmd[cmd.index("--steps") + 1], cmd[cmd.index("--lr") + 1]) == ("2000", "1e-4")
    assert cmd[cmd.index("--weight-init") + 1] == "flownet" and "--init" not in cmd
    assert cmd[cmd.index("--augment") + 1] == "flownet"  # FlowNet's, unless a variant says otherwise

    (tmp_path / "runs" / "flownets-ft").mkdir(parents=True)
    (tmp_path / "runs" / "flownets-ft" / "last.ckpt").write_bytes(b"")
    gf.train(gf.parse_args(["--from-study", "--runs", "runs", "--records", "records"]), "flownets")
    assert "--resume" in calls[-1] and "--init" not in calls[-1]  # a killed run continues, its recipe in its checkpoint


def test_init_fine_tunes_one_network_from_given_weights_with_its_norm(tmp_path, monkeypatch):
    gf = load("gesture_flow")
    calls = []
    monkeypatch.setattr(gf, "miburi", lambda *args: calls.append(list(args)))
    monkeypatch.setattr(gf, "REPO", tmp_path)
    weights = tmp_path / "plateau" / "model.safetensors"
    a = gf.parse_args(["--init", str(weights), "--norm", "group", "--variant", "gn-noaug", "--runs", "runs",
                       "--records", "records", "--models", "flownext32"])
    gf.train(a, "flownext32")
    cmd = calls[-1]
    assert gf.tag(a, "flownext32") == "flownext32-ft-gn-noaug"
    assert cmd[cmd.index("--init") + 1] == str(weights) and cmd[cmd.index("--norm") + 1] == "group"
    assert gf.arch_key("flownext32-ft-gn-noaug@160x120") == "flownext32-gn@160x120"  # timed as its own network
    assert gf.arch_key("flownext32-chairs-gn-noaug") == "flownext32-gn" and gf.arch_key("flownext32-ft-noaug") == "flownext32"
    with pytest.raises(SystemExit, match="--variant"):
        gf.main(["--init", str(weights), "--models", "flownext32"])


def test_report_has_a_row_per_score_with_the_validation_column(tmp_path, monkeypatch):
    gf = load("gesture_flow")
    monkeypatch.setattr(gf, "REPO", tmp_path)
    a = gf.parse_args(["--records", "records", "--plot", "docs/img/g.png", "--results", "docs/results.md"])
    (tmp_path / "records").mkdir()
    scores = {"dis-medium": {"steps": None, "val": {"mean_epe_person": 0.15}, "unseen": {"mean_epe": 0.35, "mean_epe_person": 0.14},
                             "chairs": {"mean_epe": 2.28}},
              "flownets-ft": {"steps": 2000, "unseen": {"mean_epe": 0.5, "mean_epe_person": 0.3}, "chairs": {"mean_epe": 4.0}}}
    scores["flownets-ft-noaug@160x120"] = {**scores["flownets-ft"], "steps": 6000}
    timing = {"ms": {"dis-medium": 12.04, "flownets@160x120": 9.0, "flownets": 18.6, "flownets[onnxruntime]": 10.2,
                     "flownets[compile]": 15.0, "flownets-w0.125": 8.0}, "date": "2026-12-21T10:00", "threads": 1,
              "paths": ["onnxruntime", "compile"]}
    text = gf.report(a, scores, timing)
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| ") and "method" not in line}
    assert rows["dis-medium"] == "| dis-medium | – | 0.150 | 0.140 | 0.350 | 2.28 | 12.0 | – |"
    # no validation score: scored before the column existed; eager, then the fastest other path
    assert rows["flownets-ft"] == "| flownets-ft | 2000 | – | 0.300 | 0.500 | 4.00 | 18.6 | 10.2 (onnxruntime) |"
    assert rows["flownets-ft-noaug@160x120"].endswith("| 9.0 | – |")  # the network's time at that size, whatever its weights
    assert gf.fastest(timing["ms"], "flownets-ft-w0.125-x") == (8.0, "eager")  # another width: not flownets' paths
    assert gf.arch_key("flownets-w0.125-noaug-6k@160x120") == "flownets-w0.125@160x120"  # but not whatever its width
    assert text.startswith(gf.BEGIN) and text.endswith(gf.END) and (tmp_path / "docs" / "img" / "g.png").exists()
    assert (tmp_path / "docs" / "img" / "g_speed.png").exists() and "onnxruntime, compile" in text


def test_a_run_is_timed_as_its_cards_architecture(tmp_path):
    gf = load("gesture_flow")
    for name, arch in {"flownets-ft-w0.125-s6x2-fine2": {"prior": "dis-medium-s6", "prior_scale": 2, "fine": 2},
                       "flownets-ft-w0.125-s6": {"prior": "dis-medium-s6"}, "flownets-ft-w0.125-plain": {}}.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "card.json").write_text(json.dumps({"model": "flownets", "arch": arch}))
    assert gf.arch_key("flownets-ft-w0.125-s6x2-fine2", tmp_path) == "flownets-w0.125-fine2+dis-medium-s6/2"
    assert gf.arch_key("flownets-ft-w0.125-s6@160x120", tmp_path) == "flownets-w0.125+dis-medium-s6@160x120"
    assert gf.arch_key("flownets-ft-w0.125-plain", tmp_path) == "flownets-w0.125"
