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


def test_eval_refuses_a_cuda_device_this_torch_cannot_use_first(tmp_path, capsys):
    """--device cuda on a CPU-only torch was an AssertionError from deep in torch."""
    import torch

    device, msg = ("cuda", "this torch has no CUDA") if not torch.backends.cuda.is_built() else \
        ("cuda:99", "CUDA device(s) visible")
    rc = main(["gesture", "eval", "--dataset", f"folder:{tmp_path / 'none'}", "--quiet", "--device", device])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and f"--device {device}: {msg}" in err and "\n" not in err, err


# (argv, flag) of commands that write results after minutes of work: each names a data set (or
# section) that does not exist, so the line shows which was checked first
FIRST = [(["flow", "eval", "--model", "zero", "--dataset", "pairs:{tmp}/none"], "--json"),
         (["flow", "eval", "--model", "zero", "--dataset", "pairs:{tmp}/none", "--report", "{tmp}/adir"], "--report"),
         (["bench", "--sections", "nosuchsection"], "--json"),
         (["bench", "--sections", "nosuchsection", "--md", "{tmp}/adir"], "--md"),
         (["gesture", "oracle", "--train", "miburi:{tmp}/none", "--test", "miburi:{tmp}/none"], "--json"),
         (["gesture", "oracle", "--train", "miburi:{tmp}/none", "--test", "miburi:{tmp}/none",
           "--confusion", "{tmp}/adir.png"], "--confusion")]


@pytest.mark.parametrize("argv, flag", FIRST, ids=["flow-eval-json", "flow-eval-report", "bench-json", "bench-md",
                                                    "oracle-json", "oracle-confusion"])
def test_outputs_are_checked_before_the_work(tmp_path, capsys, argv, flag):
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir.png").mkdir()
    (tmp_path / "adir.md").mkdir()
    argv = [a.format(tmp=tmp_path) for a in argv]
    if flag == "--json":
        argv += ["--json", str(tmp_path / "adir")]
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith(f"miburi: error: {flag} {tmp_path / 'adir'}") and "is a directory" in err, err
    assert "\n" not in err, err
