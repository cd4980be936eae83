"""The rows of Table IV: their names, labels and the paper's numbers; a row name says what it builds
(a flow method or network, then -e2e / -bninception / -ft for how)."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- gesture-results:begin -->", "<!-- gesture-results:end -->"
# Table IV of the paper (../shared/paper.tex): MIBURI accuracy %, recognition runtime s (TITAN X)
PAPER = {"idt": (98.3, 27.1), "tvl1": (96.9, 11.1), "flownets": (73.9, 1.7), "flownext32": (92.1, 4.7),
         "attflownext32": (96.9, 4.1), "midflownext32": (96.9, 6.0), "attmidflownext32": (96.9, 7.2)}
NETWORKS = ["flownets", "flownext32", "attflownext32", "midflownext32", "attmidflownext32"]
LABEL = {"idt": "iDT + FV + SVM", "tvl1": "TSN / TV-L1", "dis-medium": "TSN / DIS-medium", "dis-fast": "TSN / DIS-fast",
         "flownets": "TSN / FlowNetS", "flownext32": "TSN / FlowNeXt32", "attflownext32": "TSN / AttFlowNeXt32",
         "midflownext32": "TSN / MidFlowNeXt32", "attmidflownext32": "TSN / AttMidFlowNeXt32"}
E2E = "-e2e"  # suffix of a row that fine-tunes its fixed-flow row's TSN and network together
LABEL.update({f"{n}{E2E}": f"{LABEL[n]}, end-to-end" for n in NETWORKS})
PAPER.update({f"{n}{E2E}": PAPER[n] for n in NETWORKS if n in PAPER})  # the paper's rows are all end-to-end
BNI = "-bninception"  # suffix: the paper's backbone over a fixed-flow row's cache, the small backbone's other point
LABEL.update({f"{n}{BNI}": LABEL[n].replace("TSN", "TSN (BN-Inception)", 1)
              for n in ("dis-medium", "dis-fast", "tvl1", *NETWORKS)})
TVL1_NOTE = {  # what the TV-L1 row's solver is, measured on this CPU (Zen 3) at 160x120
    "tvl1": "OpenCV's default solver, as TSN's extraction: ~0.44 s per pair, ~11 h of one core for the row (792 clips of 110 pairs)",
    "tvl1-fast": "`tvl1-fast`: OpenCV's solver, defaults but for a stopping tolerance of 0.03 instead of 0.01, 3.8x "
                 "faster (median 88 vs 338 ms per pair) for 0.18 vs 0.17 px EPE on the person over the 1539 unseen "
                 "pairs (`miburi flow eval --model tvl1[-fast] --size 160x120`, 2026-12-18): the defaults' ~11 h of one core would not fit a session; the row's runtime is the fast solver's. "
                 "It suits small motion only: on Chairs-synth's large moves, 4 scales/2 warps or eps 0.05 gave 3.5-4.5 px "
                 "EPE against the defaults' 2.79 (2026-12-17)"}
FT = "-ft"  # suffix: the study's network fine-tuned on the training people's gesture motion, then a fixed-flow row
LABEL.update({f"{n}{FT}": f"{LABEL[n]}, flow fine-tuned on gestures" for n in NETWORKS})
V2 = "-k7l10"  # suffix: the recognizer shipped since session 11 (K=7 segments, 10 fields per snippet, dropout 0.2)
V2_FLAGS = ["--segments", "7", "--length", "10", "--dropout", "0.2"]
LABEL["exact"] = "TSN / exact flow (oracle)"  # the generator's own flow: the ceiling of TSN over flow, no method computes it
V2_BASES = ("dis-medium", "dis-fast", "tvl1", "flownets", "exact", f"flownets{FT}")
LABEL.update({f"{n}{V2}": f"{LABEL[n]}, K=7 x 10 fields" for n in V2_BASES})
E2E_V2 = f"flownets{FT}{V2}{E2E}"  # the gesture-trained network and the shipped recognizer's recipe, trained together
LABEL[E2E_V2] = f"{LABEL[f'flownets{FT}{V2}']}, end-to-end"


def reads_exact(row: str) -> bool:
    """An oracle row: its flow is the generator's, read from caches, so it has no runtime to report."""
    return row.removesuffix(V2) == "exact"


DEFAULT_ROWS = ["dis-medium", "dis-fast", *NETWORKS, "tvl1", "idt", *(f"{n}{E2E}" for n in NETWORKS),
                f"flownext32{BNI}", f"flownext32{FT}", *(f"{n}{V2}" for n in V2_BASES), E2E_V2]
ALPHA = 0.05  # a finding holds (or is reversed) only beyond what chance would give this often


def label(r: dict) -> str:
    """A row's name in the table: the TV-L1 row says when its solver is the fast one."""
    return LABEL[r["row"]] + (" (tvl1-fast)" if r.get("flow_method") == "tvl1-fast" else "")
