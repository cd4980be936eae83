"""The paper's Table IV findings, each checked against the measured rows (never asserted)."""

from __future__ import annotations

from miburi.gesture import compare

from .catalog import ALPHA, BNI, E2E, E2E_V2, FT, LABEL, NETWORKS, V2
from .quality import flow_epe
from .timing import seconds, sitting


def p_value(a: dict, b: dict) -> tuple[float, str] | None:
    """Two-sided p that rows a and b are equally accurate on unseen people, and the test used: exact
    McNemar over the clips both classified, else (records from before per-clip results were kept) a
    two-proportion z-test; None without clip counts. 132 clips: one clip is 0.8 points."""
    ua, ub = a["unseen"], b["unseen"]
    ca, cb = ua.get("correct"), ub.get("correct")
    if ca and cb:
        common = ca.keys() & cb.keys()
        wins = sum(1 for k in common if ca[k] and not cb[k])
        losses = sum(1 for k in common if cb[k] and not ca[k])
        return compare.mcnemar_p(wins, losses), f"McNemar over {len(common)} clips"
    na, nb = ua.get("videos"), ub.get("videos")
    if not na or not nb:
        return None
    return compare.two_proportion_p(ua["accuracy"], na, ub["accuracy"], nb), f"two-proportion z over {na} + {nb} clips"


def significance(a: dict, b: dict) -> str:
    test = p_value(a, b)
    return "" if test is None else f"; {test[1]}, p = {test[0]:.3f}"


def verdict(a: dict, b: dict) -> str:
    """Whether row a beats row b on unseen people beyond noise."""
    better = a["unseen"]["accuracy"] > b["unseen"]["accuracy"]
    test = p_value(a, b)
    if test is None:
        return f"**{'holds' if better else 'does not hold'}**"
    p, how = test
    if p >= ALPHA:
        return f"**not shown**: the difference is within noise ({how}, p = {p:.2f})"
    return f"**holds** ({how}, p = {p:.3f})" if better else f"**does not hold**: the reverse is significant ({how}, p = {p:.3f})"


def findings(rows: list[dict], *, stuck: dict[str, float] | None = None) -> list[str]:
    """The paper's Table IV findings, each checked against this run (never asserted). `stuck`:
    networks (-> their Chairs EPE) still on the no-motion plateau; a finding on them is not testable."""
    acc = {r["row"]: 100 * r["unseen"]["accuracy"] for r in rows}
    common = sitting(rows)
    sec = {r["row"]: seconds(r, common)[0] for r in rows}
    by_row = {r["row"]: r for r in rows}
    stuck = stuck or {}
    zero = flow_epe("zero")
    out = []

    def pair(text, a, b, paper):
        if a not in acc or b not in acc:
            out.append(f"- {text}: not measured yet ({', '.join(k for k in (a, b) if k not in acc)} not run)")
            return
        flat = [n for n in (k.removesuffix(E2E).removesuffix(BNI) for k in (a, b)) if n in stuck]
        if flat:
            why = ", ".join(f"{LABEL[k][6:]} {stuck[k]:.2f}" for k in flat)
            out.append(f"- {text} ({paper}): here {acc[a]:.1f} vs {acc[b]:.1f} % on unseen people -> **not testable**: "
                       f"the flow network predicts almost no motion (Chairs-synth EPE {why}"
                       f"{f' vs zero flow {zero:.2f}' if zero else ''}: still on the flow study's initial plateau)")
            return
        out.append(f"- {text} ({paper}): here {acc[a]:.1f} vs {acc[b]:.1f} % on unseen people -> "
                   f"{verdict(by_row[a], by_row[b])}")

    epes = [flow_epe(k) for k in ("dis-medium", "dis-fast")]
    epe_text = f" (flow EPE {epes[0]:.2f} vs {epes[1]:.2f})" if None not in epes else ""
    pair(f"better flow, better gestures: TSN/DIS-medium beats TSN/DIS-fast{epe_text}",
         "dis-medium", "dis-fast", "the paper's thesis")
    if f"dis-medium{V2}" in acc:
        pair("the recognizer that fits (K=7 x 10 fields) beats TSN's K=3 x 5 over the same DIS-medium flow",
             f"dis-medium{V2}", "dis-medium", "not in the paper")
        pair("better flow, better gestures, with that recognizer: DIS-medium beats DIS-fast", f"dis-medium{V2}",
             f"dis-fast{V2}", "the paper's thesis")
        pair("what flow still costs it: the generator's exact flow beats DIS-medium", f"exact{V2}", f"dis-medium{V2}",
             "the ceiling of TSN over flow")
        pair("learned flow trained for gestures beats DIS-medium, with that recognizer", f"flownets{FT}{V2}",
             f"dis-medium{V2}", "the paper's thesis on our data, issue 19")
        pair("training the flow on gestures helps TSN/FlowNetS, with that recognizer", f"flownets{FT}{V2}",
             f"flownets{V2}", "not in the paper")
        pair("end-to-end training helps that learned flow, with that recognizer", E2E_V2, f"flownets{FT}{V2}",
             "the paper trains end to end")
        pair("learned flow trained for gestures, then end to end, beats DIS-medium, with that recognizer", E2E_V2,
             f"dis-medium{V2}", "the paper's thesis on our data, issue 19")
    if (rank := flow_accuracy_rank(rows)) is not None:
        out.append(rank)
    ref = "tvl1" if "tvl1" in acc else "dis-medium"  # the paper's TSN row, or our best until TV-L1 has run
    pair(f"iDT+FV+SVM is more accurate than TSN ({LABEL[ref]})", "idt", ref, "paper, TSN/TV-L1: 98.3 vs 96.9")
    def net(*names):  # the paper trains every network end to end: those rows once all of them exist, like with like
        both = all(f"{n}{E2E}" in acc for n in names)
        return [f"{n}{E2E}" if both else n for n in names]

    pair("TSN/FlowNetS falls well short of TSN/TV-L1", "tvl1", *net("flownets"), "paper 96.9 vs 73.9")
    pair("a stronger extractor helps: TSN/FlowNeXt32 beats TSN/FlowNetS", *net("flownext32", "flownets"),
         "paper 92.1 vs 73.9")
    pair("attention helps: TSN/AttFlowNeXt32 beats TSN/FlowNeXt32", *net("attflownext32", "flownext32"),
         "paper 96.9 vs 92.1")
    pair("midway helps: TSN/MidFlowNeXt32 beats TSN/FlowNeXt32", *net("midflownext32", "flownext32"),
         "paper 96.9 vs 92.1")
    for n in NETWORKS:
        if n in acc and f"{n}{E2E}" in acc:
            pair(f"end-to-end training helps {LABEL[n]}", f"{n}{E2E}", n, "the paper trains end to end")
    for n in NETWORKS:
        if n in acc and f"{n}{FT}" in acc:
            pair(f"flow fine-tuned on the training people's gestures helps {LABEL[n]} (not in the paper)", f"{n}{FT}", n,
                 "the flow EPE column's cure")
    for big in [r for r in acc if r.endswith(BNI) and r[: -len(BNI)] in acc]:
        small = big[: -len(BNI)]
        out.append(f"- our CPU backbone choice, small vs BN-Inception (the paper's) over the same {LABEL[small][6:]} flow: "
                   f"{acc[small]:.1f} vs {acc[big]:.1f} % on unseen people at {sec[small]:.2f} vs {sec[big]:.2f} s per video"
                   f"{backbone_costs(by_row[small], by_row[big])}{significance(by_row[small], by_row[big])}")
    att = net("attflownext32")[0]
    if att in acc and "tvl1" in acc and "attflownext32" in stuck:
        out.append(f"- TSN/AttFlowNeXt32 matches TSN/TV-L1 (paper 96.9 vs 96.9): here {acc[att]:.1f} vs {acc['tvl1']:.1f} % "
                   "-> **not testable**: the AttFlowNeXt32 weights predict almost no motion")
    elif att in acc and "tvl1" in acc:
        same = abs(acc[att] - acc["tvl1"]) <= 2.0
        out.append(f"- TSN/AttFlowNeXt32 matches TSN/TV-L1 (paper 96.9 vs 96.9): here {acc[att]:.1f} vs "
                   f"{acc['tvl1']:.1f} % -> **{'holds' if same else 'does not hold'}** (within 2 points)")
    else:
        out.append("- TSN/AttFlowNeXt32 matches TSN/TV-L1 (paper 96.9 vs 96.9): not measured yet")
    if "tvl1" in sec and sec["tvl1"]:
        fast = ", ".join(f"{LABEL[k]} {sec['tvl1'] / v:.1f}x" for k, v in sec.items() if k != "tvl1" and v)
        solver = (" (TV-L1 here is `tvl1-fast`, 3.8x faster per pair than OpenCV's defaults: against the defaults "
                  "every ratio would be larger)" if by_row["tvl1"].get("flow_method") == "tvl1-fast" else "")
        out.append(f"- learned/fast flow makes recognition faster than TSN/TV-L1 (paper 11.1 s vs 4.1 s for "
                   f"TSN/AttFlowNeXt32, 27.1 s for iDT): TSN/TV-L1 {sec['tvl1']:.2f} s per video; speed-up over it: "
                   f"{fast}{solver}")
    else:
        out.append("- recognition faster than TSN/TV-L1 (paper 11.1 s vs 4.1 s for TSN/AttFlowNeXt32, 27.1 s for iDT): "
                   "not measured yet (TV-L1 row not run)")
    return out


def backbone_costs(small: dict, big: dict) -> str:
    """' (TSN alone 0.15 vs 0.60 s; training 80 epochs 18 min vs 40 epochs 55 min)', from what the records hold."""
    parts = []
    timed = "retimed" if all(r.get("retimed") for r in (small, big)) else "test"  # one sitting's, when both have it
    tsn = [(r[timed].get("breakdown") or {}).get("tsn") for r in (small, big)]
    if all(tsn):
        parts.append(f"TSN alone {tsn[0]:.2f} vs {tsn[1]:.2f} s")
    if all(r.get("train_seconds") for r in (small, big)):
        epochs = [f"{e:g} epochs " if isinstance(e := r.get("epochs"), (int, float)) else "" for r in (small, big)]
        parts.append("training " + " vs ".join(f"{e}{r['train_seconds'] / 60:.0f} min" for e, r in zip(epochs, (small, big))))
    return f" ({'; '.join(parts)})" if parts else ""


def flow_accuracy_rank(rows: list[dict]) -> str | None:
    """Spearman's rank correlation of the flow's EPE on the person with unseen accuracy over the TSN rows."""
    from scipy.stats import spearmanr

    pts = [(r["flow_epe"]["epe_person"], r["unseen"]["accuracy"]) for r in rows  # one backbone: BN-Inception
           if (r.get("flow_epe") or {}).get("epe_person") is not None and not r["row"].endswith((BNI, V2))]  # rows repeat a flow
    if len(pts) < 4:
        return None
    rho, p = spearmanr(*zip(*pts))
    holds = "holds" if rho < 0 and p < ALPHA else "not shown"
    return (f"- better flow, better gestures, across all {len(pts)} small-backbone K=3 TSN rows with a flow EPE: Spearman's rho between "
            f"the flow's EPE on the person and unseen accuracy = {rho:.2f} (p = {p:.3f}) -> **{holds}**")
