"""Measuring finished rows again with their model here: seconds per video (rows built in different
sessions met different loads, so a retiming puts every row in one sitting), or both evaluations."""

from __future__ import annotations

import datetime as dt
import json
import shutil
from pathlib import Path

from .catalog import REPO, reads_exact
from .records import add_to_record, this_machine
from .run import evaluate, miburi


def model_of(r: dict) -> Path | None:
    """The row's trained model on this machine (a TSN model folder, iDT's run), or None."""
    m = REPO / (r.get("model") or "").split(" (")[0]  # "models/gesture (the shipped model: ...)"
    ok = (m / "model" if r["row"] == "idt" else m / "card.json").exists()
    return m if r.get("model") and ok else None


def retime(rows: list[dict], a, runs: Path, records: Path) -> list[dict]:
    """Seconds per video of every row with a model here, in one sitting (a day on one machine)
    under one load, on a spread subset of the unseen videos; each record keeps it beside its own
    run's timing."""
    out, stamp = [], {"date": dt.date.today().isoformat(), "machine": this_machine()}
    spec = f"miburi:{a.unseen}:all"
    for r in rows:
        model, t = model_of(r), r.get("retimed") or {}
        if model is None or reads_exact(r["row"]) or (t.get("date"), t.get("machine")) == (stamp["date"], stamp["machine"]):
            out.append(r)  # no model here, or timed in this sitting already (a killed retime resumes)
            continue
        js = runs / "retime" / f"{r['row']}.json"
        for stale in (js, Path(f"{js}.partial.jsonl")):  # a resumed timing would mix two sittings
            stale.unlink(missing_ok=True)
        if r["row"] == "idt":
            feats = runs / "retime" / "idt"
            shutil.rmtree(feats, ignore_errors=True)  # cached features would skip the extraction being timed
            miburi("gesture", "idt", "--model", str(model), "--test", spec, "--every", str(a.retime), "--out", str(feats),
                   "--json", str(js), "--quiet", log=runs / "retime.log")
        else:
            miburi("gesture", "eval", "--dataset", spec, "--checkpoint", str(model), "--every", str(a.retime),
                   "--json", str(js), "--quiet", log=runs / "retime.log")
        res = json.loads(js.read_text())
        r = {**r, "retimed": {"seconds_per_video": res["seconds_per_video"], "videos": res["videos"], "every": a.retime,
                              "breakdown": res.get("seconds_breakdown") or res.get("seconds"), **stamp}}
        add_to_record(r, records)
        out.append(r)
        print(f"{r['row']}: {r['retimed']['seconds_per_video']:.2f} s per video (retimed)", flush=True)
    return out


def sitting(rows: list[dict]) -> tuple[str, str] | None:
    """(date, machine) of the latest common retiming, or None when no row was retimed."""
    stamps = sorted({(x["retimed"]["date"], x["retimed"]["machine"]) for x in rows if x.get("retimed")})
    return stamps[-1] if stamps else None


def seconds(r: dict, common: tuple[str, str] | None) -> tuple[float | None, bool]:
    """(the table's seconds per video, whether from the common sitting): rows it did not reach
    (no model on that machine) keep their own run's timing."""
    if reads_exact(r["row"]):
        return None, False  # flow read from the generator's ground truth: no runtime of a method
    t = r.get("retimed")
    if common and t and (t["date"], t["machine"]) == common:
        return t["seconds_per_video"], True
    return r["test"]["seconds_per_video"], False


def measured_on(rows: list[dict]) -> str:
    """Which machine and day each row comes from: rows accumulate over sessions and machines."""
    seen: dict[str, list[str]] = {}
    for r in rows:
        where = f"{r.get('machine') or this_machine()} on {r.get('date', dt.date.today().isoformat())}"
        seen.setdefault(where, []).append(r["row"])
    return "; ".join(f"{where} ({', '.join(names)})" for where, names in seen.items()) or "-"


def timing_note(rows: list[dict]) -> str:
    common = sitting(rows)
    if common is None:
        return ", each timed during its row's run (loads differed: the other core idle, busy, or running the tests)"
    n = {x["retimed"]["videos"] for x in rows if seconds(x, common)[1]}
    return (f", all timed in one sitting (`--retime`, {common[1]}, {common[0]}; {'/'.join(map(str, sorted(n)))} unseen "
            "videos, every class; one thread, the other core busy with another job); † its own run's timing (not in "
            "that sitting: no model on that machine, or built after it)")


def reevaluate(r: dict, a, runs: Path, records: Path) -> dict:
    """Both evaluations of a finished TSN row again, with its model here (the shipped DIS-medium
    model, say, whose record predates per-clip results): the record takes the new accuracy,
    timing and per-clip results and keeps the accuracies it replaced."""
    model = model_of(r)
    if r["row"] == "idt" or model is None:
        raise SystemExit(f"--reevaluate {r['row']}: " + ("iDT is measured again with --rerun idt" if r["row"] == "idt"
                         else f"its model {r.get('model')!r} is not on this machine; --rerun {r['row']} builds it"))
    was = {k: r[k]["accuracy"] for k in ("test", "unseen")}
    r = {**r, **evaluate(model, a, runs, r["row"]),
         "reevaluated": {"date": dt.date.today().isoformat(), "machine": this_machine(), "was": was}}
    add_to_record(r, records)
    now = {k: r[k]["accuracy"] for k in was}
    print(f"{r['row']}: re-evaluated, test {was['test']:.4f} -> {now['test']:.4f}, "
          f"unseen {was['unseen']:.4f} -> {now['unseen']:.4f}", flush=True)
    return r
