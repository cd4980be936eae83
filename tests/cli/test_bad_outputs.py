"""`gesture eval` checks where its results go before it spends minutes evaluating."""

import pytest

from miburi.cli.main import main


@pytest.mark.parametrize("extra, msg", [(["--device", "foo"], "not a torch device"),
                                        (["--confusion", "x.xyz"], "an image name"),
                                        (["--json", "."], "is a directory")])
def test_eval_refuses_unusable_outputs_first(tmp_path, capsys, extra, msg, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = main(["gesture", "eval", "--dataset", f"folder:{tmp_path / 'none'}", "--quiet", *extra])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and msg in err and "\n" not in err
