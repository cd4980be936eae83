"""miburi: gesture commands for service robots, built on deep optical flow."""

__version__ = "0.1.0"
