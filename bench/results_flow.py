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

from studylib.runner import miburi
from studylib.sections import replace_section

from miburi.flow.models import model_info

REPO = Path(__file__).resolve().parents[1]
MODELS = ["flownets", "flownext32", "attflownext32", "midflownext32", "attmidflownext32"]
CLASSICAL = ["tvl1", "dis-medium", "dis-fast", "farneback", "zero"]  # zero flow: the no-learning floor
BEGIN, END = "<!-- flow-results:begin -->", "<!-- flow-results:end -->"
# Table III of the paper (Chairs EPE), for the claims check
PAPER_CHAIRS = {"flownets": 2.71, "flownext32": 2.58, "attflownext32": 1.94, "midflownext32": 1.74, "attmidflownext32": 1.51}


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




def probe(model: str, a, runs: Path) -> float | None:
    """Training pairs/s of `model` from a short real run (warm-up steps excluded)."""
    out = runs / "probe" / model
    log = out / "log.jsonl"
    if not log.exists() or len(log.read_text().splitlines()) < a.measure_steps:
        if out.exists():
            for f in out.iterdir():
                f.unlink()
        miburi("flow", "train", "--model", model, "--width", str(a.width), "--dataset", f"chairs:{a.data}:train",
               "--steps", str(a.measure_steps), "--batch", str(a.batch), "--crop", a.crop, "--log-every", "1",
               "--ckpt-every", str(a.measure_steps), "--seed", str(a.seed), "--out", str(out), "--quiet",
               log=runs / "probe.log")
    rows = [json.loads(x) for x in log.read_text().splitlines() if '"loss"' in x]
    warm = min(3, len(rows) - 2)
    if len(rows) < 2:
        return None
    dt_s = rows[-1]["seconds"] - rows[warm]["seconds"]
    return a.batch * (len(rows) - 1 - warm) / dt_s if dt_s > 0 else None


def evaluate_cached(spec: str, a, records: Path, runtime_hw) -> dict | None:
    """Table III columns of one method, cached in the records; a network is evaluated again when
    its weights have trained further than the cached row (the card's steps), and its record stands
    in when this machine no longer has the weights."""
    from miburi.flow.report import build_report
    from miburi.flow.train.export import machine_description
    from miburi.flow.weights import read_card
    from miburi.utils.atomic import atomic_write_text

    key = spec.split("@")[0]
    cache = records / "eval" / f"{key}.json"
    weights = Path(spec.split("@")[1]) if "@" in spec else None
    row = json.loads(cache.read_text()) if cache.exists() else None
    if weights is not None and not weights.exists():
        return row
    stamp = read_card(weights).get("steps", 0) if weights else 0
    if row is not None and (stamp < row.get("_stamp", 0) or
                            (stamp == row.get("_stamp") and row.get("_machine") == machine_description())):
        return row  # a deeper recorded run wins; a row timed on another machine is timed again here
    rep = build_report([spec], [f"Chairs-synth test=chairs:{a.data}:test"], runtime_hw=runtime_hw,
                       repeats=a.repeats, warmup=2, progress=False)
    row = rep["rows"][0]
    row.update(_stamp=stamp, _machine=rep["machine"], _load=os.getloadavg()[0], _threads=rep["runtime"]["threads"],
               _date=dt.date.today().isoformat())
    atomic_write_text(cache, json.dumps(row, indent=1) + "\n")
    return row


def keep_weights(runs: Path, keep: Path, models: list[str]) -> list[Path]:
    """fp16 copy of each run's exported weights (with its card) where the copy is older or missing,
    so a machine without runs/ still has the study's networks (Table IV's rows use them)."""
    import torch

    from miburi.flow.weights import load_state, read_card, save_state

    kept = []
    for m in models:
        src = runs / m / "model.safetensors"
        dst = keep / f"{m}.safetensors"
        if not src.exists():
            continue
        card = read_card(src)
        if dst.exists() and read_card(dst).get("steps", 0) >= card.get("steps", 0):
            continue  # the kept copy is as deep or deeper (e.g. from a longer run on another machine)
        keep.mkdir(parents=True, exist_ok=True)
        save_state(load_state(src), dst, {**card, "dtype": "float16", "kept_from": str(src)}, dtype=torch.float16)
        kept.append(dst)
    return kept


def sync_records(runs: Path, records: Path, models: list[str]) -> None:
    """Copy each run's log and card into the records when the run is at least as far as they are."""
    import shutil

    def last_step(log: Path) -> int:
        lines = log.read_text().splitlines() if log.exists() else []
        return int(json.loads(lines[-1])["step"]) if lines else -1

    for m in models:
        log, card = runs / m / "log.jsonl", runs / m / "model.json"
        if log.exists() and last_step(log) >= last_step(records / m / "log.jsonl"):
            (records / m).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(log, records / m / "log.jsonl")
            if card.exists():
                shutil.copyfile(card, records / m / "card.json")


def curves(runs: Path, models: list[str]) -> dict[str, dict[int, float]]:
    """Validation EPE by step of each run (the whole test split, logged during training)."""
    out = {}
    for m in models:
        log = runs / m / "log.jsonl"
        if log.exists():
            rows = [json.loads(x) for x in log.read_text().splitlines() if '"val_epe"' in x]
            out[m] = {int(r["step"]): float(r["val_epe"]) for r in rows}
    return out


def run_clock(runs: Path, models: list[str]) -> dict[str, tuple[float, int]]:
    """(training minutes, last step) of each run, from its log's cumulative clock."""
    out = {}
    for m in models:
        log = runs / m / "log.jsonl"
        rows = [json.loads(x) for x in log.read_text().splitlines() if '"seconds"' in x] if log.exists() else []
        if rows:
            out[m] = (rows[-1]["seconds"] / 60, int(rows[-1]["step"]))
    return out


def common_step(curve: dict[str, dict[int, float]]) -> int | None:
    """The deepest step every network has a validation point at: the equal-budget comparison."""
    shared = set.intersection(*(set(c) for c in curve.values())) if curve else set()
    return max(shared) if shared else None


NAMES = {m: model_info(m).paper_name for m in MODELS}
# Table III's runtime (s, TITAN X) and parameters (M), for the paper's cost claims (Sec. IV-A):
# attention makes the network faster and smaller, midway faster but larger, both together slower
PAPER_COST = {m: (model_info(m).paper_seconds, model_info(m).paper_params / 1e6) for m in MODELS}


def cost_claims(rows: dict[str, dict]) -> list[str]:
    """Runtime and size claims against FlowNeXt32: independent of training, so testable now."""
    base = rows.get("flownext32")
    out = []
    for k in ("attflownext32", "midflownext32", "attmidflownext32"):
        if base is None or k not in rows:
            continue
        for what, i, here, there, unit, scale in (
                ("runtime", 0, rows[k]["seconds"], base["seconds"], "ms", 1000),
                ("parameters", 1, rows[k]["params"], base["params"], "M", 1e-6)):
            p_a, p_b = PAPER_COST[k][i], PAPER_COST["flownext32"][i]
            word = "lowers" if p_a < p_b else "raises"
            verdict = "holds" if (here < there) == (p_a < p_b) else "does not hold"
            out.append(f"- {NAMES[k]} {word} {what} vs FlowNeXt32 (paper {p_a:g} vs {p_b:g}"
                       f"{' s' if i == 0 else 'M'}): here {here * scale:.{1 if i else 0}f} vs "
                       f"{there * scale:.{1 if i else 0}f} {unit} -> **{verdict}**")
    return out


def claims(rows: dict[str, dict], col: str, at: dict[str, float] | None = None,
           curve: dict[str, dict[int, float]] | None = None) -> list[str]:
    """The paper's Chairs claims, each checked against this run's numbers (not asserted).

    `curve`: validation EPE by step; each claim compares its two networks at the deepest step both
    have reached (an equal budget per pair, so two networks trained further are compared there).
    `at`: otherwise, each network's EPE at one equal-budget step; without either, the final weights'.
    """
    def epe(k):
        if at is not None and k in MODELS:
            return at.get(k)
        return rows.get(k, {}).get(col)

    out = []
    checks = [
        ("stronger extractor: FlowNeXt32 beats FlowNetS on Chairs", "flownext32", "flownets"),
        ("attention: AttFlowNeXt32 beats FlowNeXt32", "attflownext32", "flownext32"),
        ("midway: MidFlowNeXt32 beats FlowNeXt32", "midflownext32", "flownext32"),
        ("attention + midway: AttMidFlowNeXt32 beats FlowNeXt32", "attmidflownext32", "flownext32"),
        ("attention + midway: AttMidFlowNeXt32 beats MidFlowNeXt32", "attmidflownext32", "midflownext32"),
    ]
    zero = epe("zero")

    for text, a_, b_ in checks:
        shared = set(curve.get(a_, {})) & set(curve.get(b_, {})) if curve else set()
        if shared:
            step = max(shared)
            ea, eb, where = curve[a_][step], curve[b_][step], f" at step {step}"
        else:
            ea, eb, where = epe(a_), epe(b_), ""
        if ea is None or eb is None:
            out.append(f"- {text}: not measured")
            continue
        head = f"- {text} (paper {PAPER_CHAIRS[a_]:.2f} vs {PAPER_CHAIRS[b_]:.2f}): here {ea:.2f} vs {eb:.2f}{where}"
        left = [k for k, e in ((a_, ea), (b_, eb)) if zero is None or e < 0.95 * zero]
        if not left:
            out.append(f"{head} -> **not testable**: both networks are within 5 % of zero flow ({zero:.2f}), i.e. "
                       "still on the initial plateau where they predict little motion")
            continue
        paper = PAPER_CHAIRS[a_] < PAPER_CHAIRS[b_]
        verdict = "holds" if (ea < eb) == paper else "does not hold"
        if len(left) == 1:
            stuck = b_ if left == [a_] else a_
            out.append(f"{head} -> **{verdict} at this budget** only in the sense that {NAMES[left[0]]} left the "
                       f"initial plateau sooner; {NAMES[stuck]} is still within 5 % of zero flow ({zero:.2f}), so the "
                       "converged ranking is untested")
            continue
        out.append(f"{head} -> **{verdict}** at this scale")
    out += cost_claims(rows)
    nets = [k for k in MODELS if epe(k) is not None and k in rows]
    if epe("zero") is not None and nets:
        gains = ", ".join(f"{rows[k]['method'].split(' (')[0]} {100 * (1 - epe(k) / epe('zero')):+.0f} %" for k in nets)
        out.append(f"- learnt beyond predicting no motion (EPE change vs zero flow {epe('zero'):.2f}"
                   f"{' at the step every network has reached' if at is not None else ''}; negative = worse): {gains}")
    classical = [k for k in rows if k not in MODELS and k != "zero" and rows[k].get(col) is not None]
    if nets and classical:
        final = lambda k: rows[k][col]  # noqa: E731 - each method's latest weights, not an equal budget
        best_net = min(nets, key=final)
        best_cl = min(classical, key=final)
        fastest_net = min(nets, key=lambda k: rows[k]["seconds"])
        out.append(f"- deep vs classical accuracy: best network {rows[best_net]['method']} {final(best_net):.2f} "
                   f"(latest weights, {rows[best_net].get('_stamp', '?')} steps), best classical "
                   f"{rows[best_cl]['method']} {final(best_cl):.2f}")
        tv = rows.get("tvl1")
        if tv:
            out.append(f"- deep flow is faster than TV-L1 (the paper's premise): {rows[fastest_net]['method']} "
                       f"{rows[fastest_net]['seconds'] * 1000:.0f} ms vs TV-L1 {tv['seconds'] * 1000:.0f} ms -> "
                       f"**{'holds' if rows[fastest_net]['seconds'] < tv['seconds'] else 'does not hold'}**")
    return out


def plot(rows: dict[str, dict], col: str, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for key, r in rows.items():
        if r.get(col) is None:
            continue
        if key == "zero":  # no runtime to place on a log axis: a reference line
            ax.axhline(r[col], color="grey", ls="--", lw=1)
            ax.annotate(f"zero flow {r[col]:.2f}", (0.01, r[col]), xycoords=("axes fraction", "data"), fontsize=7,
                        xytext=(0, 3), textcoords="offset points", color="grey")
            continue
        deep = key in MODELS
        ax.scatter(r["seconds"] * 1000, r[col], marker="o" if deep else "s", color="tab:blue" if deep else "tab:orange")
        order = sorted((k for k in rows if k in MODELS), key=lambda k: rows[k]["seconds"])
        nudge = (4, 5) if not deep or order.index(key) % 2 == 0 else (4, -11)  # neighbours alternate above/below
        ax.annotate(r["method"].split(" (width")[0], (r["seconds"] * 1000, r[col]), fontsize=7,
                    xytext=nudge, textcoords="offset points")
    ax.set_xscale("log")
    ax.set_xlabel("CPU time per pair (ms, log scale)")
    ax.set_ylabel(f"EPE on {col} (px)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_curves(curve: dict[str, dict[int, float]], refs: dict[str, float], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for m, c in curve.items():
        steps = sorted(c)
        ax.plot(steps, [c[k] for k in steps], marker="o", ms=3, label=m)
    for (name, v), color in zip(refs.items(), ("grey", "tab:orange", "tab:red", "tab:green")):
        ax.axhline(v, color=color, ls="--", lw=1)
        ax.annotate(f"{name} {v:.2f}", (1.0, v), xycoords=("axes fraction", "data"), fontsize=7, ha="right",
                    xytext=(0, 3), textcoords="offset points", color=color)
    ax.set_xlabel("training step (batch 8)")
    ax.set_ylabel("test EPE (px)")
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def add_time(runs: Path, stage: str, seconds: float) -> dict:
    """Wall seconds per stage summed over every invocation (reruns skip finished work)."""
    from miburi.utils.atomic import atomic_write_text

    path = runs / "study_times.json"
    times = json.loads(path.read_text()) if path.exists() else {}
    times[stage] = times.get(stage, 0.0) + seconds
    atomic_write_text(path, json.dumps(times, indent=1))
    return times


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
            miburi("flow", "train", "--model", m, "--width", str(a.width), "--dataset", f"chairs:{a.data}:train",
                   "--val", f"chairs:{a.data}:test", "--val-limit", "100", "--steps", str(a.steps), "--batch", str(a.batch),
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
