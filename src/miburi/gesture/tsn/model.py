"""Temporal Segment Network, optical-flow branch (Wang et al., ECCV 2016).

A video is K snippets, each a stack of `length` flow fields (2*length channels, x1,y1,x2,y2,...);
one backbone scores every snippet and the scores are averaged (the segmental consensus), so a
video costs K forward passes and the label supervises the whole clip, not one snippet.
TSN's average is blind to order (pick-bag and drop-bag are near time-reverses), so
`consensus="order"` gives each of the K segments its own classifier: a snippet is scored by the
classifier of the segment it falls in (by its position among the N evenly spaced snippets),
then the scores are averaged as before — the average consensus is the case of K equal ones. TSN's
three tricks against over-fitting a small set are here: dropout 0.7 before the classifier,
partial BN, and cross-modality initialisation of the first conv from RGB weights.
"""

from __future__ import annotations

import torch
import torch.nn as nn

from miburi.errors import MiburiError

from .bninception import BNInception
from .small import SmallFlowNet

BACKBONES = {"bninception": BNInception, "small": SmallFlowNet}
# TSN's input side per backbone; the small one trades resolution for CPU speed
DEFAULT_INPUT = {"bninception": 224, "small": 112}
DROPOUT = 0.7
CONSENSUS = ("avg", "order")


def create_backbone(name: str, in_channels: int) -> nn.Module:
    if name not in BACKBONES:
        raise MiburiError(f"unknown TSN backbone {name!r}; known: {', '.join(BACKBONES)}")
    return BACKBONES[name](in_channels=in_channels)


class TSN(nn.Module):
    """forward(x (B, K, C*L, H, W)) -> consensus logits (B, classes); `predict` adds the softmax.
    `channels` per field: 2 for flow (x, y), 3 for TSN's RGB stream (rgb.py, length 1)."""

    def __init__(self, num_classes: int, *, backbone: str = "bninception", segments: int = 3, length: int = 5,
                 dropout: float = DROPOUT, partial_bn: bool = False, consensus: str = "avg",
                 channels: int = 2) -> None:
        super().__init__()
        if num_classes < 2:
            raise MiburiError(f"TSN needs at least 2 classes, got {num_classes}")
        if segments < 1 or length < 1:
            raise MiburiError(f"segments and length must be >= 1, got {segments} and {length}")
        if consensus not in CONSENSUS:
            raise MiburiError(f"consensus must be one of {', '.join(CONSENSUS)}, got {consensus!r}")
        if channels not in (2, 3):
            raise MiburiError(f"a field has 2 (flow) or 3 (RGB) channels, got {channels}")
        self.backbone_name, self.segments, self.length = backbone, int(segments), int(length)
        self.num_classes, self.consensus, self.channels = int(num_classes), consensus, int(channels)
        self.base = create_backbone(backbone, self.channels * self.length)
        self.dropout = nn.Dropout(p=dropout)
        heads = self.segments if consensus == "order" else 1
        self.fc = nn.Linear(self.base.out_features, heads * self.num_classes)
        nn.init.normal_(self.fc.weight, 0, 0.001)  # TSN's init of the new classifier
        nn.init.zeros_(self.fc.bias)
        self.partial_bn = bool(partial_bn)

    @property
    def in_channels(self) -> int:
        return self.channels * self.length

    def snippet_scores(self, x: torch.Tensor) -> torch.Tensor:
        """(B, N, 2L, H, W) -> per-snippet logits (B, N, classes), N snippets of any number,
        in temporal order (evenly spaced over the clip, as TSN samples them)."""
        return self.snippet_features_and_scores(x)[1]

    def snippet_features_and_scores(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The backbone's features (B, N, D) beside the logits: what familiarity measures."""
        b, n = x.shape[:2]
        if x.ndim != 5 or x.shape[2] != self.in_channels:
            raise ValueError(f"expected (B, N, {self.in_channels}, H, W), got {tuple(x.shape)}")
        feats = self.base(x.reshape(b * n, *x.shape[2:]))
        scores = self.fc(self.dropout(feats)).reshape(b, n, -1, self.num_classes)
        feats = feats.reshape(b, n, -1)
        if self.consensus == "avg":
            return feats, scores[:, :, 0]
        segment = torch.div(torch.arange(n, device=x.device) * self.segments, n, rounding_mode="floor")
        return feats, scores[:, torch.arange(n, device=x.device), segment]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.snippet_scores(x).mean(dim=1)

    @torch.no_grad()
    def predict(self, x: torch.Tensor) -> torch.Tensor:
        """Class probabilities: consensus of the logits, then softmax (TSN averages scores)."""
        return torch.softmax(self.forward(x).float(), dim=-1)

    # -- partial BN -------------------------------------------------------------------------
    def bn_layers(self) -> list[nn.modules.batchnorm._BatchNorm]:
        return [m for m in self.base.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]

    def train(self, mode: bool = True) -> "TSN":
        """With partial BN every BN but the first keeps its (pre-trained) statistics and affine
        parameters: flow statistics differ from the pre-training data only at the input, and a
        small set cannot re-estimate them (TSN §3.2). The first BN adapts to the new modality."""
        super().train(mode)
        frozen = self.bn_layers()[1:] if self.partial_bn else []
        for m in self.bn_layers():
            keep = m in frozen
            if mode and keep:
                m.eval()
            for p in m.parameters():
                p.requires_grad_(not keep)
        return self

    def set_partial_bn(self, enabled: bool) -> "TSN":
        self.partial_bn = bool(enabled)
        return self.train(self.training)

    # -- cross-modality initialisation --------------------------------------------------------
    def init_from_rgb(self, state_dict: dict[str, torch.Tensor]) -> list[str]:
        """Load an RGB-trained backbone (e.g. ImageNet BN-Inception) into this flow network.

        The first conv's kernels are averaged over the RGB channels and replicated over the
        2L flow channels (TSN's cross-modality initialisation); every other backbone weight is
        copied as is, the classifier (fc / last_linear) is left new. Returns the keys loaded."""
        state = {_strip(k): v for k, v in state_dict.items()}
        own = self.base.state_dict()
        first = next(k for k, v in self.base.named_parameters() if v is self.base.first_conv.weight)
        if first not in state:
            raise MiburiError(f"RGB weights have no {first!r}; not a {self.backbone_name} state dict")
        w = state[first]
        if w.ndim != 4 or w.shape[0] != own[first].shape[0] or w.shape[2:] != own[first].shape[2:]:
            raise MiburiError(f"RGB weights: {first} has shape {tuple(w.shape)}, expected "
                              f"({own[first].shape[0]}, C, {own[first].shape[2]}, {own[first].shape[3]})")
        state[first] = w.float().mean(dim=1, keepdim=True).expand(-1, self.in_channels, -1, -1).contiguous()
        loaded = [k for k in own if k in state]
        bad = [k for k in loaded if state[k].shape != own[k].shape]
        missing = [k for k in own if k not in state and not k.endswith("num_batches_tracked")]
        if bad or missing:
            sample = (bad + missing)[:3]
            raise MiburiError(f"RGB weights do not fit {self.backbone_name}: {len(bad)} mismatched, "
                              f"{len(missing)} missing keys, e.g. {sample}")
        self.base.load_state_dict({k: state[k] for k in loaded}, strict=False)
        return loaded


def _strip(key: str) -> str:
    for prefix in ("module.", "base_model.", "base.", "model."):
        if key.startswith(prefix):
            key = key[len(prefix):]
    return key
