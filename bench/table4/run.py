"""Building a row: each stage is a `miburi` command in a subprocess (its own threads, its own
log), and each resumes, so a killed study picks up where it stopped."""

from __future__ import annotations

import json
import time
from pathlib import Path

from studylib.runner import side_by_side as miburi_side_by_side

from miburi.gesture import compare

from .catalog import BNI, E2E, FT, NETWORKS, REPO, V2, V2_FLAGS, reads_exact

SHIPPED = REPO / "models" / "flow"  # where a network trained for gestures ships (bench/gesture_flow.py)


def miburi(*args: str, log: Path) -> None:
    miburi_side_by_side([list(args)], log=log)  # looked up here: the tests replace this module's runner


def study_weights(net: str, a) -> Path | None:
    """The flow study's weights of `net`: this machine's run, else the copy kept in git, else the shipped one."""
    shipped = REPO / "models" / "flow" / f"{net}_w0.25_chairs-synth.safetensors"  # FlowNetS's 20k-step run
    for f in (REPO / a.flow_runs / net / "model.safetensors", REPO / a.flow_kept / f"{net}.safetensors", shipped):
        if f.exists():
            return f
    return None


def gesture_flow_weights(net: str, runs: Path) -> Path | None:
    """The gesture-trained `net` if there is one already: the shipped network, else this machine's run."""
    for f in (SHIPPED / f"{net}_w0.25_gestures.safetensors", runs / "flow_ft" / net / "model.safetensors"):
        if f.exists():
            return f
    return None


def gesture_flow(net: str, a, runs: Path) -> Path | None:
    """The study's `net` trained for gesture motion: the shipped gesture network if `net` is it
    (models/flow/NET_w0.25_gestures, from bench/gesture_flow.py), else fine-tuned here (`flow
    train --init`) on the training split's frame pairs and exact flow, validated on rep 4 of the
    same people (never on the unseen ones); resumes."""
    if (ready := gesture_flow_weights(net, runs)) is not None:
        return ready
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
    if row == "exact":  # the generator's flow, read from its ground truth at the same size and pooling
        return ["--flow", "exact", "--size", a.size, "--pool", str(a.pool)]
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
    the network its flow came from (flow_args: the study's weights, or an -ft row's gesture-trained
    ones; a -k7l10 row keeps its recognizer's recipe), --e2e-epochs of frames decoded on the fly;
    the flow keeps an EPE term to the generated set's exact flow."""
    base = row[: -len(E2E)]
    recipe = V2_FLAGS if base.endswith(V2) else []
    fa = flow_args(base.removesuffix(V2), a, runs)
    if fa is None:
        return None
    net, weights = fa[1], fa[fa.index("--weights") + 1]
    init = runs / "tsn" / base
    if not (init / "card.json").exists():  # runs/ did not survive: the fixed row's record does not hold its model
        print(f"{row}: starts from {init}, not on this machine; build it with --rows {base},{row} --rerun {base}", flush=True)
        return None
    model = runs / "tsn" / row
    t0 = time.time()
    if not (model / "card.json").exists():
        resume = ["--resume"] if (model / "train" / "last.ckpt").exists() else []
        miburi("gesture", "train", "--dataset", f"miburi:{a.data}:train", "--flow", net, "--flow-weights", str(weights),
               "--flow-size", a.size, "--flow-pool", str(a.pool), "--end-to-end", "--init", str(init), *recipe,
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
    if row.endswith(V2):  # the same flow cache as its fixed-flow row, the new recognizer's recipe
        flow, backbone = row[: -len(V2)], [*backbone, *V2_FLAGS]
    if row.endswith(BNI):  # same flow cache and recipe, the paper's backbone at the small one's 112 px crops
        flow, backbone, epochs = row[: -len(BNI)], ["--backbone", "bninception", "--input-size", "112"], a.bni_epochs
    fa = flow_args(flow, a, runs)
    if fa is None:
        return None
    cache, model = runs / "cache" / flow, runs / "tsn" / row
    t0 = time.time()
    extract_cache(a.data, fa, cache, a, log=runs / f"{row}.log")
    weights = fa[fa.index("--weights") + 1] if "--weights" in fa else None
    if not (model / "card.json").exists():  # a killed run continues from its checkpoint
        resume = ["--resume"] if (model / "train" / "last.ckpt").exists() else []
        miburi("gesture", "train", "--dataset", f"miburi:{a.data}:train", "--flow", f"cache:{cache}",
               *(["--flow-weights", weights] if weights else []), *backbone, "--optimizer", "adam", "--epochs", str(epochs),
               "--out", str(model), "--quiet", *resume, log=runs / f"{row}.log")
    if reads_exact(row):  # no method computes it from frames: the unseen people are scored on a cache too
        extract_cache(a.unseen, fa, runs / "cache" / "exact-unseen", a, log=runs / f"{row}.log")
    scores = evaluate(model, a, runs, row)  # before build_s: the evaluations are part of the build
    return {"row": row, "model": str(model), "backbone": backbone[1], "epochs": epochs, "build_s": time.time() - t0,
            **({"flow_method": fa[1]} if flow == "tvl1" else {}), **trained(model), **scores}


def extract_cache(data: str, fa: list[str], cache: Path, a, *, log: Path) -> None:
    """A set's flow cache (in shards side by side with --workers); finished clips are skipped."""
    extract = ["gesture", "extract-flow", "--dataset", f"miburi:{data}:all", *fa, "--format", "npy", "--out", str(cache),
               *(["--threads", str(a.threads)] if a.threads else []), "--quiet"]
    shards = [[*extract, "--shard", f"{k}/{a.workers}"] for k in range(a.workers)] if a.workers > 1 else [extract]
    miburi_side_by_side(shards, log=log)


def trained(model: Path) -> dict:
    """What training cost, from the model card: the backbone comparison weighs accuracy against it."""
    if not (model / "card.json").exists():
        return {}
    card = json.loads((model / "card.json").read_text())
    return {"train_seconds": card.get("train_seconds"), "steps": card.get("steps")}


def evaluate(model: Path, a, runs: Path, row: str) -> dict:
    """Both test sets (side by side with --workers 2); each evaluation is cached by its JSON. An
    oracle row reads its flow from caches (the time is then the TSN's alone); others compute it."""
    sets = {"test": f"miburi:{a.data}:test", "unseen": f"miburi:{a.unseen}:all"}
    res = {name: runs / "eval" / f"{row}.{name}" for name in sets}
    caches = {"test": runs / "cache" / "exact", "unseen": runs / "cache" / "exact-unseen"} if reads_exact(row) else None
    cached = lambda name: ["--flow-cache", str(caches[name])] if caches else []  # noqa: E731
    todo = [["gesture", "eval", "--dataset", spec, "--checkpoint", str(model), "--json", f"{res[name]}.json",
             "--confusion", f"{res[name]}.png", *cached(name), "--quiet"]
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
