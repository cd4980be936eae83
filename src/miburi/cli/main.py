"""The `miburi` command: a thin layer that wires subcommand modules to argparse.

Each module listed in COMMANDS defines ``register(subparsers)`` and attaches its handler with
``set_defaults(func=...)``; handlers take the parsed namespace and return an exit status.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from miburi import __version__
from miburi.errors import MiburiError

# group -> (help, modules that add subcommands to it). A group of None adds top-level commands.
COMMANDS: dict[str | None, tuple[str, list[str]]] = {
    "flow": ("optical flow: models, inference, evaluation, training", ["miburi.cli.flow", "miburi.cli.flow_train", "miburi.cli.flow_demo"]),
    "data": ("generate and convert data sets", ["miburi.cli.data_chairs", "miburi.cli.data_gestures"]),
    "gesture": (
        "gesture recognition: flow extraction, TSN, baselines",
        ["miburi.cli.gesture", "miburi.cli.gesture_tsn", "miburi.cli.gesture_idt", "miburi.cli.gesture_compare",
         "miburi.cli.gesture_oracle", "miburi.cli.gesture_familiar", "miburi.cli.gesture_fuse"],
    ),
    None: (
        "",
        ["miburi.cli.demo", "miburi.cli.record", "miburi.cli.run", "miburi.cli.robot_sim", "miburi.cli.bench", "miburi.cli.export"],
    ),
}


def _load(module: str):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:  # a command module not present in this install
        if exc.name == module:
            return None
        raise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="miburi", description="Gesture commands for service robots, built on deep optical flow."
    )
    parser.add_argument("--version", action="version", version=f"miburi {__version__}")
    top = parser.add_subparsers(dest="command", metavar="COMMAND")
    for group, (help_text, modules) in COMMANDS.items():
        loaded = [m for m in map(_load, modules) if m is not None]
        if not loaded:
            continue
        if group is None:
            for mod in loaded:
                mod.register(top)
            continue
        gp = top.add_parser(group, help=help_text, description=help_text)
        sub = gp.add_subparsers(dest="subcommand", metavar="SUBCOMMAND")
        gp.set_defaults(func=lambda args, _gp=gp: (_gp.print_help(), 2)[1])
        for mod in loaded:
            mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except MiburiError as exc:
        print(f"miburi: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("miburi: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
