from miburi.gesture.synth.sequence import Scripted
from miburi.live.score import score

SCRIPT = [Scripted("follow-me", 0.5, 3.0), Scripted("none", 4.0, 6.0, "distractor"), Scripted("yes", 7.0, 9.0)]


def msg(gesture, w0, w1, t):
    return {"gesture": gesture, "window": [w0, w1], "t": t}


def test_each_command_goes_to_the_action_it_overlaps_most():
    outcomes, stray = score(SCRIPT, [msg("follow-me", 0.4, 3.2, 3.6), msg("no", 6.8, 9.1, 9.5)])
    assert [o.verdict for o in outcomes] == ["ok", "ok", "wrong"]
    assert abs(outcomes[0].delay - 0.6) < 1e-9 and outcomes[1].delay is None
    assert stray == []


def test_distractor_command_repeats_misses_and_strays_are_reported():
    messages = [msg("follow-me", 0.5, 1.5, 2.0), msg("follow-me", 1.6, 3.0, 3.5), msg("on-the-left", 4.2, 5.0, 5.5),
                msg("yes", 10.0, 11.0, 11.5)]
    outcomes, stray = score(SCRIPT, messages)
    assert [o.verdict for o in outcomes] == ["repeated", "false command", "missed"]
    assert [m["gesture"] for m in stray] == ["yes"]
    assert not any(o.correct for o in outcomes)
