"""`miburi run`: the main job — a camera (or file, folder, ROS topic) in, robot commands out.

    miburi run --source camera:0 --sink ros:/miburi/command --model models/gesture
    miburi run --source clip.mp4 --realtime --sink stdout --stats

Flow runs once per frame pair at the model's flow size, a recogniser classifies the last
`--window` s every `--hop` s, and the spotter turns that into one command per gesture (see
miburi.live.decisions). Problems with the source or ROS are reported on stderr and survived.
"""

from __future__ import annotations

import dataclasses


def register(sub) -> None:
    p = sub.add_parser("run", help="recognise gestures live and send robot commands",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--source", required=True, help="video file, image folder, camera:N, /dev/videoN, rtsp://..., ros:/topic, "
                   "bag:FILE[:TOPIC] (ROS 1 .bag or ROS 2 bag folder)")
    p.add_argument("--sink", action="append", metavar="SINK",
                   help="stdout (default), jsonl:FILE, bag:FILE[:TOPIC] (.bag: ROS 1, else a ROS 2 bag folder), "
                        "ros:/topic (ROS 1), ros2:/topic; repeatable")
    p.add_argument("--model", metavar="DIR", help="gesture model folder (TSN card.json, or recognizer.json)")
    p.add_argument("--flow", metavar="METHOD", help="flow method (default: the model's own, else dis-fast)")
    p.add_argument("--flow-weights", metavar="F", help="weights (.safetensors) for a flow network")
    p.add_argument("--commands", metavar="F.yaml", help="gesture -> command map (default: the shipped one)")
    p.add_argument("--max-latency", type=float, default=2.0, metavar="S",
                   help="drop a command that would arrive more than S s after the gesture ended (default 2)")
    p.add_argument("--stats", action="store_true", help="print stage timings and drop counts to stderr")
    p.add_argument("--realtime", action="store_true", help="pace a file at its fps, as a camera")
    g = p.add_argument_group("recognition")
    g.add_argument("--window", type=float, default=4.0, metavar="S", help="seconds of flow per recognition (4)")
    g.add_argument("--hop", type=float, default=0.25, metavar="S", help="seconds between recognitions (0.25)")
    g.add_argument("--snippets", type=int, metavar="N",
                   help="snippets per window (default: the model's, 25 for a TSN; fewer is faster)")
    g.add_argument("--threshold", type=float,
                   help="probability that starts a class (default: the model card's for this mode, else 0.5)")
    g.add_argument("--release", type=float,
                   help="probability below which it stops (default: the card's, else 0.35 or 0.7 x --threshold)")
    g.add_argument("--cooldown", type=float, default=1.0, metavar="S",
                   help="ignore a gesture starting < S s after the last commanded one ended (1.0)")
    g.add_argument("--energy-on", type=float, default=6.0,
                   help="least motion (px/s at 160 px wide) that opens a gesture; also >= 1.5x the noise floor (6)")
    g.add_argument("--energy-off", type=float, default=4.0, help="motion below which a gesture may end (4)")
    g.add_argument("--hold", type=float, default=0.4, metavar="S", help="stillness that ends a gesture (0.4)")
    g.add_argument("--no-gate", action="store_true",
                   help="spot gestures from the classifier alone (no motion gate; recognises every hop)")
    s = p.add_argument_group("source and output")
    s.add_argument("--timeout", type=float, default=2.0, metavar="S", help="a live source silent this long is reopened (2)")
    s.add_argument("--fps", type=float, default=30.0, help="frame rate of an image folder (30)")
    s.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    s.add_argument("--max-frames", type=int, metavar="N", help="stop after N frames")
    s.add_argument("--node", default="miburi", help="ROS node name (default miburi)")
    s.add_argument("--latch", action="store_true", help="latch the ROS command topic")
    s.add_argument("--queue-size", type=int, default=10, help="ROS publisher queue size (10)")
    s.add_argument("--threads", type=int, metavar="N", help="torch threads (default: torch's choice)")
    s.add_argument("--show", nargs="?", type=int, const=8765, metavar="PORT",
                   help="serve the annotated live view on http://127.0.0.1:PORT/ (default port 8765)")
    s.add_argument("--save", metavar="F.mp4", help="write the annotated view of every frame to F.mp4")
    s.add_argument("-v", "--verbose", action="store_true", help="also report rejected / suppressed gestures")
    p.set_defaults(func=cmd_run)


def cmd_run(args) -> int:
    """The flags, one to one, as a `miburi.robot.app.LiveConfig`; see `run_live`."""
    from miburi.robot.app import LiveConfig, run_live

    fields = {f.name for f in dataclasses.fields(LiveConfig)} - {"sinks"}
    cfg = LiveConfig(sinks=args.sink, **{name: getattr(args, name) for name in fields})
    return run_live(cfg)
