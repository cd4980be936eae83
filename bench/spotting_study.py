"""Live spotting on scripted scenes: does a model command each gesture once, and nothing else?

    .venv/bin/python bench/spotting_study.py --model models/gesture --model runs/recognizer/partial-none
    .venv/bin/python bench/spotting_study.py --report-only

Clip accuracy says nothing of the stream: a classifier that names a half-done gesture makes the
spotter command it early and then again. Each scene is one generated person doing all ten
gestures and three non-gestures in a row at the camera's 640x480, streamed through
`miburi.robot.app.run_live` as fast as it goes (every frame; the same decisions as in real time
when the CPU keeps up) with the demo's spotting (`DEMO_SPOTTING`), and scored as the demo
scores. Validation people (generator seed 2) choose models and settings; the unseen people
(seed 1) are reported. Scenes are rendered once into runs/spotting/; a model's record goes to
docs/records/spotting/<name>.json and the table to docs/results_spotting.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import functools
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "records" / "spotting"
REPORT = ROOT / "docs" / "results_spotting.md"
SCENES_DIR = ROOT / "runs" / "spotting"
SCRIPT = ("pick-bag,drop-bag,none:scratch,follow-me,stop-follow-me,bring-drink,none:distractor,bring-food,"
          "on-the-left,on-the-right,none:walk,yes,no")
SCENES = {"val": (2, (1, 2, 3, 4, 5, 6)), "unseen": (1, (1, 2, 3, 4, 5, 6))}  # set -> (generator seed, users)
SIZE = (640, 480)


def scene(seed: int, user: int) -> tuple[Path, list]:
    from miburi.gesture.synth.sequence import Scripted, parse_script, render_sequence
    from miburi.utils.atomic import atomic_write_text

    video = SCENES_DIR / f"s{seed}_u{user}.mp4"
    meta = video.with_suffix(".json")
    if not (video.exists() and meta.exists()):
        SCENES_DIR.mkdir(parents=True, exist_ok=True)
        print(f"rendering seed {seed} user {user} ...", file=sys.stderr, flush=True)
        timeline = render_sequence(parse_script(SCRIPT), video, seed=seed, user=user, size=SIZE)
        atomic_write_text(meta, json.dumps([vars(s) for s in timeline]) + "\n")
    return video, [Scripted(**s) for s in json.loads(meta.read_text())]


def _scored(scene: str, timeline: list, messages: list[dict], window: float) -> dict:
    from miburi.live.score import score

    outcomes, stray = score(timeline, messages, lookback=window)
    return {"scene": scene, "outcomes": [dict(vars(o), verdict=o.verdict) for o in outcomes],
            "correct": sum(o.correct for o in outcomes), "scripted": len(outcomes), "stray": len(stray)}


def spot(model: str, video: Path, timeline: list, threads: int) -> dict:
    """The scene through `run_live`; every window's probabilities are kept beside its commands
    (runs/spotting/probs/), so other spotting settings can be replayed without the network."""
    import numpy as np

    from miburi.robot.app import DEMO_SPOTTING, LiveConfig, run_live
    from miburi.utils.atomic import atomic_path

    name = f"{Path(model).name}_{video.stem}"
    probs = SCENES_DIR / "probs" / f"{name}.npz"
    if _fresh(model, probs):
        from miburi.live.recognizer import load_recognizer
        from miburi.robot.app import spotting_settings

        settings = spotting_settings(LiveConfig(source=str(video), model=model, **DEMO_SPOTTING), load_recognizer(model))
        return replay(model, video, timeline, settings)  # the windows are the same; replay is exact
    log = SCENES_DIR / "commands" / f"{name}.jsonl"
    log.parent.mkdir(parents=True, exist_ok=True)
    log.unlink(missing_ok=True)
    cfg = LiveConfig(source=str(video), sinks=[f"jsonl:{log}"], model=model, threads=threads, **DEMO_SPOTTING)
    trace: list[tuple[float, np.ndarray]] = []
    run_live(cfg, on_probs=lambda t, p: trace.append((float(t), np.asarray(p, np.float32))))
    if not trace or trace[-1][0] < timeline[-1].end:  # run_live returns normally when stopped by a signal
        raise SystemExit(f"{video}: the live run stopped at {trace[-1][0] if trace else 0:.1f} s of "
                         f"{timeline[-1].end:.1f} s (interrupted?); its windows are not recorded")
    probs.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(probs) as tmp, open(tmp, "wb") as f:
        np.savez(f, t=np.array([t for t, _ in trace]), probs=np.stack([p for _, p in trace]), card=_card_digest(model))
    messages = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    return _scored(video.stem, timeline, messages, cfg.window)


def _card_digest(model: str) -> str:
    """The model card without its spotting settings: writing those (`--tune --write`) changes
    no window, so it must not make the recorded windows stale."""
    import hashlib

    card = json.loads(_card(model).read_text())
    card.pop("spotting", None)
    return hashlib.sha256(json.dumps(card, sort_keys=True).encode()).hexdigest()


def _fresh(model: str, probs: Path) -> bool:
    """Recorded windows are reused while the weights are older and the card (spotting aside) is
    the same; a recording from before cards were digested goes by the card file's age."""
    import numpy as np

    if not probs.exists():
        return False
    files = [p for p in Path(model).rglob("*") if p.suffix in (".safetensors", ".onnx")]
    if any(probs.stat().st_mtime <= w.stat().st_mtime for w in files):
        return False
    with np.load(probs) as data:
        if "card" in data.files:
            return str(data["card"]) == _card_digest(model)
    return probs.stat().st_mtime > _card(model).stat().st_mtime


def _card(model: str) -> Path:
    """A TSN folder's card.json, or a window model's recognizer.json."""
    card = Path(model) / "card.json"
    return card if card.exists() else Path(model) / "recognizer.json"


@functools.lru_cache(maxsize=None)
def _classes(model: str) -> tuple[str, ...]:
    """A model's classes, loaded once: a tuning grid replays thousands of scenes."""
    from miburi.live.recognizer import load_recognizer

    return tuple(load_recognizer(model).classes)


def replay(model: str, video: Path, timeline: list, settings: dict) -> dict:
    """Classifier spotting (no motion gate) over the recorded window probabilities: exactly what
    `run_live` decides with `settings`, as its windows do not depend on the spotter."""
    import numpy as np

    from miburi.live.decisions import DecisionConfig, Spotter
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig

    min_windows = settings.pop("min_windows", 2)
    switch_hold = settings.pop("switch_hold", 0)
    cfg = LiveConfig(source=str(video), model=model, **{**DEMO_SPOTTING, **settings})
    if not cfg.no_gate or cfg.window != DEMO_SPOTTING["window"] or cfg.snippets != DEMO_SPOTTING["snippets"]:
        raise SystemExit("replay: only the spotter's settings can change (windows were recorded as computed)")
    classes = _classes(model)
    if cfg.threshold is None or cfg.release is None:
        raise SystemExit("replay: give threshold and release")
    spotter = Spotter(classes, DecisionConfig(threshold=cfg.threshold, release=cfg.release, gate=False,
                                              min_windows=min_windows, switch_hold=switch_hold,
                                              cooldown=max(cfg.cooldown, cfg.window), max_latency=cfg.max_latency))
    data = np.load(SCENES_DIR / "probs" / f"{Path(model).name}_{video.stem}.npz")
    decisions = []
    for t, p in zip(data["t"], data["probs"]):
        spotter.motion(float(t), float(t), 0.0)  # without a gate only its clock (media time) counts
        decisions += spotter.step(float(t), p, float(t))
    decisions += spotter.finish(float(data["t"][-1]), float(data["t"][-1]), None, float(data["t"][-1]))
    messages = [{"t": d.t, "gesture": d.gesture, "window": [d.start, d.end]} for d in decisions if d.kind == "command"]
    return _scored(video.stem, timeline, messages, cfg.window)


def measure(model: str, threads: int) -> dict:
    from miburi.flow.train.export import cpu_name
    from miburi.live.recognizer import load_recognizer
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig, spotting_settings
    from miburi.utils.atomic import atomic_write_text

    sets = {}
    for name, (seed, users) in SCENES.items():
        sets[name] = [spot(model, *scene(seed, u), threads) for u in users]
    used = spotting_settings(LiveConfig(source="-", model=model, **DEMO_SPOTTING), load_recognizer(model))
    rec = {"model": model, "script": SCRIPT, "size": f"{SIZE[0]}x{SIZE[1]}", "sets": sets, "settings": used,
           "date": dt.date.today().isoformat(), "machine": f"{cpu_name()}, {os.cpu_count()} cores"}
    RECORDS.mkdir(parents=True, exist_ok=True)
    atomic_write_text(RECORDS / f"{Path(model).name}.json", json.dumps(rec, indent=1) + "\n")
    return rec


GRID = [{"threshold": th, "release": round(th * r, 3), "min_windows": mw, "switch_hold": sh}
        for th in (0.25, 0.35, 0.45, 0.55, 0.65, 0.75, 0.85) for r in (0.5, 0.7, 0.9) for mw in (1, 2, 3, 4)
        for sh in (0, 4, 6, 8)]


def tune(model: str) -> dict:
    """The spotting settings that do best on the validation people (most ok, then fewest stray),
    replayed over the recorded windows; the unseen people's result with them is reported only."""
    from miburi.robot.app import DEMO_SPOTTING

    def total(name: str, settings: dict) -> tuple[int, int, list]:
        seed, users = SCENES[name]
        runs = [replay(model, *scene(seed, u), dict(settings)) for u in users]
        return sum(r["correct"] for r in runs), sum(r["stray"] for r in runs), runs

    rows = []
    for settings in GRID:
        ok, stray, _ = total("val", settings)
        rows.append((ok, -stray, settings))
    ok, neg_stray, best = max(rows, key=lambda r: r[:2])
    unseen_ok, unseen_stray, runs = total("unseen", best)
    return {"model": model, "best": best, "val_ok": ok, "val_stray": -neg_stray, "unseen_ok": unseen_ok,
            "unseen_stray": unseen_stray, "scripted": sum(r["scripted"] for r in runs),
            "grid": [{"settings": s, "val_ok": o, "val_stray": -n} for o, n, s in rows], "unseen": runs,
            "mode": dict(DEMO_SPOTTING)}


def write_card(model: str, res: dict) -> None:
    """The chosen operating point into MODEL/card.json ("spotting"), which `miburi run` reads."""
    from miburi.utils.atomic import atomic_write_text

    path = Path(model) / "card.json"
    card = json.loads(path.read_text())
    card["spotting"] = {**res["mode"], **res["best"],
                        "chosen_on": f"bench/spotting_study.py --tune, validation scenes (generator seed "
                                     f"{SCENES['val'][0]}, users {', '.join(map(str, SCENES['val'][1]))}), "
                                     f"{dt.date.today().isoformat()}",
                        "val_ok": f"{res['val_ok']}/{res['scripted']}", "val_stray": res["val_stray"]}
    atomic_write_text(path, json.dumps(card, indent=2) + "\n")


def report() -> str:
    from miburi.utils.atomic import atomic_write_text

    lines = ["# Live spotting on scripted scenes", "",
             "Made by `.venv/bin/python bench/spotting_study.py --report-only` from docs/records/spotting/. "
             f"Each scene: one person, `{SCRIPT}` at 640x480, streamed through `miburi run`'s path with the demo's "
             "spotting settings, every frame. ok: the gesture commanded once and nothing else (a non-gesture: no "
             "command); stray: commands overlapping no scripted action. Validation people: generator seed 2, "
             "users 1-6; unseen: seed 1, users 1-6.", "",
             "| model | threshold / release / min_windows / switch_hold | val ok | val missed / wrong / repeated / false | "
             "val stray | unseen ok | unseen missed / wrong / repeated / false | unseen stray | date, machine |",
             "|---|---|---:|---|---:|---:|---|---:|---|"]
    for path in sorted(p for p in RECORDS.glob("*.json") if not p.name.endswith(".tuned.json")):
        rec = json.loads(path.read_text())
        cells = []
        for name in SCENES:
            runs = rec["sets"].get(name, [])
            verdicts = [o["verdict"] for r in runs for o in r["outcomes"]]
            ok, total = sum(v == "ok" for v in verdicts), len(verdicts)
            bad = " / ".join(str(verdicts.count(v)) for v in ("missed", "wrong", "repeated", "false command"))
            cells += [f"{ok}/{total}", bad, str(sum(r["stray"] for r in runs))]
        s = rec.get("settings") or {}
        used = " / ".join(str(s.get(k, "-")) for k in ("threshold", "release", "min_windows", "switch_hold"))
        lines.append(f"| {rec['model']} | {used} | " + " | ".join(cells) + f" | {rec['date']}, {rec['machine']} |")
    lines += ["", "The rows above spot with the settings shown. Tuned: the settings that "
              "do best on the validation scenes (`--tune MODEL`: the recorded windows replayed over "
              f"{len(GRID)} settings of threshold, release, min_windows and switch_hold), and the unseen scenes with them:",
              "", "| model | threshold | release | min_windows | switch_hold | val ok | unseen ok | stray (val, unseen) | date |",
              "|---|---:|---:|---:|---:|---:|---:|---|---|"]
    for path in sorted(RECORDS.glob("*.tuned.json")):
        r = json.loads(path.read_text())
        b = r["best"]
        lines.append(f"| {r['model']} | {b['threshold']:g} | {b['release']:g} | {b['min_windows']} | {b.get('switch_hold', 0)} | "
                     f"{r['val_ok']}/{r['scripted']} | {r['unseen_ok']}/{r['scripted']} | {r['val_stray']}, "
                     f"{r['unseen_stray']} | {r['date']} |")
    text = "\n".join(lines) + "\n"
    atomic_write_text(REPORT, text)
    return text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", action="append", default=[], help="model folder (repeatable)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    p.add_argument("--tune", metavar="MODEL", help="replay the recorded windows of MODEL over a grid of spotting "
                                                   "settings; choose on the validation people")
    p.add_argument("--write", action="store_true", help="with --tune: write the chosen settings into MODEL/card.json")
    a = p.parse_args(argv)
    if a.tune:
        res = tune(a.tune)
        print(json.dumps({k: v for k, v in res.items() if k not in ("grid", "unseen")}, indent=1))
        if a.write:
            write_card(a.tune, res)
        from miburi.utils.atomic import atomic_write_text

        RECORDS.mkdir(parents=True, exist_ok=True)
        rec = {k: v for k, v in res.items() if k != "grid"}
        rec["date"] = dt.date.today().isoformat()
        atomic_write_text(RECORDS / f"{Path(a.tune).name}.tuned.json", json.dumps(rec, indent=1) + "\n")
        print(report())
        return 0
    for model in [] if a.report_only else a.model:
        measure(model, a.threads)
    print(report())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
