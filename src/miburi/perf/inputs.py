"""The pair every timed method sees: a rendered Chairs-style pair, so content-dependent methods
(TV-L1's stopping rule, DIS) work on image-like content, not noise."""

from __future__ import annotations

import functools

import torch


@functools.lru_cache(maxsize=8)
def bench_pair(width: int, height: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    from miburi.flow.data.synth_render import pair_rng, render_pair
    from miburi.flow.methods import image_tensor

    pair = render_pair(pair_rng(seed, 0), width=width, height=height)
    return image_tensor(pair.img1), image_tensor(pair.img2)
