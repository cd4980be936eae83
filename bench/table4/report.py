"""The table (Markdown + CSV), the speed-accuracy plot and the docs section they go in."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from studylib.sections import replace_section

from .catalog import BEGIN, BNI, E2E, END, LABEL, PAPER, REPO, TVL1_NOTE, label
from .findings import findings
from .quality import predicts_no_motion
from .timing import measured_on, seconds, sitting, timing_note


def table(rows: list[dict], missing: list[str]) -> tuple[str, str]:
    lines = ["| method | accuracy, rep-4 test (%) | accuracy, unseen people (%) | s per video (CPU) | flow EPE, person / frame (px) "
             "| paper (end-to-end): acc % / s (TITAN X) |", "|---|---:|---:|---:|---:|---|"]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["method", "test_accuracy", "unseen_accuracy", "seconds_per_video", "flow_epe_person", "flow_epe",
                "paper_accuracy", "paper_seconds"])
    common = sitting(rows)
    for r in rows:
        pa, ps = PAPER.get(r["row"], (None, None))
        paper = "–" if pa is None else f"{pa:.1f}" + (f" / {ps:.1f}" if ps else "")
        sec, same = seconds(r, common)
        mark = "" if same or common is None or sec is None else " †"
        fq = r.get("flow_epe") or {}
        epe = f"{fq['epe_person']:.2f} / {fq['epe']:.2f}" if fq.get("epe_person") is not None else "–"
        lines.append(f"| {label(r)} | {100 * r['test']['accuracy']:.1f} | {100 * r['unseen']['accuracy']:.1f} "
                     f"| {'–' if sec is None else f'{sec:.2f}{mark}'} | {epe} | {paper} |")
        w.writerow([label(r), r["test"]["accuracy"], r["unseen"]["accuracy"], sec, fq.get("epe_person"), fq.get("epe"),
                    pa, ps])
    for m in missing:
        lines.append(f"| {LABEL[m]} | not run yet | | | | {PAPER.get(m, ('–',))[0]} |")
    return "\n".join(lines), buf.getvalue()


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9.5, 4.6))
    common = sitting(rows)
    pts = [(label(r), sec, 100 * r["unseen"]["accuracy"]) for r in rows if (sec := seconds(r, common)[0]) is not None]
    markers, colors = "osD^vP*Xh<>p", plt.get_cmap("tab20").colors
    for k, (name, sec, acc) in enumerate(pts):  # a legend, not labels: a dozen rows crowd the low corner
        ax.scatter(sec, acc, s=55, marker=markers[k % len(markers)], color=colors[k % len(colors)],
                   edgecolor="black", linewidth=0.4, label=f"{name} ({acc:.0f} %, {sec:.1f} s)")
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8, frameon=False)
    ax.set_xscale("log")
    from matplotlib.ticker import FormatStrFormatter, FuncFormatter

    ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
    ax.xaxis.set_minor_formatter(FuncFormatter(lambda v, _: f"{v:g}" if round(v / 10 ** math.floor(math.log10(v))) in (2, 3, 5) else ""))
    ax.margins(x=0.25, y=0.15)
    ax.set_xlabel("seconds per video on this CPU (flow + TSN, log)")
    ax.set_ylabel("accuracy on unseen people (%)")
    ax.set_title("Gesture recognition: speed vs accuracy")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def epochs_of(rows: list[dict], suffix: str, default: float) -> str:
    """The epochs the rows with this suffix were trained for, as recorded (a later run's flags may differ)."""
    seen = sorted({float(r["epochs"]) for r in rows if r["row"].endswith(suffix) and r.get("epochs") is not None})
    return "/".join(f"{e:g}" for e in seen or [default])


def write_docs(rows: list[dict], missing: list[str], a, elapsed: float, zero: dict | None = None) -> None:
    docs = REPO / a.docs
    md, csv_text = table(rows, missing)
    from miburi.utils.atomic import atomic_write_text

    atomic_write_text(docs / "results_gesture.csv", csv_text)
    plot(rows, docs / "img" / "gesture_speed_accuracy.png")
    body = "\n".join([
        BEGIN, "",
        "Produced by `make results-gesture` (`bench/results_gesture.py`); rows measured on " + measured_on(rows)
        + ". Each row's build time (flow extraction + training + both evaluations, "
        "1 thread, sharing the CPU with other jobs) is in `" + a.records + "/<row>.json` with its date; stages resume, "
        "so a full run's time is the sum over sessions, and finished rows are kept in git so a later session adds rows "
        "rather than starting over. Data: `" + a.data + "` (reps 1-3 train, rep 4 tests) and `"
        + a.unseen + "` (other people, another generator seed). TSN: small backbone (BN-Inception in its own rows, at "
        f"{epochs_of(rows, BNI, a.bni_epochs)} epochs), K=3, 112 px, "
        "dropout 0.7 (rows \"K=7 x 10 fields\": the recognizer shipped since session 11, K=7 segments of 10 flow fields, "
        "dropout 0.2; the DIS-medium one is the model shipped in session 11, the exact-flow one reads the generator's flow from "
        "caches, so it has no runtime), "
        f"{a.epochs:g} epochs (Adam 1e-3, x0.1 at 60 % and 90 %), 25 snippets x 1 centre crop at test; end-to-end rows: "
        f"{epochs_of(rows, E2E, a.e2e_epochs)} epochs from the fixed-flow row's TSN (Adam 1e-4, flow network 1e-5, + 0.1 x EPE to the exact flow); flow computed at {a.size} and pooled by "
        f"{a.pool} (TV-L1 at {a.tvl1_size} with " + TVL1_NOTE[a.tvl1] + "); "
        f"iDT at {a.idt_size}, GMM K={a.idt_gmm}. "
        "Seconds per video: decoded frames to class, flow included, 1 process on this CPU" + timing_note(rows) + ". "
        f"Flow EPE: `miburi flow eval` of the flow the row's TSN reads on `gestures:{a.unseen}:all` (every 10th frame "
        "pair at 320x240 against the generator's exact flow), on the gesturing person / over the whole frame"
        + (f"; a flow of zeros scores {zero['epe_person']:.2f} / {zero['epe']:.2f}" if zero else "") + ".", "",
        md, "", "Paper findings checked at this scale:", "", *findings(rows, stuck=predicts_no_motion()), "",
        "![speed vs accuracy](img/gesture_speed_accuracy.png)", "", END])
    atomic_write_text(docs / "results_gesture.md", body + "\n")
    replace_section(docs / "results.md", body, begin=BEGIN, end=END, heading="## Gesture recognition (Table IV at CPU scale)")
