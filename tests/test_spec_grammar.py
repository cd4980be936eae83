"""One KIND:ROOT[:OPTION] grammar for flow and gesture data: a string parses the same way
whatever is on the disk."""

import pytest

from miburi.errors import MiburiError
from miburi.utils.spec import Grammar, Kind

GRAMMAR = Grammar("spec", [
    Kind("set", lambda root, split: ("set", root, split), ("train", "test"), "test", accepts=lambda s: "@" in s),
    Kind("list", lambda root, opt: ("list", root, opt), None, None),
    Kind("dir", lambda root: ("dir", root)),
], join=lambda parts: parts)


@pytest.mark.parametrize("spec, want", [
    ("set:/a/b", ("set", "/a/b", "test")),
    ("set:/a/b:train", ("set", "/a/b", "train")),
    ("set:/a:b:train", ("set", "/a:b", "train")),  # a ':' in ROOT, then the option
    ("set:/a/b:test@users=3", ("set", "/a/b", "test@users=3")),  # an option the kind accepts
    ("set:/a:b/c", ("set", "/a:b/c", "test")),  # text after ':' with a '/' is ROOT
    ("list:/r:lists/one.txt", ("list", "/r", "lists/one.txt")),  # any text is its option
    ("dir:/x:y", ("dir", "/x:y")),  # a kind without options reads all of it as ROOT
])
def test_terms(spec, want):
    assert GRAMMAR.parse(spec) == want


def test_sums_and_errors(tmp_path):
    assert GRAMMAR.parse("dir:/a + set:/b:train") == [("dir", "/a"), ("set", "/b", "train")]
    (tmp_path / "x:val").mkdir()  # a folder of that name changes nothing: the disk is never read
    for bad, words in ((f"set:{tmp_path}/x:val", "unknown set option 'val' (expected train or test)"),
                       ("list:/r", "list needs an option"), ("nope:/r", "expected KIND:ROOT[:OPTION]"),
                       ("set:", "expected KIND:ROOT"), ("dir:/a+", "empty term")):
        with pytest.raises(MiburiError) as err:
            GRAMMAR.parse(bad)
        assert words in str(err.value)
