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


def check_device(text: str, flag: str = "--device") -> None:
    """A torch device this install can use, checked before minutes of work: a CPU-only torch asked
    for CUDA fails deep inside with an AssertionError, not a line."""
    import torch

    try:
        device = torch.device(text)
    except (RuntimeError, ValueError):
        raise MiburiError(f"{flag} {text!r}: not a torch device (cpu, cuda, cuda:1, ...)") from None
    if device.type != "cuda":
        return
    if not torch.backends.cuda.is_built():
        raise MiburiError(f"{flag} {text}: this torch has no CUDA (it is torch {torch.__version__}); use --device cpu")
    count = torch.cuda.device_count()
    if count == 0 or (device.index or 0) >= count:
        raise MiburiError(f"{flag} {text}: {count} CUDA device(s) visible" + ("" if count else "; use --device cpu"))


def devices(text: str):
    return text if text == "auto" else positive_int(text)


def add_config_flags(p: argparse.ArgumentParser, flags) -> None:
    """A trainer's (flag, config field, kwargs) table; every default is None, so a flag left out is
    told apart from one given (on --resume, left out means "as the checkpoint had it")."""
    for flag, dest, kw in flags:
        p.add_argument(flag, dest=dest, default=None, **kw)


def config_values(args, flags, *, needs: tuple[str, ...], command: str) -> tuple[set[str], dict]:
    """The config fields the user gave, and the values a run's config is built from."""
    from miburi.flow.train.config import default_workers

    explicit = {dest for _, dest, _ in flags if getattr(args, dest) is not None}
    if not args.resume:
        missing = [f"--{d.replace('_', '-')}" for d in needs if d not in explicit]
        if missing:
            raise MiburiError(f"{command} needs {' and '.join(missing)} (or --resume)")
    values = {d: getattr(args, d) for d in explicit}
    for d in needs:
        values.setdefault(d, "")
    values.setdefault("workers", default_workers())
    return explicit, values
