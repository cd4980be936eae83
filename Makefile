# miburi: the two commands of the README work from nothing (they create .venv and install).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)

.PHONY: demo test lint install bench bench-quick results-flow results-gesture clean ros browser

install: $(STAMP)

# torch first, pinned to the CPU build on disk; then the package with its extras. A range on
# torch in pyproject keeps pip from replacing it with a CUDA build.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --disable-pip-version-check torch==2.13.0
	$(BIN)/pip install -q --disable-pip-version-check -e ".[train,test,onnx]"
	rm -f $(VENV)/.installed-*; touch $@

demo: $(STAMP)
	$(BIN)/miburi demo --out out/demo

# System parts the tests use for real: ROS 1 (rospy, rosmaster) from Debian, exposed to the
# venv module by module, and headless Chromium. Each prints why and carries on if it cannot.
ros: $(STAMP)
	sh tools/ros_venv.sh $(VENV)

browser:
	sh tools/browser.sh

test: $(STAMP) ros browser
	$(BIN)/pytest

# ruff is not a dependency of the package: installed into the venv on first use
lint: $(STAMP)
	test -x $(BIN)/ruff || $(BIN)/pip install -q --disable-pip-version-check ruff==0.17.7
	$(BIN)/ruff check src tests bench

clean:
	rm -rf out .pytest_cache

# Every speed figure of docs/performance.md (~20 min on the 2-core EPYC; --quick ~2 min)
bench: $(STAMP)
	$(BIN)/miburi bench --json out/bench/bench.json --md out/bench/bench.md \
	  --accuracy docs/results_flow_epe.json --plot out/bench/speed_accuracy.png

bench-quick: $(STAMP)
	$(BIN)/miburi bench --quick --json out/bench/quick.json --md out/bench/quick.md

# The CPU-scale flow study of docs/results.md (resumable, one torch thread; each --stop-at slice
# of the five networks takes hours here: see the command's time in docs/results.md)
results-flow: $(STAMP)
	nice -n 10 $(BIN)/python bench/results_flow.py --threads 1

# Table IV at CPU scale (resumable; rows are kept in docs/records/gesture). One thread per process
# and two processes side by side (extraction shards, both evaluations): the conditions the
# recorded rows were timed under (one thread, the other core busy).
results-gesture: $(STAMP)
	nice -n 10 $(BIN)/python bench/results_gesture.py --threads 1 --workers 2
