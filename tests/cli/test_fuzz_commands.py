"""Every command over a table of bad arguments and files: exit 2 and one line that says what is
wrong, never a traceback (issue 20's rule for the CLI). In process, so the table stays cheap."""

import pytest

from miburi.cli.main import build_parser, main

# {tmp}: a scratch folder holding text.txt (a text file), empty.bin (zero bytes) and adir/ (a folder)
TABLE = {
    "flow infer": [["flow", "infer", "--model", "zero", "{tmp}/missing.png", "{tmp}/missing.png", "--out", "{tmp}/o.flo"],
                   ["flow", "infer", "--model", "zero", "{tmp}/text.txt", "{tmp}/text.txt", "--out", "{tmp}/o.flo"]],
    "flow eval": [["flow", "eval", "--model", "zero", "--dataset", "chairs:{tmp}/missing"],
                  ["flow", "eval", "--model", "zero", "--dataset", "nosuchkind:{tmp}"]],
    "flow train": [["flow", "train", "--model", "flownets", "--dataset", "chairs:{tmp}/missing", "--out", "{tmp}/t"],
                   ["flow", "train", "--model", "flownets", "--steps", "-5", "--out", "{tmp}/t2"]],
    "flow export": [["flow", "export", "--checkpoint", "{tmp}/missing.ckpt", "--out", "{tmp}/e.safetensors"],
                    ["flow", "export", "--checkpoint", "{tmp}/text.txt", "--out", "{tmp}/e.safetensors"]],
    "flow report": [["flow", "report", "--methods", "nosuchmethod", "--dataset", "chairs:{tmp}/missing", "--out", "{tmp}/r"]],
    "flow models": [["flow", "models", "--width", "-1"]],
    "flow demo": [["flow", "demo", "--size", "0x0", "--out", "{tmp}/fd"]],
    "data chairs": [["data", "chairs", "--out", "{tmp}/text.txt", "--pairs", "2"],
                    ["data", "chairs", "--out", "{tmp}/c", "--pairs", "-1"]],
    "data gestures": [["data", "gestures", "--out", "{tmp}/g", "--users", "0"],
                      ["data", "gestures", "--out", "{tmp}/g2", "--gestures", "wave-hands"]],
    "data export-flow": [["data", "export-flow", "--dataset", "miburi:{tmp}/missing", "--clip", "no/u01_r1", "--frame", "1",
                          "--out", "{tmp}/f.flo"]],
    "gesture extract-flow": [["gesture", "extract-flow", "--dataset", "miburi:{tmp}/missing", "--flow", "dis-fast",
                              "--out", "{tmp}/x"],
                             ["gesture", "extract-flow", "--dataset", "folder:{tmp}/adir", "--flow", "nosuchflow",
                              "--out", "{tmp}/x2"]],
    "gesture train": [["gesture", "train", "--dataset", "miburi:{tmp}/missing", "--flow", "dis-fast", "--out", "{tmp}/m"],
                      ["gesture", "train", "--dataset", "folder:{tmp}/adir", "--flow", "cache:{tmp}/missing",
                       "--out", "{tmp}/m2"],
                      ["gesture", "train", "--dataset", "folder:{tmp}/adir", "--segments", "0", "--out", "{tmp}/m3"]],
    "gesture eval": [["gesture", "eval", "--dataset", "folder:{tmp}/adir", "--checkpoint", "{tmp}/missing"],
                     ["gesture", "eval", "--dataset", "folder:{tmp}/adir", "--checkpoint", "{tmp}/adir"]],
    "gesture idt": [["gesture", "idt", "{tmp}/missing.mp4"], ["gesture", "idt", "{tmp}/text.txt"]],
    "gesture compare": [["gesture", "compare", "{tmp}/missing.json", "{tmp}/missing.json"],
                        ["gesture", "compare", "{tmp}/empty.bin", "{tmp}/text.txt"]],
    "gesture fuse-scores": [["gesture", "fuse-scores", "{tmp}/missing.json", "{tmp}/missing.json"],
                            ["gesture", "fuse-scores", "{tmp}/text.txt", "{tmp}/empty.bin", "--weights", "1,x"],
                            ["gesture", "fuse-scores", "{tmp}/text.txt"]],
    "gesture oracle": [["gesture", "oracle", "--train", "miburi:{tmp}/missing", "--test", "miburi:{tmp}/missing"]],
    "gesture familiar": [["gesture", "familiar", "--model", "{tmp}/missing", "--fit", "miburi:{tmp}/missing",
                          "--calibrate", "miburi:{tmp}/missing"]],
    "gesture fuse": [["gesture", "fuse", "--members", "{tmp}/missing1,{tmp}/missing2", "--out", "{tmp}/fu"]],
    "demo": [["demo", "--script", "juggle:3", "--out", "{tmp}/d"], ["demo", "--model", "{tmp}/missing", "--out", "{tmp}/d2"]],
    "record": [["record", "--gesture", "juggle", "--user", "1", "--out", "{tmp}/rec"],
               ["record", "--gesture", "yes", "--user", "0", "--out", "{tmp}/rec2"]],
    "run": [["run", "--source", "{tmp}/missing.mp4"], ["run", "--source", "{tmp}/text.txt"],
            ["run", "--source", "camera:abc"], ["run", "--source", "{tmp}/missing.mp4", "--model", "{tmp}/missing"]],
    "robot-sim": [["robot-sim", "--input", "{tmp}/missing.jsonl"], ["robot-sim", "--duration", "-1"]],
    "bench": [["bench", "--sections", "nosuchsection"], ["bench", "--sizes", "0x0"]],
    "export onnx": [["export", "onnx", "--model", "nosuchnet", "--size", "64x64", "--out", "{tmp}/o.onnx"],
                    ["export", "onnx", "--model", "flownets", "--size", "0x0", "--out", "{tmp}/o.onnx"]],
}
CASES = [(cmd, k) for cmd, rows in TABLE.items() for k in range(len(rows))]

# rows whose one line must also say what is wrong: (argv, words the line holds). {tmp} also holds
# img.png (a 64x48 image), pv5.json ({"per_video": 5}) and pvlist.json ({"per_video": [1, 2]})
SAID = [
    # a missing weights file is named as missing, not as a file without a model card
    (["flow", "infer", "--weights", "{tmp}/missing.safetensors", "{tmp}/img.png", "{tmp}/img.png", "--out", "{tmp}/o.flo"],
     "missing.safetensors: weights file not found"),
    (["flow", "eval", "--weights", "{tmp}/missing.safetensors", "--dataset", "chairs:{tmp}/missing"],
     "missing.safetensors: weights file not found"),
    (["export", "onnx", "--weights", "{tmp}/missing.safetensors", "--size", "64x64", "--out", "{tmp}/o.onnx"],
     "missing.safetensors: weights file not found"),
    # results of another shape
    (["gesture", "compare", "{tmp}/pv5.json", "{tmp}/pv5.json"], "pv5.json: 'per_video' must be a list of clip objects"),
    (["gesture", "compare", "{tmp}/pvlist.json", "{tmp}/pvlist.json"], "pvlist.json: 'per_video' must be a list of clip objects"),
    (["gesture", "fuse-scores", "{tmp}/pv5.json", "{tmp}/pv5.json"], "pv5.json: 'per_video' must be a list of clip objects"),
    (["gesture", "fuse-scores", "{tmp}/pvlist.json", "{tmp}/pvlist.json"], "pvlist.json: 'per_video' must be a list"),
    # an output folder that is a file, or an output file under a file: said first, before any work
    (["demo", "--out", "{tmp}/text.txt", "--script", "yes", "--size", "64x48", "--fast", "--no-save"],
     "--out {tmp}/text.txt: is a file, not a folder"),
    (["flow", "demo", "--out", "{tmp}/text.txt", "--size", "64x48"], "--out {tmp}/text.txt: is a file, not a folder"),
    (["flow", "train", "--model", "flownets", "--dataset", "chairs:{tmp}/missing", "--out", "{tmp}/text.txt"],
     "--out {tmp}/text.txt: is a file, not a folder"),
    (["gesture", "idt", "--train", "folder:{tmp}/adir", "--out", "{tmp}/text.txt"], "--out {tmp}/text.txt: is a file"),
    (["gesture", "extract-flow", "--dataset", "folder:{tmp}/adir", "--flow", "dis-fast", "--out", "{tmp}/text.txt"],
     "--out {tmp}/text.txt: is a file, not a folder"),
    (["gesture", "train", "--dataset", "folder:{tmp}/adir", "--flow", "dis-fast", "--out", "{tmp}/text.txt"],
     "--out {tmp}/text.txt: is a file, not a folder"),
    (["gesture", "fuse", "--members", "{tmp}/missing1,{tmp}/missing2", "--out", "{tmp}/text.txt"],
     "--out {tmp}/text.txt: is a file, not a folder"),
    (["record", "--gesture", "yes", "--user", "1", "--source", "{tmp}/missing.mp4", "--out", "{tmp}/text.txt"],
     "--out {tmp}/text.txt: is a file, not a folder"),
    (["flow", "infer", "--model", "zero", "{tmp}/img.png", "{tmp}/img.png", "--out", "{tmp}/text.txt/x.flo"],
     "--out {tmp}/text.txt/x.flo: {tmp}/text.txt is a file, not a folder"),
    (["gesture", "eval", "--dataset", "folder:{tmp}/adir", "--checkpoint", "{tmp}/missing", "--json", "{tmp}/text.txt/x.json"],
     "--json {tmp}/text.txt/x.json: {tmp}/text.txt is a file, not a folder"),
]


def _commands() -> set[str]:
    import argparse

    out = set()

    def walk(parser, prefix):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            out.add(" ".join(prefix))
        for a in subs:
            for name, sp in a.choices.items():
                walk(sp, [*prefix, name])

    walk(build_parser(), [])
    return out


def test_the_table_covers_every_command():
    assert _commands() == set(TABLE)


def _scratch(tmp_path) -> None:
    (tmp_path / "text.txt").write_text("not a video, an image, a model or JSON\n")
    (tmp_path / "empty.bin").write_bytes(b"")
    (tmp_path / "adir").mkdir()


@pytest.mark.parametrize("cmd, k", CASES, ids=[f"{c.replace(' ', '-')}-{k}" for c, k in CASES])
def test_bad_arguments_are_one_line_and_exit_2(cmd, k, tmp_path, capsys):
    _scratch(tmp_path)
    argv = [a.format(tmp=tmp_path) for a in TABLE[cmd][k]]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = [line for line in capsys.readouterr().err.strip().splitlines() if line.strip()]
    assert code == 2, (argv, err)
    assert err and "error" in err[-1] and "Traceback" not in "\n".join(err), (argv, err)


SAID_IDS = [f"{'-'.join(w for w in a[:2] if not w.startswith('-'))}-{k}" for k, (a, _) in enumerate(SAID)]


@pytest.mark.parametrize("argv, said", SAID, ids=SAID_IDS)
def test_the_one_line_says_what_is_wrong(argv, said, tmp_path, capsys):
    import json

    import cv2
    import numpy as np

    _scratch(tmp_path)
    cv2.imwrite(str(tmp_path / "img.png"), np.full((48, 64, 3), 128, np.uint8))
    (tmp_path / "pv5.json").write_text(json.dumps({"per_video": 5}))
    (tmp_path / "pvlist.json").write_text(json.dumps({"per_video": [1, 2]}))
    argv = [a.format(tmp=tmp_path) for a in argv]
    code = main(argv)
    err = [line for line in capsys.readouterr().err.strip().splitlines() if line.strip()]
    assert code == 2 and len(err) == 1 and said.format(tmp=tmp_path) in err[0], (argv, err)
