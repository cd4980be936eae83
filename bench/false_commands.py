"""False commands: how often does `miburi run`, with its default settings, command a robot in
front of people who make no command gesture? (issue 20 item 10)

    .venv/bin/python bench/false_commands.py [--model DIR] [--real ../shared/real] [--threads 1]
    .venv/bin/python bench/false_commands.py --report-only

Two kinds of input, each clip through `miburi.robot.app.run_live` as `miburi run --source CLIP`
would take it: real footage (every video under --real: people walking, talking, signing) and
long generated idle scenes (unseen people, generator seed 1: standing, passers-by behind them,
walking, scratching, talking with their hands; every one a `none`). Every command counts as
false. A model's record goes to docs/records/false_commands/<name>.json, the table to
docs/results_false_commands.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORDS = ROOT / "docs" / "records" / "false_commands"
REPORT = ROOT / "docs" / "results_false_commands.md"
SCENES = ROOT / "runs" / "idle"
IDLE = "none:still,none:distractor,none:walk,none:gesticulate,none:scratch,none:distractor,none:gesticulate,none:walk"
IDLE_PEOPLE = (1, (1, 2, 3))  # generator seed, users: unseen people
VIDEO = (".mp4", ".avi", ".mkv", ".mov", ".gif", ".webm")


def idle_scene(seed: int, user: int) -> Path:
    from miburi.gesture.synth.sequence import parse_script, render_sequence

    video = SCENES / f"idle_s{seed}_u{user}.mp4"
    if not video.exists():
        SCENES.mkdir(parents=True, exist_ok=True)
        print(f"rendering idle scene seed {seed} user {user} ...", file=sys.stderr, flush=True)
        render_sequence(parse_script(IDLE), video, seed=seed, user=user, size=(640, 480))
    return video


def commands_on(model: str | None, clip: Path, threads: int) -> dict:
    """The commands `miburi run --source CLIP [--model M]` sends, and the clip's length."""
    from miburi.gesture.data.video import probe_video
    from miburi.robot.app import LiveConfig, run_live

    log = ROOT / "runs" / "false_commands" / f"{clip.stem}.jsonl"
    log.parent.mkdir(parents=True, exist_ok=True)
    log.unlink(missing_ok=True)
    run_live(LiveConfig(source=str(clip), sinks=[f"jsonl:{log}"], model=model, threads=threads))
    sent = [json.loads(line) for line in log.read_text().splitlines() if line.strip()] if log.exists() else []
    info = probe_video(clip)
    return {"clip": str(clip.relative_to(ROOT) if clip.is_relative_to(ROOT) else clip),
            "seconds": round(info.frames / info.fps, 2) if info.fps > 0 else None,
            "commands": [{"t": m["t"], "gesture": m["gesture"], "confidence": m["confidence"]} for m in sent]}


def measure(model: str | None, real: Path, threads: int, name: str | None = None) -> dict:
    from miburi.flow.train.export import cpu_name
    from miburi.utils.atomic import atomic_write_text

    clips = {"real": sorted(p for p in real.rglob("*") if p.suffix.lower() in VIDEO),
             "idle": [idle_scene(IDLE_PEOPLE[0], u) for u in IDLE_PEOPLE[1]]}
    if not clips["real"]:
        raise SystemExit(f"{real}: no videos")
    sets = {k: [commands_on(model, c, threads) for c in v] for k, v in clips.items()}
    name = name or (Path(model).name if model else "gesture")
    rec = {"model": model or "models/gesture", "settings": "miburi run defaults", "sets": sets, "idle_script": IDLE,
           "date": dt.date.today().isoformat(), "machine": f"{cpu_name()}, {os.cpu_count()} cores"}
    RECORDS.mkdir(parents=True, exist_ok=True)
    atomic_write_text(RECORDS / f"{name}.json", json.dumps(rec, indent=1) + "\n")
    return rec


def report() -> str:
    from miburi.utils.atomic import atomic_write_text

    lines = ["# False commands (issue \"Nothing run from data, nothing lost, no false commands\", item 10)", "",
             "Made by `.venv/bin/python bench/false_commands.py --report-only` from docs/records/false_commands/. "
             "Every clip through `miburi run --source CLIP` with its default settings (motion gate, 4 s windows, "
             "the model's threshold); every command is false: real footage of people walking, talking, signing "
             "(../shared/real, not in the repository) and long generated idle scenes of unseen people "
             f"(seed {IDLE_PEOPLE[0]}, users {', '.join(map(str, IDLE_PEOPLE[1]))}: `{IDLE}`).", "",
             "| model | real: clips, minutes | real: false commands | idle scenes: minutes | idle: false commands | date, machine |",
             "|---|---:|---:|---:|---:|---|"]
    for path in sorted(RECORDS.glob("*.json")):
        r = json.loads(path.read_text())
        cells = []
        for k in ("real", "idle"):
            s = r["sets"][k]
            n, mins = sum(len(c["commands"]) for c in s), sum(c["seconds"] or 0 for c in s) / 60
            cells.append((len(s), mins, n))
        lines.append(f"| {path.stem} (`{r['model']}`) | {cells[0][0]}, {cells[0][1]:.1f} | {cells[0][2]} | {cells[1][1]:.1f} | {cells[1][2]} | "
                     f"{r['date']}, {r['machine']} |")
    lines += ["", "Commands per clip (false, all of them):", ""]
    for path in sorted(RECORDS.glob("*.json")):
        r = json.loads(path.read_text())
        fired = [f"{Path(c['clip']).name}: " + ", ".join(f"{m['gesture']} ({m['confidence']:.2f})" for m in c["commands"])
                 for k in ("real", "idle") for c in r["sets"][k] if c["commands"]]
        lines.append(f"- {path.stem}: " + ("; ".join(fired) if fired else "none"))
    text = "\n".join(lines) + "\n"
    atomic_write_text(REPORT, text)
    return text


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--model", action="append", default=[], help="model folder (repeatable; default: the shipped one)")
    p.add_argument("--real", default=str(ROOT.parent / "shared" / "real"), help="folder of real clips (searched recursively)")
    p.add_argument("--name", action="append", default=[], help="record name of each --model (default: its folder's name)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--report-only", action="store_true")
    a = p.parse_args(argv)
    if not a.report_only:
        models = a.model or [None]
        if a.name and len(a.name) != len(models):
            raise SystemExit("--name: one per --model")
        for model, name in zip(models, a.name or [None] * len(models)):
            measure(model, Path(a.real), a.threads, name)
    print(report())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
