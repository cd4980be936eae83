"""`miburi run` end to end: file in, JSON commands out on stdout, a JSONL file and ROS."""

import json
import queue
import threading
import time

import pytest
from live_clips import CLASSES, FLOW_SIZE, RIGHT, HorizontalMotion, render, write_video

from miburi.cli.main import main
from miburi.live.recognizer import save_window_model


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    clip = write_video(d / "right.mp4", render(RIGHT))
    model = save_window_model(d / "model", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                              snippets=5, flow_method="dis-fast")
    return clip, model


def test_run_file_to_stdout_and_jsonl(setup, tmp_path, capsys):
    clip, model = setup
    log = tmp_path / "cmds.jsonl"
    rc = main(["run", "--source", str(clip), "--model", str(model), "--sink", "stdout",
               "--sink", f"jsonl:{log}", "--stats"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    lines = [json.loads(x) for x in out.splitlines()]
    assert len(lines) == 1 and lines == [json.loads(x) for x in log.read_text().splitlines()]
    msg = lines[0]
    assert msg["gesture"] == "on-the-right" and msg["command"] == {"action": "side", "side": "right"}
    assert {"t", "gesture", "command", "confidence", "window", "latency_ms"} <= set(msg)
    assert 0.5 < msg["confidence"] <= 1 and msg["window"][0] < msg["window"][1] <= msg["t"]
    assert "stats:" in err and "flow" in err and "recognise" in err and "dropped_capture=0" in err


def test_run_with_custom_commands_and_yaml_errors(setup, tmp_path, capsys):
    clip, model = setup
    cmds = tmp_path / "robot.yaml"
    cmds.write_text("on-the-right:\n  action: turn\n  degrees: -90\n")
    assert main(["run", "--source", str(clip), "--model", str(model), "--commands", str(cmds)]) == 0
    assert json.loads(capsys.readouterr().out)["command"] == {"action": "turn", "degrees": -90}
    cmds.write_text("yes: {action: confirm}\non-the-right: {action: turn\nno: {action: cancel}\n")
    assert main(["run", "--source", str(clip), "--model", str(model), "--commands", str(cmds)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"miburi: error: {cmds}:3:") and "\n" not in err


def test_run_user_errors_are_one_line(setup, tmp_path, capsys):
    clip, model = setup
    assert main(["run", "--source", str(tmp_path / "missing.mp4"), "--model", str(model)]) == 2
    assert "missing.mp4" in capsys.readouterr().err
    assert main(["run", "--source", str(clip), "--model", str(tmp_path)]) == 2
    assert "not a gesture model folder" in capsys.readouterr().err
    assert main(["run", "--source", str(clip), "--model", str(model), "--sink", "udp:x"]) == 2
    assert "expected stdout" in capsys.readouterr().err


def test_run_publishes_on_ros(setup, ros_master, tmp_path, capsys):
    from miburi.ros.ros1 import RosChild

    clip, model = setup
    sub = RosChild("sub-string", "/miburi/command", "--node", "listener")
    assert sub.proc.stdout.readline().strip() == "ready"
    got: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [got.put(x) for x in sub.lines()], daemon=True).start()
    try:
        log = tmp_path / "c.jsonl"
        rc = main(["run", "--source", str(clip), "--model", str(model), "--sink", "ros:/miburi/command",
                   "--sink", f"jsonl:{log}", "--node", "miburi_test", "--latch"])
        assert rc == 0
        first = json.loads(got.get(timeout=15))
        time.sleep(0.5)
        assert got.empty()  # exactly the commands: one gesture, one message
        assert first == json.loads(log.read_text())
    finally:
        sub.stop()


def test_a_failing_sink_does_not_stop_the_others(setup, tmp_path, capsys):
    clip, model = setup
    log = tmp_path / "cmds.jsonl"
    rc = main(["run", "--source", str(clip), "--model", str(model), "--sink", "jsonl:/dev/full",
               "--sink", f"jsonl:{log}", "--stats"])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert [json.loads(x)["gesture"] for x in log.read_text().splitlines()] == ["on-the-right"]
    assert err.count("sink jsonl:/dev/full") == 1 and "sink_errors=1" in err
    assert err.count("/dev/full") == 1 and "on close" not in err, err  # its close fails on the same bytes: no news


@pytest.mark.slow
def test_a_reader_that_hangs_up_on_stdout_costs_no_other_sink_a_command(tmp_path):
    """`miburi run | head -0`: stdout's reader is gone before the first command. That sink is
    reported once; the command log still gets every command, and the run ends as usual (0)."""
    import subprocess
    import sys

    both = RIGHT[:2] + [(22, (0, 0)), (21, (-3, 0)), (24, (0, 0))]  # right, pause 1.5 s, left
    clip = write_video(tmp_path / "both.mp4", render(both))
    model = save_window_model(tmp_path / "model", HorizontalMotion(), classes=CLASSES, flow_size=FLOW_SIZE,
                              snippets=5, flow_method="dis-fast")
    log = tmp_path / "cmds.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "miburi", "run", "--source", str(clip), "--model", str(model),
                             "--sink", "stdout", "--sink", f"jsonl:{log}", "--threads", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader hangs up at once
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0, err
    assert [json.loads(x)["gesture"] for x in log.read_text().splitlines()] == ["on-the-right", "on-the-left"]
    lines = [x for x in err.splitlines() if x.strip()]
    assert lines == ["miburi: sink stdout: Broken pipe; the other sinks keep receiving commands"], err


def test_save_is_checked_before_the_run_starts(setup, tmp_path, capsys):
    """--save naming a folder (or a path under a file) was two lines at the end of the run."""
    clip, model = setup
    (tmp_path / "d.mp4").mkdir()
    (tmp_path / "afile").write_text("x")
    for save, said in [(tmp_path / "d.mp4", f"--save {tmp_path / 'd.mp4'}: is a directory, not a file to write"),
                       (tmp_path / "afile" / "v.mp4", f"{tmp_path / 'afile'} is a file, not a folder")]:
        assert main(["run", "--source", str(clip), "--model", str(model), "--save", str(save)]) == 2
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert out == "" and len(lines) == 1 and said in lines[0], err  # no command: the clip was never run


def test_run_with_a_vocabulary_of_ones_own(setup, tmp_path, capsys):
    clip, _ = setup
    ours = save_window_model(tmp_path / "ours", HorizontalMotion(), classes=("swipe-left", "swipe-right", "none"),
                             flow_size=FLOW_SIZE, snippets=5, flow_method="dis-fast")
    run = ["run", "--source", str(clip), "--model", str(ours), "--stats"]
    assert main(run) == 0  # the shipped map shares no class with this model: recognised, nothing sent
    out, err = capsys.readouterr()
    assert out == "" and "swipe-left, swipe-right have no command" in err and "unmapped=1" in err
    cmds = tmp_path / "ours.yaml"
    cmds.write_text("swipe-right: {action: turn, degrees: -90}\n")
    assert main(run + ["--commands", str(cmds)]) == 0
    msg = json.loads(capsys.readouterr().out)
    assert msg["gesture"] == "swipe-right" and msg["command"] == {"action": "turn", "degrees": -90}
    cmds.write_text("swipe-right: turn\nwave: hello\n")  # a class the model lacks: an error at start
    assert main(run + ["--commands", str(cmds)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"miburi: error: {cmds}: maps wave, which the model does not recognise "
                   "(its classes: swipe-left, swipe-right)")


def test_a_live_config_and_its_run_flags_are_one_to_one():
    import dataclasses

    from miburi.cli.main import build_parser
    from miburi.robot.app import DEMO_SPOTTING, LiveConfig

    cfg = LiveConfig(source="bag:robot.bag", sinks=["stdout", "jsonl:c.jsonl"], model="m", threads=1, **DEMO_SPOTTING)
    args = build_parser().parse_args(["run", *cfg.flags()])
    fields = {f.name for f in dataclasses.fields(LiveConfig)} - {"sinks"}
    assert LiveConfig(sinks=args.sink, **{n: getattr(args, n) for n in fields}) == cfg
