"""Flow trained for gestures (issue 19, item 2): the five study networks at one budget on generated
gesture pairs with their exact flow, mixed with Chairs-synth so they stay general.

Each network trains (from scratch with `--weight-init`, or from its flow-study Chairs weights with
`--from-study`) on `gestures:TRAIN:train` (every 10th frame pair of the training people's clips,
320x240) plus Chairs-synth, crop 128x192 (the plateau study's), batch 8, Adam, seed 0, validated on
the validation people (generator seed 2), who also choose what ships. Then each is scored on the
validation and unseen people (person EPE, the number recognition needs) and on Chairs-synth test
(item 4), and timed per 320x240 pair alternately with DIS-medium and the shipped dis-medium-s4 in
one process (`--threads` each). Runs resume; logs, cards and scores go to docs/records/gesture_flow/,
the report to docs/results.md. The rows of docs/results.md came from:
    P="nice -n 10 .venv/bin/python bench/gesture_flow.py --threads 1 --from-study --no-time --half"
    $P --models flownets,flownext32,attflownext32,midflownext32,attmidflownext32 --steps 2000 --augment none --variant noaug
    $P --models flownets --steps 6000 --stop-at 6000 --augment none --variant noaug-6k   # shipped until 20k
    $P --models flownets --steps 20000 --stop-at 20000 --augment none --variant noaug-20k  # shipped
    $P --models flownets --steps 2000 --augment none --loss-weight motion --variant noaug-motion
    $P --models flownets --steps 2000 --augment none --loss-weight motion-pair --variant noaug-mpair
    $P --models flownext32 --init runs/plateau/flownext32-flownet-gn/model.safetensors --norm group --steps 2000 --augment none --variant gn-noaug
    $P --models attflownext32 --init runs/plateau/attflownext32-flownet-gn/model.safetensors --norm group --steps 2000 --augment none --variant gn-noaug
    $P --models midflownext32 --init runs/plateau/midflownext32-flownet-gn/model.safetensors --norm group --steps 2000 --augment none --variant gn-noaug
    # FlowNetS@0.125: its Chairs start first (the study's recipe at that width; records: flownets-w0.125-chairs)
    .venv/bin/miburi flow train --out runs/flow_small/flownets-w0.125-chairs --stop-at 7000 --threads 1 --model flownets \
        --width 0.125 --dataset chairs:data/chairs_study:train --val chairs:data/chairs_study:test --val-limit 100 \
        --val-every 1000 --steps 20000 --batch 8 --crop 128x192 --lr 3e-4 --seed 0 --augment flownet --precision fp32
    $P --models flownets --width 0.125 --init runs/flow_small/flownets-w0.125-chairs/model.safetensors --steps 6000 --stop-at 6000 --augment none --variant w0.125-noaug-6k
    $P --models flownets --width 0.125 --init runs/flow_small/flownets-w0.125-chairs/model.safetensors --steps 20000 --stop-at 20000 --augment none --variant w0.125-noaug-20k
    # FlowNetS@0.125 refining DIS (session 25; --prior: docs/models.md), from the 20k gesture network's weights
    # (trained first by `miburi flow train` with these settings and --val-every 500, then resumed and scored by:)
    R="nice -n 10 .venv/bin/python bench/gesture_flow.py --threads 1 --no-time --models flownets --width 0.125 --init runs/gesture_flow/flownets-ft-w0.125-noaug-20k/model.safetensors --steps 6000 --stop-at 6000 --augment none"
    $R --prior dis-medium-s6 --variant w0.125-s6-6k
    $R --prior dis-medium-s6 --prior-scale 2 --loss-weight motion-pair --variant w0.125-s6x2-mpair-6k
    .venv/bin/python bench/gesture_flow.py --gap dis-medium-s6 runs/gesture_flow/flownets-ft-w0.125-{noaug-20k,s6-6k,s6x2-mpair-6k}/model.safetensors --gap-record gap-prior.json
    # session 26: refining DIS-medium itself (at the --init weights' half resolution), then fine stages (--fine 2)
    F="nice -n 10 .venv/bin/python bench/gesture_flow.py --threads 1 --no-time --models flownets --width 0.125 --steps 3000 --stop-at 3000 --augment none --loss-weight motion-pair"
    $F --init runs/gesture_flow/flownets-ft-w0.125-s6x2-mpair-6k/model.safetensors --prior dis-medium --variant w0.125-dism-mpair-3k
    $F --init runs/gesture_flow/flownets-ft-w0.125-s6x2-mpair-6k/model.safetensors --prior dis-medium --gestures-only --variant w0.125-dism-mpair-gest-3k
    $F --fine 2 --init runs/gesture_flow/flownets-ft-w0.125-dism-mpair-3k/model.safetensors --prior dis-medium --variant w0.125-dism-mpair-fine2-3k
    $F --fine 2 --init runs/gesture_flow/flownets-ft-w0.125-s6x2-mpair-6k/model.safetensors --prior dis-medium-s6 --prior-scale 2 --variant w0.125-s6x2-mpair-fine2-3k
    .venv/bin/python bench/gesture_flow.py --gap runs/gesture_flow/flownets-ft-w0.125-dism-mpair{,-gest}-3k/model.safetensors --gap-record gap-dism.json
    W="nice -n 10 .venv/bin/python bench/gesture_flow.py --threads 1 --no-time --models flownets --width 0.25 --steps 3000 --stop-at 3000 --augment none --loss-weight motion-pair --prior-scale 2 --init runs/gesture_flow/flownets-ft-noaug-20k/model.safetensors"
    $W --prior dis-medium --variant dismx2-mpair-3k; $W --prior dis-medium-s6 --variant s6x2-mpair-3k   # width 0.25
    $P --models flownets                  # FlowNet's augmentation, the 20k schedule: the recipe it replaced
    .venv/bin/python bench/gesture_flow.py --time-only --threads 1 --half --repeats 40   # every other job paused
    .venv/bin/python bench/gesture_flow.py --viz | --gap | --floor | --report-only
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import re
import statistics
import sys
from pathlib import Path

from studylib.records import keep_run, val_curve, write_record
from studylib.runner import miburi
from studylib.sections import replace_section

from miburi.flow.losses import LOSS_WEIGHTS

REPO = Path(__file__).resolve().parents[1]
MODELS = ["flownets", "flownext32", "attflownext32", "midflownext32", "attmidflownext32"]
CLASSICAL = ["dis-medium", "dis-medium-s4", "dis-medium-s6"]  # DIS-medium: the target; -s4: the shipped flow; -s6: a prior
BEGIN, END = "<!-- gesture-flow:begin -->", "<!-- gesture-flow:end -->"
SHIPPED = REPO / "models" / "flow" / "flownets_w0.25_gestures.safetensors"  # the network this study ships


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--train", default="data/miburi_v2_320", help="generated gesture set: the training people")
    p.add_argument("--val", default="data/miburi_v2_320_seed2", help="the validation people (they choose)")
    p.add_argument("--unseen", default="data/miburi_v2_320_seed1", help="the unseen people (scored, never chosen on)")
    p.add_argument("--chairs", default="data/chairs_study")
    p.add_argument("--runs", default="runs/gesture_flow")
    p.add_argument("--records", default="docs/records/gesture_flow")
    p.add_argument("--results", default="docs/results.md")
    p.add_argument("--plot", default="docs/img/gesture_flow.png")
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--width", default="0.25", help="network width (a run at another width says so in --variant: -wX)")
    p.add_argument("--weight-init", default="flownet", help="how every network starts (miburi flow train --weight-init)")
    p.add_argument("--from-study", action="store_true",
                   help="fine-tune each network from its flow-study Chairs weights (models/flow/study/NET) instead of "
                        "training from scratch; runs and rows are tagged NET-ft")
    p.add_argument("--init", metavar="WEIGHTS",
                   help="fine-tune one network from these weights instead (e.g. a plateau run's Chairs weights); "
                        "tagged NET-ft-VARIANT, its start scored as NET-chairs-VARIANT")
    p.add_argument("--norm", choices=["batch", "group", "none"],
                   help="the blocks' normalisation (miburi flow train --norm; it must match --init's card); a "
                        "GroupNorm run says so in --variant: gn...")
    p.add_argument("--stop-at", type=int, default=2000, help="train each network this far (resumable)")
    p.add_argument("--lr", default="3e-4")
    p.add_argument("--steps", type=int, default=20000,
                   help="the schedule's length (halved at 1/2, 2/3, 5/6): --steps 2000 decays within the budget")
    p.add_argument("--gestures-only", action="store_true", help="no Chairs-synth pairs in the training mix")
    p.add_argument("--augment", default="flownet", choices=["flownet", "geometric", "none"],
                   help="`flow train --augment`: none trains on the pairs as the camera gives them (crops only)")
    p.add_argument("--loss-weight", default="uniform", choices=LOSS_WEIGHTS,
                   help="per-pixel loss weight (miburi flow train --loss-weight; say so in --variant)")
    p.add_argument("--prior", help="a classical method the networks refine (miburi flow train --prior; say so in --variant)")
    p.add_argument("--prior-scale", help="... at 1/S of the resolution (miburi flow train --prior-scale)")
    p.add_argument("--fine", help="FlowNetS's correcting stages after 1/4 (miburi flow train --fine; say so in --variant)")
    p.add_argument("--variant", default="",
                   help="a tag suffix for runs whose --lr/--steps/--gestures-only/--augment differ from the equal-budget recipe")
    p.add_argument("--half", action="store_true",
                   help="also score and time each network on frames at 160x120 (its flow resized back: the midway "
                        "resolution the TSN, which pools the field by 2, can take)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--repeats", type=int, default=20, help="timed forwards per method and round")
    p.add_argument("--paths", default="onnxruntime,compile",
                   help="runtime paths timed for each network besides eager (miburi.flow.runtime.prepare, fp32); "
                        "the report gives the fastest")
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--viz", nargs="*", metavar="WEIGHTS",
                   help="only a picture (docs/img/gesture_flow_viz.png): one validation pair's exact flow beside "
                        "DIS-medium's and these networks' (default: the shipped gesture network and its Chairs start)")
    p.add_argument("--gap", nargs="*", metavar="METHOD",
                   help="only where the shipped network's person error is, by true speed, against DIS-medium and its "
                        "Chairs start, and how much motion each puts on the still background (gap.json); given "
                        "METHODs (classical names or weights files, a run's named by its folder), those beside "
                        "DIS-medium instead, into --gap-record")
    p.add_argument("--gap-record", default="gap.json", help="the record --gap METHOD... writes (default gap.json)")
    p.add_argument("--floor", action="store_true",
                   help="only the EPE of the exact flow itself at 1/2, 1/4, 1/8 resolution, upsampled: the best a "
                        "network whose finest output is there can reach (floor.json)")
    p.add_argument("--time-only", action="store_true",
                   help="only the timing of every trained run (every other job paused), then the report")
    p.add_argument("--no-time", dest="time", action="store_false", help="skip the timing")
    return p.parse_args(argv)


def study(model: str) -> Path:
    """The flow study's Chairs-only weights of `model`, where every --from-study run starts."""
    return REPO / "models" / "flow" / "study" / f"{model}.safetensors"


def tag(a, model: str) -> str:
    return (f"{model}-ft" if a.from_study or a.init else model) + (f"-{a.variant}" if a.variant else "")


def start_weights(a, model: str) -> Path | None:
    """Where a fine-tuning run starts: --init, else the study's Chairs weights (--from-study)."""
    return Path(a.init).resolve() if a.init else study(model) if a.from_study else None


def train(a, model: str) -> None:
    out = REPO / a.runs / tag(a, model)
    cmd = ["flow", "train", "--out", str(out), "--stop-at", str(a.stop_at), "--quiet", "--threads", str(a.threads)]
    if (out / "last.ckpt").exists():
        cmd += ["--resume"]
    else:
        init = start_weights(a, model)
        start = ["--init", str(init)] if init else ["--weight-init", a.weight_init]
        cmd += ["--model", model, "--width", a.width, *start, *(["--norm", a.norm] if a.norm else []),
                *(["--prior", a.prior] if a.prior else []), *(["--prior-scale", a.prior_scale] if a.prior_scale else []),
                *(["--fine", a.fine] if a.fine else []),
                "--dataset", f"gestures:{a.train}:train" + ("" if a.gestures_only else f"+chairs:{a.chairs}:train"),
                "--val", f"gestures:{a.val}:all", "--val-limit", "200", "--val-every", "250", "--steps", str(a.steps),
                "--batch", "8", "--crop", "128x192", "--lr", a.lr, "--seed", "0", "--augment", a.augment,
                "--loss-weight", a.loss_weight]
    miburi(*cmd)
    keep_run(out, REPO / a.records / tag(a, model))


HALF = "160x120"


def score(a, name: str, weights: Path | None, size: str | None = None) -> dict:
    """Person EPE on the validation people (which choose the network to ship) and the unseen ones
    (reported), and Chairs-synth EPE, cached per trained step; `size`: the
    method on frames resized to it (`flow eval --size`)."""
    steps = json.loads(weights.with_suffix(".json").read_text())["steps"] if weights else None
    key_name = name + (f"@{size}" if size else "")
    path = REPO / a.records / "scores" / f"{key_name}.json"
    kept = json.loads(path.read_text()) if path.exists() else {}
    if kept.get("steps") != steps:
        kept = {}
    method = (["--weights", str(weights)] if weights else ["--model", name]) + (["--size", size] if size else [])
    result = {"method": key_name, "steps": steps, "date": dt.date.today().isoformat(), "machine": _machine(a.threads)}
    sets = (("val", f"gestures:{a.val}:all"), ("unseen", f"gestures:{a.unseen}:all"), ("chairs", f"chairs:{a.chairs}:test"))
    if all(key in kept for key, _ in sets):
        return kept
    for key, spec in sets:
        if key in kept:  # scored by an earlier invocation at the same step
            result[key] = kept[key]
            continue
        tmp = REPO / a.runs / "scores" / f"{key_name}-{key}.json"
        tmp.parent.mkdir(parents=True, exist_ok=True)
        miburi("flow", "eval", *method, "--dataset", spec, "--quiet", "--json", str(tmp))
        summary = json.loads(tmp.read_text())
        result[key] = {k: summary[k] for k in ("mean_epe", "mean_epe_person") if k in summary}
    path.parent.mkdir(parents=True, exist_ok=True)
    write_record(path, result)
    return result


def time_all(a, nets: dict[str, Path]) -> dict:
    """Seconds per 320x240 pair, methods alternating round by round in one process."""
    import cv2
    import torch

    from miburi.flow.evaluate import measure_runtime
    from miburi.flow.methods import load_method
    from miburi.flow.resized import AtSize
    from miburi.flow.runtime import prepare

    torch.set_num_threads(a.threads)
    cv2.setNumThreads(a.threads)  # DIS on as many threads as the networks
    methods = {n: load_method(n) for n in CLASSICAL} | {n: load_method(weights=str(w)) for n, w in nets.items()}
    if a.half:
        methods |= {f"{n}@{HALF}": AtSize(load_method(weights=str(w)), (160, 120)).eval() for n, w in nets.items()}
    failed, paths = {}, [p for p in a.paths.split(",") if p]
    for path in paths:  # the same network, exported / compiled for 320x240, fp32
        for n, w in nets.items():
            try:
                methods[f"{n}[{path}]"] = prepare(load_method(weights=str(w)), precision="fp32", backend=path, size=(240, 320))
            except Exception as exc:  # a path that cannot take a network is a finding, not the end of the timing
                failed[f"{n}[{path}]"] = f"{type(exc).__name__}: {exc}"[:300]
                print(f"gesture_flow: {n} through {path} failed: {failed[f'{n}[{path}]']}", file=sys.stderr)
    times: dict[str, list[float]] = {n: [] for n in methods}
    for _ in range(3):
        for n, m in methods.items():
            times[n].append(measure_runtime(m, height=240, width=320, repeats=a.repeats, warmup=3)["median_s"])
    record = {"date": dt.datetime.now().isoformat(timespec="minutes"), "machine": _machine(a.threads), "threads": a.threads,
              "size": "320x240", "rounds": 3, "repeats": a.repeats, "eager": "miburi.flow.methods.load_method, fp32",
              "paths": paths, "failed": failed,
              "ms": {n: round(1e3 * statistics.median(t), 2) for n, t in times.items()},
              "ms_rounds": {n: [round(1e3 * x, 2) for x in t] for n, t in times.items()}}
    write_record(REPO / a.records / timing_name(a.threads), record)
    return record


def fastest(ms: dict, name: str) -> tuple[float, str] | None:
    """A row's fastest timed runtime path: (ms, path), eager or one of --paths (`NET[path]` keys)."""
    key = name if name in ms else arch_key(name)
    timed = [(ms[key], "eager")] if key in ms else []
    timed += [(t, k[len(key) + 1:-1]) for k, t in ms.items() if k.startswith(key + "[")]
    return min(timed) if timed else None


def report(a, scores: dict, timing: dict | None) -> str:
    rows = []
    ms = (timing or {}).get("ms", {})
    for name, s in scores.items():
        eager, best = ms.get(name, ms.get(arch_key(name))), fastest(ms, name)
        steps = s.get("steps")
        val = s.get("val", {}).get("mean_epe_person")
        rows.append(f"| {name} | {steps if steps is not None else '–'} | " + (f"{val:.3f}" if val is not None else "–")
                    + f" | {s['unseen'].get('mean_epe_person', float('nan')):.3f} | "
                    f"{s['unseen']['mean_epe']:.3f} | {s['chairs']['mean_epe']:.2f} | "
                    + (f"{eager:.1f}" if eager is not None else "–") + " | "
                    + (f"{best[0]:.1f} ({best[1]})" if best and best[1] != "eager" else "–") + " |")
    plot(a, sorted(d.name for d in (REPO / a.records).iterdir() if (d / "log.jsonl").exists()))
    speed_plot(a, scores, ms)
    when = f"timed {timing['date']}, {timing['threads']} thread(s)" if timing else "not timed"
    return "\n".join([
        BEGIN, "", f"Produced by `python bench/gesture_flow.py` ({dt.date.today().isoformat()}; {_machine(a.threads)}; {when}). "
        f"Networks at width {a.width} (a row tagged -wX: at X; -fineN: with N fine stages; refining a classical "
        f"prior: the card's arch), trained on `gestures:{a.train}:train+chairs:{a.chairs}:train` (crop 128x192, "
        "batch 8, Adam 3e-4, seed 0, weight init of each run's card); "
        f"EPE on the validation people (`gestures:{a.val}:all`: they choose what ships), on the unseen people "
        f"(`gestures:{a.unseen}:all`, 1539 pairs at 320x240: on the gesturing person / the "
        f"whole frame) and on `chairs:{a.chairs}:test`; @160x120: the network on frames resized to it, its flow "
        "resized back to 320x240; ms per 320x240 pair (resizing included; one run per network: weights do not change it), "
        "methods alternating in one process, the networks eager in fp32 and, where timed, through the faster of the "
        f"other runtime paths ({', '.join((timing or {}).get('paths', [])) or 'none timed'}; fp32, "
        "`miburi.flow.runtime.prepare`). "
        "NET-chairs: the flow study's Chairs-only weights (models/flow/study), where each NET-ft run starts "
        "(NET-chairs-VARIANT: the weights a NET-ft-VARIANT run started from, `--init`); a row "
        "with a further suffix is a recipe variant of one network (its card in the records says how it differs).", "",
        "| method | steps | person EPE, validation | person EPE, unseen | frame EPE, unseen | Chairs-synth EPE | ms / pair "
        "| fastest other path, ms |",
        "|---|---:|---:|---:|---:|---:|---:|---:|", *rows, "",
        f"![gesture-flow curves]({os.path.relpath(REPO / a.plot, (REPO / a.results).parent)})", "",
        f"![person EPE against time per pair]({os.path.relpath(REPO / speed_path(a), (REPO / a.results).parent)})", "",
        END])


def speed_path(a) -> Path:
    return Path(a.plot).with_name(Path(a.plot).stem + "_speed.png")


def speed_plot(a, scores: dict, ms: dict) -> None:
    """The issue's target as a picture: person EPE on the unseen people against ms per 320x240 pair;
    a method beats DIS-medium only in the box below and left of it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import ScalarFormatter

    points = {n: (t[0], s["unseen"]["mean_epe_person"]) for n, s in scores.items()  # trained for gestures, and DIS
              if ("-ft" in n or n in CLASSICAL) and (t := fastest(ms, n)) is not None
              and "mean_epe_person" in s.get("unseen", {})}
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    for n, (t, e) in points.items():
        style = ("s", "k") if n in CLASSICAL else ("^", "tab:orange") if "@" in n else ("o", "tab:blue")
        ax.plot(t, e, style[0], color=style[1], ms=5)
        ax.annotate(n.replace("-ft", ""), (t, e), fontsize=6, xytext=(3, 2), textcoords="offset points")
    if "dis-medium" in points:
        t, e = points["dis-medium"]
        ax.axvline(t, color="k", ls=":", lw=1), ax.axhline(e, color="k", ls=":", lw=1)
    if "zero" in scores:
        ax.axhline(scores["zero"]["unseen"]["mean_epe_person"], color="tab:red", ls="--", lw=1, label="zero flow")
        ax.legend(fontsize=8)
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(ScalarFormatter()), ax.xaxis.set_minor_formatter(ScalarFormatter())
    ax.tick_params(axis="x", which="minor", labelsize=7)
    ax.set_xlabel("ms per 320x240 pair, fastest runtime path (one thread; triangles: on frames at 160x120)"), ax.set_ylabel("person EPE, unseen people (px)")
    ax.set_title("learned flow against DIS-medium: the target is below and left of the dotted lines", fontsize=9)
    fig.tight_layout()
    fig.savefig(REPO / speed_path(a), dpi=110)


def plot(a, models: list[str]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for m in models:
        curve = val_curve(REPO / a.records / m / "log.jsonl")
        if curve:
            ax.plot(sorted(curve), [curve[s] for s in sorted(curve)], "-o", ms=3, label=m)
    zero = REPO / a.records / "scores" / "zero.json"
    if zero.exists() and "val" in (z := json.loads(zero.read_text())):
        ax.axhline(z["val"]["mean_epe"], color="k", ls=":", lw=1, label="zero flow")
    ax.set_xlabel("step"), ax.set_ylabel("val EPE over the frame, validation people (px)")
    ax.set_title("flow trained on gestures + Chairs-synth")
    ax.legend(fontsize=8)
    fig.tight_layout()
    (REPO / a.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(REPO / a.plot, dpi=110)


def viz(a, weights: list[str]) -> None:
    """The validation pair whose person moves most: frame, exact flow, then each method's flow in
    one colour scale (the exact flow's largest motion)."""
    import matplotlib
    import numpy as np
    import torch

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from miburi.cli.flow import with_gesture_data
    from miburi.flow.data.spec import parse_dataset_spec
    from miburi.flow.methods import load_method
    from miburi.flow.viz import flow_to_color

    with_gesture_data()
    ds = parse_dataset_spec(f"gestures:{a.val}:all")
    best, best_i = -1.0, 0
    for i in range(0, len(ds), 5):
        _, _, gt, _ = ds[i]
        person = ds.masks(i, boundary=False)["person"]
        motion = float(gt.norm(dim=0).numpy()[person].mean()) if person.any() else 0.0
        if motion > best:
            best, best_i = motion, i
    img1, img2, gt, _ = ds[best_i]
    methods = {"DIS-medium": load_method("dis-medium")} | {f"{Path(w).parent.name}/{Path(w).stem}": load_method(weights=w) for w in weights}
    top = float(gt.norm(dim=0).max())
    panels = [("frame 1", (img1.permute(1, 2, 0).numpy() * (255 if img1.max() <= 1 else 1)).astype(np.uint8)),
              ("exact flow", flow_to_color(gt.permute(1, 2, 0).numpy(), max_flow=top))]
    with torch.inference_mode():
        for name, m in methods.items():
            flow = m(img1[None], img2[None])["flow"][0]
            epe = float((flow - gt).norm(dim=0).mean())
            panels.append((f"{name} (EPE {epe:.2f})", flow_to_color(flow.permute(1, 2, 0).numpy(), max_flow=top)))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.2 * len(panels), 2.9))
    for ax, (title, im) in zip(axes, panels, strict=True):
        ax.imshow(im), ax.set_title(title, fontsize=8), ax.axis("off")
    fig.suptitle(f"{ds.names[best_i]} (validation people): colour = direction, saturation = speed up to {top:.1f} px",
                 fontsize=9)
    fig.tight_layout()
    out = REPO / "docs" / "img" / "gesture_flow_viz.png"
    fig.savefig(out, dpi=100)
    print(f"{out}: written")


def timing_name(threads: int) -> str:
    """timing.json for one thread a method (the pipeline's: one flow field per core), else its own file."""
    return "timing.json" if threads == 1 else f"timing-{threads}threads.json"


BINS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, float("inf"))  # px of true motion


def floor(a) -> None:
    """The best a network whose finest output is at 1/F can do on the person: the exact flow
    pooled to 1/F as the loss pools it (after the network's padding to a multiple of 64), then
    upsampled back as FlowNetS's output is (bilinear), against the exact flow. Mean over the
    unseen people's pairs of each pair's mean, as `flow eval` reports."""
    import numpy as np
    import torch
    import torch.nn.functional as F

    from miburi.cli.flow import with_gesture_data
    from miburi.flow.data.spec import parse_dataset_spec
    from miburi.flow.losses import pool_ground_truth
    from miburi.flow.metrics import masked_mean
    from miburi.flow.models.layers import Padder

    torch.set_num_threads(a.threads)
    with_gesture_data()
    spec = f"gestures:{a.unseen}:all"
    ds = parse_dataset_spec(spec)
    factors = (2, 4, 8)
    person = {f: [] for f in factors}
    frame = {f: [] for f in factors}
    for i in range(len(ds)):
        _, _, gt, valid = ds[i]
        mask = torch.as_tensor(ds.masks(i, boundary=False)["person"])
        padder = Padder(gt[None].shape, multiple=64)
        padded = padder(gt[None])
        for f in factors:
            coarse, _ = pool_ground_truth(padded, torch.ones_like(padded[:, 0]), f)
            back = padder.unpad(F.interpolate(coarse, size=padded.shape[-2:], mode="bilinear", align_corners=False))[0]
            err = (back - gt).norm(dim=0)
            frame[f].append(masked_mean(err, valid.bool()))
            if mask.any():
                person[f].append(masked_mean(err, mask))
    record = {"date": dt.date.today().isoformat(), "machine": _machine(a.threads), "dataset": spec, "pairs": len(ds),
              "upsampling": "bilinear, align_corners=False (FlowNetS's x4)",
              "person_epe": {f"1/{f}": round(float(np.mean(person[f])), 4) for f in factors},
              "frame_epe": {f"1/{f}": round(float(np.mean(frame[f])), 4) for f in factors}}
    write_record(REPO / a.records / "floor.json", record)
    print(json.dumps(record, indent=1))


def gap(a) -> None:
    """Per-pixel errors over ~60 validation pairs spread through the set: on the person by the
    true speed of each pixel, and the mean speed each method gives the background."""
    import numpy as np
    import torch

    from miburi.cli.flow import with_gesture_data
    from miburi.flow.data.spec import parse_dataset_spec
    from miburi.flow.methods import load_method

    torch.set_num_threads(a.threads)
    with_gesture_data()
    ds = parse_dataset_spec(f"gestures:{a.val}:all")
    if a.gap:
        weights = [m for m in a.gap if m.endswith(".safetensors")]  # a run's weights, named by its folder
        methods = {"dis-medium": load_method("dis-medium")} | {
            Path(m).parent.name if m in weights else m: load_method(weights=m) if m in weights else load_method(m)
            for m in a.gap}
    else:
        methods = {"dis-medium": load_method("dis-medium"), "shipped": load_method(weights=str(SHIPPED)),
                   "chairs start": load_method(weights=str(study("flownets")))}
    person_err = {m: [[] for _ in BINS[1:]] for m in methods}
    counts, background, truth_bg = [0] * (len(BINS) - 1), {m: [] for m in methods}, []
    with torch.inference_mode():
        for i in range(0, len(ds), max(1, len(ds) // 60)):
            img1, img2, gt, _ = ds[i]
            person = torch.as_tensor(ds.masks(i, boundary=False)["person"])
            speed = gt.norm(dim=0)
            truth_bg.append(float(speed[~person].mean()))
            which = [(speed >= lo) & (speed < hi) & person for lo, hi in zip(BINS, BINS[1:])]
            for j, sel in enumerate(which):
                counts[j] += int(sel.sum())
            for m, method in methods.items():
                flow = method(img1[None], img2[None])["flow"][0]
                err = (flow - gt).norm(dim=0)
                background[m].append(float(flow.norm(dim=0)[~person].mean()))
                for j, sel in enumerate(which):
                    person_err[m][j].append(err[sel])
    total = sum(counts)
    rows = []
    for j, (lo, hi) in enumerate(zip(BINS, BINS[1:])):
        row = {"true speed px": f"{lo:g}-{hi:g}", "share of person pixels": round(counts[j] / total, 4)}
        for m in methods:
            e = torch.cat(person_err[m][j])
            row[f"{m} EPE"] = round(float(e.mean()), 3) if e.numel() else None
        rows.append(row)
    record = {"date": dt.date.today().isoformat(), "machine": _machine(a.threads), "dataset": f"gestures:{a.val}:all",
              "pairs": len(truth_bg), "person_by_speed": rows,
              "background_mean_speed_px": {"exact": round(float(np.mean(truth_bg)), 3),
                                           **{m: round(float(np.mean(v)), 3) for m, v in background.items()}}}
    write_record(REPO / a.records / a.gap_record, record)
    print(json.dumps(record, indent=1))


def arch_key(name: str, records: Path = REPO / "docs" / "records" / "gesture_flow") -> str:
    """The network (and resolution) a row's time is that of: `flownets-ft-noaug@160x120` ->
    `flownets@160x120`; a run at another width than --width carries it in its tag (`-w0.125`), a
    GroupNorm one its variant's `gn` (GroupNorm does not fold into the convs as BatchNorm does);
    a run that refines a classical prior (its card's arch) is timed with it: `+PRIOR[/SCALE]`, one with
    fine stages as `-fineN`."""
    net, _, size = name.partition("@")
    width = re.search(r"-w(\d*\.\d+)", net)
    gn = re.search(r"-(ft|chairs)-gn", net)
    card = records / net / "card.json"
    arch = json.loads(card.read_text()).get("arch") or {} if card.exists() else {}
    prior = (f"+{arch['prior']}" + (f"/{arch['prior_scale']}" if arch.get("prior_scale", 1) != 1 else "")
             if arch.get("prior") else "")
    fine = f"-fine{arch['fine']}" if arch.get("fine") else ""
    return (net.split("-")[0] + (f"-w{width.group(1)}" if width else "") + ("-gn" if gn else "") + fine + prior
            + (f"@{size}" if size else ""))


def _machine(threads: int) -> str:
    """The machine with the thread count every run of the section used (--threads), not this process's."""
    from miburi.flow.train.export import machine_description

    return machine_description(threads=threads)


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.viz is not None:
        viz(a, a.viz or [str(SHIPPED), str(study("flownets"))])
        return 0
    if a.gap is not None:
        gap(a)
        return 0
    if a.floor:
        floor(a)
        return 0
    if a.time_only:
        a.report_only = True
    models = a.models.split(",")
    if a.init and (len(models) != 1 or not a.variant):
        raise SystemExit("--init fine-tunes one network (--models NET) and needs --variant to name the run")
    if not a.report_only:
        os.environ["OMP_NUM_THREADS"] = str(a.threads)
        for m in models:
            train(a, m)
    models = [tag(a, m) for m in models]
    nets = {m: REPO / a.runs / m / "model.safetensors" for m in models if (REPO / a.runs / m / "model.safetensors").exists()}
    scores = {}
    for name in ["zero", *CLASSICAL]:
        kept = REPO / a.records / "scores" / f"{name}.json"
        scores[name] = json.loads(kept.read_text()) if a.report_only and kept.exists() else score(a, name, None)
    for m in models:
        for size in [None, HALF] if a.half else [None]:
            key = m + (f"@{size}" if size else "")
            kept = REPO / a.records / "scores" / f"{key}.json"
            if m in nets and not a.report_only:
                scores[key] = score(a, m, nets[m], size)
            elif kept.exists():
                scores[key] = json.loads(kept.read_text())
    own_run = a.init and (REPO / a.runs) in Path(a.init).resolve().parents  # a run of this study: it has its row
    if (a.from_study or a.init) and not own_run:  # the start, Chairs-only (item 4: the gesture network's Chairs EPE beside it)
        for m in a.models.split(","):
            name = f"{m}-chairs-{a.variant}" if a.init else f"{m}-chairs"
            scores[name] = score(a, name, start_weights(a, m))
    for kept in sorted((REPO / a.records / "scores").glob("*.json")):  # rows of earlier invocations too
        scores.setdefault(kept.stem, json.loads(kept.read_text()))
    fixed = ["zero", *CLASSICAL]  # the references first, then every network by name, whichever run added it
    scores = {k: scores[k] for k in [*fixed, *sorted(set(scores) - set(fixed))] if k in scores}
    every_net = {}  # one trained run per architecture: weights do not change the time
    for d in sorted((REPO / a.runs).glob("*")):
        if (d / "model.safetensors").exists():
            every_net.setdefault(arch_key(d.name), d / "model.safetensors")
    timing_path = REPO / a.records / timing_name(a.threads)
    timed = a.time_only or (a.time and not a.report_only)
    timing = time_all(a, every_net) if timed and every_net else (
        json.loads(timing_path.read_text()) if timing_path.exists() else None)
    replace_section(REPO / a.results, report(a, scores, timing), begin=BEGIN, end=END,
                    heading="### Flow trained for gestures (issue 19, item 2)")
    print(f"{a.results}: gesture-flow section written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
