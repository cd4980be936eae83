"""The project's TSN plugs into the live pipeline: flow computed incrementally, one field per
frame pair, must give the recogniser exactly what `Recognizer.predict(frames)` computes."""

import numpy as np
import pytest
import torch
from live_clips import RIGHT, render

tsn_rec = pytest.importorskip("miburi.gesture.tsn.recognizer")
from miburi.flow.methods import load_method  # noqa: E402
from miburi.gesture.layout import CLASSES  # noqa: E402
from miburi.gesture.tsn.model import TSN  # noqa: E402
from miburi.live.recognizer import SnippetRecognizer  # noqa: E402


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
