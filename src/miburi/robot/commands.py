"""The gesture -> command map, a small YAML file users edit for their robot.

Mistakes in it are the most likely user error of a deployment, so every problem is reported
as ``FILE:LINE: ...``. The loader resolves booleans as YAML 1.2 does (only true/false): under
PyYAML's YAML 1.1 rules the keys `yes`, `no`, `on` and `off` would silently become booleans.

Keys are class names of any vocabulary; which of them a model knows is checked when `miburi run`
starts (`for_classes`), because only then are the model's classes known.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from miburi.errors import MiburiError
from miburi.gesture.layout import NEGATIVE, check_gesture

DEFAULT_NAME = "commands.yaml"


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 booleans."""


_Loader.yaml_implicit_resolvers = {
    ch: [(tag, rx) for tag, rx in rs if tag != "tag:yaml.org,2002:bool"]
    for ch, rs in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                              list("tTfF"))


@dataclass(frozen=True)
class CommandMap:
    commands: dict[str, dict[str, Any]]
    source: str  # the file it came from, for messages

    def get(self, gesture: str) -> dict[str, Any] | None:
        return self.commands.get(gesture)

    def for_classes(self, classes, *, strict: bool = True) -> "CommandMap":
        """The entries of a model's `classes`. A user's map naming a class the model lacks is
        an error (a typo would otherwise never fire); the shipped map (`strict=False`) just
        drops them, so a model of another vocabulary runs with the entries it shares."""
        unknown = [g for g in self.commands if g not in classes]
        if unknown and strict:
            known = ", ".join(c for c in classes if c != NEGATIVE)
            raise MiburiError(f"{self.source}: maps {', '.join(unknown)}, which the model does not recognise "
                              f"(its classes: {known})")
        return CommandMap({g: c for g, c in self.commands.items() if g in classes}, self.source)


def default_path() -> Path:
    return Path(str(resources.files("miburi.robot").joinpath(DEFAULT_NAME)))


def load_commands(path: str | Path | None = None) -> CommandMap:
    """The map in `path`, or the shipped default (the ten MIBURI gestures)."""
    path = Path(path) if path is not None else default_path()
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MiburiError(f"{path}: cannot read command map ({exc.strerror or exc})") from None
    return parse_commands(text, source=str(path))


def parse_commands(text: str, *, source: str = "<commands>") -> CommandMap:
    try:
        root = yaml.compose(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = f":{mark.line + 1}" if mark is not None else ""
        raise MiburiError(f"{source}{line}: invalid YAML: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise MiburiError(f"{source}: invalid YAML: {exc}") from None
    if root is None:
        raise MiburiError(f"{source}: empty command map")
    if not isinstance(root, yaml.MappingNode):
        raise MiburiError(f"{source}:{root.start_mark.line + 1}: expected a mapping of gesture: command")
    loader = _Loader("")
    commands: dict[str, dict[str, Any]] = {}
    for key_node, value_node in root.value:
        line = f"{source}:{key_node.start_mark.line + 1}"
        key = loader.construct_object(key_node, deep=True)
        if not isinstance(key, str):
            raise MiburiError(f"{line}: gesture names are strings, got {key!r}")
        try:
            check_gesture(key)
        except MiburiError as exc:
            raise MiburiError(f"{line}: {exc}") from None
        if key == NEGATIVE:
            raise MiburiError(f"{line}: {NEGATIVE!r} is the no-command class; it cannot be mapped to a command")
        if key in commands:
            raise MiburiError(f"{line}: gesture {key!r} mapped twice")
        value = loader.construct_object(value_node, deep=True)
        if isinstance(value, str) and value:
            value = {"action": value}
        if not isinstance(value, dict) or not isinstance(value.get("action"), str) or not value["action"]:
            raise MiburiError(f"{line}: command for {key!r} must be a mapping with an 'action' string "
                              f"(or just the action name), got {value!r}")
        if not all(isinstance(k, str) for k in value):
            raise MiburiError(f"{line}: command keys for {key!r} must be strings")
        commands[key] = value
    if not commands:
        raise MiburiError(f"{source}: empty command map")
    return CommandMap(commands, source)
