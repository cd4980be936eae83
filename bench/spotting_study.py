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
SCENES = {"val": (2, (1, 2, 3)), "unseen": (1, (1, 2, 3))}  # set -> (generator seed, users)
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


def spot(model: str, video: Path, timeline: list, threads: int) -> dict:
    from miburi.live.score import score
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig, run_live

    log = SCENES_DIR / "commands" / f"{Path(model).name}_{video.stem}.jsonl"
    log.parent.mkdir(parents=True, exist_ok=True)
    log.unlink(missing_ok=True)
    cfg = LiveConfig(source=str(video), sinks=[f"jsonl:{log}"], model=model, threads=threads, **DEMO_SPOTTING)
    run_live(cfg)
    messages = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    outcomes, stray = score(timeline, messages, lookback=cfg.window)
    return {"scene": video.stem, "outcomes": [dict(vars(o), verdict=o.verdict) for o in outcomes],
            "correct": sum(o.correct for o in outcomes), "scripted": len(outcomes), "stray": len(stray)}


def measure(model: str, threads: int) -> dict:
    from miburi.flow.train.export import cpu_name
    from miburi.utils.atomic import atomic_write_text

    sets = {}
    for name, (seed, users) in SCENES.items():
        sets[name] = [spot(model, *scene(seed, u), threads) for u in users]
    rec = {"model": model, "script": SCRIPT, "size": f"{SIZE[0]}x{SIZE[1]}", "sets": sets,
           "date": dt.date.today().isoformat(), "machine": f"{cpu_name()}, {os.cpu_count()} cores"}
    RECORDS.mkdir(parents=True, exist_ok=True)
    atomic_write_text(RECORDS / f"{Path(model).name}.json", json.dumps(rec, indent=1) + "\n")
    return rec


def report() -> str:
    from miburi.utils.atomic import atomic_write_text

    lines = ["# Live spotting on scripted scenes", "",
             "Made by `.venv/bin/python bench/spotting_study.py --report-only` from docs/records/spotting/. "
             f"Each scene: one person, `{SCRIPT}` at 640x480, streamed through `miburi run`'s path with the demo's "
             "spotting settings, every frame. ok: the gesture commanded once and nothing else (a non-gesture: no "
             "command); stray: commands overlapping no scripted action. Validation people: generator seed 2, "
             "users 1-3; unseen: seed 1, users 1-3.", "",
             "| model | val ok | val missed / wrong / repeated / false | val stray | unseen ok | "
             "unseen missed / wrong / repeated / false | unseen stray | date, machine |",
             "|---|---:|---|---:|---:|---|---:|---|"]
    for path in sorted(RECORDS.glob("*.json")):
        rec = json.loads(path.read_text())
        cells = []
        for name in SCENES:
            runs = rec["sets"].get(name, [])
            verdicts = [o["verdict"] for r in runs for o in r["outcomes"]]
            ok, total = sum(v == "ok" for v in verdicts), len(verdicts)
            bad = " / ".join(str(verdicts.count(v)) for v in ("missed", "wrong", "repeated", "false command"))
            cells += [f"{ok}/{total}", bad, str(sum(r["stray"] for r in runs))]
        lines.append(f"| {rec['model']} | " + " | ".join(cells) + f" | {rec['date']}, {rec['machine']} |")
    text = "\n".join(lines) + "\n"
    atomic_write_text(REPORT, text)
    return text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", action="append", default=[], help="model folder (repeatable)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    a = p.parse_args(argv)
    for model in [] if a.report_only else a.model:
        measure(model, a.threads)
    print(report())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
