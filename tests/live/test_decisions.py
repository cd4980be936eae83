"""Gesture spotting on scripted energy / probability streams (the logic alone, exact timings)."""

import numpy as np

from miburi.live.decisions import DecisionConfig, Spotter

CLASSES = ("yes", "no", "none")
FPS, HOP = 20, 0.25


def run(spotter, script, *, now_lag=0.0):
    """`script`: (seconds, energy, probs) segments fed at 20 fps with a tick every 0.25 s."""
    out, t = [], 0.0
    next_tick = HOP
    for seconds, energy, probs in script:
        for _ in range(int(round(seconds * FPS))):
            t += 1 / FPS
            spotter.motion(t, t, energy)
            if t >= next_tick - 1e-9:
                next_tick += HOP
                p = np.asarray(probs, float) if spotter.wants_probs else None
                out += spotter.step(t, p, now=t + now_lag)
    out += spotter.finish(t, t, None, now=t + now_lag)
    return out


YES = (0.1, 0.8, 0.1)  # probabilities ordered as CLASSES: p(no)=0.8
STILL, MOVE = 0.0, 50.0


def commands(ds):
    """(gesture, start, end) rounded to the 20 fps frame (the 3-field median delays by one)."""
    return [(d.gesture, round(d.start * 20) / 20, round(d.end * 20) / 20) for d in ds if d.kind == "command"]


def test_one_gesture_one_command():
    ds = run(Spotter(CLASSES), [(1, STILL, YES), (2, MOVE, YES), (1.5, STILL, YES)])
    assert commands(ds) == [("no", 1.1, 3.05)] and len(ds) == 1
    assert abs(ds[0].confidence - 0.8) < 1e-9 and ds[0].t >= 3.05 + 0.4


def test_no_motion_no_command_even_if_the_classifier_insists():
    assert run(Spotter(CLASSES), [(5, STILL, YES)]) == []


def test_none_class_and_low_confidence_are_rejected():
    none = (0.1, 0.1, 0.8)
    ds = run(Spotter(CLASSES), [(1, STILL, YES), (2, MOVE, none), (1, STILL, none)])
    assert [(d.kind, d.gesture, d.reason) for d in ds] == [("rejected", "none", "not a gesture")]
    unsure = (0.45, 0.3, 0.25)
    ds = run(Spotter(CLASSES), [(1, STILL, YES), (2, MOVE, unsure), (1, STILL, unsure)])
    assert [d.kind for d in ds] == ["rejected"] and "no class held" in ds[0].reason


def test_hysteresis_needs_consecutive_windows_and_holds_until_release():
    flicker = [(1, STILL, YES)] + [(0.25, MOVE, p) for p in [(0.6, 0.3, 0.1), (0.3, 0.6, 0.1)] * 4]
    ds = run(Spotter(CLASSES), flicker + [(1, STILL, (0.3, 0.3, 0.4))])
    assert [d.kind for d in ds] == ["rejected"]  # never two windows in a row above threshold
    # once "no" is active, a dip to 0.4 (>= release 0.35) keeps it active over a rival at 0.45
    steady = [(1, STILL, YES), (0.5, MOVE, YES), (1.0, MOVE, (0.45, 0.4, 0.15)), (1, STILL, YES)]
    ds = run(Spotter(CLASSES), steady)
    assert commands(ds)[0][0] == "no"


def test_cooldown_suppresses_a_second_gesture_right_after():
    script = [(1, STILL, YES), (1.5, MOVE, YES), (0.6, STILL, YES), (1.5, MOVE, YES), (1, STILL, YES)]
    ds = run(Spotter(CLASSES, DecisionConfig(cooldown=2.0)), script)
    assert [d.kind for d in ds] == ["command", "cooldown"]
    ds = run(Spotter(CLASSES, DecisionConfig(cooldown=0.1)), script)
    assert [d.kind for d in ds] == ["command", "command"]


def test_stale_command_is_dropped():
    script = [(1, STILL, YES), (2, MOVE, YES), (1, STILL, YES)]
    ds = run(Spotter(CLASSES, DecisionConfig(max_latency=0.5)), script, now_lag=1.0)
    assert [d.kind for d in ds] == ["stale"] and ds[0].latency > 0.5
    ds = run(Spotter(CLASSES, DecisionConfig(max_latency=2.0)), script, now_lag=1.0)
    assert [d.kind for d in ds] == ["command"]


def test_twitch_is_too_short_and_a_gesture_cut_by_the_stream_end_is_no_command():
    ds = run(Spotter(CLASSES), [(1, STILL, YES), (0.2, MOVE, YES), (1, STILL, YES)])
    assert [d.kind for d in ds] == ["short"]
    for tail in (0.0, 0.1):  # the clip ends mid-gesture: cut, never commanded
        ds = run(Spotter(CLASSES), [(1, STILL, YES), (2, MOVE, YES), (tail, STILL, YES)])
        assert [(d.kind, d.gesture) for d in ds] == [("cut", "no")] and commands(ds) == []
        assert round(ds[0].start * 20) / 20 == 1.1 and "ended before the gesture" in ds[0].reason
    for tail in (0.35, 0.5):  # at rest when it ends (before or after the gate's `hold` closed it): commanded
        ds = run(Spotter(CLASSES), [(1, STILL, YES), (2, MOVE, YES), (tail, STILL, YES)])
        assert commands(ds) == [("no", 1.1, 3.05)]
    nogate = DecisionConfig(gate=False)  # classifier segments: nothing says whether the person still moves
    assert [d.kind for d in run(Spotter(CLASSES, nogate), [(1, STILL, YES), (2, MOVE, YES)])] == ["command"]


def test_energy_spikes_are_smoothed_out():
    spike = [(1, STILL, YES), (0.05, MOVE, YES), (2, STILL, YES)]
    assert run(Spotter(CLASSES), spike) == []


def test_gate_threshold_follows_the_noise_floor():
    from miburi.live.gate import MotionGate

    gate, t = MotionGate(), 0.0
    noisy = [8.0, 12.0, 10.0, 9.0, 11.0] * 20  # a shaking head: ~10 px/s all the time
    for e in noisy:
        t += 0.05
        assert gate.update(t, t, e) is None  # 12 < 1.5 x floor: noise never opens the gate
    assert 8 <= gate.floor() <= 10 and gate.levels()[0] >= 12
    events = [gate.update(t + 0.05 * (i + 1), 0.0, 25.0) for i in range(3)]
    assert [e.kind for e in events if e] == ["open"]


def test_classifier_driven_spotting_without_gate():
    none = (0.1, 0.1, 0.8)
    cfg = DecisionConfig(gate=False, cooldown=4.0)
    script = [(1, STILL, none), (1.5, STILL, YES), (1, STILL, none), (1.0, STILL, YES), (1, STILL, none)]
    ds = run(Spotter(CLASSES, cfg), script)
    assert [(d.kind, d.gesture) for d in ds] == [("command", "no"), ("cooldown", "no")]
    assert run(Spotter(CLASSES, cfg), [(4, STILL, none)]) == []


def test_a_class_held_briefly_before_another_is_its_start_misread():
    """Without a gate a new class taking over ends the held one as a gesture of its own (back to
    back gestures), unless it was held fewer than `switch_hold` windows: then it was the start of
    the new gesture read wrong, and only the new one is commanded."""
    none, yes = (0.1, 0.1, 0.8), (0.8, 0.1, 0.1)
    brief = [(1, STILL, none), (0.75, STILL, yes), (2.0, STILL, YES), (1, STILL, none)]  # 3 windows of yes, then no
    split = run(Spotter(CLASSES, DecisionConfig(gate=False)), brief)
    assert [(d.kind, d.gesture) for d in split] == [("command", "yes"), ("command", "no")]
    merged = run(Spotter(CLASSES, DecisionConfig(gate=False, switch_hold=4)), brief)
    assert [(d.kind, d.gesture) for d in merged] == [("command", "no")]
    long = [(1, STILL, none), (2.0, STILL, yes), (2.0, STILL, YES), (1, STILL, none)]  # yes held 8 windows
    kept = run(Spotter(CLASSES, DecisionConfig(gate=False, switch_hold=4)), long)
    assert [(d.kind, d.gesture) for d in kept] == [("command", "yes"), ("command", "no")]


def test_a_class_held_surely_is_no_misread_start():
    """A stream that begins mid-gesture shows the whole gesture in only a few windows: a class
    held more surely than the one taking over is a gesture of its own, however briefly held."""
    none, sure, weak = (0.1, 0.1, 0.8), (0.98, 0.01, 0.01), (0.3, 0.6, 0.1)  # yes surely, then no weakly
    script = [(0.75, STILL, sure), (2.5, STILL, weak), (1, STILL, none)]
    cfg = DecisionConfig(gate=False, switch_hold=8)
    assert [(d.kind, d.gesture) for d in run(Spotter(CLASSES, cfg), script)] == [("command", "yes"), ("command", "no")]
    # the same brief start held less surely than what follows is still that gesture's start misread
    script = [(0.75, STILL, (0.55, 0.35, 0.1)), (2.5, STILL, YES), (1, STILL, none)]
    assert [(d.kind, d.gesture) for d in run(Spotter(CLASSES, cfg), script)] == [("command", "no")]


def test_a_brief_class_after_a_gesture_is_its_end_misread():
    """A class that takes over from a gesture and falls to nothing within `switch_hold` windows
    was the end of that gesture read wrong (a lowered hand after stop-follow-me looks like yes):
    rejected. At the end of the stream it is decided as usual: nothing showed it was over."""
    none, yes = (0.1, 0.1, 0.8), (0.8, 0.1, 0.1)
    cfg = DecisionConfig(gate=False, switch_hold=4)
    tail = [(2.0, STILL, YES), (0.75, STILL, yes), (1, STILL, none)]  # no, then 3 windows of yes
    ds = run(Spotter(CLASSES, cfg), tail)
    assert [(d.kind, d.gesture) for d in ds] == [("command", "no"), ("rejected", "yes")]
    assert "end misread" in ds[1].reason
    both = [(2.0, STILL, YES), (2.0, STILL, yes), (1, STILL, none)]  # yes held 8 windows: a gesture of its own
    assert [(d.kind, d.gesture) for d in run(Spotter(CLASSES, cfg), both)] == [("command", "no"), ("command", "yes")]
    ended = [(2.0, STILL, YES), (0.75, STILL, yes)]  # the stream ends while yes is held
    assert [(d.kind, d.gesture) for d in run(Spotter(CLASSES, cfg), ended)] == [("command", "no"), ("command", "yes")]
