"""`miburi gesture fuse`: one model folder from several TSN models (late fusion of class scores);
`miburi gesture fuse-scores`: the same fusion over saved evaluations (e.g. RGB and flow streams)."""

from __future__ import annotations

import sys

from miburi.errors import MiburiError
from miburi.utils.outputs import check_out_dir, check_out_file


def register(sub) -> None:
    p = sub.add_parser("fuse", help="fuse several TSN model folders into one (weighted average of their class scores)",
                       description="TSN's late fusion over models that read the same flow (method, size, pool) and "
                                   "snippet length: the flow is computed once, each member scores the snippets, the "
                                   "scores are averaged with --weights. The result is a model folder like any "
                                   "other (gesture eval, gesture familiar, miburi run).")
    p.add_argument("--members", required=True, metavar="DIR,DIR[,...]", help="model folders from `gesture train`")
    p.add_argument("--weights", metavar="W,W[,...]", help="one per member (default: equal)")
    p.add_argument("--out", required=True, metavar="DIR", help="the fused model folder (new)")
    p.add_argument("--snippets", type=int, metavar="N",
                   help="snippets per clip at test (default: the members' card; fewer fields of flow, less time)")
    p.set_defaults(func=cmd_fuse)

    q = sub.add_parser("fuse-scores", help="fuse saved evaluations' class scores (TSN's two-stream late fusion)",
                       description="Each clip's class probabilities from several `gesture eval --json` results of "
                                   "one data set, averaged with --weights (TSN fuses RGB and flow 1:1.5): the "
                                   "accuracy of a fusion of models that read different inputs. The --json result "
                                   "reads like an evaluation (`gesture compare` takes it).")
    q.add_argument("results", nargs="+", metavar="RESULT.json")
    q.add_argument("--weights", metavar="W,W[,...]", help="one per result (default: equal)")
    q.add_argument("--json", metavar="F", help="write the fused evaluation here")
    q.set_defaults(func=cmd_fuse_scores)


def _weights(text: str | None) -> list[float] | None:
    if not text:
        return None
    try:
        return [float(w) for w in text.split(",")]
    except ValueError:
        raise MiburiError(f"--weights {text!r}: expected numbers, e.g. 1,1.5") from None


def cmd_fuse_scores(args) -> int:
    import json

    from miburi.gesture.scorefusion import fuse_scores
    from miburi.utils.atomic import atomic_write_text

    check_out_file(args.json, "--json")
    r = fuse_scores(args.results, _weights(args.weights))
    print(f"fused {len(args.results)} results (weights {r['weights']}): accuracy {100 * r['accuracy']:.1f} % of "
          f"{r['videos']} clips" + (f" ({r['left_out']} scored by only some, left out)" if r["left_out"] else ""))
    for c, acc in r["per_class"].items():
        if acc is not None:
            print(f"  {c:<16} {100 * acc:5.1f} %  ({r['support'][c]})")
    if args.json:
        atomic_write_text(args.json, json.dumps(r, indent=1) + "\n")
    return 0


def cmd_fuse(args) -> int:
    from miburi.gesture.tsn.fusion import save_fusion

    check_out_dir(args.out)
    members = [m.strip() for m in args.members.split(",") if m.strip()]
    weights = _weights(args.weights)
    card = save_fusion(args.out, members, weights, snippets=args.snippets)
    print(f"{args.out}: fusion of {len(members)} models (weights {card['weights']})", file=sys.stderr)
    return 0
