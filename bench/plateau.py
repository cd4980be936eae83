"""FlowNet's no-motion plateau, before and after the init fix (issue 19, item 1).

The five study networks train on the flow study's data and schedule (bench/results_flow.py:
Chairs-synth 256x192, crop 128x192, batch 8, Adam 3e-4, width 0.25, seed 0) with
`--weight-init flownet`, validated every 250 steps; "before" is the flow study's own runs with
PyTorch's default init (docs/records/flow/<net>/log.jsonl, validated every 1000 steps), or a
rerun of them at the same 250-step resolution with --before. A network has left the plateau at
the first validation 5 % below zero flow's EPE. Resumable (each run continues its checkpoint);
the records go to docs/records/plateau/ and the report to docs/results.md. Usage:
    nice -n 10 .venv/bin/python bench/plateau.py --threads 1 [--stop-at 2000] [--mean-loss] [--bn0] [--before] [--report-only]
        [--variants flownet-gw4,flownet-plain --only-variants]  (architecture options: 4 channels per group, plain conv1)
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
from pathlib import Path

from studylib.records import keep_run, val_curve, write_record
from studylib.runner import miburi
from studylib.sections import replace_section

REPO = Path(__file__).resolve().parents[1]
MODELS = ["flownets", "attflownext32", "flownext32", "midflownext32", "attmidflownext32"]
BEGIN, END = "<!-- plateau:begin -->", "<!-- plateau:end -->"
OFF = 0.95  # off the plateau: 5 % below zero flow


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="data/chairs_study")
    p.add_argument("--runs", default="runs/plateau")
    p.add_argument("--records", default="docs/records/plateau")
    p.add_argument("--study-records", default="docs/records/flow", help="the flow study's runs: the 'before' curves")
    p.add_argument("--results", default="docs/results.md")
    p.add_argument("--plot", default="docs/img/plateau.png")
    p.add_argument("--models", default=",".join(MODELS))
    p.add_argument("--stop-at", type=int, default=2000, help="train each network this far (resumable)")
    p.add_argument("--before", action="store_true", help="also rerun PyTorch's default init every 250 steps")
    p.add_argument("--mean-loss", action="store_true",
                   help="also the flownet init with --loss-reduction mean (every scale by its weight: coarse first)")
    p.add_argument("--bn0", action="store_true",
                   help="also --weight-init flownet-bn0 (residual blocks start as their shortcut; block networks)")
    p.add_argument("--variants", default="",
                   help="also these run tags (comma list of VARIANTS: flownet-gw4, flownet-plain, ...)")
    p.add_argument("--only-variants", action="store_true", help="skip the plain flownet-init run of each network")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--diagnose", action="store_true", help="only measure the signal spread (diagnosis.json)")
    p.add_argument("--movement", action="store_true",
                   help="only how far each run's conv weights moved from their seeded start (movement.json)")
    p.add_argument("--probe", action="store_true",
                   help="only the linear probe at init (probe.json): how much flow a linear map reads from random features")
    return p.parse_args(argv)


# run tag -> (its label in the report, the init and recipe flags it trains with)
VARIANTS = {"flownet": ("", ["--weight-init", "flownet"]),
            "flownet-mean": (" (mean loss)", ["--weight-init", "flownet", "--loss-reduction", "mean"]),
            "flownet-bn0": (" (bn0)", ["--weight-init", "flownet-bn0"]),
            "flownet-even": (" (even)", ["--weight-init", "flownet-even"]),
            "flownet-dense": (" (dense bottleneck)", ["--weight-init", "flownet", "--group-width", "1024"]),
            "flownet-gw4": (" (4 ch/group)", ["--weight-init", "flownet", "--group-width", "4"]),
            "flownet-plain": (" (plain conv1)", ["--weight-init", "flownet", "--stem", "plain"]),
            "flownet-lr1e-3": (" (lr 1e-3)", ["--weight-init", "flownet"], "0.25", "1e-3"),
            "flownet-w0.125": (" (width 0.125)", ["--weight-init", "flownet"], "0.125"),
            "flownet-w0.5": (" (width 0.5)", ["--weight-init", "flownet"], "0.5"),
            "flownet-gw4-plain": (" (plain conv1, 4 ch/group)",
                                  ["--weight-init", "flownet", "--stem", "plain", "--group-width", "4"]),
            "flownet-plain2": (" (plain conv1-conv2)", ["--weight-init", "flownet", "--stem", "plain-conv2"]),
            "flownet-plain3": (" (plain conv1-conv3_1)", ["--weight-init", "flownet", "--stem", "plain-conv3_1"]),
            "flownet-plain4": (" (plain conv1-conv4_1)", ["--weight-init", "flownet", "--stem", "plain-conv4_1"]),
            "flownet-wd0": (" (no weight decay)", ["--weight-init", "flownet", "--weight-decay", "0"]),
            "flownet-gn": (" (GroupNorm)", ["--weight-init", "flownet", "--norm", "group"]),
            "flownet-gn-mean": (" (GroupNorm, mean loss)",
                                ["--weight-init", "flownet", "--norm", "group", "--loss-reduction", "mean"]),
            "flownet-nonorm": (" (no norm)", ["--weight-init", "flownet", "--norm", "none"]),
            "flownet-plain5": (" (plain conv1-conv5_1)", ["--weight-init", "flownet", "--stem", "plain-conv5_1"]),
            "flownet-quiet": (" (quiet norms)", ["--weight-init", "flownet-quiet"]),
            "flownet-plain5-nonorm": (" (plain conv1-conv5_1, no norm)",
                                      ["--weight-init", "flownet", "--stem", "plain-conv5_1", "--norm", "none"]),
            "flownet-plain5-gn": (" (plain conv1-conv5_1, GroupNorm)",
                                  ["--weight-init", "flownet", "--stem", "plain-conv5_1", "--norm", "group"]),
            "flownet-plain6": (" (plain conv1-conv6_1: FlowNetS built as a hybrid)",
                               ["--weight-init", "flownet", "--stem", "plain-conv6_1"]),
            # flownet-plain5 again, under the fp32 this script now pins: its own tag keeps the bf16-mixed record
            "flownet-plain5-fp32": (" (plain conv1-conv5_1)", ["--weight-init", "flownet", "--stem", "plain-conv5_1"]),
            "flownet-deep-plain": (" (plain conv6-conv6_1)", ["--weight-init", "flownet", "--plain-from", "conv6"]),
            "flownet-noaug": (" (no augmentation)", ["--weight-init", "flownet", "--augment", "none"]),
            "flownet-geo": (" (geometric augmentation only)", ["--weight-init", "flownet", "--augment", "geometric"])}


def run(a, model: str, init: str) -> None:
    """One run; `init` is a run tag: the init, optionally with a recipe variant (VARIANTS)."""
    out = REPO / a.runs / f"{model}-{init}"
    cmd = ["flow", "train", "--out", str(out), "--stop-at", str(a.stop_at), "--quiet"]
    if (out / "last.ckpt").exists():
        cmd += ["--resume"]
    else:
        variant = VARIANTS.get(init, ("", ["--weight-init", init]))
        width = variant[2] if len(variant) > 2 else "0.25"
        lr = variant[3] if len(variant) > 3 else "3e-4"
        norm = [] if "--norm" in variant[1] else ["--norm", "batch"]  # the study's BatchNorm, not flow train's default
        cmd += ["--model", model, "--width", width, *variant[1], *norm,
                "--dataset", f"chairs:{a.data}:train",
                "--val", f"chairs:{a.data}:test", "--val-limit", "100", "--val-every", "250", "--steps", "20000",
                "--batch", "8", "--crop", "128x192", "--lr", lr, "--seed", "0", "--threads", str(a.threads),
                "--precision", "fp32"]  # every row's recipe: auto would pick bf16-mixed on a CPU with bf16 units
    miburi(*cmd)
    keep_records(a, model, init)


def keep_records(a, model: str, init: str) -> None:
    """A run's log (and card) into docs/records: a paused run's curve is reported as far as it goes;
    with it zero flow's EPE on the validation pairs this run saw (a regenerated set is not the one
    of older rows, and "off the plateau" is relative to zero flow on the same pairs)."""
    src, dest = REPO / a.runs / f"{model}-{init}", REPO / a.records / f"{model}-{init}"
    keep_run(src, dest)
    zero = dest / "zero.json"
    if (src / "log.jsonl").exists() and not zero.exists():  # the run trained on this machine's --data
        write_record(zero, {"data": f"chairs:{a.data}:test", "limit": 100, "epe": zero_epe(a)})


def zero_epe(a) -> float:
    """Zero flow's mean EPE over the pairs `flow train --val ... --val-limit 100` validates on."""
    from miburi.flow.data import parse_dataset_spec
    from miburi.flow.evaluate import evaluate, summarize
    from miburi.flow.methods import load_method

    ds = parse_dataset_spec(f"chairs:{a.data}:test")
    return summarize(evaluate(load_method("zero"), ds, limit=100, progress=False))["mean_epe"]


def run_zero(a, run: str, default: float) -> float:
    f = REPO / a.records / run / "zero.json"
    return json.loads(f.read_text())["epe"] if f.exists() else default


def signal(model, img1, img2) -> dict:
    """Spread (std) of the signal where the plateau lives: encoder in/out, each attention's output,
    what the evaluated (finest) predictor reads, and the first flow."""
    import torch

    seen: dict[str, float] = {}
    hooks = []
    finest = model.head.stages[-1].predict if hasattr(model.head, "stages") else model.head.pr0.predict
    for name, mod in model.named_modules():
        if name in ("encoder.conv1", "encoder.conv6_1") or type(mod).__name__ == "Attention":
            hooks.append(mod.register_forward_hook(lambda m_, i, o, k=name: seen.__setitem__(k, float(o.std()))))
    hooks.append(finest.register_forward_hook(lambda m_, i, o: seen.__setitem__("finest_input", float(i[0].std()))))
    with torch.no_grad():
        out = model(img1, img2)
    for h in hooks:
        h.remove()
    att = [v for k, v in seen.items() if k not in ("encoder.conv1", "encoder.conv6_1", "finest_input")]
    return {"conv1": seen["encoder.conv1"], "conv6_1": seen["encoder.conv6_1"], "finest_input": seen["finest_input"],
            "attention_outputs": att, "flow_std": float(out["flow"].std())}


def diagnose(a) -> None:
    """Signal spread at init (both inits) and in the study's trained weights, on real test pairs."""
    import torch

    from miburi.flow.data import parse_dataset_spec
    from miburi.flow.models import create_model
    from miburi.flow.weights import load_into, read_card
    from miburi.utils.atomic import atomic_write_text

    torch.set_num_threads(a.threads)
    test = parse_dataset_spec(f"chairs:{a.data}:test")
    pairs = [test[i] for i in range(4)]
    img1, img2 = torch.stack([p[0] for p in pairs]), torch.stack([p[1] for p in pairs])
    result = {}
    for m in a.models.split(","):
        row = {}
        for init in ("torch", "flownet"):
            torch.manual_seed(0)
            # BatchNorm in training mode: the signal the first steps learn from
            row[f"init_{init}"] = signal(create_model(m, width=0.25, init=init).train(), img1, img2)
        weights = REPO / "models" / "flow" / "study" / f"{m}.safetensors"
        if weights.exists():
            card = read_card(weights)
            net = load_into(create_model(m, width=card["width"], init="torch"), weights).float().eval()
            row["study_weights"] = {**signal(net, img1, img2), "steps": card.get("steps"), "init": "torch"}
        result[m] = row
    path = REPO / a.records / "diagnosis.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps({"date": dt.date.today().isoformat(), "machine": _machine(),
                                        "data": f"chairs:{a.data}:test, pairs 0-3", "networks": result}, indent=1))
    print(f"{path}: written")


def movement(a) -> None:
    """|w - w0| / |w0| of every conv weight of each run in --runs (w0 rebuilt from the run's seed, init
    and options): a layer the loss pulls one way moves far; one that only takes Adam's noisy steps
    moves ~ lr * sqrt(steps) per weight whatever the loss."""
    import torch

    from miburi.flow.models import create_model
    from miburi.flow.train.checkpoint import load_checkpoint
    from miburi.utils.atomic import atomic_write_text

    result = {}
    for run in sorted((REPO / a.runs).glob("*/last.ckpt")):
        ckpt = load_checkpoint(run)
        cfg = ckpt["config"]
        if cfg.get("init"):  # fine-tuned: no seeded start to compare with
            continue
        torch.manual_seed(int(cfg.get("seed", 0)))
        start = create_model(ckpt["model"], width=float(ckpt["width"]), init=cfg.get("weight_init", "torch"),
                             **ckpt.get("arch", {})).state_dict()
        moved = {k: float((v.float() - start[k]).norm() / start[k].norm()) for k, v in ckpt["state_dict"].items()
                 if v.ndim == 4 and start[k].norm() > 0}
        enc = sorted(v for k, v in moved.items() if k.startswith("encoder."))
        head = sorted(v for k, v in moved.items() if not k.startswith("encoder."))
        result[run.parent.name] = {"step": int(ckpt["step"]), "lr": cfg.get("lr"),
                                   "encoder": {"median": round(enc[len(enc) // 2], 3), "min": round(enc[0], 3),
                                               "max": round(enc[-1], 3)},
                                   "head": {"median": round(head[len(head) // 2], 3)}}
        print(run.parent.name, result[run.parent.name])
    path = REPO / a.records / "movement.json"
    atomic_write_text(path, json.dumps({"date": dt.date.today().isoformat(), "machine": _machine(), "runs": result},
                                       indent=1))
    print(f"{path}: written")


PROBED = ["flownets", "flownetres", "flownetinc", "flownext32", "flownext32:stem=plain", "flownext32:group_width=4"]


def probe(a, pairs: int = 160, held_out: int = 40) -> None:
    """Ridge regression from each random-init encoder's features (training-mode BatchNorm, two seeds)
    to the flow averaged to their grid, fitted on the first pairs and scored on the held-out rest: if
    one family's random features already carried motion, it would start with a signal the others lack."""
    import torch
    import torch.nn.functional as F

    from miburi.flow.data import parse_dataset_spec
    from miburi.flow.models import create_model
    from miburi.utils.atomic import atomic_write_text

    torch.set_num_threads(a.threads)
    ds = parse_dataset_spec(f"chairs:{a.data}:train")
    items = [ds[i] for i in range(pairs)]
    crop = (..., slice(32, 160), slice(32, 224))  # 128x192, the training crop
    x = torch.cat([torch.stack([it[0][crop] for it in items]), torch.stack([it[1][crop] for it in items])], 1) - 0.5
    flow = torch.stack([it[2][crop] for it in items])
    fit = pairs - held_out
    result = {}
    for spec in PROBED:
        name, *opts = spec.split(":")
        arch = {k: int(v) if v.isdigit() else v for k, v in (o.split("=") for o in opts)}
        row: dict[str, list[float]] = {}
        for seed in (0, 1):
            torch.manual_seed(seed)
            net = create_model(name, width=0.25, init="flownet", **arch).train()
            with torch.no_grad():
                chunks = [net.encoder(x[i:i + 16]) for i in range(0, pairs, 16)]
            for level, stride in (("conv2", 4), ("conv3_1", 8), ("conv4_1", 16)):
                f = torch.cat([c[level] for c in chunks]).permute(0, 2, 3, 1)
                g = F.avg_pool2d(flow, stride).permute(0, 2, 3, 1)
                xf, yf = f[:fit].reshape(-1, f.shape[-1]), g[:fit].reshape(-1, 2)
                mu, sd = xf.mean(0), xf.std(0) + 1e-6

                def design(t):
                    t = (t.reshape(-1, f.shape[-1]) - mu) / sd
                    return torch.cat([t, torch.ones(len(t), 1)], 1)

                X = design(f[:fit])
                w = torch.linalg.solve(X.T @ X + 10.0 * torch.eye(X.shape[1]), X.T @ yf)
                yt = g[fit:].reshape(-1, 2)
                err = ((design(f[fit:]) @ w - yt) ** 2).sum()
                row.setdefault(level, []).append(round(float(1 - err / ((yt - yf.mean(0)) ** 2).sum()), 4))
        result[spec] = row
        print(spec, row)
    path = REPO / a.records / "probe.json"
    atomic_write_text(path, json.dumps({"date": dt.date.today().isoformat(), "machine": _machine(),
                                        "data": f"chairs:{a.data}:train, pairs 0-{pairs - 1}, crop 128x192, "
                                                f"fitted on {fit}, R^2 on the last {held_out}; seeds 0 and 1",
                                        "r2": result}, indent=1))
    print(f"{path}: written")


def left_at(points: dict[int, float], zero: float) -> int | None:
    return next((s for s in sorted(points) if points[s] <= OFF * zero), None)


def _left(step, points) -> str:
    return f"{step}" if step is not None else f"not in {max(points)}" if points else "–"


def reported(a) -> list[str]:
    """--models, then every other network with a run in the records: a run of one network (an
    ablation beside the study's five) never drops the others' rows from the table."""
    recorded = sorted({d.name.split("-", 1)[0] for d in (REPO / a.records).glob("*-*") if d.is_dir()})
    return list(dict.fromkeys([*a.models.split(","), *recorded]))


def report(a) -> str:
    zero = json.loads((REPO / a.study_records / "eval" / "zero.json").read_text())["Chairs-synth test"]
    rows, curves = [], {}
    for m in reported(a):
        before = val_curve(REPO / a.records / f"{m}-torch" / "log.jsonl") or val_curve(REPO / a.study_records / m / "log.jsonl")
        resolution = 250 if (REPO / a.records / f"{m}-torch" / "log.jsonl").exists() else 1000
        for tag, (what, *_) in VARIANTS.items():
            after = val_curve(REPO / a.records / f"{m}-{tag}" / "log.jsonl")
            if tag == "flownet":
                curves[m] = (before, after)
            elif tag != "flownet-mean" and after:  # the encoder options
                curves[f"{m}{what}"] = ({}, after)
            if not after:
                continue
            deepest = max(after)
            own = run_zero(a, f"{m}-{tag}", zero)
            b_left, f_left = left_at(before, zero), left_at(after, own)
            shared = max((s for s in before if s in after), default=None)
            card = REPO / a.records / f"{m}-{tag}" / "card.json"
            precision = json.loads(card.read_text()).get("precision") if card.exists() else None
            mixed = f" [{precision}]" if precision not in (None, "32-true") else ""  # not the fp32 recipe of the rest
            rows.append(f"| {m}{what}{mixed} | {_left(b_left, before)} (every {resolution}) | {_left(f_left, after)} | {own:.2f} | "
                        + (f"{before[shared]:.2f} / {after[shared]:.2f} at {shared}" if shared else "–")
                        + f" | {after[deepest]:.2f} at {deepest} |")
    plot(a, curves, zero)
    date = dt.date.today().isoformat()
    return "\n".join([
        BEGIN, "", f"Produced by `python bench/plateau.py` ({date}; {_machine()}); zero flow {zero:.2f} px, "
        f"off the plateau at <= {OFF * zero:.2f}. Same data, schedule, batch and seed; only the init "
        "or the marked option differs (rows marked mean loss: also `--loss-reduction mean`; bn0: `--weight-init flownet-bn0`, each residual block "
        "starting as its shortcut; 4 ch/group: `--group-width 4`, every grouped conv with at least 4 channels per group; plain "
        "conv1: `--stem plain`, FlowNetS's 7x7 conv as the first layer; dense bottleneck: `--group-width 1024`, no "
        "grouping; even: `--weight-init flownet-even`, every conv before a BatchNorm at one weight scale; plain "
        "conv1-STAGE: `--stem plain-STAGE`, every stage through STAGE FlowNetS's plain conv and the network's "
        "blocks after it; no / geometric augmentation: `--augment none` / `geometric`; no weight decay: "
        "`--weight-decay 0`; GroupNorm / no norm: `--norm group` / `none`, the blocks' BatchNorm replaced; quiet norms: "
        "`--weight-init flownet-quiet`, every norm layer's scale starting at 0.2; plain conv6-conv6_1: `--plain-from conv6`, "
        "the 1/64 stage FlowNetS's plain convs and the network's blocks before it).", "",
        "| network | before (PyTorch init): steps to leave | after (`--weight-init flownet`) | zero flow, the run's "
        "validation pairs | val EPE before / after, same step | after, deepest |", "|---|---|---|---|---|---|", *rows, "",
        f"![plateau curves]({os.path.relpath(REPO / a.plot, (REPO / a.results).parent)})", "", END])


def plot(a, curves, zero) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (m, (before, after)) in enumerate(curves.items()):
        colour = f"C{i}"
        if before:
            ax.plot(sorted(before), [before[s] for s in sorted(before)], "--", color=colour, alpha=0.6)
        if after:
            ax.plot(sorted(after), [after[s] for s in sorted(after)], "-o", ms=3, color=colour, label=m)
    ax.axhline(zero, color="k", lw=0.8)
    ax.axhline(OFF * zero, color="k", lw=0.8, ls=":")
    ax.set_xlabel("step"), ax.set_ylabel("val EPE (px)"), ax.set_xlim(0, a.stop_at * 1.5)
    ax.set_title("dashed: PyTorch init; solid: flownet init; lines: zero flow, -5 %")
    ax.legend(fontsize=8)
    fig.tight_layout()
    (REPO / a.plot).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(REPO / a.plot, dpi=110)


def _machine() -> str:
    from miburi.flow.train.export import machine_description

    return machine_description()


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.diagnose:
        diagnose(a)
        return 0
    if a.probe:
        probe(a)
        return 0
    if a.movement:
        movement(a)
        return 0
    if not a.report_only:
        os.environ["OMP_NUM_THREADS"] = str(a.threads)  # every miburi stage inherits it
        extra = [v for v in a.variants.split(",") if v]
        unknown = [v for v in extra if v not in VARIANTS]
        if unknown:
            raise SystemExit(f"unknown --variants {', '.join(unknown)}; known: {', '.join(VARIANTS)}")
        for m in a.models.split(","):
            if not a.only_variants:
                run(a, m, "flownet")
            for v in extra:
                run(a, m, v)
            if a.mean_loss:
                run(a, m, "flownet-mean")
            if a.bn0 and m != "flownets":  # FlowNetS has no residual blocks
                run(a, m, "flownet-bn0")
            if a.before:
                run(a, m, "torch")
    for m in a.models.split(","):
        for init in (*VARIANTS, "torch"):
            keep_records(a, m, init)
    replace_section(REPO / a.results, report(a), begin=BEGIN, end=END, heading="### The no-motion plateau (issue 19)")
    print(f"{a.results}: plateau section written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
