"""`miburi gesture fuse`: one model folder from several TSN models (late fusion of class scores)."""

from __future__ import annotations

import sys

from miburi.errors import MiburiError


def register(sub) -> None:
    p = sub.add_parser("fuse", help="fuse several TSN model folders into one (weighted average of their class scores)",
                       description="TSN's late fusion over models that read the same flow (method, size, pool) and "
                                   "snippet length: the flow is computed once, each member scores the snippets, the "
                                   "scores are averaged with --weights. The result is a model folder like any "
                                   "other (gesture eval, gesture familiar, miburi run).")
    p.add_argument("--members", required=True, metavar="DIR,DIR[,...]", help="model folders from `gesture train`")
    p.add_argument("--weights", metavar="W,W[,...]", help="one per member (default: equal)")
    p.add_argument("--out", required=True, metavar="DIR", help="the fused model folder (new)")
    p.set_defaults(func=cmd_fuse)


def cmd_fuse(args) -> int:
    from miburi.gesture.tsn.fusion import save_fusion

    members = [m.strip() for m in args.members.split(",") if m.strip()]
    weights = None
    if args.weights:
        try:
            weights = [float(w) for w in args.weights.split(",")]
        except ValueError:
            raise MiburiError(f"--weights {args.weights!r}: expected numbers, e.g. 1,1.5") from None
    card = save_fusion(args.out, members, weights)
    print(f"{args.out}: fusion of {len(members)} models (weights {card['weights']})", file=sys.stderr)
    return 0
