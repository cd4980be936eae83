"""FlowNet's multi-scale EPE loss, for every network of the zoo.

Each prediction in ``out["flows"]`` is compared with the ground truth average-pooled to its
size, on flow / 20 (FlowNet's target scaling; the zoo's predictions are already x20, so both
sides are divided by 20 here). Choices, written down because FlowNet's papers leave them open:

- Weights by downsampling factor: Caffe FlowNet's 0.005, 0.01, 0.02, 0.08, 0.32 for
  1/4 ... 1/64. The att/mid heads' (and fine stages') 1/2 and 1/1 predictions get 0.005 each, the finest
  weight: with the per-pixel sum below the full-resolution output (the one that is evaluated)
  then carries the most weight, just as 1/4 does in FlowNetS.
- Per pixel: EPE is *summed* over pixels and averaged over the batch, as Caffe's L1Loss with
  ``l2_per_location`` (and ClementPinard's FlowNetPytorch) does; ``reduction="mean"`` averages
  over valid pixels instead (NVIDIA's flownet2-pytorch). The sum makes a scale's weight grow
  with its pixel count, which is what Caffe's weights were tuned for.
- Per-pixel weights (``loss_weight``, "uniform" by default). On camera footage of a gesturing
  person 92 % of the person's pixels move under 1 px, so an unweighted loss is won on still
  pixels and the fast thin limbs, where the flow matters for recognition, barely count
  (docs/results.md, issue 19 item 2). "motion": each pixel's EPE times 1 + its true motion in
  px; in a mix with Chairs pairs (10 px and more everywhere) that hands the loss to them.
  "motion-pair": 1 + the motion capped at MOTION_CAP_PX, divided by its mean over the pair's
  valid pixels, so every pair keeps its share of the loss and only moves it, inside the pair,
  from still pixels to moving ones (a Chairs pair, moving everywhere, stays near uniform).
- Validity: the ground truth is padded exactly as the network padded its input (valid = 0 in
  the margin), then flow*valid and valid are pooled separately; the pooled flow is their ratio
  and each coarse pixel counts with the fraction of valid pixels under it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

DIV_FLOW = 20.0
LOSS_WEIGHTS = ("uniform", "motion", "motion-pair")  # per pixel (pixel_weights)
MOTION_CAP_PX = 8.0  # "motion-pair": motion above this counts as this (a fast limb, not a Chairs object)
SCALE_WEIGHTS: dict[int, float] = {1: 0.005, 2: 0.005, 4: 0.005, 8: 0.01, 16: 0.02, 32: 0.08, 64: 0.32}


def pad_ground_truth(flow: torch.Tensor, valid: torch.Tensor, padding) -> tuple[torch.Tensor, torch.Tensor]:
    """Pad (B,2,H,W) flow and (B,H,W) valid by the network's (left, right, top, bottom), valid=0."""
    pad = tuple(int(p) for p in padding)
    if not any(pad):
        return flow, valid
    return F.pad(flow, pad), F.pad(valid, pad)


def pool_ground_truth(flow: torch.Tensor, valid: torch.Tensor, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Valid-weighted average pooling by an integer factor: (flow, fraction of valid pixels)."""
    if factor == 1:
        return flow, valid
    v = valid.unsqueeze(1)
    pooled_v = F.avg_pool2d(v, factor)
    pooled_f = F.avg_pool2d(flow * v, factor) / pooled_v.clamp_min(1e-6)
    return pooled_f, pooled_v.squeeze(1)


def pixel_weights(gt_px: torch.Tensor, valid: torch.Tensor, kind: str) -> torch.Tensor | None:
    """(B,h,w) weight of each pixel's EPE for (B,2,h,w) true flow in px, or None for uniform."""
    if kind == "uniform":
        return None
    motion = torch.linalg.vector_norm(gt_px, dim=1)
    if kind == "motion":
        return 1.0 + motion
    if kind != "motion-pair":
        raise ValueError(f"loss weight must be one of {', '.join(LOSS_WEIGHTS)}, got {kind!r}")
    raw = 1.0 + motion.clamp(max=MOTION_CAP_PX)
    mean = (raw * valid).sum((1, 2), keepdim=True) / valid.sum((1, 2), keepdim=True).clamp_min(1e-6)
    return raw / mean


def scale_factor(pred: torch.Tensor, padded_hw: tuple[int, int]) -> int:
    h, w = padded_hw
    fh, fw = h / pred.shape[-2], w / pred.shape[-1]
    factor = int(round(fh))
    if factor < 1 or abs(fh - factor) > 1e-6 or abs(fw - factor) > 1e-6:
        raise ValueError(f"prediction {tuple(pred.shape[-2:])} is not an integer downscale of {padded_hw}")
    return factor


def multiscale_loss(
    out: dict, flow: torch.Tensor, valid: torch.Tensor, *, reduction: str = "sum", weights: dict[int, float] | None = None,
    loss_weight: str = "uniform",
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Total loss and, for logging, each scale's EPE in pixels (mean over valid pixels, detached).

    `out` is a network's output dict; `flow` (B,2,H,W) pixels and `valid` (B,H,W) in {0,1} are
    the ground truth at the network's input size.
    """
    if reduction not in ("sum", "mean"):
        raise ValueError(f"reduction must be 'sum' or 'mean', got {reduction!r}")
    if weights is None:  # a network run below its input's resolution keys its own weights anew (models.prior.coarse)
        weights = out.get("scale_weights") or SCALE_WEIGHTS
    flow = flow.float() / DIV_FLOW
    valid = valid.float()
    flow, valid = pad_ground_truth(flow, valid, out.get("padding", (0, 0, 0, 0)))
    padded = (flow.shape[-2], flow.shape[-1])
    batch = flow.shape[0]
    total = flow.new_zeros(())
    logs: dict[str, torch.Tensor] = {}
    for pred in out["flows"]:
        factor = scale_factor(pred, padded)
        if factor not in weights:
            raise ValueError(f"no loss weight for a 1/{factor} prediction; known: {sorted(weights)}")
        gt, w = pool_ground_truth(flow, valid, factor)
        epe = torch.linalg.vector_norm(pred.float() / DIV_FLOW - gt, dim=1) * w
        n_valid = w.sum().clamp_min(1e-6)
        pw = pixel_weights(gt * DIV_FLOW, w, loss_weight)
        weighted = epe if pw is None else epe * pw
        term = weighted.sum() / batch if reduction == "sum" else weighted.sum() / n_valid
        total = total + weights[factor] * term
        logs[f"epe_1/{factor}"] = (epe.sum() / n_valid).detach() * DIV_FLOW
    return total, logs
