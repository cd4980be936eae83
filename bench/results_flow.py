"""Table III at CPU scale: train five networks on a generated Chairs-style set, compare with
classical flow, and write docs/results.md's flow section + docs/img/flow_speed_accuracy.png.

Every stage resumes: the data generator skips finished pairs, each training run continues its
last checkpoint (finished runs are skipped), and each method's evaluation is cached. The networks
share one long schedule (--steps) spent in slices (--stop-at): the claims are checked on the
validation curves at the deepest step every network has reached, so a later session that raises
--stop-at extends the same runs. Usage:
    nice -n 10 .venv/bin/python bench/results_flow.py [--stop-at 5000] [--steps 20000] [--pairs 1000]
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import shlex
import sys
import time
from pathlib import Path

from flowstudy.catalog import BEGIN, CLASSICAL, END, MODELS, REPO
from flowstudy.claims import (
    claims,
    common_step,
    cost_claims,  # noqa: F401 - the parts, reachable from the command (its tests)
)
from flowstudy.plots import plot, plot_curves
from flowstudy.runs import add_time, curves, evaluate_cached, keep_weights, probe, run_clock, sync_records
from studylib.runner import miburi
from studylib.sections import replace_section


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data/chairs_study", help="generated set (FlyingChairs layout)")
    p.add_argument("--runs", default="runs/flow_long", help="training runs")
    p.add_argument("--records", default="docs/records/flow",
                   help="each run's log and card and each evaluation, tracked in git: the report survives a machine "
                        "that no longer has runs/")
    p.add_argument("--docs", default="docs", help="where results.md and img/ live")
    p.add_argument("--keep", default="models/flow/study",
                   help="fp16 copies of each FlowNeXt network's latest weights + card, tracked in git for the gesture "
                        "study (FlowNetS's 20k-step run is shipped in models/flow)")
    p.add_argument("--pairs", type=int, default=1000)
    p.add_argument("--size", default="256x192", help="WxH of the generated frames (Chairs is 512x384)")
    p.add_argument("--test-fraction", type=float, default=0.1)
    p.add_argument("--crop", default="128x192", help="training crop HxW")
    p.add_argument("--width", type=float, default=0.25)
    p.add_argument("--steps", type=int, default=20000, help="length of the shared schedule (lr halvings at 1/2, 2/3, 5/6)")
    p.add_argument("--stop-at", type=int, default=5000, help="train each network only this far this time (resumable)")
    p.add_argument("--lr", type=float, default=3e-4, help="initial learning rate (1e-4 stays on FlowNet's plateau here)")
    p.add_argument("--val-every", type=int, default=1000)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--classical", default=",".join(CLASSICAL))
    p.add_argument("--measure-steps", type=int, default=12, help="steps of the throughput probe per model (0: skip)")
    p.add_argument("--repeats", type=int, default=10, help="timed forwards for the runtime column")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, help="torch threads for training and timing (default: all cores)")
    p.add_argument("--only-probe", action="store_true", help="generate data, print the throughput probe and stop")
    p.add_argument("--report-only", action="store_true",
                   help="no data, probe or training: evaluate what the runs hold now and rewrite the docs")
    return p.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    t0 = time.time()
    for key in ("data", "runs", "records", "docs", "keep"):  # relative to the repository, wherever it runs from
        setattr(a, key, str(REPO / getattr(a, key)))
    runs, docs, records = Path(a.runs), Path(a.docs), Path(a.records)
    if a.threads:
        import torch

        torch.set_num_threads(a.threads)
        os.environ["OMP_NUM_THREADS"] = str(a.threads)  # every miburi it runs inherits it
    runs.mkdir(parents=True, exist_ok=True)
    models = [m for m in a.models.split(",") if m]
    w, h = (int(v) for v in a.size.split("x"))
    command = "nice -n 10 .venv/bin/python bench/results_flow.py " + " ".join(shlex.quote(x) for x in (argv or sys.argv[1:]))

    # 1. data (skips finished pairs)
    if a.report_only:
        a.measure_steps = 0
    t = time.time()
    if not a.report_only:
        miburi("data", "chairs", "--out", a.data, "--pairs", str(a.pairs), "--size", a.size, "--seed", str(a.seed + 1),
               "--test-fraction", str(a.test_fraction), "--quiet")
        add_time(runs, "data", time.time() - t)

    # 2. throughput probe (pairs/s of each model's real training step, data and augmentation included)
    t = time.time()
    rates = {m: probe(m, a, runs) for m in models} if a.measure_steps else {}
    if rates:
        add_time(runs, "probe", time.time() - t)
    if rates:
        per_step = sum(a.batch / r for r in rates.values() if r)
        print(f"probe: {', '.join(f'{m} {r:.1f}' for m, r in rates.items() if r)} pairs/s; "
              f"projected training {per_step * a.steps / 60:.0f} min for {a.steps} steps", flush=True)
    if a.only_probe:
        return 0

    # 3. training (each resumes; finished runs are skipped)
    failures = {}
    for m in models if not a.report_only else []:
        out = runs / m
        t = time.time()
        try:
            miburi("flow", "train", "--model", m, "--width", str(a.width), "--norm", "batch",  # the paper's blocks
                   "--dataset", f"chairs:{a.data}:train", "--val", f"chairs:{a.data}:test", "--val-limit", "100", "--steps", str(a.steps), "--batch", str(a.batch),
                   "--crop", a.crop, "--schedule", "scaled", "--lr", str(a.lr), "--seed", str(a.seed),
                   "--val-every", str(a.val_every), "--stop-at", str(a.stop_at), "--out", str(out), "--quiet",
                   *(["--resume"] if (out / "last.ckpt").exists() else []), log=runs / f"{m}.log")
        except RuntimeError as exc:
            failures[m] = str(exc)
        add_time(runs, f"train {m}", time.time() - t)

    # 4. evaluation: Table III columns on the generated test split
    col = "Chairs-synth test"
    rows = {}
    t = time.time()
    sync_records(runs, records, models)
    for f in keep_weights(runs, Path(a.keep), models):  # FlowNetS too: Table IV compares like-trained networks
        print(f"kept {f} ({f.stat().st_size / 1e6:.1f} MB)", flush=True)
    for m in models:
        row = evaluate_cached(f"{m}@{runs / m / 'model.safetensors'}", a, records, (h, w))
        if row is not None:
            rows[m] = row
    for c in [c for c in a.classical.split(",") if c]:
        rows[c] = evaluate_cached(c, a, records, (h, w))
    times = add_time(runs, "evaluation", time.time() - t)

    # 5. docs

    cards = {m: json.loads((records / m / "card.json").read_text()) for m in rows
             if m in models and (records / m / "card.json").exists()}
    some = next(iter(cards.values()), {})
    curve = {m: c for m, c in curves(records, models).items() if c}
    step = common_step(curve)
    at = {m: c[step] for m, c in curve.items()} if step else None
    miles = ", ".join(str(round(f * a.steps)) for f in (1 / 2, 2 / 3, 5 / 6))
    lines = [
        "## Optical flow: Table III at CPU scale", "",
        f"Command: `{command.replace(' --report-only', '').strip()}` (resumable; `make results-flow`; "
        f"`--report-only` rewrites this section from the runs). Date {dt.date.today().isoformat()}, "
        f"machine: {next(iter(rows.values()), {}).get('_machine', '?')}. Training wall time per network, from "
        "each run's own clock (all slices, 1 thread, the CPU shared with one or two other jobs): "
        + ", ".join(f"{m} {wall:.0f} min for {st} steps" for m, (wall, st) in run_clock(records, models).items())
        + "".join(f"; {k} {times[k] / 60:.1f} min" for k in ("data", "evaluation") if times.get(k)) + ".", "",
        f"Data: {a.pairs} generated FlyingChairs-style pairs at {w}x{h} (Chairs is 512x384; motion scales with the "
        f"frame), split {1 - a.test_fraction:.0%} train / {a.test_fraction:.0%} test by the split file. Sintel is not "
        "available here, so Table III's Sintel columns are absent.", "",
        f"Training (identical for every network): width {a.width:g}, one schedule of {a.steps} steps of batch {a.batch}, "
        f"crop {a.crop}, Adam lr {a.lr:g} halved at {miles} (S_short's fractions), FlowNet augmentation, multi-scale "
        f"EPE loss, precision {some.get('precision', '?')}, seed {a.seed}, one torch thread. Each run is spent in "
        f"slices (`--stop-at`; each network's depth is its 'steps trained'); the learning rate is the same for every network up to step "
        f"{round(a.steps / 2)}, so validation EPE at a shared step is an equal-budget comparison.", "",
        f"| Method | EPE @ step {step or '-'} (equal budget) | steps trained | {col} EPE | boundary EPE | params | "
        f"s per pair @ {w}x{h} | train pairs/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, r in rows.items():
        rate = cards.get(k, {}).get("pairs_per_s")
        eq = f"{at[k]:.2f}" if at and k in at else "-"
        trained = str(cards[k]["steps"]) if k in cards else "-"
        lines.append(f"| {r['method']} | {eq} | {trained} | {r[col]:.2f} | {r.get(col + ' boundary', float('nan')):.2f} | "
                     f"{r['params'] / 1e6:.2f}M | {r['seconds']:.3f} | {f'{rate:.1f}' if rate else '-'} |"
                     .replace("| 0.00M |", "| - |"))
    for m in models:
        if m not in rows:
            lines.append(f"| {m} (width {a.width:g}) | not trained yet | | | | | | |")
    threads = next(iter(rows.values()), {}).get("_threads", "?")
    lines += ["", f"Equal budget: validation EPE on the whole test split, logged during training (in the training precision) at step "
              f"{step}. The other columns evaluate each network's latest exported weights ({col}; fp32) at the steps "
              f"listed. EPE over valid pixels of all test pairs; boundary = within 2 px of a flow jump > 1 px. "
              f"s = median of {a.repeats} forwards of one {w}x{h} pair after 2 warm-up, CPU, {threads} torch threads "
              f"(classical methods: OpenCV on the same CPU); 1-min load average during measurement was "
              + ", ".join(f"{r.get('_load', 0):.1f}" for r in rows.values()) + ".", ""]
    if curve:
        lines += ["Validation EPE by step (the curves of the figure below):", "",
                  "| step | " + " | ".join(curve) + " |", "|---" * (len(curve) + 1) + "|"]
        for st in sorted(set().union(*curve.values())):
            if st <= max(step or 0, a.stop_at):
                lines.append(f"| {st} | " + " | ".join(f"{c[st]:.2f}" if st in c else "-" for c in curve.values()) + " |")
        lines += ["", "![training curves](img/flow_training_curves.png)", ""]
    if rates:
        lines += ["Throughput probe before training (pairs/s, data loading and augmentation included): "
                  + ", ".join(f"{m} {r:.1f}" for m, r in rates.items() if r) + ".", ""]
    if failures:
        lines += ["Failed runs: " + "; ".join(f"{m}: {e}" for m, e in failures.items()), ""]
    lines += ["Paper claims (Chairs) checked at this scale, each on the validation EPE of its two networks at the "
              "deepest step both have reached (an equal budget per pair, on the one shared schedule); "
              "a network counts as off FlowNet's initial plateau when it is 5 % better than zero flow:", "",
              *claims(rows, col, at, curve), "",
              f"Caveat: {step} steps of batch {a.batch} are {(step or 0) * a.batch / (600_000 * 8):.2%} of the pairs S_short "
              f"(the deepest run here, {max((c['steps'] for c in cards.values()), default=0)} steps: "
              f"{max((c['steps'] for c in cards.values()), default=0) * a.batch / (600_000 * 8):.2%}) "
              f"shows a network, at width {a.width:g} (params in the table), on a generated stand-in for Chairs: "
              "the networks are far from converged, and the ranking of architectures may change with the full "
              "schedule. The paper's numbers are not expected here; what can be checked is the direction of each claim."
              + (" At this width the grouped 3x3 convolutions of the FlowNeXt blocks (32 groups over half the block's "
                 "channels) are depthwise, one channel per group, up to conv3_1: narrowing costs FlowNeXt32 more than "
                 "FlowNetS, whose plain convolutions keep their full fan-in." if a.width <= 0.25 else ""), "",
              "![speed vs accuracy](img/flow_speed_accuracy.png)"]
    refs = {k: rows[k][col] for k in ("zero", "dis-medium", "tvl1") if k in rows}
    if curve:
        plot_curves(curve, {rows[k]["method"]: v for k, v in refs.items()}, docs / "img" / "flow_training_curves.png",
                    f"test EPE during training (width {a.width:g}, lr {a.lr:g}, {a.steps}-step schedule)")
    plot(rows, col, docs / "img" / "flow_speed_accuracy.png",
         f"{col}: EPE vs CPU time per pair ({w}x{h}, width {a.width:g}, latest weights)")
    replace_section(docs / "results.md", f"{BEGIN}\n{chr(10).join(lines).rstrip()}\n{END}", begin=BEGIN, end=END)
    from miburi.utils.atomic import atomic_write_text

    # the bench's --accuracy input (`make bench` plots each method's latency against it)
    epe = {(f"{k}@{a.width:g}" if k in models else k): round(r[col], 3) for k, r in rows.items() if k != "zero"}
    atomic_write_text(docs / "results_flow_epe.json", json.dumps(
        {"metric": f"{col} EPE (px)", "values": epe}, indent=1) + "\n")
    from miburi.flow.report import write_report

    write_report({"rows": [{k: v for k, v in r.items() if not k.startswith("_")} for r in rows.values()], "datasets": [col], "limit": None,
                  "runtime": {"height": h, "width": w, "repeats": a.repeats, "warmup": 2, "threads": threads, "device": "cpu"},
                  "machine": next(iter(rows.values()), {}).get("_machine", "?"), "date": dt.date.today().isoformat()},
                 docs / "results_flow")
    print(f"wrote {docs / 'results.md'}, {docs / 'results_flow.md'}, {docs / 'results_flow.csv'} and "
          f"{docs / 'img' / 'flow_speed_accuracy.png'} in {(time.time() - t0) / 60:.1f} min", flush=True)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
