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
    (["flow", "infer", "--weights", "{tmp}/w.safetensors", IMG, IMG, "--out", "{tmp}/y.flo"], "must name a network"),
    (["flow", "infer", "--model", "flownets", "--width", "0.5", "--weights", "{tmp}/bare.safetensors", IMG, IMG,
      "--out", "{tmp}/z.flo"], "weights do not fit flownets"),
    (["flow", "infer", "--weights", "{tmp}/nan.safetensors", IMG, IMG, "--out", "{tmp}/n.flo"], "NaN or inf"),
    (["flow", "infer", "--model", "flownets", "--width", "0.25", "{tmp}/one.png", "{tmp}/one.png", "--out", "{tmp}/o.flo"],
     "at least 32x32"),
    (["data", "export-flow", "--dataset", "miburi:{tmp}/gs", "--clip", "no/u01_r1", "--frame", "1", "--out", "{tmp}/f.flo"],
     "not a miburi ground-truth file"),
]
SHIPPED_FLOW = Path(__file__).resolve().parents[2] / "models" / "flow" / "flownets_w0.25_chairs-synth.safetensors"


@pytest.mark.parametrize("argv, msg", CASES, ids=["out-is-a-file", "huge-size", "binary-input", "huge-width",
                                                  "card-model-not-a-name", "weights-of-another-width", "nan-weights",
                                                  "1x1-images",
                                                  "empty-ground-truth"])
@pytest.mark.slow
def test_bad_input_is_a_clear_error_and_exit_2(tmp_path, argv, msg):
    import shutil

    (tmp_path / "afile").write_text("x")
    (tmp_path / "bin.dat").write_bytes(bytes(range(128, 256)) * 8)
    shutil.copyfile(SHIPPED_FLOW, tmp_path / "w.safetensors")
    (tmp_path / "w.json").write_text('{"model": 5}')
    import cv2
    import numpy as np

    cv2.imwrite(str(tmp_path / "one.png"), np.zeros((1, 1, 3), np.uint8))
    shutil.copyfile(SHIPPED_FLOW, tmp_path / "bare.safetensors")  # width 0.25, no card beside it
    from safetensors.torch import load_file, save_file

    state = load_file(str(SHIPPED_FLOW))
    first = next(iter(state))
    state[first] = state[first].clone().fill_(float("nan"))
    save_file(state, str(tmp_path / "nan.safetensors"))
    shutil.copyfile(SHIPPED_FLOW.with_suffix(".json"), tmp_path / "nan.json")
    gt = tmp_path / "gs" / "gt" / "no"
    gt.mkdir(parents=True)
    (gt / "u01_r1.npz").write_bytes(b"")  # a zero-byte ground truth
    (tmp_path / "gs" / "annotations.csv").write_text(
        "path,gesture,user,repetition,frames,fps,width,height,start_frame,end_frame\n"
        "videos/no/u01_r1.mp4,no,1,1,10,30,64,48,1,9\n")
    argv = [a.format(tmp=tmp_path) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "miburi", *argv], capture_output=True, text=True, timeout=120)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and msg in err and "Traceback" not in err, err
    assert msg in err.splitlines()[-1], err  # one line says it (argparse prints its usage above)
