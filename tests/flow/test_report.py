"""`miburi flow report` (Table III layout) and `miburi flow eval --report`."""

import csv

import pytest

from miburi.cli.main import main
from miburi.flow.data.synth_chairs import generate_chairs
from miburi.flow.models import create_model
from miburi.flow.report import dataset_label, parse_method
from miburi.flow.weights import save_weights


@pytest.fixture(scope="module")
def chairs(tmp_path_factory):
    root = tmp_path_factory.mktemp("chairs")
    generate_chairs(root, pairs=4, width=96, height=64, seed=2, workers=1, test_fraction=0.5, progress=False)
    return root


def test_report_writes_table_three_markdown_and_csv(chairs, tmp_path, capsys):
    weights = tmp_path / "s.safetensors"
    save_weights(create_model("flownets", width=0.125), weights, {"model": "flownets", "width": 0.125})
    prefix = tmp_path / "docs" / "table3"
    code = main(["flow", "report", "--methods", f"flownets@{weights},{weights},zero,farneback",
                 "--dataset", f"chairs:{chairs}:test", "--dataset", f"Everything=chairs:{chairs}:all",
                 "--out", str(prefix), "--runtime-size", "64x64", "--repeats", "2", "--warmup", "1"])
    assert code == 0, capsys.readouterr().err
    md = (tmp_path / "docs" / "table3.md").read_text()
    assert md.startswith("| Method | Chairs test | Everything | params | s |")
    assert "| FlowNetS (width 0.125) |" in md and "| Farneback |" in md and "64x64" in md
    rows = list(csv.DictReader(open(tmp_path / "docs" / "table3.csv")))
    assert [r["method"] for r in rows] == ["FlowNetS (width 0.125)", "FlowNetS (width 0.125)", "zero flow", "Farneback"]
    assert float(rows[0]["Chairs test"]) == pytest.approx(float(rows[1]["Chairs test"]))
    assert float(rows[2]["params"]) == 0 and float(rows[0]["params"]) > 0
    assert all(float(r["seconds"]) > 0 for r in rows)
    assert "Everything boundary" in rows[0]  # region EPEs go to the CSV (and a second table)


def test_eval_report_keeps_the_json_and_adds_markdown(chairs, tmp_path, capsys):
    js, prefix = tmp_path / "e.json", tmp_path / "row"
    code = main(["flow", "eval", "--model", "zero", "--dataset", f"chairs:{chairs}:test", "--json", str(js),
                 "--report", str(prefix), "--quiet"])
    assert code == 0
    import json

    payload = json.loads(js.read_text())
    assert {"model", "mean_epe", "samples"} <= set(payload)
    assert "| zero flow |" in (tmp_path / "row.md").read_text()


def test_method_and_dataset_specs():
    assert parse_method("flownets@runs/a/model.safetensors") == ("flownets", "runs/a/model.safetensors")
    assert parse_method("runs/a/model.safetensors") == (None, "runs/a/model.safetensors")
    assert parse_method("tvl1") == ("tvl1", None)
    assert dataset_label("sintel:/data/Sintel:final") == ("Sintel final", "sintel:/data/Sintel:final")
    assert dataset_label("Mine=pairs:/x") == ("Mine", "pairs:/x")
    assert main(["flow", "report", "--methods", "nosuch", "--dataset", "pairs:/nonexistent", "--out", "/tmp/x"]) == 2
