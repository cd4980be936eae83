"""Table IV at CPU scale: TSN over each flow method and the iDT baseline on the generated MIBURI
set (paper's split: reps 1-3 train, rep 4 tests), plus a second set of unseen people; writes
docs/results.md's gesture section, docs/results_gesture.{md,csv} and docs/img/gesture_speed_accuracy.png.

Every stage resumes (flow caches skip finished clips, TSN runs continue their checkpoint,
evaluations are cached), so an interrupted run picks up where it stopped. Rows whose inputs are
missing (e.g. a flow network not trained yet) are listed as not run, never invented. Usage:
    nice -n 10 .venv/bin/python bench/results_gesture.py [--rows dis-medium,flownets,...] [--threads 1] [--workers 2]
    .venv/bin/python bench/results_gesture.py --retime 6 --threads 1   # every finished row's timing, one sitting
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import io
import json
import math
import os
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

from miburi.gesture import compare

REPO = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- gesture-results:begin -->", "<!-- gesture-results:end -->"
# Table IV of the paper (../shared/paper.tex): MIBURI accuracy %, recognition runtime s (TITAN X)
PAPER = {"idt": (98.3, 27.1), "tvl1": (96.9, 11.1), "flownets": (73.9, 1.7), "flownext32": (92.1, 4.7),
         "attflownext32": (96.9, 4.1), "midflownext32": (96.9, 6.0), "attmidflownext32": (96.9, 7.2)}
NETWORKS = ["flownets", "flownext32", "attflownext32", "midflownext32", "attmidflownext32"]
LABEL = {"idt": "iDT + FV + SVM", "tvl1": "TSN / TV-L1", "dis-medium": "TSN / DIS-medium", "dis-fast": "TSN / DIS-fast",
         "flownets": "TSN / FlowNetS", "flownext32": "TSN / FlowNeXt32", "attflownext32": "TSN / AttFlowNeXt32",
         "midflownext32": "TSN / MidFlowNeXt32", "attmidflownext32": "TSN / AttMidFlowNeXt32"}
E2E = "-e2e"  # suffix of a row that fine-tunes its fixed-flow row's TSN and network together
LABEL.update({f"{n}{E2E}": f"{LABEL[n]}, end-to-end" for n in NETWORKS})
PAPER.update({f"{n}{E2E}": PAPER[n] for n in NETWORKS if n in PAPER})  # the paper's rows are all end-to-end
BNI = "-bninception"  # suffix: the paper's backbone over a fixed-flow row's cache, the small backbone's other point
LABEL.update({f"{n}{BNI}": LABEL[n].replace("TSN", "TSN (BN-Inception)", 1)
              for n in ("dis-medium", "dis-fast", "tvl1", *NETWORKS)})
FT = "-ft"  # suffix: the study's network fine-tuned on the training people's gesture motion, then a fixed-flow row
LABEL.update({f"{n}{FT}": f"{LABEL[n]}, flow fine-tuned on gestures" for n in NETWORKS})
DEFAULT_ROWS = ["dis-medium", "dis-fast", *NETWORKS, "tvl1", "idt", *(f"{n}{E2E}" for n in NETWORKS),
                f"flownext32{BNI}", f"flownext32{FT}"]


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data/miburi_v2_320", help="generated MIBURI set (train/test by repetition)")
    p.add_argument("--unseen", default="data/miburi_v2_320_seed1", help="a set of other people (another --seed)")
    p.add_argument("--runs", default="runs/results_gesture")
    p.add_argument("--records", default="docs/records/gesture",
                   help="finished rows, tracked in git: a row measured in one session survives the next (runs/ may not)")
    p.add_argument("--rerun", default="", help="comma-separated rows to measure again although a record exists")
    p.add_argument("--docs", default="docs")
    p.add_argument("--rows", default=",".join(DEFAULT_ROWS))
    p.add_argument("--flow-runs", default="runs/flow_long", help="flow study checkpoints: DIR/<net>/model.safetensors")
    p.add_argument("--flow-kept", default="models/flow/study",
                   help="the study's weights kept in git (DIR/<net>.safetensors), used where --flow-runs has none")
    p.add_argument("--size", default="320x240", help="frame size the flow is computed at")
    p.add_argument("--pool", type=int, default=2, help="flow field pooled by this before the TSN")
    p.add_argument("--tvl1-size", default="160x120", help="TV-L1's frame size (it costs ~0.4 s per 160x120 pair here)")
    p.add_argument("--tvl1", default="tvl1-fast", choices=["tvl1", "tvl1-fast"],
                   help="the TV-L1 row's solver: tvl1-fast (stopping tolerance 0.03, 4.4x faster: the row fits one "
                        "session) or tvl1 (OpenCV's defaults: ~9 h of one core for the row)")
    p.add_argument("--epochs", type=float, default=80)
    p.add_argument("--e2e-epochs", type=float, default=5,
                   help="end-to-end fine-tuning of a fixed-flow row's model (5: what the table's rows ran, ~1 h each here)")
    p.add_argument("--bni-epochs", type=float, default=40,
                   help="epochs of a BN-Inception row (40: what the table's row ran, ~1 h here; --epochs' 80 is ~2 h)")
    p.add_argument("--ft-steps", type=int, default=2000, help="steps of a -ft row's flow fine-tuning on gestures:")
    p.add_argument("--ft-lr", type=float, default=1e-4, help="its learning rate (halved at 1/2, 2/3, 5/6)")
    p.add_argument("--idt-size", default="160x120")
    p.add_argument("--idt-gmm", type=int, default=64)
    p.add_argument("--threads", type=int, help="torch threads for every stage (default: all cores)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes side by side: flow extraction in shards, the two evaluations at once "
                        "(with --threads 1, one per core)")
    p.add_argument("--no-flow-epe", dest="flow_epe", action="store_false",
                   help="skip each row's flow EPE on the unseen clips (TV-L1's takes ~30 min here)")
    p.add_argument("--retime", type=int, default=0, metavar="K",
                   help="only time the finished rows again (builds nothing), one after another, on every K-th unseen "
                        "video (6: 22 videos, two per class): rows timed in their own runs met different loads; rows "
                        "without a model here keep their own timing")
    p.add_argument("--report-only", action="store_true", help="only rewrite the docs from cached results")
    return p.parse_args(argv)


def miburi(*args: str, log: Path) -> None:
    miburi_side_by_side([list(args)], log=log)


def miburi_side_by_side(commands: list[list[str]], *, log: Path) -> None:
    """Run `miburi` commands at once (one per core, with --threads 1) and wait for all; any
    failure is an error. Each command is a whole stage of its own, so they share nothing but the log."""
    log.parent.mkdir(parents=True, exist_ok=True)
    procs = []
    with open(log, "a") as fh:
        for args in commands:
            cmd = [sys.executable, "-m", "miburi", *args]
            print("+", " ".join(shlex.quote(c) for c in cmd), flush=True)
            procs.append((args, subprocess.Popen(cmd, cwd=REPO, stdout=fh, stderr=subprocess.STDOUT)))
        codes = [(args, p.wait()) for args, p in procs]
    for args, code in codes:
        if code:
            tail = log.read_text().strip().splitlines()[-1:]
            raise RuntimeError(f"{' '.join(args[:2])} failed ({code}): {' '.join(tail)}")


def study_weights(net: str, a) -> Path | None:
    """The flow study's weights of `net`: this machine's run, else the copy kept in git, else the shipped one."""
    shipped = REPO / "models" / "flow" / f"{net}_w0.25_chairs-synth.safetensors"  # FlowNetS's 20k-step run
    for f in (REPO / a.flow_runs / net / "model.safetensors", REPO / a.flow_kept / f"{net}.safetensors", shipped):
        if f.exists():
            return f
    return None


def gesture_flow(net: str, a, runs: Path) -> Path | None:
    """The study's `net` fine-tuned (`flow train --init`) on the training split's frame pairs and
    exact flow: the flow EPE column has every learned network worse than no flow on the person,
    and flow trained for the domain is the cure it points to. Validated on rep 4 of the same
    people (never on the unseen ones); resumes."""
    init = study_weights(net, a)
    if init is None:
        return None
    out = runs / "flow_ft" / net
    if not (out / "model.safetensors").exists():
        resume = ["--resume"] if (out / "last.ckpt").exists() else []
        miburi("flow", "train", "--model", net, "--init", str(init), "--dataset", f"gestures:{a.data}:train",
               "--val", f"gestures:{a.data}:test", "--val-limit", "200", "--val-every", "500", "--crop", "192x256",
               "--lr", str(a.ft_lr), "--steps", str(a.ft_steps), "--out", str(out), "--quiet",
               *(["--threads", str(a.threads)] if a.threads else []), *resume, log=runs / f"{net}{FT}.log")
    return out / "model.safetensors"


def flow_args(row: str, a, runs: Path | None = None) -> list[str] | None:
    """extract-flow arguments of a TSN row, or None when its flow network is not trained yet."""
    if row == "tvl1":
        return ["--flow", a.tvl1, "--size", a.tvl1_size]
    if row.endswith(FT):
        weights = gesture_flow(row[: -len(FT)], a, runs)
        if weights is None:
            return None
        return ["--flow", row[: -len(FT)], "--weights", str(weights), "--size", a.size, "--pool", str(a.pool)]
    if row in NETWORKS:
        weights = study_weights(row, a)
        if weights is None:
            return None
        return ["--flow", row, "--weights", str(weights), "--size", a.size, "--pool", str(a.pool)]
    return ["--flow", row, "--size", a.size, "--pool", str(a.pool)]


def e2e_row(row: str, a, runs: Path) -> dict | None:
    """The paper's training: flow network and TSN together, here from the fixed-flow row's TSN and
    the flow study's weights (10 epochs of frames decoded on the fly; the flow keeps an EPE term
    to the generated set's exact flow)."""
    base = row[: -len(E2E)]
    init, weights = runs / "tsn" / base, study_weights(base, a)
    if not (init / "card.json").exists() or weights is None:
        return None
    model = runs / "tsn" / row
    t0 = time.time()
    if not (model / "card.json").exists():
        resume = ["--resume"] if (model / "train" / "last.ckpt").exists() else []
        miburi("gesture", "train", "--dataset", f"miburi:{a.data}:train", "--flow", base, "--flow-weights", str(weights),
               "--flow-size", a.size, "--flow-pool", str(a.pool), "--end-to-end", "--init", str(init),
               "--backbone", "small", "--optimizer", "adam", "--lr", "1e-4", "--flow-lr", "1e-5",
               "--epochs", str(a.e2e_epochs), "--ckpt-every", "20",  # steps of 10-20 s: a kill loses minutes, not half an hour
               "--out", str(model), "--quiet", *resume, log=runs / f"{row}.log")
    scores = evaluate(model, a, runs, row)  # before build_s: the evaluations are part of the build
    return {"row": row, "model": str(model), "backbone": "small", "epochs": a.e2e_epochs, "build_s": time.time() - t0,
            **trained(model), **scores}


def tsn_row(row: str, a, runs: Path) -> dict | None:
    if row.endswith(E2E):
        return e2e_row(row, a, runs)
    flow, backbone, epochs = row, ["--backbone", "small"], a.epochs
    if row.endswith(BNI):  # same flow cache and recipe, the paper's backbone at the small one's 112 px crops
        flow, backbone, epochs = row[: -len(BNI)], ["--backbone", "bninception", "--input-size", "112"], a.bni_epochs
    fa = flow_args(flow, a, runs)
    if fa is None:
        return None
    cache, model = runs / "cache" / flow, runs / "tsn" / row
    t0 = time.time()
    extract = ["gesture", "extract-flow", "--dataset", f"miburi:{a.data}:all", *fa, "--format", "npy", "--out", str(cache),
               *(["--threads", str(a.threads)] if a.threads else []), "--quiet"]
    shards = [[*extract, "--shard", f"{k}/{a.workers}"] for k in range(a.workers)] if a.workers > 1 else [extract]
    miburi_side_by_side(shards, log=runs / f"{row}.log")
    weights = fa[fa.index("--weights") + 1] if "--weights" in fa else None
    if not (model / "card.json").exists():  # a killed run continues from its checkpoint
        resume = ["--resume"] if (model / "train" / "last.ckpt").exists() else []
        miburi("gesture", "train", "--dataset", f"miburi:{a.data}:train", "--flow", f"cache:{cache}",
               *(["--flow-weights", weights] if weights else []), *backbone, "--optimizer", "adam", "--epochs", str(epochs),
               "--out", str(model), "--quiet", *resume, log=runs / f"{row}.log")
    scores = evaluate(model, a, runs, row)  # before build_s: the evaluations are part of the build
    return {"row": row, "model": str(model), "backbone": backbone[1], "epochs": epochs, "build_s": time.time() - t0,
            **({"flow_method": fa[1]} if flow == "tvl1" else {}), **trained(model), **scores}


def trained(model: Path) -> dict:
    """What training cost, from the model card: the backbone comparison weighs accuracy against it."""
    if not (model / "card.json").exists():
        return {}
    card = json.loads((model / "card.json").read_text())
    return {"train_seconds": card.get("train_seconds"), "steps": card.get("steps")}


def evaluate(model: Path, a, runs: Path, row: str) -> dict:
    """Both test sets (side by side with --workers 2); each evaluation is cached by its JSON."""
    sets = {"test": f"miburi:{a.data}:test", "unseen": f"miburi:{a.unseen}:all"}
    res = {name: runs / "eval" / f"{row}.{name}" for name in sets}
    todo = [["gesture", "eval", "--dataset", spec, "--checkpoint", str(model), "--json", f"{res[name]}.json",
             "--confusion", f"{res[name]}.png", "--quiet"]
            for name, spec in sets.items() if not Path(f"{res[name]}.json").exists()]
    for k in range(0, len(todo), a.workers):
        miburi_side_by_side(todo[k: k + a.workers], log=runs / f"{row}.log")
    out = {}
    for name in sets:
        r = json.loads(Path(f"{res[name]}.json").read_text())
        out[name] = {"accuracy": r["accuracy"], "seconds_per_video": r["seconds_per_video"], "videos": r["videos"],
                     "breakdown": r.get("seconds_breakdown"), "correct": per_clip(r)}
    return out


def per_clip(result: dict) -> dict[str, int]:
    """clip id -> 1 if classified right: two rows are then compared clip by clip (McNemar); {} for a
    result from before evaluations kept them."""
    if "per_video" not in result and "predictions" not in result:
        return {}
    return {k: int(v) for k, v in compare.per_clip(result).items()}


def idt_row(a, runs: Path) -> dict:
    out = runs / "idt"
    res = out / "results.json"
    if not res.exists():
        miburi("gesture", "idt", "--train", f"miburi:{a.data}:train", "--test", f"miburi:{a.data}:test",
               "--size", a.idt_size, "--gmm-k", str(a.idt_gmm), "--out", str(out), "--quiet", log=runs / "idt.log")
    r = json.loads(res.read_text())
    unseen = out / "unseen.json"
    if not unseen.exists():
        miburi("gesture", "idt", "--model", str(out), "--test", f"miburi:{a.unseen}:all", "--json", str(unseen),
               "--quiet", log=runs / "idt.log")
    u = json.loads(unseen.read_text())
    pick = lambda d: {"accuracy": d["accuracy"], "seconds_per_video": d.get("seconds_per_video"),  # noqa: E731
                      "videos": d.get("videos"), "correct": per_clip(d)}
    metrics = lambda d: d["test"] if isinstance(d.get("test"), dict) else d  # noqa: E731 - "test" may name the split
    return {"row": "idt", "model": str(out), "test": pick(metrics(r)), "unseen": pick(metrics(u))}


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
        if model is None or (t.get("date"), t.get("machine")) == (stamp["date"], stamp["machine"]):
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
    t = r.get("retimed")
    if common and t and (t["date"], t["machine"]) == common:
        return t["seconds_per_video"], True
    return r["test"]["seconds_per_video"], False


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
    if row.endswith(E2E) or row.endswith(FT):
        return None  # its fine-tuned flow lives only in its model folder
    if base in NETWORKS:
        weights = study_weights(base, a)
        return None if weights is None else ["--weights", str(weights)]
    return ["--model", base]


def flow_quality(row: str, a, runs: Path) -> dict | None:
    """EPE of the row's flow against the generator's exact flow on the unseen people's clips (every
    10th frame pair at the videos' 320x240), over the frame and over the gesturing person: the
    paper's thesis, better flow -> better gestures, checked across every row, not one pair."""
    row = row.removesuffix(BNI)  # a BN-Inception row reads its fixed-flow row's flow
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


def flow_accuracy_rank(rows: list[dict]) -> str | None:
    """Spearman's rank correlation of the flow's EPE on the person with unseen accuracy over the TSN rows."""
    from scipy.stats import spearmanr

    pts = [(r["flow_epe"]["epe_person"], r["unseen"]["accuracy"]) for r in rows  # one backbone: BN-Inception
           if (r.get("flow_epe") or {}).get("epe_person") is not None and not r["row"].endswith(BNI)]  # rows repeat a flow
    if len(pts) < 4:
        return None
    rho, p = spearmanr(*zip(*pts))
    holds = "holds" if rho < 0 and p < ALPHA else "not shown"
    return (f"- better flow, better gestures, across all {len(pts)} small-backbone TSN rows with a flow EPE: Spearman's rho between "
            f"the flow's EPE on the person and unseen accuracy = {rho:.2f} (p = {p:.3f}) -> **{holds}**")


def table(rows: list[dict], missing: list[str]) -> tuple[str, str]:
    lines = ["| method | accuracy, rep-4 test (%) | accuracy, unseen people (%) | s per video (CPU) | flow EPE, person / frame (px) "
             "| paper (end-to-end): acc % / s (TITAN X) |", "|---|---:|---:|---:|---:|---|"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["method", "test_accuracy", "unseen_accuracy", "seconds_per_video", "flow_epe_person", "flow_epe",
                "paper_accuracy", "paper_seconds"])
    common = sitting(rows)
    for r in rows:
        pa, ps = PAPER.get(r["row"], (None, None))
        paper = "–" if pa is None else f"{pa:.1f}" + (f" / {ps:.1f}" if ps else "")
        sec, same = seconds(r, common)
        mark = "" if same or common is None or sec is None else " †"
        fq = r.get("flow_epe") or {}
        epe = f"{fq['epe_person']:.2f} / {fq['epe']:.2f}" if fq.get("epe_person") is not None else "–"
        lines.append(f"| {LABEL[r['row']]} | {100 * r['test']['accuracy']:.1f} | {100 * r['unseen']['accuracy']:.1f} "
                     f"| {'–' if sec is None else f'{sec:.2f}{mark}'} | {epe} | {paper} |")
        w.writerow([LABEL[r["row"]], r["test"]["accuracy"], r["unseen"]["accuracy"], sec, fq.get("epe_person"), fq.get("epe"),
                    pa, ps])
    for m in missing:
        lines.append(f"| {LABEL[m]} | not run yet | | | | {PAPER.get(m, ('–',))[0]} |")
    return "\n".join(lines), buf.getvalue()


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


ALPHA = 0.05  # a finding holds (or is reversed) only beyond what chance would give this often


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

    pair("better flow, better gestures: TSN/DIS-medium beats TSN/DIS-fast (flow EPE 2.28 vs 3.20)",
         "dis-medium", "dis-fast", "the paper's thesis")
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
        fast = ", ".join(f"{LABEL[k]} {sec['tvl1'] / v:.0f}x" for k, v in sec.items() if k != "tvl1" and v)
        out.append(f"- learned/fast flow makes recognition faster than TSN/TV-L1 (paper 11.1 s vs 4.1 s for "
                   f"TSN/AttFlowNeXt32, 27.1 s for iDT): {fast}")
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


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.5, 4.6))
    common = sitting(rows)
    pts = [(r["row"], sec, 100 * r["unseen"]["accuracy"]) for r in rows if (sec := seconds(r, common)[0]) is not None]
    markers, colors = "osD^vP*Xh<>p", plt.get_cmap("tab20").colors
    for k, (row, sec, acc) in enumerate(pts):  # a legend, not labels: a dozen rows crowd the low corner
        ax.scatter(sec, acc, s=55, marker=markers[k % len(markers)], color=colors[k % len(colors)],
                   edgecolor="black", linewidth=0.4, label=f"{LABEL[row]} ({acc:.0f} %, {sec:.1f} s)")
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8, frameon=False)
    ax.set_xscale("log")
    from matplotlib.ticker import FormatStrFormatter, FuncFormatter

    ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if round(v / 10 ** math.floor(math.log10(v))) in (2, 3, 5) else ""))
    ax.margins(x=0.25, y=0.15)
    ax.set_xlabel("seconds per video on this CPU (flow + TSN, log)")
    ax.set_ylabel("accuracy on unseen people (%)")
    ax.set_title("Gesture recognition: speed vs accuracy")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def this_machine() -> str:
    from miburi.flow.train.export import cpu_name

    return f"{cpu_name()}, {os.cpu_count()} cores"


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


def epochs_of(rows: list[dict], suffix: str, default: float) -> str:
    """The epochs the rows with this suffix were trained for, as recorded (a later run's flags may differ)."""
    seen = sorted({float(r["epochs"]) for r in rows if r["row"].endswith(suffix) and r.get("epochs") is not None})
    return "/".join(f"{e:g}" for e in seen or [default])


def write_docs(rows: list[dict], missing: list[str], a, elapsed: float, zero: dict | None = None) -> None:
    docs = REPO / a.docs
    md, csv_text = table(rows, missing)
    from miburi.utils.atomic import atomic_write_text

    atomic_write_text(docs / "results_gesture.csv", csv_text)
    plot(rows, docs / "img" / "gesture_speed_accuracy.png")
    body = "\n".join([
        BEGIN, "",
        "Produced by `make results-gesture` (`bench/results_gesture.py`); rows measured on " + measured_on(rows)
        + ". Each row's build time (flow extraction + training + both evaluations, "
        "1 thread, sharing the CPU with other jobs) is in `" + a.records + "/<row>.json` with its date; stages resume, "
        "so a full run's time is the sum over sessions, and finished rows are kept in git so a later session adds rows "
        "rather than starting over. Data: `" + a.data + "` (reps 1-3 train, rep 4 tests) and `"
        + a.unseen + "` (other people, another generator seed). TSN: small backbone (BN-Inception in its own rows, at "
        f"{epochs_of(rows, BNI, a.bni_epochs)} epochs), K=3, 112 px, "
        f"{a.epochs:g} epochs (Adam 1e-3, x0.1 at 60 % and 90 %), 25 snippets x 1 centre crop at test; end-to-end rows: "
        f"{epochs_of(rows, E2E, a.e2e_epochs)} epochs from the fixed-flow row's TSN (Adam 1e-4, flow network 1e-5, + 0.1 x EPE to the exact flow); flow computed at {a.size} and pooled by "
        f"{a.pool} (TV-L1 at {a.tvl1_size}: OpenCV's default solver, as TSN's extraction, costs ~0.37 s per pair "
        "there, ~6.8 h of one core for the two sets; cheaper settings are no stand-in: 4 scales/2 warps or eps 0.05 "
        "give 3.5-4.5 px EPE on Chairs-synth against the default's 2.79, worse than DIS-fast's 3.20); "
        f"iDT at {a.idt_size}, GMM K={a.idt_gmm}. "
        "Seconds per video: decoded frames to class, flow included, 1 process on this CPU" + timing_note(rows) + ". "
        f"Flow EPE: `miburi flow eval` of the flow the row's TSN reads on `gestures:{a.unseen}:all` (every 10th frame "
        "pair at 320x240 against the generator's exact flow), on the gesturing person / over the whole frame"
        + (f"; a flow of zeros scores {zero['epe_person']:.2f} / {zero['epe']:.2f}" if zero else "") + ".", "",
        md, "", "Paper findings checked at this scale:", "", *findings(rows, stuck=predicts_no_motion()), "",
        "![speed vs accuracy](img/gesture_speed_accuracy.png)", "", END])
    atomic_write_text(docs / "results_gesture.md", body + "\n")
    results = docs / "results.md"
    text = results.read_text() if results.exists() else "# Results\n"
    if BEGIN in text:
        text = text[:text.index(BEGIN)] + body + text[text.index(END) + len(END):]
    else:
        text = text.rstrip() + "\n\n## Gesture recognition (Table IV at CPU scale)\n\n" + body + "\n"
    atomic_write_text(results, text)


def load_row(row: str, records: Path, runs: Path, *, use_cache: bool = True) -> dict | None:
    """A finished row: its tracked record first, then this machine's cache (older runs wrote only there)."""
    if not use_cache:
        return None
    for f in (records / f"{row}.json", runs / "rows" / f"{row}.json"):
        if f.exists():
            try:
                return json.loads(f.read_text())
            except json.JSONDecodeError as exc:
                raise SystemExit(f"{f}: not a row record ({exc}); delete it or pass --rerun {row}") from None
    return None


def add_to_record(result: dict, records: Path) -> None:
    """A later measurement of a finished row (its flow EPE): the row keeps its own date and machine."""
    from miburi.utils.atomic import atomic_write_text

    atomic_write_text(records / f"{result['row']}.json", json.dumps(result, indent=1) + "\n")


def save_row(result: dict, a, records: Path) -> dict:
    result = {**result, "date": dt.date.today().isoformat(), "machine": this_machine(),
              "data": a.data, "unseen_data": a.unseen}
    add_to_record(result, records)
    return result


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {a.workers}")
    if a.threads:  # inherited by every stage's process (torch, OpenCV and OpenMP read it)
        os.environ["OMP_NUM_THREADS"] = str(a.threads)
    runs = REPO / a.runs
    t0 = time.time()
    rows, missing = [], []
    records, rerun = REPO / a.records, {r for r in a.rerun.split(",") if r}
    for row in [r for r in a.rows.split(",") if r]:
        if row not in LABEL:
            raise SystemExit(f"unknown row {row!r}; known: {', '.join(LABEL)}")
        result = load_row(row, records, runs, use_cache=row not in rerun)
        if result is None and not a.report_only and not a.retime:
            result = idt_row(a, runs) if row == "idt" else tsn_row(row, a, runs)
            if result is not None:
                result = save_row(result, a, records)
        if result is not None and "flow_epe" not in result and not a.report_only and not a.retime and a.flow_epe:
            if (fq := flow_quality(row, a, runs)) is not None:
                result = {**result, "flow_epe": fq}
                add_to_record(result, records)
        (rows if result is not None else missing).append(result if result is not None else row)
        print(f"{row}: {'done' if result else 'not run (inputs missing)'}", flush=True)
    if a.retime and not a.report_only:
        rows = retime(rows, a, runs, records)
    write_docs(rows, missing, a, time.time() - t0, zero_flow_quality(a, runs, records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
