"""How good the flow each row's TSN reads is: EPE against the generator's exact flow."""

from __future__ import annotations

import datetime as dt
import json
from pathlib import Path

from .catalog import BNI, E2E, FT, NETWORKS, REPO, V2
from .records import add_to_record, this_machine
from .run import gesture_flow_weights, miburi, study_weights


def flow_eval_args(row: str, a, runs: Path) -> list[str] | None:
    """`miburi flow eval` arguments for the flow a row's TSN reads: its model folder's own flow
    network (end-to-end rows fine-tuned it), else the method with the study's weights."""
    if row == "idt":
        return None
    own = runs / "tsn" / row / "flow.safetensors"
    if own.exists():
        return ["--weights", str(own)]  # the card beside it names the network
    base = row.removesuffix(BNI)
    if base == "tvl1":  # its TSN reads TV-L1 computed at 160x120: score that field, upsampled
        return ["--model", a.tvl1, "--size", a.tvl1_size]
    if row.endswith(FT):  # the gesture-trained network its TSN read
        weights = gesture_flow_weights(row.removesuffix(FT), runs)
        return None if weights is None else ["--weights", str(weights)]
    if row.endswith(E2E):
        return None  # its fine-tuned flow lives only in its model folder
    if base in NETWORKS:
        weights = study_weights(base, a)
        return None if weights is None else ["--weights", str(weights)]
    return ["--model", base]


def flow_quality(row: str, a, runs: Path) -> dict | None:
    """EPE of the row's flow against the generator's exact flow on the unseen people's clips (every
    10th frame pair at the videos' 320x240), over the frame and over the gesturing person: the
    paper's thesis, better flow -> better gestures, checked across every row, not one pair."""
    row = row.removesuffix(BNI).removesuffix(V2)  # these rows read their fixed-flow row's flow
    if row == "exact":
        return None  # the reference itself
    kept = REPO / a.records / f"{row}.json"
    if kept.exists() and "flow_epe" in (rec := json.loads(kept.read_text())):
        return rec["flow_epe"]  # measured with that row (TV-L1's takes ~30 min)
    args = flow_eval_args(row, a, runs)
    if args is None:
        return None
    out = runs / "eval" / f"{row}.flow.json"
    if not out.exists():
        miburi("flow", "eval", *args, "--dataset", f"gestures:{a.unseen}:all", "--json", str(out), "--quiet",
               log=runs / f"{row}.log")
    r = json.loads(out.read_text())
    return {"epe": r["mean_epe"], "epe_person": r.get("mean_epe_person"), "pairs": len(r["samples"]),
            **({"computed_at": r["size"]} if r.get("size") else {}), "date": dt.date.today().isoformat(),
            "machine": this_machine()}


def zero_flow_quality(a, runs: Path, records: Path) -> dict | None:
    """The same EPE for a flow of zeros: what a method that sees no motion scores (kept in the records)."""
    rec = records / "zero-flow.json"
    if rec.exists():
        return json.loads(rec.read_text())
    if a.report_only or not a.flow_epe:
        return None
    out = runs / "eval" / "zero.flow.json"
    if not out.exists():
        miburi("flow", "eval", "--model", "zero", "--dataset", f"gestures:{a.unseen}:all", "--json", str(out), "--quiet",
               log=runs / "zero.log")
    r = json.loads(out.read_text())
    fq = {"epe": r["mean_epe"], "epe_person": r.get("mean_epe_person"), "pairs": len(r["samples"]), "data": a.unseen}
    add_to_record({"row": "zero-flow", **fq}, records)
    return fq



FLOW_EVAL = REPO / "docs" / "records" / "flow" / "eval"  # the flow study's records: Chairs-synth test EPE per method


def flow_epe(name: str, records: Path = FLOW_EVAL) -> float | None:
    f = records / f"{name}.json"
    return json.loads(f.read_text()).get("Chairs-synth test") if f.exists() else None


def predicts_no_motion(records: Path = FLOW_EVAL) -> dict[str, float]:
    """Networks whose study weights are within 5 % of zero flow's EPE (the flow study's plateau
    rule): a TSN over them reads almost no motion, so it tests nothing about their architecture."""
    zero = flow_epe("zero", records)
    if zero is None:
        return {}
    return {n: e for n in NETWORKS if (e := flow_epe(n, records)) is not None and e >= 0.95 * zero}
