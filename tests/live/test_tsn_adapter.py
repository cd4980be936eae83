"""The project's TSN plugs into the live pipeline: flow computed incrementally, one field per
frame pair, must give the recogniser exactly what `Recognizer.predict(frames)` computes."""

import numpy as np
import pytest
import torch
from live_clips import RIGHT, render

import miburi.gesture.tsn.recognizer as tsn_rec  # noqa: E402
from miburi.flow.methods import load_method  # noqa: E402
from miburi.gesture.layout import CLASSES  # noqa: E402
from miburi.gesture.tsn.model import TSN  # noqa: E402
from miburi.live.recognizer import SnippetRecognizer, snippet_index  # noqa: E402


def test_live_flow_window_matches_offline_predict():
    torch.manual_seed(0)
    tsn = TSN(len(CLASSES), backbone="small", segments=3, length=5)
    card = {"classes": list(CLASSES), "flow": {"method": "dis-fast", "size": [64, 48]}, "input_size": 32,
            "length": 5, "test_snippets": 4}
    rec = tsn_rec.Recognizer(tsn, load_method("dis-fast"), card, precision="fp32")
    frames = render(RIGHT)[10:40]
    small = np.stack([__import__("cv2").resize(f, (64, 48), interpolation=3) for f in frames])
    offline, _ = rec.predict(small)
    live = SnippetRecognizer.from_tsn(rec)
    assert live.flow_size == (64, 48) and live.classes == tuple(CLASSES)
    with torch.inference_mode():
        fields = np.stack([live.flow(torch.from_numpy(a).permute(2, 0, 1)[None].float() / 255,
                                     torch.from_numpy(b).permute(2, 0, 1)[None].float() / 255)["flow"][0].numpy()
                           for a, b in zip(small[:-1], small[1:])])
    assert np.allclose(live.predict(fields), offline, atol=1e-5)


@pytest.mark.parametrize("crops", [1, 10])
def test_fields_prepared_one_by_one_as_a_stream_does_give_the_window_prediction(crops):
    """The pipeline crops each field once as it arrives (not once per window it is in): the
    window's probabilities must be those of the whole-window transform."""
    torch.manual_seed(0)
    tsn = TSN(len(CLASSES), backbone="small", segments=3, length=5)
    card = {"classes": list(CLASSES), "flow": {"method": "dis-fast", "size": [64, 48]}, "input_size": 32,
            "length": 5, "test_snippets": 4}
    rec = tsn_rec.Recognizer(tsn, None, card, precision="fp32", crops=crops)
    live = SnippetRecognizer.from_tsn(rec)
    rng = np.random.default_rng(0)
    flows = (rng.normal(size=(23, 2, 48, 64)) + np.linspace(-2, 2, 64)).astype(np.float32)  # a pan plus noise
    one_by_one = np.stack([live.prepare(f[None])[0] for f in flows])
    assert one_by_one.shape == (23, crops, 2, 32, 32)
    with torch.inference_mode():
        index = torch.from_numpy(snippet_index(23, 4, 5))
        whole = torch.softmax(rec.window_scores(torch.from_numpy(flows)[index.reshape(-1)].reshape(4, 10, 48, 64))[0]
                              .mean(0), -1).numpy()
    assert np.allclose(live.predict_prepared(one_by_one), whole, atol=1e-5)
    assert np.allclose(live.predict(flows), whole, atol=1e-5)
