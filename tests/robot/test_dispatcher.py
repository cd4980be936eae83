"""robot-sim's dialogue: requests, arguments, confirmation, cancellation, follow mode."""

import json
import subprocess
import sys

from miburi.robot.commands import load_commands
from miburi.robot.dispatcher import Dispatcher

CMDS = load_commands().commands


def say(d: Dispatcher, gesture: str, now: float = 0.0) -> list[str]:
    return d.handle({"gesture": gesture, "command": CMDS[gesture]}, now=now)


def test_bring_left_yes_executes():
    d = Dispatcher()
    assert say(d, "bring-drink") == ["bring the drink? (left or right? yes/no)"]
    assert say(d, "on-the-left") == ["bring the drink (on the left)? (yes/no)"]
    assert say(d, "yes") == ["executing: bring the drink (on the left)"]
    assert d.pending is None and [r.describe() for r in d.done] == ["bring the drink (on the left)"]


def test_an_action_of_ones_own_runs_at_once_and_leaves_a_request_pending():
    d = Dispatcher()
    say(d, "bring-drink")
    assert d.handle({"gesture": "swipe-right", "command": {"action": "turn", "degrees": -90}}, now=1.0) == \
        ["executing: turn degrees=-90"]
    assert d.pending is not None and say(d, "yes", now=2.0) == ["executing: bring the drink"]
    assert [r.describe() for r in d.done] == ["turn degrees=-90", "bring the drink"]


def test_no_cancels_and_nothing_runs():
    d = Dispatcher()
    say(d, "bring-food")
    say(d, "on-the-right")
    assert say(d, "no") == ["cancelled: bring the food (on the right)"]
    assert d.done == [] and say(d, "yes") == ["yes? there is nothing to confirm"]


def test_bag_and_follow_state():
    d = Dispatcher()
    assert say(d, "drop-bag") == ["I am not holding a bag"]
    say(d, "pick-bag")
    assert say(d, "yes") == ["executing: pick the bag"] and d.holding == "bag"
    assert say(d, "pick-bag") == ["I am already holding the bag"]
    assert say(d, "follow-me") == ["following you"] and d.following
    assert say(d, "follow-me") == ["already following you"]
    say(d, "drop-bag")
    assert say(d, "yes") == ["executing: drop the bag"] and d.holding is None
    assert say(d, "stop-follow-me") == ["stopped following"] and not d.following


def test_side_without_request_and_expiry():
    d = Dispatcher(pending_timeout=5.0)
    assert "no request" in say(d, "on-the-left")[0]
    say(d, "bring-drink", now=0.0)
    assert say(d, "yes", now=10.0) == ["request expired: bring the drink", "yes? there is nothing to confirm"]


def test_robot_sim_cli_reads_json_lines(tmp_path):
    lines = [{"gesture": g, "command": CMDS[g]} for g in ("bring-drink", "on-the-left", "yes")]
    lines.append({"gesture": "swipe-right", "command": {"action": "turn", "degrees": -90}})  # another vocabulary
    log = tmp_path / "cmds.jsonl"
    log.write_text("\n".join(json.dumps(x) for x in lines) + "\nnot json\n")
    r = subprocess.run([sys.executable, "-m", "miburi", "robot-sim", "--input", str(log)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[-2:] == ["robot: executing: bring the drink (on the left)",
                                          "robot: executing: turn degrees=-90"]
    assert "line 5: not a JSON object" in r.stderr
