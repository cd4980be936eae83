"""Argument types shared by every command, so a bad flag reads the same everywhere."""

from __future__ import annotations

import argparse
from typing import Callable

from miburi.errors import MiburiError
from miburi.utils.sizes import parse_size


def number_in(lo: float | None = None, hi: float | None = None, *, integer: bool = False, strict_lo: bool = False) -> Callable[[str], float]:
    """An argparse type: a number within [lo, hi] (or (lo, hi] with strict_lo)."""
    kind = "an integer" if integer else "a number"

    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not {kind}: {text!r}") from None
        if lo is not None and (value <= lo if strict_lo else value < lo):
            raise argparse.ArgumentTypeError(f"must be {'>' if strict_lo else '>='} {lo:g}, got {text}")
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f"must be <= {hi:g}, got {text}")
        return value

    return parse


positive_int = number_in(1, integer=True)
non_negative = number_in(0.0)
positive_float = number_in(0.0, strict_lo=True)
fraction = number_in(0.0, 1.0)


def int_at_least(lo: int) -> Callable[[str], int]:
    return number_in(lo, integer=True)


def size_wh(*, min_side: int = 32, even: bool = False) -> Callable[[str], tuple[int, int]]:
    """An argparse type for 'WxH' -> (W, H): `miburi.utils.sizes.parse_size`, the one size parser."""

    def parse(text: str) -> tuple[int, int]:
        try:
            return parse_size(text, min_side=min_side, even=even)
        except MiburiError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def devices(text: str):
    return text if text == "auto" else positive_int(text)
