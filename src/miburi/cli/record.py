"""`miburi record`: file one gesture take into a MIBURI-layout root (camera or video file)."""

from __future__ import annotations

from pathlib import Path

from miburi.cli.args import non_negative as _non_negative
from miburi.cli.flow import positive_float
from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_dir


def register(sub) -> None:
    p = sub.add_parser("record", help="record a gesture take into a MIBURI-layout folder",
                       description="Writes ROOT/videos/<gesture>/u<UU>_r<R>.mp4 under the next free repetition "
                                   "and updates annotations.csv (repetitions 1-3 train, 4 tests).")
    p.add_argument("--gesture", required=True, help="the class: one of the paper's ten, 'none' (no command), or any name "
                   "of your own vocabulary (lowercase letters, digits and '-')")
    p.add_argument("--user", required=True, type=int, help="user number")
    p.add_argument("--source", default="camera:0",
                   help="camera:N (or camera:/dev/videoN), a video FILE to cut, or bag:FILE[:TOPIC] (a ROS 1 .bag or "
                        "ROS 2 bag folder; the first image topic when none is named)")
    p.add_argument("--out", required=True, help="MIBURI root folder")
    p.add_argument("--seconds", type=positive_float, default=4.0, help="camera take length (default 4)")
    p.add_argument("--countdown", type=int, default=3, help="camera countdown seconds (default 3)")
    p.add_argument("--start", type=_non_negative, help="file/bag: cut from S seconds (default 0; a bag's times count "
                                                          "from its first image)")
    p.add_argument("--end", type=positive_float, help="file/bag: cut until E seconds (default the end)")
    p.add_argument("--rep", type=int, help="overwrite this repetition instead of adding the next one")
    p.add_argument("--fps", type=positive_float, help="frame rate to store (default: the source's)")
    p.set_defaults(func=cmd_record)


def _camera(source: str) -> int | str | None:
    if not source.startswith("camera:"):
        return None
    dev = source[len("camera:"):]
    return int(dev) if dev.isdigit() else dev


def cmd_record(args) -> int:
    from miburi.gesture.layout import check_gesture
    from miburi.gesture.record import capture_camera, file_take, record_from_bag, record_from_file

    check_gesture(args.gesture)
    check_out_dir(args.out)
    cam = _camera(args.source)
    if args.source.startswith("bag:"):
        ann = record_from_bag(args.source[4:], root=args.out, gesture=args.gesture, user=args.user,
                              start=args.start, end=args.end, rep=args.rep, fps=args.fps)
    elif cam is None:
        if not Path(args.source).is_file():
            raise MiburiError(f"{args.source}: no such video file (or use --source camera:N)")
        ann = record_from_file(args.source, root=args.out, gesture=args.gesture, user=args.user,
                               start=args.start, end=args.end, rep=args.rep, fps=args.fps)
    else:
        if args.start is not None or args.end is not None:
            raise MiburiError("--start/--end cut a video file; with a camera use --seconds")
        if args.countdown < 0:
            raise MiburiError(f"--countdown must be >= 0, got {args.countdown}")
        frames, fps = capture_camera(cam, seconds=args.seconds, countdown=args.countdown, fps=args.fps)
        if len(frames) < 2:
            raise MiburiError(f"camera {cam}: captured {len(frames)} frame(s); nothing filed")
        ann = file_take(frames, root=args.out, gesture=args.gesture, user=args.user, fps=fps, rep=args.rep)
    print(f"wrote {Path(args.out) / ann.path}: {ann.frames} frames, {ann.width}x{ann.height}, {ann.fps:g} fps "
          f"({ann.frames / ann.fps:.2f} s), repetition {ann.repetition} ({ann.split}); annotations.csv updated")
    return 0
