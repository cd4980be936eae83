"""A study's stages are `miburi` commands in subprocesses (their own threads, their own log), so a
killed study resumes at the stage it was in; the thread count reaches them as OMP_NUM_THREADS."""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def miburi(*args: str, log: Path | None = None) -> None:
    """One stage; its output goes to `log` (appended) or to the terminal."""
    if log is None:
        cmd = [sys.executable, "-m", "miburi", *args]
        print("+", " ".join(shlex.quote(c) for c in cmd), flush=True)
        code = subprocess.run(cmd, cwd=REPO).returncode
        if code:
            raise RuntimeError(f"{' '.join(args[:2])} failed ({code})")
        return
    side_by_side([list(args)], log=log)


def side_by_side(commands: list[list[str]], *, log: Path) -> None:
    """Run `miburi` commands at once (one per core, with --threads 1) and wait for all; any
    failure is an error. Each command is a whole stage of its own, so they share nothing but the log."""
    log.parent.mkdir(parents=True, exist_ok=True)
    procs = []
    with open(log, "a") as fh:
        for args in commands:
            cmd = [sys.executable, "-m", "miburi", *args]
            print("+", " ".join(shlex.quote(c) for c in cmd), flush=True)
            procs.append((args, subprocess.Popen(cmd, cwd=REPO, stdout=fh, stderr=subprocess.STDOUT, env=os.environ)))
        codes = [(args, p.wait()) for args, p in procs]
    for args, code in codes:
        if code:
            tail = log.read_text().strip().splitlines()[-1:]
            raise RuntimeError(f"{' '.join(args[:2])} failed ({code}): {' '.join(tail)}")
