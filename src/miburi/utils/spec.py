"""One grammar for every data set named on the command line: ``KIND:ROOT[:OPTION]``, summed
with '+'. Flow and gesture data differ only in their tables of kinds.

The rule never looks at the disk, so a string parses the same way everywhere: where a kind
takes options, the text after the last ':' is the option when it is one of them (or one the
kind accepts, like ``test@users=3,4``); text there that is no option and holds no path
separator is an error naming the options; anything else is part of ROOT. A kind that takes no
option reads all of it as ROOT (so a ROOT with ':' in it needs no escaping there).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterable

from miburi.errors import MiburiError


@dataclass(frozen=True)
class Kind:
    name: str
    load: Callable[..., Any]  # load(root) for a kind without options, else load(root, option)
    options: tuple[str, ...] | None = ()  # the allowed options; None: any text (e.g. a list file); (): none
    default: str | None = None  # the option when none is given; None: one is required
    accepts: Callable[[str], bool] | None = None  # options beyond the list, checked by the loader
    help: str = ""

    @property
    def takes_option(self) -> bool:
        return self.options is None or bool(self.options)

    def is_option(self, text: str) -> bool:
        return self.options is None or text in self.options or (self.accepts is not None and self.accepts(text))


class Grammar:
    """`what` names the specs in messages ("dataset spec", "gesture data spec")."""

    def __init__(self, what: str, kinds: Iterable[Kind], join: Callable[[list], Any]) -> None:
        self.what, self.join = what, join
        self.kinds: dict[str, Kind] = {}
        for k in kinds:
            self.register(k)

    def register(self, kind: Kind) -> None:
        """Add (or replace) a kind: how a higher layer's data joins a lower layer's specs."""
        self.kinds[kind.name] = kind

    def help(self) -> str:
        return ", ".join(k.help or f"{k.name}:ROOT" for k in self.kinds.values()) + "; join several with '+'"

    def split(self, term: str) -> tuple[Kind, str, str | None]:
        """(kind, root, option or None) of one term."""
        name, sep, rest = term.partition(":")
        if name not in self.kinds or not sep or not rest:
            raise MiburiError(f"{self.what} {term!r}: expected KIND:ROOT[:OPTION] ({self.help()})")
        k = self.kinds[name]
        if not k.takes_option:
            return k, rest, None
        head, colon, tail = rest.rpartition(":")
        if colon and head and k.is_option(tail):
            return k, head, tail
        if colon and head and "/" not in tail and "\\" not in tail:
            raise MiburiError(f"{self.what} {term!r}: unknown {name} option {tail!r} "
                              f"(expected {' or '.join(k.options or ())})")
        if k.default is None:
            example = f" (e.g. {name}:{rest}:{k.options[0]})" if k.options else ""
            raise MiburiError(f"{self.what} {term!r}: {name} needs an option: {k.help or name}{example}")
        return k, rest, k.default

    def parse(self, spec: str):
        terms = [t.strip() for t in str(spec).split("+")]
        if not all(terms):
            raise MiburiError(f"{self.what} {spec!r}: empty term ({self.help()})")
        loaded = []
        for t in terms:
            k, root, option = self.split(t)
            loaded.append(k.load(root) if option is None else k.load(root, option))
        return loaded[0] if len(loaded) == 1 else self.join(loaded)
