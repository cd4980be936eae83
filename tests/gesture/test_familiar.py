"""Familiarity (open-set rejection): distances, the fitted threshold, and the folder round trip."""

from __future__ import annotations

import numpy as np
import pytest

from miburi.errors import MiburiError
from miburi.gesture.tsn.familiar import Familiarity, unfamiliar_probs


def _two_classes(rng, n=200):
    a = rng.normal(0, 1, (n, 8))
    b = rng.normal(0, 1, (n, 8)) + 6.0
    return np.concatenate([a, b]), np.array([0] * n + [1] * n)


def test_distance_is_small_near_a_class_and_large_far_from_all():
    rng = np.random.default_rng(0)
    f, y = _two_classes(rng)
    fam = Familiarity.fit(f, y)
    held_out, _ = _two_classes(np.random.default_rng(1), 50)
    d_in = fam.distance(held_out)
    assert d_in.shape == (100,) and np.median(d_in) < 12  # chi-square with 8 dof: median ~7.3
    far = np.full(8, -6.0)  # beyond class a, away from b: near neither
    assert fam.distance(far) > 4 * np.percentile(d_in, 99)
    assert isinstance(fam.distance(f[0]), float)


def test_threshold_save_and_load(tmp_path):
    rng = np.random.default_rng(0)
    fam = Familiarity.fit(*_two_classes(rng))
    fam.threshold = 50.0
    fam.save(tmp_path)
    back = Familiarity.load(tmp_path, {"familiarity": {"threshold": 50.0}})
    assert back.threshold == 50.0 and back.familiar(np.zeros(8)) and not back.familiar(np.full(8, -6.0))
    assert np.allclose(back.distance(np.ones(8)), fam.distance(np.ones(8)), rtol=1e-5)
    assert Familiarity.load(tmp_path, {}) is None
    with pytest.raises(MiburiError, match="familiarity"):
        Familiarity.load(tmp_path, {"familiarity": {"threshold": "high"}})


def test_fit_needs_two_classes_and_unfamiliar_probs_name_nothing():
    with pytest.raises(MiburiError, match="2 classes"):
        Familiarity.fit(np.zeros((5, 3)), np.zeros(5))
    assert unfamiliar_probs(["a", "none", "b"]).tolist() == [0.0, 1.0, 0.0]
    assert np.allclose(unfamiliar_probs(["a", "b", "c", "d"]), 0.25)
