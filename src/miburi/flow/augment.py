"""FlowNet's data augmentation on torch batches, with the flow transformed exactly.

Geometry: each output pixel p of the crop reads frame 1 at T1 p and frame 2 at T2 p, where
T1 = translation . rotation . zoom . flips about the crop centre, and T2 = T1 . R with R a small
relative transform of frame 2. The new flow at p is the point of frame 2's crop that shows where
frame 1's pixel went: q = T2^-1 (T1 p + f(T1 p)), flow' = q - p. Flips are just negative
diagonal entries of T1, so the sign change of u (or v) falls out of the same formula. Windows that
would read outside a source frame are never drawn (the translation is sampled inside the
feasible range), so no black borders enter training.

Ranges are FlowNet's (Dosovitskiy et al. 2015, sec. 5.2): translation +-20 % of the size,
rotation +-17 deg, zoom [0.9, 2.0], Gaussian noise sigma in [0, 0.04], contrast [-0.8, 0.4],
multiplicative colour per channel [0.5, 2] (the hue-ish change), gamma [0.7, 1.5], additive
brightness with sigma 0.2; plus saturation and flips, which FlowNet did not use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from miburi.errors import DataError


@dataclass(frozen=True)
class AugmentConfig:
    geometric: bool = True
    photometric: bool = True
    translate: float = 0.2  # +- fraction of the source width / height
    rotate: float = 17.0  # +- degrees
    zoom: tuple[float, float] = (0.9, 2.0)  # > 1 magnifies
    rel_translate: float = 0.03  # frame 2 relative to frame 1: +- fraction of the crop size
    rel_rotate: float = 1.0  # +- degrees
    rel_zoom: tuple[float, float] = (0.97, 1.03)
    hflip: float = 0.5
    vflip: float = 0.1
    brightness: float = 0.2  # sigma of an additive shift
    contrast: tuple[float, float] = (-0.8, 0.4)  # added to a gain of 1
    color: tuple[float, float] = (0.5, 2.0)  # per-channel gain
    saturation: tuple[float, float] = (0.6, 1.4)
    gamma: tuple[float, float] = (0.7, 1.5)
    noise: float = 0.04  # max sigma of Gaussian noise
    rel_color: float = 0.02  # sigma of log-gain jitter of frame 2's channels

    @classmethod
    def preset(cls, name: str) -> "AugmentConfig":
        presets = {"flownet": cls(), "geometric": cls(photometric=False), "none": cls(geometric=False, photometric=False)}
        if name not in presets:
            raise ValueError(f"unknown augmentation preset {name!r}; known: {', '.join(presets)}")
        return presets[name]


def _u(g: torch.Generator, lo: float, hi: float) -> float:
    return lo + (hi - lo) * float(torch.rand((), generator=g, dtype=torch.float64))


def _rot(deg: float, zoom: float) -> torch.Tensor:
    a = math.radians(deg)
    c, s = math.cos(a) / zoom, math.sin(a) / zoom
    return torch.tensor([[c, -s], [s, c]], dtype=torch.float64)


def _corner_offsets(a1: torch.Tensor, rel: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """Source-frame offsets from the window centre c of the crop's 4 corners, in both frames."""
    c_out = torch.tensor([(w - 1) / 2, (h - 1) / 2], dtype=torch.float64)
    p = torch.tensor([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]], dtype=torch.float64)
    p2 = p @ rel[:2, :2].T + rel[:2, 2]
    return torch.cat([(p - c_out) @ a1.T, (p2 - c_out) @ a1.T])


def _centre_range(offs: torch.Tensor, size: int, axis: int, base: float, spread: float):
    lo = max(float(-offs[:, axis].min()), base - spread)
    hi = min(size - 1 - float(offs[:, axis].max()), base + spread)
    if hi < lo <= hi + 1e-6:  # a window that fits exactly, up to rounding
        lo = hi = (lo + hi) / 2
    return lo, hi


def sample_geometry(g: torch.Generator, *, src_hw, crop_hw, cfg: AugmentConfig):
    """One sample's (A1 2x2, centre c (2,), R 3x3): T1 p = A1 (p - c_out) + c, T2 = T1 . R."""
    (sh, sw), (h, w) = src_hw, crop_hw
    flips = torch.diag(torch.tensor([-1.0 if _u(g, 0, 1) < cfg.hflip else 1.0,
                                     -1.0 if _u(g, 0, 1) < cfg.vflip else 1.0], dtype=torch.float64))
    need = max((h - 1) / max(sh - 1, 1), (w - 1) / max(sw - 1, 1))  # least zoom whose window fits
    cx, cy = (w - 1) / 2, (h - 1) / 2
    for attempt in range(20):
        last = attempt == 19  # fallback: no rotation, no relative motion, always feasible
        zoom = max(_u(g, *cfg.zoom), need)
        a1 = (_rot(0.0 if last else _u(g, -cfg.rotate, cfg.rotate), zoom)) @ flips
        if last:
            rel = torch.eye(3, dtype=torch.float64)
        else:
            rel = torch.eye(3, dtype=torch.float64)
            rel[:2, :2] = _rot(_u(g, -cfg.rel_rotate, cfg.rel_rotate), 1.0 / _u(g, *cfg.rel_zoom))
            t = torch.tensor([_u(g, -1, 1) * cfg.rel_translate * w, _u(g, -1, 1) * cfg.rel_translate * h], dtype=torch.float64)
            # rotate/zoom about the crop centre, then shift
            rel[:2, 2] = torch.tensor([cx, cy], dtype=torch.float64) - rel[:2, :2] @ torch.tensor([cx, cy], dtype=torch.float64) + t
        offs = _corner_offsets(a1, rel, h, w)
        x_lo, x_hi = _centre_range(offs, sw, 0, (sw - 1) / 2, cfg.translate * sw)
        y_lo, y_hi = _centre_range(offs, sh, 1, (sh - 1) / 2, cfg.translate * sh)
        if x_lo <= x_hi and y_lo <= y_hi:
            c = torch.tensor([_u(g, x_lo, x_hi), _u(g, y_lo, y_hi)], dtype=torch.float64)
            return a1, c, rel
    raise AssertionError("unreachable: the fallback window always fits")  # pragma: no cover


def _grid(h: int, w: int, batch: int, device) -> torch.Tensor:
    ys, xs = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32), indexing="ij")
    return torch.stack([xs, ys]).to(device).expand(batch, 2, h, w)


def _apply(a: torch.Tensor, c: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """a (B,2,2) @ p + c for points p (B,2,H,W)."""
    return torch.einsum("bij,bjhw->bihw", a, p) + c.view(-1, 2, 1, 1)


def _sample(img: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of img (B,C,H,W) at absolute pixel coords (B,2,h,w), zeros outside.

    grid_sample's normalised coordinates are good to ~1e-4 px, far below what augmentation
    needs, and it is an order of magnitude faster than warp.backward_warp's exact gather here.
    """
    src_h, src_w = img.shape[-2:]
    scale = torch.tensor([2.0 / max(src_w - 1, 1), 2.0 / max(src_h - 1, 1)], device=coords.device).view(1, 2, 1, 1)
    grid = (coords * scale - 1.0).permute(0, 2, 3, 1)
    return F.grid_sample(img.float(), grid.float(), mode="bilinear", padding_mode="zeros", align_corners=True)


def geometric(img1, img2, flow, valid, *, crop_hw, generator: torch.Generator, cfg: AugmentConfig,
              share: tuple[int, int] = (0, 1)):
    """Batched affine augmentation of (B,3,H,W) x2, (B,2,H,W), (B,H,W) to a (h, w) crop.

    `share` = (rank, world): the batch is rank's share (global positions rank, rank+world, ...) of a
    global batch of B*world; every rank draws the global batch's parameters and keeps its own, so a
    run on N devices augments each sample exactly as one device does.
    """
    b, _, sh, sw = img1.shape
    h, w = crop_hw
    if h > sh or w > sw:
        raise DataError(f"sample of {sw}x{sh} is smaller than the training crop {w}x{h}")
    if not cfg.geometric:
        return random_crop(img1, img2, flow, valid, crop_hw=crop_hw, generator=generator, share=share)
    dev = img1.device
    rank, world = share
    params = [sample_geometry(generator, src_hw=(sh, sw), crop_hw=crop_hw, cfg=cfg) for _ in range(b * world)]
    params = params[rank::world]
    a1 = torch.stack([p[0] for p in params])
    c = torch.stack([p[1] for p in params])
    rel = torch.stack([p[2] for p in params])
    c_out = torch.tensor([(w - 1) / 2, (h - 1) / 2], dtype=torch.float64)
    # T1 p = A1 p + (c - A1 c_out); T2 p = T1 (R p + r); the inverse maps frame 2's source back
    t1 = c - torch.einsum("bij,j->bi", a1, c_out)
    a2 = a1 @ rel[:, :2, :2]
    t2 = torch.einsum("bij,bj->bi", a1, rel[:, :2, 2]) + t1
    a2_inv = torch.linalg.inv(a2)
    f32 = lambda t: t.to(dev, torch.float32)  # noqa: E731
    p = _grid(h, w, b, dev)
    s1 = _apply(f32(a1), f32(t1), p)
    s2 = _apply(f32(a2), f32(t2), p)
    v = valid.unsqueeze(1).float()
    sampled = _sample(torch.cat([img1.float(), flow.float() * v, v], 1), s1)
    v1 = sampled[:, 5]
    f1 = sampled[:, 3:5] / v1.clamp_min(1e-6).unsqueeze(1)
    # where frame 1's pixel lands in frame 2's source, mapped back into frame 2's crop
    q = _apply(f32(a2_inv), f32(-torch.einsum("bij,bj->bi", a2_inv, t2)), s1 + f1)
    new_valid = (v1 > 1 - 1e-4).to(valid.dtype)
    new_flow = ((q - p) * new_valid.unsqueeze(1)).to(flow.dtype)
    out1 = sampled[:, :3].to(img1.dtype)
    out2 = _sample(img2, s2).to(img2.dtype)
    return out1, out2, new_flow, new_valid


def random_crop(img1, img2, flow, valid, *, crop_hw, generator: torch.Generator, share: tuple[int, int] = (0, 1)):
    """Integer-offset crops (one per sample): exact, for the no-augmentation preset and eval."""
    b, _, sh, sw = img1.shape
    h, w = crop_hw
    rank, world = share
    offsets = [(int(torch.randint(0, sh - h + 1, (), generator=generator)),
                int(torch.randint(0, sw - w + 1, (), generator=generator))) for _ in range(b * world)]
    outs = ([], [], [], [])
    for i, (y, x) in enumerate(offsets[rank::world]):
        for o, t in zip(outs, (img1, img2, flow, valid)):
            o.append(t[i, ..., y : y + h, x : x + w])
    return tuple(torch.stack(o) for o in outs)


def photometric(img1: torch.Tensor, img2: torch.Tensor, *, generator: torch.Generator, cfg: AugmentConfig,
                share: tuple[int, int] = (0, 1)):
    """The same colour change on both frames (brightness constancy survives), noise per frame.

    `share` as in `geometric`: the global batch's draws are made and this rank's kept."""
    if not cfg.photometric:
        return img1, img2
    b, dev, g = img1.shape[0], img1.device, generator
    rank, world = share
    total = b * world  # the global batch

    def draw(t: torch.Tensor) -> torch.Tensor:  # (total, ...) global draws -> this rank's (b, ...) on the device
        return t[rank::world].to(dev)

    def uniform(lo: float, hi: float) -> torch.Tensor:
        return draw(lo + (hi - lo) * torch.rand(total, generator=g)).view(b, 1, 1, 1)

    sat = uniform(*cfg.saturation)
    contrast = 1 + uniform(*cfg.contrast)
    bright = draw(torch.randn(total, generator=g) * cfg.brightness).view(b, 1, 1, 1)
    color = draw(cfg.color[0] + (cfg.color[1] - cfg.color[0]) * torch.rand(total, 3, generator=g)).view(b, 3, 1, 1)
    rel = draw(torch.exp(torch.randn(total, 3, generator=g) * cfg.rel_color)).view(b, 3, 1, 1)
    gamma = uniform(*cfg.gamma)
    sigma = uniform(0.0, cfg.noise)
    noise = [draw(torch.randn((total, *img1.shape[1:]), generator=g)) for _ in range(2)]
    outs = []
    for img, gain, n in ((img1, 1.0, noise[0]), (img2, rel, noise[1])):
        x = img.float()
        grey = x.mean(1, keepdim=True)
        x = grey + (x - grey) * sat
        mean = x.mean((1, 2, 3), keepdim=True)
        x = (x - mean) * contrast + mean + bright
        x = (x * color * gain).clamp(0, 1) ** gamma
        x = (x + n * sigma).clamp(0, 1)
        outs.append(x.to(img.dtype))
    return outs[0], outs[1]
