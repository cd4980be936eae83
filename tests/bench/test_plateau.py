"""bench/plateau.py's report: steps to leave the plateau, before and after, from the records."""

import json

from bench_scripts import load


def write_log(path, points):
    path.mkdir(parents=True, exist_ok=True)
    lines = [{"step": s, "loss": 1.0} for s in points] + [{"step": s, "val_epe": v} for s, v in points.items()]
    (path / "log.jsonl").write_text("\n".join(json.dumps(x) for x in lines))


def test_report_counts_the_first_validation_five_percent_below_zero_flow(tmp_path, monkeypatch):
    plateau = load("plateau")
    study, records = tmp_path / "study", tmp_path / "records"
    (study / "eval").mkdir(parents=True)
    (study / "eval" / "zero.json").write_text(json.dumps({"Chairs-synth test": 6.0}))
    write_log(study / "flownets", {1000: 6.0, 2000: 5.9, 3000: 5.5})  # before: 5.7 is the line, left at 3000
    write_log(records / "flownets-flownet", {250: 6.0, 500: 5.8, 750: 5.6, 1000: 5.2})
    write_log(study / "attflownext32", {1000: 6.1, 2000: 6.1})  # never left
    write_log(records / "attflownext32-flownet", {250: 6.1, 500: 6.0})  # not yet either
    (tmp_path / "docs").mkdir()
    a = plateau.parse_args(["--study-records", str(study), "--records", str(records), "--models",
                            "flownets,attflownext32,flownext32", "--plot", "docs/p.png", "--results", "docs/results.md"])
    monkeypatch.setattr(plateau, "REPO", tmp_path)
    text = plateau.report(a)
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| ") and "network" not in line}
    assert set(rows) == {"flownets", "attflownext32"}  # no after-run: no row
    assert "| 3000 (every 1000) | 750 |" in rows["flownets"]
    assert "5.20 at 1000" in rows["flownets"]
    assert "not in 2000" in rows["attflownext32"] and "| not in 500 |" in rows["attflownext32"]
    assert (tmp_path / "docs" / "p.png").stat().st_size > 1000 and "![plateau curves](p.png)" in text
    write_log(records / "flownetres-flownet", {250: 6.0, 500: 5.5})  # an ablation run of another network
    a = plateau.parse_args(["--study-records", str(study), "--records", str(records), "--models", "flownetres",
                            "--plot", "docs/p.png", "--results", "docs/results.md"])
    rows = [line.split("|")[1].strip() for line in plateau.report(a).splitlines()
            if line.startswith("| ") and "network" not in line]
    assert rows == ["flownetres", "attflownext32", "flownets"]  # a run of one keeps the others' rows
    # a run on a regenerated set: judged against zero flow on its own validation pairs, and a
    # run outside the fp32 recipe says so
    write_log(records / "flownext32-flownet-noaug", {250: 5.6, 500: 5.4})
    (records / "flownext32-flownet-noaug" / "zero.json").write_text(json.dumps({"epe": 5.5}))
    (records / "flownext32-flownet-noaug" / "card.json").write_text(json.dumps({"precision": "bf16-mixed"}))
    a = plateau.parse_args(["--study-records", str(study), "--records", str(records), "--models", "flownext32",
                            "--plot", "docs/p.png", "--results", "docs/results.md"])
    rows = {line.split("|")[1].strip(): line for line in plateau.report(a).splitlines()
            if line.startswith("| ") and "network" not in line}
    noaug = rows["flownext32 (no augmentation) [bf16-mixed]"]
    assert "| not in 500 | 5.50 |" in noaug  # 5.4 is not 5 % below its own zero flow (5.5), though below 6.0's
    assert "| 750 | 6.00 |" in rows["flownets"]
