"""Which threshold a live run spots with: the flags, else the model's operating point for the
mode it runs in (its card's "spotting"), else the defaults; nonsense is refused."""

from __future__ import annotations

import pytest

from miburi.errors import MiburiError
from miburi.robot.app import DEFAULT_THRESHOLD, LiveConfig, spotting_settings


class _Model:
    spotting = {"no_gate": True, "threshold": 0.65, "release": 0.325, "min_windows": 3}


def _cfg(**kw) -> LiveConfig:
    return LiveConfig(source="x.mp4", **kw)


def test_the_card_applies_in_its_own_mode_only():
    assert spotting_settings(_cfg(no_gate=True), _Model()) == {"threshold": 0.65, "release": 0.325, "min_windows": 3,
                                                               "switch_hold": 0}
    gated = spotting_settings(_cfg(), _Model())  # the card's point was chosen without the motion gate
    assert gated["threshold"] == DEFAULT_THRESHOLD and gated["min_windows"] == 2


def test_flags_win_and_a_lone_threshold_brings_its_own_release():
    assert spotting_settings(_cfg(no_gate=True, threshold=0.4, release=0.2), _Model())["threshold"] == 0.4
    s = spotting_settings(_cfg(no_gate=True, threshold=0.4), _Model())
    assert s["release"] == pytest.approx(0.28)  # not the card's 0.325, which belongs to its own threshold


def test_nonsense_is_refused():
    with pytest.raises(MiburiError, match="--threshold is a probability"):
        _cfg(threshold=2.0)
    with pytest.raises(MiburiError, match="must not be above"):
        spotting_settings(_cfg(threshold=0.3, release=0.5), _Model())


def test_numbers_that_cannot_be_are_refused_before_anything_starts():
    for kw, msg in [({"fps": float("nan")}, "--fps must be > 0"), ({"threads": 0}, "--threads must be >= 1"),
                    ({"max_frames": -1}, "--max-frames must be >= 1"), ({"duration": 0.0}, "--duration must be > 0"),
                    ({"show": -1}, "--show is a TCP port"), ({"show": 70000}, "--show is a TCP port")]:
        with pytest.raises(MiburiError, match=msg):
            _cfg(**kw)


def test_gate_and_timing_numbers_that_mean_nothing_are_refused():
    """NaN, negative or infinite settings were accepted and ran a gate that never opens or closes."""
    nan, inf = float("nan"), float("inf")
    for kw, msg in [({"energy_on": nan}, "--energy-on must be a finite number >= 0, got nan"),
                    ({"energy_off": -1.0}, "--energy-off must be a finite number >= 0, got -1.0"),
                    ({"cooldown": nan}, "--cooldown must be a finite number >= 0"),
                    ({"cooldown": -1.0}, "--cooldown must be a finite number >= 0"),
                    ({"hold": nan}, "--hold must be a finite number >= 0"),
                    ({"hold": inf}, "--hold must be a finite number >= 0"),
                    ({"fps": inf}, "--fps must be a finite number, got inf"),
                    ({"window": inf}, "--window must be a finite number"),
                    ({"queue_size": 0}, "--queue-size must be >= 1, got 0")]:
        with pytest.raises(MiburiError, match=msg):
            _cfg(**kw)
    assert _cfg(cooldown=0.0, energy_on=0.0, energy_off=0.0, hold=0.0, max_latency=inf).max_latency == inf


def test_run_refuses_them_in_one_line(capsys):
    from miburi.cli.main import main

    assert main(["run", "--source", "x.mp4", "--energy-on", "nan"]) == 2
    assert capsys.readouterr().err.strip() == "miburi: error: --energy-on must be a finite number >= 0, got nan"
