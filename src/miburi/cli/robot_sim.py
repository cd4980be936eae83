"""`miburi robot-sim`: the robot's side of the dialogue, printing what it would do.

Reads the commands `miburi run` sends — from the ROS topic, or JSON lines from a file or stdin
(`miburi run --sink stdout | miburi robot-sim --input -`) — and drives
`miburi.robot.dispatcher.Dispatcher`, the template to adapt to a real robot's action servers.
"""

from __future__ import annotations

import json
import sys
import time

from miburi.cli.args import positive_float


def register(sub) -> None:
    p = sub.add_parser("robot-sim", help="simulate the robot's side of the gesture dialogue",
                       description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group()
    src.add_argument("--topic", default="/miburi/command", help="ROS 1 topic to subscribe to (default /miburi/command)")
    src.add_argument("--input", metavar="FILE", help="read JSON lines from FILE ('-' for stdin) instead of ROS")
    p.add_argument("--node", default="miburi_robot_sim", help="ROS node name")
    p.add_argument("--pending-timeout", type=float, default=30.0, metavar="S",
                   help="forget an unconfirmed request after S seconds (default 30)")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S", help="stop after S seconds (ROS input)")
    p.add_argument("--state", action="store_true", help="print the robot state after every command")
    p.set_defaults(func=cmd_robot_sim)


def _lines(args):
    if args.input is None:
        from miburi.robot.ros1_listen import Ros1Listener

        listener = Ros1Listener(args.topic, node=args.node)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        try:
            yield from listener.until(deadline)  # ends on time without a master or a publisher too
        finally:
            listener.close()
        return
    if args.input == "-":
        yield from sys.stdin
        return
    from miburi.errors import MiburiError

    try:
        with open(args.input, encoding="utf-8") as fh:
            yield from fh
    except OSError as exc:
        raise MiburiError(f"{args.input}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise MiburiError(f"{args.input}: not text (byte {exc.start} is not UTF-8); expected JSON lines of commands") from None


def cmd_robot_sim(args) -> int:
    from miburi.robot.dispatcher import Dispatcher

    robot = Dispatcher(pending_timeout=args.pending_timeout)
    for n, line in enumerate(_lines(args), 1):
        if not line.strip():
            continue
        try:
            message = json.loads(line)
            if not isinstance(message, dict):
                raise ValueError
        except ValueError:
            print(f"miburi: line {n}: not a JSON object, skipped", file=sys.stderr)
            continue
        for said in robot.handle(message):
            print(f"robot: {said}", flush=True)
        if args.state:
            print(f"state: {json.dumps(robot.state())}", flush=True)
    return 0
