"""`miburi demo` end to end at a tiny size: scene rendered, streamed through `miburi run`,
commands handed to the in-process robot, every scripted action scored, files written. The model
is an untrained TSN, so only the plumbing is asserted, not the recognition."""

import json

import torch

from miburi.cli.main import main
from miburi.gesture.layout import CLASSES
from miburi.gesture.tsn.model import TSN
from miburi.gesture.tsn.modeldir import read_card, save_model_dir


def test_demo_runs_the_script_through_the_live_pipeline(tmp_path, capsys):
    torch.manual_seed(0)
    tsn = TSN(len(CLASSES), backbone="small", segments=3, length=5)
    with torch.no_grad():  # bias towards a gesture so the spotter has something to command
        tsn.fc.bias[CLASSES.index("yes")] = 5.0
    card = {"classes": list(CLASSES), "backbone": "small", "segments": 3, "length": 5, "input_size": 32,
            "test_snippets": 3, "flow": {"method": "dis-fast", "size": [160, 120], "pool": 2}}
    save_model_dir(tmp_path / "model", tsn, card)
    assert read_card(tmp_path / "model")["flow"]["pool"] == 2
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--model", str(tmp_path / "model"), "--script", "yes,none:still",
                 "--size", "160x120", "--fast", "--threads", "1"]) == 0
    text = capsys.readouterr().out
    assert "script vs commands" in text and "fps sustained" in text
    report = json.loads((out / "report.json").read_text())
    assert [o["expected"] for o in report["outcomes"]] == ["yes", "none"]
    sent = [json.loads(line)["gesture"] for line in (out / "commands.jsonl").read_text().splitlines()]
    assert sent == [m["gesture"] for m in report["commands"]]  # the robot got what the sink wrote, in order
    assert set(sent) <= set(CLASSES)
    assert report["stats"]["counts"]["frames"] > 60
    assert (out / "scene.mp4").stat().st_size > 0 and (out / "annotated.mp4").stat().st_size > 0
    assert len((out / "commands.jsonl").read_text().splitlines()) == len(report["commands"])
