"""The gesture -> command YAML: the shipped default and errors that point at the line."""

import pytest

from miburi.errors import MiburiError
from miburi.gesture.layout import GESTURES
from miburi.robot.commands import load_commands, parse_commands


def test_default_map_covers_the_ten_gestures():
    m = load_commands()
    assert set(m.commands) == set(GESTURES)
    assert m.get("follow-me") == {"action": "follow", "enable": True}
    assert m.get("yes") == {"action": "confirm"} and m.get("no") == {"action": "cancel"}


def test_yes_no_on_off_stay_strings_and_shorthand():
    m = parse_commands("yes: confirm\nno: {action: cancel, say: off}\nfollow-me: {action: follow, enable: true}\n")
    assert m.commands == {"yes": {"action": "confirm"}, "no": {"action": "cancel", "say": "off"},
                          "follow-me": {"action": "follow", "enable": True}}


@pytest.mark.parametrize("text, line, words", [
    ("yes: confirm\nno: [cancel\n", 3, "invalid YAML"),
    ("yes: confirm\n\nWave!: {action: hello}\n", 3, "bad gesture name 'Wave!'"),
    ("yes: confirm\nnone: {action: stop}\n", 2, "'none' is the no-command class"),
    ("7: confirm\n", 1, "gesture names are strings"),
    ("yes: confirm\nno: 3\n", 2, "must be a mapping"),
    ("yes: confirm\nyes: cancel\n", 2, "mapped twice"),
    ("yes: confirm\n  bad indent: x\n", 2, "invalid YAML"),
    ("- yes\n", 1, "expected a mapping"),
])
def test_errors_name_file_and_line(tmp_path, text, line, words):
    f = tmp_path / "cmds.yaml"
    f.write_text(text)
    with pytest.raises(MiburiError) as exc:
        load_commands(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}:{line}:") and words in msg and "\n" not in msg


def test_missing_and_empty_files(tmp_path):
    with pytest.raises(MiburiError, match="cannot read"):
        load_commands(tmp_path / "none.yaml")
    (tmp_path / "e.yaml").write_text("# nothing\n")
    with pytest.raises(MiburiError, match="empty"):
        load_commands(tmp_path / "e.yaml")
