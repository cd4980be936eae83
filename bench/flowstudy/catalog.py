"""The flow study's networks, methods and the paper's Table III figures it checks against."""

from __future__ import annotations

from pathlib import Path

from miburi.flow.models import model_info

REPO = Path(__file__).resolve().parents[2]
MODELS = ["flownets", "flownext32", "attflownext32", "midflownext32", "attmidflownext32"]
CLASSICAL = ["tvl1", "dis-medium", "dis-fast", "farneback", "zero"]  # zero flow: the no-learning floor
BEGIN, END = "<!-- flow-results:begin -->", "<!-- flow-results:end -->"
# Table III of the paper (Chairs EPE), for the claims check
PAPER_CHAIRS = {m: model_info(m).paper_chairs_epe for m in MODELS}
NAMES = {m: model_info(m).paper_name for m in MODELS}
# Table III's runtime (s, TITAN X) and parameters (M), for the paper's cost claims (Sec. IV-A):
# attention makes the network faster and smaller, midway faster but larger, both together slower
PAPER_COST = {m: (model_info(m).paper_seconds, model_info(m).paper_params / 1e6) for m in MODELS}
