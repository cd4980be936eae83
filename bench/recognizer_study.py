"""The recognizer study of issue "Recognition that learns": one lever at a time, each scored on the
same four sets and tested against the current model (exact McNemar) on people no run trained on.

    .venv/bin/python bench/recognizer_study.py --runs dropout-0.2,scale-pretrain --threads 1
    .venv/bin/python bench/recognizer_study.py --report-only

Every run is `miburi gesture train` (resumes: `--resume` when its folder holds a checkpoint) and
then `miburi gesture eval --flow-cache` on the DIS-medium caches (the flow `miburi run` computes,
read instead of recomputed: TSN time only). Sets: the training clips in eval mode (does it fit?),
the held-out repetition (protocol test), the validation people (generator seed 2: settings are
chosen here) and the unseen people (seed 1: reported, never used to choose). A run's record goes
to docs/records/recognizer/<run>.json (runs/ does not outlive the machine); --report-only writes
docs/results_recognizer.md from the records alone.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "records" / "recognizer"
REPORT = ROOT / "docs" / "results_recognizer.md"
RUNS_DIR = ROOT / "runs" / "recognizer"
BEGIN, END = "<!-- recognizer-results:begin -->", "<!-- recognizer-results:end -->"
DATA = "data/miburi_v2_320"
CACHES = {"dis": "data/cache_v2/dism320p2", "exact": "data/cache_v2/exact320p2",  # + _seed1, _seed2, _s100
          "dis-fast": "data/cache_v2/disf320p2",
          "dis-s4": "data/cache_v2/dis-medium-s4-320p2"}  # DIS-medium without refinement, patch stride 4 (issue 23)
SETS = {  # name -> (data set spec, cache suffix)
    "train": (f"miburi:{DATA}:train", ""),
    "rep4": (f"miburi:{DATA}:test", ""),
    "val": (f"miburi:{DATA}_seed2:all", "_seed2"),
    "unseen": (f"miburi:{DATA}_seed1:all", "_seed1"),
}
# the camera-resolution check (seed 3): the same people rendered at the camera's 640x480 (flow at
# 320x240 after `miburi run`'s resize) and at the training size; DIS-medium caches only
CAMERA_SETS = {"cam640": ("miburi:data/miburi_v2_640_seed3:all", "data/cache_v2/dism320p2_r640_seed3"),
               "cam320": ("miburi:data/miburi_v2_320_seed3:all", "data/cache_v2/dism320p2_r320_seed3")}
PRETRAIN = (f"miburi:{DATA}_seed100:all", "_s100")  # 40 more people (generator seed 100)
# 48 more none clips of the protocol's 12 people (reps 5-8), kinds in turn: seed 0's 48 were drawn by chance
# (6 scratches, 17 walks) and scratching the head is what the unseen people's none clips are mistaken for
NEGATIVES = (f"miburi:{DATA}:train+miburi:{DATA}_negbal:all", "_plusnegbal")
# 48 of people talking with their hands (reps 9-12): motion that is no command, like real people's
GESTICULATE = (f"miburi:{DATA}:train+miburi:{DATA}_neggest:all", "_plusgestonly")
BASE = ["--backbone", "small", "--optimizer", "adam"]


@dataclass(frozen=True)
class Run:
    change: str  # against the shipped model
    flags: list[str] | None = None  # `gesture train` flags; None: not a TSN run of ours
    data: str = "protocol"  # protocol (seed 0, reps 1-3) | pretrain (seed 100) | both (the oracle only) | negatives | gesticulate
    flow: str = "dis"  # dis (DIS-medium) | dis-fast | dis-s4 | exact
    kind: str = "tsn"  # tsn | shipped | oracle | fusion
    base: str | None = None  # the run this one changes one lever of (its own paired test)
    members: tuple[str, ...] = ()  # a fusion's runs (`miburi gesture fuse`, equal weights)


RUNS: dict[str, Run] = {
    "shipped": Run("the model shipped until session 11 (session 5's: K=3, dropout 0.7, 80 epochs, 12 people; "
                   "replaced by length-10, its record kept)", kind="shipped"),
    "oracle-12": Run("motion oracle: the generator's joint tracks, the protocol's 12 people", kind="oracle"),
    "oracle-52": Run("motion oracle, 40 more people (seed 100)", kind="oracle", data="both"),
    "exact": Run("segments-7 over exact flow instead of DIS-medium (the ceiling of TSN over flow)",
                 BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7"], flow="exact", base="segments-7"),
    "dis-fast-k7": Run("segments-7 over DIS-fast flow instead of DIS-medium (better flow, better gestures?)",
                       BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7"], flow="dis-fast",
                       base="segments-7"),
    "dropout-0.2": Run("dropout 0.7 -> 0.2", BASE + ["--epochs", "80", "--dropout", "0.2"], base="shipped"),
    "segments-7": Run("dropout 0.2, K = 3 -> 7 segments in training",
                      BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7"], base="dropout-0.2"),
    "order": Run("dropout 0.2, order-aware consensus (a classifier per segment)",
                 BASE + ["--epochs", "80", "--dropout", "0.2", "--consensus", "order"], base="dropout-0.2"),
    "pretrain-40": Run("segments-7 on 40 more generated people instead (seed 100; 15 epochs)",
                       BASE + ["--epochs", "15", "--dropout", "0.2", "--segments", "7"], data="pretrain",
                       base="segments-7"),
    "scale-ft": Run("segments-7, pretrained on 40 more people (pretrain-40), then fine-tuned on the protocol's 12 "
                    "(40 epochs, lr 3e-4)",
                    BASE + ["--epochs", "40", "--dropout", "0.2", "--segments", "7", "--lr", "3e-4",
                            "--init", "runs/recognizer/pretrain-40"], base="segments-7"),
    "scale-ft-order": Run("scale-ft with the order-aware consensus (each segment's classifier starts as "
                          "pretrain-40's)",
                          BASE + ["--epochs", "40", "--dropout", "0.2", "--segments", "7", "--lr", "3e-4",
                                  "--consensus", "order", "--init", "runs/recognizer/pretrain-40"],
                          base="scale-ft"),
    "length-10": Run("segments-7 with 10 flow fields per snippet instead of TSN's 5",
                     BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--length", "10"],
                     base="segments-7"),
    "segments-11": Run("segments-7 with K = 11 segments in training",
                       BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "11"], base="segments-7"),
    "segments-7-seed1": Run("segments-7 again with another seed (weights, data order, augmentation): the noise "
                            "of one training run",
                            BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--seed", "1"],
                            base="segments-7"),
    "partial-none": Run("segments-7 with 30 % of gesture samples cut to part of the gesture and labelled none "
                        "(for live spotting: no command before the gesture is whole)",
                        BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--partial-none", "0.3"],
                        base="segments-7"),
    "partial-none-order": Run("partial-none (25 %) with the order-aware consensus: averaged snippet scores cannot tell "
                              "a whole gesture from part of one, a classifier per segment can",
                              BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--partial-none", "0.25",
                                      "--consensus", "order"], base="segments-7"),
    "length-15": Run("segments-7 with 15 flow fields per snippet (half a second)",
                     BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--length", "15"],
                     base="length-10"),
    "length-10-order": Run("length-10 with the order-aware consensus",
                           BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--length", "10",
                                   "--consensus", "order"], base="length-10"),
    "pretrain-40-l10": Run("length-10 on 40 more generated people instead (seed 100; 15 epochs)",
                           BASE + ["--epochs", "15", "--dropout", "0.2", "--segments", "7", "--length", "10"],
                           data="pretrain", base="length-10"),
    "scale-ft-l10": Run("length-10, pretrained on 40 more people (pretrain-40-l10), then fine-tuned on the protocol's 12 "
                        "(40 epochs, lr 3e-4)",
                        BASE + ["--epochs", "40", "--dropout", "0.2", "--segments", "7", "--length", "10", "--lr", "3e-4",
                                "--init", "runs/recognizer/pretrain-40-l10"], base="length-10"),
    "negatives-bal": Run("length-10 with 48 more none clips of the same 12 people, the four kinds in turn "
                         "(data/miburi_v2_320_negbal: reps 5-8)",
                         BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--length", "10"],
                         data="negatives", base="length-10"),
    "fusion-l10-ft": Run("late fusion of length-10 and scale-ft-l10 (`miburi gesture fuse`: class scores averaged; "
                         "chosen on val among single runs and 2-member fusions, by accuracy then log-loss)",
                         kind="fusion", members=("length-10", "scale-ft-l10"), base="length-10"),
    "negatives-gest": Run("length-10 with 48 more none clips of the same people talking with their hands "
                          "(data/miburi_v2_320_neggest: reps 9-12, kind gesticulate)",
                          BASE + ["--epochs", "80", "--dropout", "0.2", "--segments", "7", "--length", "10"],
                          data="gesticulate", base="length-10"),
    # the paper's backbone, pretrained on generated flow (our stand-in for its ImageNet start), against the small
    # one under the same recipe: K=3 (BN-Inception at K=7 x 10 fields trains at ~1.6 clips/s here, a 6 h pair of
    # runs), 10 fields per snippet, 5 epochs on the 40 seed-100 people, then 20 on the protocol's 12 (a third of
    # pretrain-40-l10's and half of scale-ft-l10's epochs: the BN-Inception pair fits one session, ~2 h of one core)
    "k3-pretrain-40": Run("small, K=3 x 10 fields, on 40 more generated people (seed 100; 5 epochs), dis-medium-s4 flow",
                          BASE + ["--epochs", "5", "--dropout", "0.2", "--length", "10"], data="pretrain",
                          flow="dis-s4"),
    "k3-scale-ft": Run("k3-pretrain-40 fine-tuned on the protocol's 12 (20 epochs, lr 3e-4)",
                       BASE + ["--epochs", "20", "--dropout", "0.2", "--length", "10", "--lr", "3e-4",
                               "--init", "runs/recognizer/k3-pretrain-40"], flow="dis-s4", base="k3-pretrain-40"),
    "bni-pretrain-40": Run("k3-pretrain-40 with BN-Inception (the paper's backbone, 112 px) instead of the small one",
                           ["--backbone", "bninception", "--input-size", "112", "--optimizer", "adam", "--epochs", "5",
                            "--dropout", "0.2", "--length", "10"], data="pretrain", flow="dis-s4",
                           base="k3-pretrain-40"),
    "bni-scale-ft": Run("bni-pretrain-40 fine-tuned on the protocol's 12 (20 epochs, lr 3e-4): k3-scale-ft with "
                        "BN-Inception",
                        ["--backbone", "bninception", "--input-size", "112", "--optimizer", "adam", "--epochs", "20",
                         "--dropout", "0.2", "--length", "10", "--lr", "3e-4", "--init", "runs/recognizer/bni-pretrain-40"],
                        flow="dis-s4", base="k3-scale-ft"),
}


def sh(cmd: list[str], threads: int) -> None:
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    print("+", " ".join(cmd), file=sys.stderr, flush=True)
    subprocess.run(cmd, check=True, cwd=ROOT, env=env)


def model_dir(run: str) -> Path:
    return ROOT / "models" / "gesture" if RUNS[run].kind == "shipped" else RUNS_DIR / run


def train(run: str, threads: int) -> None:
    r = RUNS[run]
    out = model_dir(run)
    if r.kind == "fusion" and not (out / "card.json").exists():
        sh([".venv/bin/miburi", "gesture", "fuse", "--members", ",".join(str(model_dir(m)) for m in r.members),
            "--out", str(out)], threads)
    if r.kind != "tsn" or (out / "card.json").exists():
        return
    spec, suffix = {"pretrain": PRETRAIN, "negatives": NEGATIVES, "gesticulate": GESTICULATE}.get(r.data, SETS["train"])
    if r.data in ("negatives", "gesticulate"):
        joint_cache(CACHES[r.flow], ["", "_negbal" if r.data == "negatives" else "_neggest"], suffix)
    resume = ["--resume"] if (out / "train" / "last.ckpt").exists() else []
    sh([".venv/bin/miburi", "gesture", "train", "--dataset", spec, "--flow", f"cache:{CACHES[r.flow]}{suffix}", *r.flags,
        "--out", str(out), "--quiet", *resume], threads)


def joint_cache(cache: str, parts: list[str], suffix: str) -> None:
    """One cache over several sets (`--flow cache:DIR` reads one folder): links to each part's
    finished clips; clip ids must not collide (the extra sets number their repetitions on)."""
    out = ROOT / f"{cache}{suffix}"
    for part in parts:
        for done in sorted((ROOT / f"{cache}{part}").glob("*/*/.done")):
            link = out / done.parent.parent.name / done.parent.name
            if link.exists() and link.resolve() != done.parent.resolve():
                raise SystemExit(f"{link}: clip id in two of {parts}")
            link.parent.mkdir(parents=True, exist_ok=True)
            if not link.exists():
                link.symlink_to(done.parent.resolve())


def evaluate(run: str, threads: int) -> dict:
    r = RUNS[run]
    res = {}
    for name, (spec, suffix) in SETS.items():
        out = RUNS_DIR / run / "eval" / f"{name}.json"
        if not out.exists():
            out.parent.mkdir(parents=True, exist_ok=True)
            if r.kind == "oracle":
                extra = ["--train", PRETRAIN[0]] if r.data == "both" else []
                sh([".venv/bin/miburi", "gesture", "oracle", "--train", SETS["train"][0], *extra, "--val", SETS["val"][0],
                    "--test", spec, "--json", str(out), "--quiet"], threads)
            else:
                sh([".venv/bin/miburi", "gesture", "eval", "--dataset", spec, "--checkpoint", str(model_dir(run)),
                    "--flow-cache", f"{CACHES[r.flow]}{suffix}", "--json", str(out), "--quiet"], threads)
        res[name] = json.loads(out.read_text())
    for name, (spec, cache) in CAMERA_SETS.items():
        out = RUNS_DIR / run / "eval" / f"{name}.json"
        if r.kind in ("tsn", "shipped", "fusion") and r.flow == "dis" and not out.exists() and Path(ROOT / cache).is_dir():
            sh([".venv/bin/miburi", "gesture", "eval", "--dataset", spec, "--checkpoint", str(model_dir(run)),
                "--flow-cache", cache, "--json", str(out), "--quiet"], threads)
        if out.exists():
            res[name] = json.loads(out.read_text())
    return res


def save(run: str, evals: dict) -> dict:
    from miburi.flow.train.export import cpu_name
    from miburi.gesture.compare import per_clip
    from miburi.utils.atomic import atomic_write_text

    r = RUNS[run]
    card = json.loads((model_dir(run) / "card.json").read_text()) if r.kind != "oracle" else {}
    rec = {"run": run, "change": r.change, "kind": r.kind, "flow": r.flow, "flags": r.flags,
           "trained_on": card.get("dataset") or evals["unseen"].get("train"),
           "steps": card.get("steps"), "dropout": card.get("dropout"), "lr": card.get("lr"),
           "train_seconds": card.get("train_seconds"), "init": card.get("init"),
           "date": dt.date.today().isoformat(), "machine": f"{cpu_name()}, {os.cpu_count()} cores",
           "sets": {name: {"dataset": e["dataset"], "accuracy": e["accuracy"], "videos": e["videos"],
                           "per_class": e["per_class"],
                           "correct": per_clip(e, where=f"{run}/{name}")} for name, e in evals.items()}}
    RECORDS.mkdir(parents=True, exist_ok=True)
    atomic_write_text(RECORDS / f"{run}.json", json.dumps(rec, indent=1) + "\n")
    log = model_dir(run) / "train" / "log.jsonl"
    if r.kind == "tsn" and log.exists():  # the training curve, beside the scores
        (RECORDS / "logs").mkdir(exist_ok=True)
        atomic_write_text(RECORDS / "logs" / f"{run}.train.jsonl", log.read_text())
    return rec


def report() -> str:
    from miburi.gesture.compare import compare
    from miburi.utils.atomic import atomic_write_text

    recs = {p.stem: json.loads(p.read_text()) for p in sorted(RECORDS.glob("*.json"))}
    order = [r for r in RUNS if r in recs] + sorted(set(recs) - set(RUNS))
    base = recs.get("shipped")
    lines = ["# Recognizer study (issue \"Recognition that learns\")", "",
             "Made by `.venv/bin/python bench/recognizer_study.py --report-only` from docs/records/recognizer/. "
             "TSN/small over DIS-medium flow (320x240, pooled by 2) unless the row names another flow, 25 snippets, 1 crop, flow read from caches. "
             "Sets: train = the 396 training clips in eval mode; rep 4 = their held-out repetition; "
             "val = 66 clips of 6 new people (generator seed 2, where settings are chosen); unseen = 132 clips of 6 "
             "other people (seed 1, reported only); seed 3: 132 clips of 6 more people rendered at the camera's 640x480 "
             "(resized to 320x240 as `miburi run` does) and the same clips rendered at 320x240. "
             "p: exact McNemar against the model shipped before this study (row shipped) on the same clips.", "",
             "| run | change | train | rep 4 | val | unseen | p (val) | p (unseen) | seed 3 at 640 / 320 | steps | "
             "date, machine |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in order:
        rec = recs[r]
        s = rec["sets"]
        acc = lambda k: f"{100 * s[k]['accuracy']:.1f} %" if k in s else "-"  # noqa: E731
        p = {}
        for k in ("val", "unseen"):
            if base and r != "shipped" and k in s and k in base["sets"]:
                c = compare(s[k]["correct"], base["sets"][k]["correct"])
                p[k] = f"{c.p:.3f} ({c.wins}/{c.losses})"
        lines.append(f"| {r} | {rec['change']} | {acc('train')} | {acc('rep4')} | {acc('val')} | {acc('unseen')} | "
                     f"{p.get('val', '-')} | {p.get('unseen', '-')} | {acc('cam640')} / {acc('cam320')} | "
                     f"{rec.get('steps') or '-'} | "
                     f"{rec['date']}, {rec['machine']} |")
    lines += ["", "(w/l): clips the run gets right and the previously shipped model wrong / the reverse.", ""]
    lines += ["One lever at a time: each run against the run it changes (exact McNemar, same clips):", "",
              "| run | against | val: acc vs base, p (w/l) | unseen: acc vs base, p (w/l) |", "|---|---|---|---|"]
    for r in order:
        b = RUNS[r].base if r in RUNS else None
        if b is None or b not in recs:
            continue
        cells = []
        for k in ("val", "unseen"):
            x, y = recs[r]["sets"][k], recs[b]["sets"][k]
            c = compare(x["correct"], y["correct"])
            cells.append(f"{100 * x['accuracy']:.1f} vs {100 * y['accuracy']:.1f} %, p = {c.p:.3f} ({c.wins}/{c.losses})")
        lines.append(f"| {r} | {b} | {cells[0]} | {cells[1]} |")
    lines.append("")
    classes = list(next(iter(recs.values()))["sets"]["unseen"]["per_class"]) if recs else []
    lines += ["Per class on the unseen people (%):", "",
              "| run | " + " | ".join(classes) + " |", "|---|" + "---:|" * len(classes)]
    for r in order:
        pc = recs[r]["sets"].get("unseen", {}).get("per_class", {})
        lines.append(f"| {r} | " + " | ".join("-" if pc.get(c) is None else f"{100 * pc[c]:.0f}" for c in classes) + " |")
    lines.append("")
    text = "\n".join(lines)
    atomic_write_text(REPORT, text)
    results = ROOT / "docs" / "results.md"  # the same table inside results.md, between its markers
    doc = results.read_text()
    if BEGIN in doc and END in doc:
        head, rest = doc.split(BEGIN, 1)
        atomic_write_text(results, head + BEGIN + "\n\n" + "\n".join(lines[2:]) + "\n" + END + rest.split(END, 1)[1])
    return text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--runs", default=",".join(RUNS), help=f"comma-separated, of: {', '.join(RUNS)}")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    a = p.parse_args(argv)
    if not a.report_only:
        for run in [r.strip() for r in a.runs.split(",") if r.strip()]:
            if run not in RUNS:
                raise SystemExit(f"unknown run {run!r}; known: {', '.join(RUNS)}")
            if RUNS[run].kind == "shipped" and (RECORDS / f"{run}.json").exists():
                continue  # the model it measured is no longer in models/gesture; its record stands
            train(run, a.threads)
            save(run, evaluate(run, a.threads))
    print(report())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
