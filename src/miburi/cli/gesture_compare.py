"""`miburi gesture compare A.json B.json`: is A more accurate than B beyond noise?"""

from __future__ import annotations

import json

from miburi.cli.flow import positive_float
from miburi.errors import MiburiError
from miburi.utils.atomic import atomic_write_text
from miburi.utils.outputs import check_out_file


def register(sub) -> None:
    p = sub.add_parser("compare", help="paired significance test of two evaluations on the same clips",
                       description="Exact McNemar test over the clips both results classified: the clips where "
                                   "exactly one of the two models is right decide. Reads `gesture eval --json` "
                                   "and `gesture idt --json` results, in any mix.")
    p.add_argument("a", metavar="A.json", help="first result")
    p.add_argument("b", metavar="B.json", help="second result")
    p.add_argument("--alpha", type=positive_float, default=0.05, help="significance level (default 0.05)")
    p.add_argument("--json", metavar="F", help="also write the comparison here")
    p.add_argument("--any-data", action="store_true",
                   help="compare even when the results name different data set specs (clip ids repeat across "
                        "generated sets, so this is refused by default)")
    p.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    from miburi.gesture.compare import compare, load_per_clip

    if not args.alpha < 1:
        raise MiburiError(f"--alpha must be below 1, got {args.alpha}")
    check_out_file(args.json, "--json")
    (a, set_a), (b, set_b) = load_per_clip(args.a), load_per_clip(args.b)
    if set_a and set_b and set_a != set_b and not args.any_data:
        raise MiburiError(f"{args.a} is on {set_a} but {args.b} on {set_b}: compare results on the same data set "
                          "(--any-data if they are the same set spelt two ways)")
    only = len(a.keys() ^ b.keys())
    try:
        c = compare(a, b, alpha=args.alpha)
    except MiburiError as exc:
        raise MiburiError(f"{args.a} vs {args.b}: {exc}") from None
    print(f"A {args.a}: {100 * c.accuracy_a:.1f} %   B {args.b}: {100 * c.accuracy_b:.1f} %   on {c.clips} shared clips"
          + (f" ({only} in only one result, left out)" if only else ""))
    print(f"A right where B is wrong: {c.wins}; B right where A is wrong: {c.losses}; "
          f"exact McNemar p = {c.p:.4f} -> {c.verdict} (alpha {c.alpha:g})")
    if args.json:
        atomic_write_text(args.json, json.dumps({"a": args.a, "b": args.b, **c.as_dict()}, indent=1) + "\n")
    return 0
