"""A gesture model folder whose card is hand-edited or corrupt: one clear line naming the card
and the field, exit 2, before anything is built from it (issue 20 item 8)."""

import json

import pytest
import torch

from miburi.cli.main import main
from miburi.gesture.tsn.model import TSN
from miburi.gesture.tsn.modeldir import save_model_dir

CLASSES = ["left", "right", "none"]
CARD = {"classes": CLASSES, "backbone": "small", "segments": 3, "length": 5, "input_size": 32, "test_snippets": 3,
        "flow": {"method": "dis-fast", "size": [64, 48], "pool": 1}}
BAD = {
    "classes-a-number": ({"classes": 5}, "classes must be a list of names"),
    "classes-repeated": ({"classes": ["a", "a", "b"]}, "distinct"),
    "classes-of-other-weights": ({"classes": ["a", "b"]}, "weights do not fit"),
    "flow-a-string": ({"flow": "dis-fast"}, "flow must be an object"),
    "flow-size-zero": ({"flow": {**CARD["flow"], "size": [0, -1]}}, "flow.size must be"),
    "flow-size-text": ({"flow": {**CARD["flow"], "size": "big"}}, "flow.size must be"),
    "pool-zero": ({"flow": {**CARD["flow"], "pool": 0}}, "flow.pool must be"),
    "input-size-negative": ({"input_size": -3}, "input_size must be"),
    "length-text": ({"length": "x"}, "length must be"),
    "backbone-unknown": ({"backbone": "nosuch"}, "backbone must be one of bninception, small"),
}


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    from gesture_videos import write_clip

    return write_clip(tmp_path_factory.mktemp("v") / "clip.mp4", n=8)


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_card_is_one_clear_line_and_exit_2(name, video, tmp_path, capsys):
    over, msg = BAD[name]
    torch.manual_seed(0)
    model = tmp_path / "m"
    save_model_dir(model, TSN(len(CLASSES), backbone="small", segments=3, length=5), CARD)
    card = json.loads((model / "card.json").read_text())
    (model / "card.json").write_text(json.dumps({**card, **over}))
    assert main(["run", "--source", str(video), "--model", str(model), "--max-frames", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0] and str(model) in err[0], err


def test_the_good_card_runs(video, tmp_path):
    save_model_dir(tmp_path / "m", TSN(len(CLASSES), backbone="small", segments=3, length=5), CARD)
    assert main(["run", "--source", str(video), "--model", str(tmp_path / "m"), "--max-frames", "4"]) == 0
