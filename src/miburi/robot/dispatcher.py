"""The robot's side of the gesture dialogue, as a small state machine to adapt to a robot.

A gesture vocabulary of ten words needs a grammar: `bring-drink` opens a request, `on-the-left`
fills in its argument, `yes` executes it and `no` cancels it — a misrecognised gesture then
costs a question, not a wrong action. Follow on/off acts at once (stopping must never wait for a
confirmation). An action of another vocabulary (`turn`, `wave`, ...) runs at once through
`execute`, with the command's other keys as its arguments. Subclass `Dispatcher` and override
the hooks (`start_following`, `execute`, ...) to call your robot's action servers; each returns
the sentence the robot would say.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

CONFIRMED = ("pick", "drop", "bring")  # actions that wait for a yes


@dataclass(frozen=True)
class Request:
    action: str
    object: str | None = None
    side: str | None = None
    t: float = 0.0  # when it was made (monotonic or message time), for expiry
    args: tuple[tuple[str, Any], ...] = ()  # an action of one's own vocabulary: the command's other keys

    def describe(self) -> str:
        what = f"{self.action} the {self.object}" if self.object else self.action
        what += "".join(f" {k}={v}" for k, v in self.args)
        return what + (f" (on the {self.side})" if self.side else "")


class Dispatcher:
    def __init__(self, *, confirm: tuple[str, ...] = CONFIRMED, pending_timeout: float = 30.0) -> None:
        self.confirm, self.pending_timeout = tuple(confirm), pending_timeout
        self.following = False
        self.holding: str | None = None
        self.pending: Request | None = None
        self.done: list[Request] = []  # executed requests, oldest first

    # -- hooks for a real robot ------------------------------------------------------------
    def start_following(self) -> str:
        return "following you"

    def stop_following(self) -> str:
        return "stopped following"

    def execute(self, request: Request) -> str:
        """Carry out a confirmed request (pick/drop/bring/...): call the action server here."""
        return f"executing: {request.describe()}"

    # -- the dialogue ----------------------------------------------------------------------
    def handle(self, message: dict[str, Any], *, now: float | None = None) -> list[str]:
        """One command message (the sinks' JSON, or just its "command" object) -> what the robot says."""
        now = time.monotonic() if now is None else now
        command = message.get("command", message) if isinstance(message, dict) else None
        if not isinstance(command, dict) or not isinstance(command.get("action"), str):
            return [f"ignored: no command action in {message!r}"]
        out = self._expire(now)
        action = command["action"]
        handler = getattr(self, f"_on_{action}", None)
        if handler is not None:
            out += handler(command, now)
        elif action in self.confirm:
            out += self._request(Request(action, command.get("object"), command.get("side"), now))
        else:
            args = tuple((k, v) for k, v in command.items() if k not in ("action", "object", "side"))
            out.append(self._run(Request(action, command.get("object"), command.get("side"), now, args)))
        return out

    def _expire(self, now: float) -> list[str]:
        if self.pending is not None and now - self.pending.t > self.pending_timeout:
            gone, self.pending = self.pending, None
            return [f"request expired: {gone.describe()}"]
        return []

    def _on_follow(self, command: dict, now: float) -> list[str]:
        enable = bool(command.get("enable", True))
        if enable == self.following:
            return ["already following you" if enable else "not following"]
        self.following = enable
        return [self.start_following() if enable else self.stop_following()]

    def _on_pick(self, command: dict, now: float) -> list[str]:
        obj = command.get("object") or "bag"
        if self.holding:
            return [f"I am already holding the {self.holding}"]
        return self._request(Request("pick", obj, command.get("side"), now))

    def _on_drop(self, command: dict, now: float) -> list[str]:
        obj = command.get("object") or self.holding or "bag"
        if self.holding is None:
            return [f"I am not holding a {obj}"]
        return self._request(Request("drop", obj, command.get("side"), now))

    def _request(self, request: Request) -> list[str]:
        out = [f"replacing: {self.pending.describe()}"] if self.pending is not None else []
        if request.action not in self.confirm:
            self.pending = None
            return out + [self._run(request)]
        self.pending = request
        hint = "left or right? " if request.action == "bring" and request.side is None else ""
        return out + [f"{request.describe()}? ({hint}yes/no)"]

    def _on_side(self, command: dict, now: float) -> list[str]:
        side = command.get("side")
        if self.pending is None:
            return [f"on the {side}? there is no request to apply it to"]
        self.pending = replace(self.pending, side=side, t=now)
        return [f"{self.pending.describe()}? (yes/no)"]

    def _on_confirm(self, command: dict, now: float) -> list[str]:
        if self.pending is None:
            return ["yes? there is nothing to confirm"]
        request, self.pending = self.pending, None
        return [self._run(request)]

    def _on_cancel(self, command: dict, now: float) -> list[str]:
        if self.pending is None:
            return ["no? there is nothing to cancel"]
        request, self.pending = self.pending, None
        return [f"cancelled: {request.describe()}"]

    def _run(self, request: Request) -> str:
        said = self.execute(request)
        if request.action == "pick":
            self.holding = request.object
        elif request.action == "drop":
            self.holding = None
        self.done.append(request)
        return said

    def state(self) -> dict[str, Any]:
        return {"following": self.following, "holding": self.holding,
                "pending": self.pending.describe() if self.pending else None, "done": len(self.done)}
