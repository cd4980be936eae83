"""A MIBURI-style synthetic gesture generator with exact optical flow.

An articulated, shaded, textured 2-D person (rigid/affine layered parts) performs the ten MIBURI
gestures in a textured room; every part's per-frame affine and per-pixel part labels are stored,
so the flow between any two consecutive frames is reconstructed exactly (see gt.py and
docs/datasets.md). Entry points: `generate` (a whole set), `write_clip` (one clip), `load_flow`
and `load_person_mask` (ground truth of a generated clip).
"""

from miburi.gesture.synth.dataset import GenOptions, generate, plan, write_clip
from miburi.gesture.synth.gt import GroundTruth, load_flow, load_labels, load_person_mask

__all__ = ["GenOptions", "generate", "plan", "write_clip", "GroundTruth", "load_flow", "load_labels",
           "load_person_mask"]
