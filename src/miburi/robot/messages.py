"""The message every sink sends and what sinks share (the Sink protocol, the JSON encoding):
its own module so that sinks.py and the ROS sinks import it, not each other."""

from __future__ import annotations

import json
import time
from typing import Any, Protocol


class Sink(Protocol):
    name: str

    def send(self, message: dict[str, Any]) -> bool: ...

    def close(self) -> None: ...


def command_message(decision, command: dict[str, Any] | None, *, seq: int, source: str = "") -> dict[str, Any]:
    """The JSON every sink carries. `t` and `window` are on the source's timeline (s);
    `latency_ms` is wall time from the end of the gesture to sending; `stamp` is Unix time."""
    return {
        "seq": seq, "t": round(decision.t, 3), "stamp": round(time.time(), 3), "gesture": decision.gesture,
        "command": command, "confidence": round(float(decision.confidence), 4),
        "window": [round(decision.start, 3), round(decision.end, 3)],
        "latency_ms": round(decision.latency * 1000.0, 1), "source": source,
    }


def encode(message: dict[str, Any]) -> str:
    return json.dumps(message, separators=(",", ":"), sort_keys=False)
