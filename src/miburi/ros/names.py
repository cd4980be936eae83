"""ROS names as miburi takes them from users (sinks, bags)."""

from __future__ import annotations

from miburi.errors import MiburiError


def check_topic(topic: str, where: str) -> str:
    """`topic` if it looks like a ROS topic ('/' then no whitespace), else an error naming `where`."""
    if not topic.startswith("/") or len(topic) < 2 or any(c.isspace() for c in topic):
        raise MiburiError(f"{where}: topic must look like /miburi/command")
    return topic
