"""Bad arguments and files get a clear line and exit 2, never a traceback (issue 20 item 8)."""

import subprocess
import sys
from pathlib import Path

import pytest

IMG = str(Path(__file__).resolve().parents[2] / "docs" / "img" / "gestures_strip.png")
CASES = [
    (["data", "gestures", "--out", "{tmp}/afile", "--users", "1", "--reps", "1", "--gestures", "no", "--size", "64x48"],
     "is a file"),
    (["data", "gestures", "--out", "{tmp}/big", "--size", "100000x100000"], "megapixels"),
    (["robot-sim", "--input", "{tmp}/bin.dat"], "not text"),
    (["flow", "infer", "--model", "flownets", "--width", "7", IMG, IMG, "--out", "{tmp}/x.flo"], "width must be in"),
]


@pytest.mark.parametrize("argv, msg", CASES, ids=["out-is-a-file", "huge-size", "binary-input", "huge-width"])
def test_bad_input_is_a_clear_error_and_exit_2(tmp_path, argv, msg):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "bin.dat").write_bytes(bytes(range(128, 256)) * 8)
    argv = [a.format(tmp=tmp_path) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "miburi", *argv], capture_output=True, text=True, timeout=120)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and msg in err and "Traceback" not in err, err
    assert msg in err.splitlines()[-1], err  # one line says it (argparse prints its usage above)
