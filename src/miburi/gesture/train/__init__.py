"""`miburi gesture train | eval`: TSN's flow branch on Lightning, from a flow cache or from frames
(on the fly, optionally end-to-end with the flow network), exported as a self-contained folder."""

from .config import TSNTrainConfig
from .evaluate import evaluate, save_confusion_png
from .run import train

__all__ = ["TSNTrainConfig", "evaluate", "save_confusion_png", "train"]
