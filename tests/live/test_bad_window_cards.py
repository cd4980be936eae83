"""An exported window model whose recognizer.json is hand-edited or corrupt: one clear line naming
the card and the field, exit 2, before anything is built from it (the rule of a TSN card,
tests/gesture/test_bad_cards.py), and a flow network only from the folder's own files."""

import json
import shutil

import pytest
from live_clips import CLASSES, FLOW_SIZE, RIGHT, HorizontalMotion, render, write_video

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.live.recognizer import WINDOW_CARD, load_recognizer, save_window_model

BAD = {
    "classes-a-number": ({"classes": 5}, "classes must be a list of names"),
    "classes-not-names": ({"classes": [1]}, "classes must be a list of names"),
    "classes-of-another-graph": ({"classes": ["a", "b"]}, "model.onnx scores 3 classes"),
    "flow-a-string": ({"flow": "dis-fast"}, "flow must be an object"),
    "flow-method-a-number": ({"flow": {"method": 5}}, "flow.method must be a name"),
    "flow-method-unknown": ({"flow": {"method": "nosuch"}}, "flow: unknown flow method 'nosuch'"),
    "flow-size-zero": ({"flow_size": [0, 0]}, "flow_size must be [W, H]"),
    "flow-size-text": ({"flow_size": "x"}, "flow_size must be [W, H]"),
    "length-zero": ({"length": 0}, "length must be a whole number"),
    "length-of-another-graph": ({"length": 3}, "length 3 does not fit model.onnx"),
    "snippets-of-another-graph": ({"snippets": 3}, "snippets 3 does not fit model.onnx"),
    "flow-size-of-another-graph": ({"flow_size": [32, 32]}, "flow_size 32x32 does not fit model.onnx"),
}


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("wm")
    clip = write_video(d / "right.mp4", render(RIGHT[:2]))
    model = save_window_model(d / "model", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE, snippets=5,
                              flow_method="dis-fast")
    return clip, model


def _edited(model, tmp_path, over: dict):
    d = tmp_path / "m"
    shutil.copytree(model, d)
    card = json.loads((d / WINDOW_CARD).read_text())
    (d / WINDOW_CARD).write_text(json.dumps({**card, **over}))
    return d


@pytest.mark.parametrize("name", list(BAD))
def test_a_bad_window_card_is_one_clear_line_and_exit_2(name, setup, tmp_path, capsys):
    clip, model = setup
    over, msg = BAD[name]
    d = _edited(model, tmp_path, over)
    assert main(["run", "--source", str(clip), "--model", str(d), "--max-frames", "20"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0] and str(d / WINDOW_CARD) in err[0], err


def test_a_huge_flow_size_is_refused_before_anything_is_allocated(setup, tmp_path):
    """[100000, 100000] tried to allocate 30 GB in the pipeline before anything refused it;
    loading the card is where it stops (no run here: without the check it would allocate)."""
    d = _edited(setup[1], tmp_path, {"flow_size": [100000, 100000]})
    with pytest.raises(MiburiError, match=r"recognizer.json: flow_size must be \[W, H\] of 8..4096 px"):
        load_recognizer(d)


@pytest.mark.parametrize("where", ["parent", "absolute"])
def test_flow_weights_outside_the_folder_are_refused(where, setup, tmp_path, capsys):
    """A card names its own files, never one elsewhere on the disk (modeldir.load_flow's rule)."""
    from miburi.flow.models import create_model
    from miburi.flow.weights import save_weights

    clip, model = setup
    outside = tmp_path / "w.safetensors"  # real weights, so only the rule can refuse them
    save_weights(create_model("flownets", width=0.25), outside, {"model": "flownets", "width": 0.25})
    named = "../w.safetensors" if where == "parent" else str(outside)
    d = _edited(model, tmp_path, {"flow": {"method": "flownets", "weights": named}})
    assert main(["run", "--source", str(clip), "--model", str(d), "--max-frames", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "points outside the model folder" in err[0] and str(d / WINDOW_CARD) in err[0], err


def test_weights_inside_the_folder_are_used(setup, tmp_path):
    from miburi.flow.models import create_model
    from miburi.flow.weights import save_weights

    d = _edited(setup[1], tmp_path, {"flow": {"method": "flownets", "weights": "flow.safetensors"}})
    save_weights(create_model("flownets", width=0.25), d / "flow.safetensors", {"model": "flownets", "width": 0.25})
    rec = load_recognizer(d)
    assert rec.classes == CLASSES and rec.flow.model_name == "flownets"
