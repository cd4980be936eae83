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
import datetime as dt
import json
import os
import platform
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


def run_all(threads: int) -> dict:
    from miburi.gesture.synth.sequence import parse_script, render_sequence
    from miburi.live.score import score

    w = ROOT / W
    shutil.rmtree(w, ignore_errors=True)
    w.mkdir(parents=True)
    if threads:  # every step's torch, OpenCV and OpenMP read it
        ENV["OMP_NUM_THREADS"] = str(threads)
    steps: list[dict] = []

    def step(name: str, shown: str, seconds: float, **extra) -> None:
        steps.append({"step": name, "command": shown, "seconds": round(seconds, 1), **extra})
        print(f"  -> {name}: {seconds:.1f} s", flush=True)

    # the stand-in for a team's recordings: takes of people 1-4, a robot's bag of person 5
    gestures = ",".join(g for g in NAMES if g != "none")
    s = sh(["data", "gestures", "--out", f"{W}/standin", "--gestures", gestures, "--users", str(USERS), "--reps",
            str(REPS), "--negatives", str(NEGATIVES), "--size", "320x240", "--seed", str(SEED), "--workers", "1",
            "--quiet"])
    t0 = time.perf_counter()
    timeline = render_sequence(parse_script(SCRIPT), w / "scene_u05.mp4", seed=SEED, user=HELD_OUT, size=(320, 240))
    frames = video_to_bag(w / "scene_u05.mp4", w / "robot_u05.bag", fps=30.0)
    steps.append({"step": "stand-in", "seconds": round(s + time.perf_counter() - t0, 1),
                  "note": f"{USERS * REPS * 3 + NEGATIVES} takes of people 1-{USERS}; person {HELD_OUT}'s "
                          f"{len(timeline)} actions as a {frames}-image ROS 1 bag"})

    # 1. record: each take from a video file, person 5's from the robot's bag
    from miburi.gesture.layout import scan_videos

    takes = scan_videos(w / "standin")
    t0 = time.perf_counter()
    for clip, path in takes:
        sh(["record", "--source", str(path.relative_to(ROOT)), "--gesture", NAMES[clip.gesture], "--user",
            str(clip.user), "--out", f"{W}/ours"], quiet=True)
    step("record (video files)", f"miburi record --source take.mp4 --gesture come-here --user 1 --out {W}/ours",
         time.perf_counter() - t0, takes=len(takes))
    t0 = time.perf_counter()
    for a in timeline:
        start, end = max(0.0, a.start - 0.5), a.end + 0.5
        sh(["record", "--source", f"bag:{W}/robot_u05.bag", "--start", f"{start:.2f}", "--end", f"{end:.2f}",
            "--gesture", NAMES[a.gesture], "--user", str(HELD_OUT), "--out", f"{W}/ours"], quiet=True)
    step("record (bag cuts)", f"miburi record --source bag:{W}/robot_u05.bag --start 4.1 --end 8.3 --gesture "
         f"go-left --user {HELD_OUT} --out {W}/ours", time.perf_counter() - t0, takes=len(timeline))

    # 2. flow, 3. train (from the shipped model's backbone, and from scratch to compare), 4. evaluate
    extract = ["gesture", "extract-flow", "--dataset", f"miburi:{W}/ours:all", "--flow", "dis-medium", "--size",
               "320x240", "--pool", "2", "--format", "npy", "--out", f"{W}/flow", "--quiet"]
    step("flow", "miburi " + shlex.join(extract), sh(extract))
    recipe = ["--segments", "7", "--length", "10", "--dropout", "0.2", "--optimizer", "adam", "--epochs", "40"]
    results = {}
    for name, init in (("model", ["--init", "models/gesture/members/0"]), ("scratch", [])):
        train = ["gesture", "train", "--dataset", f"miburi:{W}/ours:train@users={HELD_OUT}", "--flow",
                 f"cache:{W}/flow", *init, *recipe, "--out", f"{W}/{name}", "--quiet"]
        secs = sh(train)
        report = w / f"eval_{name}.json"
        evaluate = ["gesture", "eval", "--dataset", f"miburi:{W}/ours:test@users={HELD_OUT}", "--checkpoint",
                    f"{W}/{name}", "--flow-cache", f"{W}/flow", "--json", str(report.relative_to(ROOT)), "--quiet"]
        esecs = sh(evaluate)
        res = json.loads(report.read_text())
        results[name] = {"accuracy": res["accuracy"], "videos": res["videos"], "per_class": res["per_class"]}
        label = "train (from the shipped model)" if init else "train (from scratch, to compare)"
        step(label, "miburi " + shlex.join(train), secs)
        step(f"evaluate ({name})", "miburi " + shlex.join(evaluate), esecs, **results[name])

    # 5. run on the robot's bag with the team's command map
    (w / "ours.yaml").write_text(COMMANDS)
    run = ["run", "--source", f"bag:{W}/robot_u05.bag", "--model", f"{W}/model", "--commands", f"{W}/ours.yaml",
           "--sink", f"jsonl:{W}/commands.jsonl"]
    secs = sh(run)
    sent = [json.loads(x) for x in (w / "commands.jsonl").read_text().splitlines() if x.strip()]
    for a in timeline:
        a.gesture = NAMES[a.gesture]
    outcomes, stray = score(timeline, sent, lookback=4.0)  # `miburi run`'s default window
    mapped = [o for o in outcomes if o.expected != "none"]
    step("run", "miburi " + shlex.join(run), secs, commanded=sum(o.ok for o in mapped), gestures=len(mapped),
         stray=len(stray), idle_commanded=sum(not o.ok for o in outcomes if o.expected == "none"))

    return {"date": dt.date.today().isoformat(), "machine": machine(threads), "seed": SEED, "names": NAMES,
            "script": SCRIPT, "steps": steps, "results": results}


def machine(threads: int) -> str:
    cpu = platform.processor() or "cpu"
    try:
        cpu = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {threads or 'all'} torch thread(s)"


def render(rec: dict) -> str:
    rows = [f"| {s['step']} | {s['seconds']:.0f} s | {_what(s)} |" for s in rec["steps"]]
    return "\n".join([BEGIN, "",
                      f"Run by `python bench/walkthrough.py` on {rec['date']} ({rec['machine']}); "
                      "record: docs/records/walkthrough.json.", "",
                      "| step | wall time | result |", "|---|---|---|", *rows, "", END])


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
    p.add_argument("--report-only", action="store_true", help="only rewrite the README section from the record")
    a = p.parse_args(argv)
    if a.report_only:
        rec = json.loads(RECORD.read_text())
    else:
        rec = run_all(a.threads)
        RECORD.parent.mkdir(parents=True, exist_ok=True)
        RECORD.write_text(json.dumps(rec, indent=1) + "\n")
    write_readme(rec)
    print(f"wrote {RECORD.relative_to(ROOT)} and the README's walkthrough section")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
