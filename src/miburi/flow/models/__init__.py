"""The flow-network zoo: `create_model(name, width=1.0)` builds any of them by name.

Contract (every network): ``model(img1, img2)`` with RGB (B,3,H,W) in [0,1], any H, W >= 32,
returns ``{"flow": (B,2,H,W) pixels, "flows": [finest ... coarsest] in input-pixel units on the
padded frame, "padding": (left, right, top, bottom)}``.
"""

from . import flownet as _flownet  # noqa: F401  (registers the 17 networks)
from . import flownetc as _flownetc  # noqa: F401  (related-work baselines of Table III)
from . import spynet as _spynet  # noqa: F401
from .registry import ModelInfo, create_model, list_models, model_info

__all__ = ["ModelInfo", "create_model", "list_models", "model_info"]
