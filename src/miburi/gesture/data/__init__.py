"""Gesture video data sets (indexes of videos) and video decoding, kept apart so TSN training
and flow extraction can stream frames as they need."""

from .base import GestureDataset, VideoItem
from .folder import load_folder
from .isogd import load_isogd
from .miburi import load_miburi
from .spec import SPEC_HELP, concat, parse_gesture_spec
from .ucf import load_ucf
from .video import TruncatedVideo, VideoInfo, iter_frames, probe_video, read_video

__all__ = [
    "GestureDataset", "VideoItem", "load_folder", "load_isogd", "load_miburi", "load_ucf",
    "SPEC_HELP", "concat", "parse_gesture_spec",
    "TruncatedVideo", "VideoInfo", "iter_frames", "probe_video", "read_video",
]
