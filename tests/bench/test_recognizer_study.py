"""The recognizer study's report: records in, one table with paired tests against the shipped model."""

import json
from pathlib import Path

from bench_scripts import load

REPO = Path(__file__).resolve().parents[2]




def _record(run, right: int, n: int = 20) -> dict:
    correct = {f"c/u01_r{i}": i < right for i in range(n)}
    sets = {k: {"dataset": k, "accuracy": right / n, "videos": n, "per_class": {"a": right / n, "b": None},
                "correct": correct} for k in ("train", "rep4", "val", "unseen")}
    return {"run": run, "change": f"{run} change", "steps": 10, "date": "2026-12-18", "machine": "m", "sets": sets}


def test_report_tests_every_run_against_the_shipped_model_and_fills_results_md(tmp_path, monkeypatch):
    study = load("recognizer_study")
    records = tmp_path / "records"
    records.mkdir()
    (records / "shipped.json").write_text(json.dumps(_record("shipped", 8)))
    (records / "dropout-0.2.json").write_text(json.dumps(_record("dropout-0.2", 19)))
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text(f"# R\n{study.BEGIN}\nold\n{study.END}\ntail\n")
    monkeypatch.setattr(study, "RECORDS", records)
    monkeypatch.setattr(study, "REPORT", docs / "results_recognizer.md")
    monkeypatch.setattr(study, "ROOT", tmp_path)
    text = study.report()
    row = next(line for line in text.splitlines() if line.startswith("| dropout-0.2 |"))
    # 11 clips right that the shipped model got wrong, none the other way: p = 2 / 2**11
    assert "95.0 %" in row and "0.001 (11/0)" in row
    assert "| shipped | shipped change | 40.0 %" in text
    assert "| dropout-0.2 | 95 | - |" in text  # per class on the unseen people; a class without clips is '-'
    doc = (docs / "results.md").read_text()
    assert "old" not in doc and doc.endswith(f"{study.END}\ntail\n") and "| dropout-0.2 |" in doc
