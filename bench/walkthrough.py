"""The README's "Your own gestures" walkthrough, run for real and timed: a team's three gestures
recorded, trained, evaluated on a person the model never saw, and run with the team's command map.

    .venv/bin/python bench/walkthrough.py            # ~25 min here: runs every step into runs/walkthrough
    .venv/bin/python bench/walkthrough.py --report-only

The team's recordings are a generated stand-in (generator seed 21, never used elsewhere): takes
of four people as video files, and a fifth person recorded by the robot as a ROS 1 bag of
compressed images. The team's names for the motions: come-here (the generator's follow-me),
go-left (on-the-left) and wave-off (no), plus `none`. Every step is the `miburi` command shown,
run as a user would run it; its wall time goes to docs/records/walkthrough.json and the
README's section between the walkthrough markers is rewritten from that record.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "records" / "walkthrough.json"
README = ROOT / "README.md"
BEGIN, END = "<!-- walkthrough:begin (bench/walkthrough.py writes this) -->", "<!-- walkthrough:end -->"
W = "runs/walkthrough"
NAMES = {"follow-me": "come-here", "on-the-left": "go-left", "no": "wave-off", "none": "none"}
SEED, USERS, REPS, NEGATIVES = 21, 4, 4, 16
HELD_OUT = 5
SCRIPT = "follow-me,on-the-left,no,none:walk,no,follow-me,none:gesticulate,on-the-left,follow-me,no,on-the-left"
COMMANDS = "come-here: {action: follow, enable: true}\ngo-left: {action: side, side: left}\nwave-off: {action: cancel}\n"
MIBURI = [sys.executable, "-m", "miburi"]
ENV = dict(os.environ)


def sh(argv: list[str], *, quiet: bool = False) -> float:
    """Run one miburi command as a user would; its wall seconds."""
    print("$ miburi " + shlex.join(argv), flush=True)
    t0 = time.perf_counter()
    out = subprocess.run(MIBURI + argv, cwd=ROOT, stdout=subprocess.PIPE if quiet else None, text=True, env=ENV)
    if out.returncode != 0:
        raise SystemExit(f"step failed ({out.returncode}): miburi {shlex.join(argv)}")
    return time.perf_counter() - t0


def video_to_bag(video: Path, bag: Path, fps: float) -> int:
    """The robot's recording: the scene as sensor_msgs/CompressedImage (JPEG) in a ROS 1 bag."""
    import cv2
    import numpy as np
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    from miburi.gesture.data.video import iter_frames

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    kind = "sensor_msgs/msg/CompressedImage"
    bag.unlink(missing_ok=True)
    n, t0 = 0, 1_766_000_000 * 10**9
    with Writer(bag) as w:
        conn = w.add_connection("/head_camera/rgb/image_raw/compressed", kind, typestore=store)
        for rgb in iter_frames(video):
            ns = t0 + round(n * 1e9 / fps)
            ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(rgb[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 90])
            header = T["std_msgs/msg/Header"](seq=n, stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9,
                                              nanosec=ns % 10**9), frame_id="head_camera")
            w.write(conn, ns, store.serialize_ros1(T[kind](header=header, format="jpeg", data=buf.ravel()), kind))
            n += 1
    return n


class Stages:
    """Each step's record kept in runs/walkthrough/steps.json as it finishes: a rerun with
    --resume skips the steps done (their outputs are on disk) and keeps their times."""

    def __init__(self, w: Path, resume: bool) -> None:
        self.path = w / "steps.json"
        self.done = json.loads(self.path.read_text()) if resume and self.path.is_file() else {}
        self.steps: list[dict] = []

    def __call__(self, name: str, fn) -> dict:
        if name not in self.done:
            rec = {"step": name, **fn()}
            rec["seconds"] = round(rec["seconds"], 1)
            self.done[name] = rec
            self.path.write_text(json.dumps(self.done, indent=1) + "\n")
            print(f"  -> {name}: {rec['seconds']:.1f} s", flush=True)
        self.steps.append({k: v for k, v in self.done[name].items() if not k.startswith("_")})
        return self.done[name]


def run_all(threads: int, *, resume: bool = False) -> dict:
    from miburi.gesture.layout import scan_videos
    from miburi.gesture.synth.sequence import Scripted, parse_script, render_sequence
    from miburi.live.score import score
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig

    w = ROOT / W
    if not resume:
        shutil.rmtree(w, ignore_errors=True)
    w.mkdir(parents=True, exist_ok=True)
    if threads:  # every step's torch, OpenCV and OpenMP read it
        ENV["OMP_NUM_THREADS"] = str(threads)
    stage = Stages(w, resume)

    def standin() -> dict:
        """The stand-in for a team's recordings: takes of people 1-4, a robot's bag of person 5."""
        gestures = ",".join(g for g in NAMES if g != "none")
        secs = sh(["data", "gestures", "--out", f"{W}/standin", "--gestures", gestures, "--users", str(USERS),
                   "--reps", str(REPS), "--negatives", str(NEGATIVES), "--size", "320x240", "--seed", str(SEED),
                   "--workers", "1", "--quiet"])
        t0 = time.perf_counter()
        timeline = render_sequence(parse_script(SCRIPT), w / "scene_u05.mp4", seed=SEED, user=HELD_OUT,
                                   size=(320, 240))
        frames = video_to_bag(w / "scene_u05.mp4", w / "robot_u05.bag", fps=30.0)
        return {"seconds": secs + time.perf_counter() - t0, "_timeline": [vars(a) for a in timeline],
                "note": f"{USERS * REPS * 3 + NEGATIVES} takes of people 1-{USERS}; person {HELD_OUT}'s "
                        f"{len(timeline)} actions as a {frames}-image ROS 1 bag"}

    timeline = [Scripted(**a) for a in stage("stand-in", standin)["_timeline"]]

    def record_files() -> dict:
        takes = scan_videos(w / "standin")
        t0 = time.perf_counter()
        for clip, path in takes:
            sh(["record", "--source", str(path.relative_to(ROOT)), "--gesture", NAMES[clip.gesture], "--user",
                str(clip.user), "--out", f"{W}/ours"], quiet=True)
        return {"command": f"miburi record --source take.mp4 --gesture come-here --user 1 --out {W}/ours",
                "seconds": time.perf_counter() - t0, "takes": len(takes)}

    def record_bag() -> dict:
        t0 = time.perf_counter()
        for a in timeline:
            start, end = max(0.0, a.start - 0.5), a.end + 0.5
            sh(["record", "--source", f"bag:{W}/robot_u05.bag", "--start", f"{start:.2f}", "--end", f"{end:.2f}",
                "--gesture", NAMES[a.gesture], "--user", str(HELD_OUT), "--out", f"{W}/ours"], quiet=True)
        return {"command": f"miburi record --source bag:{W}/robot_u05.bag --start 4.1 --end 8.3 --gesture go-left "
                           f"--user {HELD_OUT} --out {W}/ours", "seconds": time.perf_counter() - t0,
                "takes": len(timeline)}

    stage("record (video files)", record_files)
    stage("record (bag cuts)", record_bag)
    extract = ["gesture", "extract-flow", "--dataset", f"miburi:{W}/ours:all", "--flow", "dis-medium", "--size",
               "320x240", "--pool", "2", "--format", "npy", "--out", f"{W}/flow", "--quiet"]
    stage("flow", lambda: {"command": "miburi " + shlex.join(extract), "seconds": sh(extract)})

    recipe = ["--segments", "7", "--length", "10", "--dropout", "0.2", "--optimizer", "adam", "--epochs", "40"]
    results = {}
    for name, init in (("model", ["--init", "models/gesture_fusion/members/0"]), ("scratch", [])):
        train = ["gesture", "train", "--dataset", f"miburi:{W}/ours:train@users={HELD_OUT}", "--flow",
                 f"cache:{W}/flow", *init, *recipe, "--out", f"{W}/{name}", "--quiet"]
        report = w / f"eval_{name}.json"
        evaluate = ["gesture", "eval", "--dataset", f"miburi:{W}/ours:test@users={HELD_OUT}", "--checkpoint",
                    f"{W}/{name}", "--flow-cache", f"{W}/flow", "--json", str(report.relative_to(ROOT)), "--quiet"]

        def scored(evaluate=evaluate, report=report) -> dict:
            secs = sh(evaluate)
            res = json.loads(report.read_text())
            return {"command": "miburi " + shlex.join(evaluate), "seconds": secs, "accuracy": res["accuracy"],
                    "videos": res["videos"], "per_class": res["per_class"]}

        label = "train (from the shipped model)" if init else "train (from scratch, to compare)"
        stage(label, lambda train=train: {"command": "miburi " + shlex.join(train), "seconds": sh(train)})
        results[name] = {k: v for k, v in stage(f"evaluate ({name})", scored).items()
                         if k in ("accuracy", "videos", "per_class")}

    def run(spotting: dict, lookback: float, tag: str) -> dict:
        (w / "ours.yaml").write_text(COMMANDS)
        log = f"{W}/commands{tag}.jsonl"
        argv = ["run", *LiveConfig(source=f"bag:{W}/robot_u05.bag", model=f"{W}/model", commands=f"{W}/ours.yaml",
                                   sinks=[f"jsonl:{log}"], **spotting).flags()]
        (ROOT / log).unlink(missing_ok=True)
        secs = sh(argv)
        sent = [json.loads(x) for x in (ROOT / log).read_text().splitlines() if x.strip()]
        ours = [dataclasses.replace(a, gesture=NAMES[a.gesture]) for a in timeline]
        outcomes, stray = score(ours, sent, lookback=lookback)
        mapped = [o for o in outcomes if o.expected != "none"]
        return {"command": "miburi " + shlex.join(argv), "seconds": secs,
                "commanded": sum(o.correct for o in mapped), "gestures": len(mapped), "stray": len(stray),
                "idle_commanded": sum(not o.correct for o in outcomes if o.expected == "none")}

    # the defaults (motion gate: a command's window brackets the motion it saw), then the
    # classifier spotting `miburi demo` uses on generated scenes (windows end at the decision)
    stage("run", lambda: run({}, 0.0, ""))
    stage("run (demo spotting)", lambda: run(DEMO_SPOTTING, float(DEMO_SPOTTING["window"]), "_demo"))
    return {"date": dt.date.today().isoformat(), "machine": machine(threads), "seed": SEED, "names": NAMES,
            "script": SCRIPT, "steps": stage.steps, "results": results}


def machine(threads: int) -> str:
    from miburi.flow.train.export import cpu_name

    return f"{cpu_name()}, {os.cpu_count()} cores, {threads or 'all'} torch thread(s)"


def render(rec: dict) -> str:
    rows = [f"| {s['step']} | {s['seconds']:.0f} s | {_what(s)} |" for s in rec["steps"]]
    return "\n".join([BEGIN, "",
                      f"Run by `python bench/walkthrough.py` on {rec['date']} ({rec['machine']}"
                      + (f"; {rec['note']}" if rec.get("note") else "") + "); record: docs/records/walkthrough.json.", "",
                      "| step | wall time | result |", "|---|---|---|", *rows, "", *_findings(rec), END])


def _findings(rec: dict) -> list[str]:
    """What the table says, in words, from the record (the figures are never typed in)."""
    by = {s["step"]: s for s in rec["steps"]}
    need = ("evaluate (model)", "evaluate (scratch)", "run", "run (demo spotting)")
    if not all(k in by for k in need):
        return []
    m, sc, run, demo = (by[k] for k in need)
    return [f"Starting from the shipped model's backbone (`--init`) is what makes {m['videos']} held-out takes "
            f"{100 * m['accuracy']:.0f} % right instead of {100 * sc['accuracy']:.0f} % from scratch: "
            f"{by['record (video files)']['takes']} takes are too few to learn motion features. `miburi run`'s "
            f"motion gate, made for a robot's camera, sees the stand-in's actions (about a second apart) as "
            f"longer motions and commands {run['commanded']} of {run['gestures']}; the classifier spotting "
            "`miburi demo` uses on generated scenes (`--no-gate --window 3 --snippets 10`) commands "
            f"{demo['commanded']} of {demo['gestures']} ({demo['stray']} stray, {demo['idle_commanded']} of the "
            "idle actions commanded).", ""]


def _what(s: dict) -> str:
    if "accuracy" in s:
        return f"{100 * s['accuracy']:.1f} % of {s['videos']} takes of the unseen person"
    if "commanded" in s:
        return (f"{s['commanded']}/{s['gestures']} gestures commanded, {s['stray']} stray, "
                f"{s['idle_commanded']} idle actions commanded")
    if "takes" in s:
        return f"{s['takes']} takes filed"
    return s.get("note", "")


def write_readme(rec: dict) -> None:
    text = README.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{README}: no walkthrough markers ({BEGIN} ... {END})")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    README.write_text(head + render(rec) + tail)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=0, help="torch threads of every step (default: all cores)")
    p.add_argument("--note", default="", help="what else the machine ran meanwhile (goes beside the timings)")
    p.add_argument("--resume", action="store_true", help="keep the steps a killed run finished (runs/walkthrough/steps.json)")
    p.add_argument("--report-only", action="store_true", help="only rewrite the README section from the record")
    a = p.parse_args(argv)
    if a.report_only:
        rec = json.loads(RECORD.read_text())
    else:
        rec = run_all(a.threads, resume=a.resume)
        rec["note"] = a.note
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(rec, indent=1) + "\n")
    write_readme(rec)
    print(f"wrote {RECORD.relative_to(ROOT)} and the README's walkthrough section")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
