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


@pytest.mark.parametrize("cmd, k", CASES, ids=[f"{c.replace(' ', '-')}-{k}" for c, k in CASES])
def test_bad_arguments_are_one_line_and_exit_2(cmd, k, tmp_path, capsys):
    (tmp_path / "text.txt").write_text("not a video, an image, a model or JSON\n")
    (tmp_path / "empty.bin").write_bytes(b"")
    (tmp_path / "adir").mkdir()
    argv = [a.format(tmp=tmp_path) for a in TABLE[cmd][k]]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = exc.code
    err = [line for line in capsys.readouterr().err.strip().splitlines() if line.strip()]
    assert code == 2, (argv, err)
    assert err and "error" in err[-1] and "Traceback" not in "\n".join(err), (argv, err)
