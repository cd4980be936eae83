"""`miburi flow train`: learning, kill -9 and resume, errors, NaN, bad samples, export."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.flow.data.synth_chairs import generate_chairs, pair_paths
from miburi.flow.methods import load_method
from miburi.flow.train import TrainConfig, load_checkpoint, make_schedule, resolve_precision, train
from miburi.utils.training import StepBatchSampler

pytestmark = [pytest.mark.filterwarnings("ignore:.*isinstance.treespec, LeafSpec.*"), pytest.mark.usefixtures("one_thread")]


TINY = dict(width=0.25, batch=4, crop=(64, 96), workers=0, progress=False, log_every=1, val_limit=2)


@pytest.fixture(scope="module")
def chairs(tmp_path_factory):
    """10 pairs of 128x96 (6 train); one training pair's flow is truncated (a bad sample to skip)."""
    root = tmp_path_factory.mktemp("chairs")
    generate_chairs(root, pairs=10, width=128, height=96, seed=1, workers=1, test_fraction=0.4, progress=False)
    labels = (root / "FlyingChairs_train_val.txt").read_text().split()
    bad = labels.index("1")
    flo = pair_paths(root, bad)[2]
    flo.write_bytes(flo.read_bytes()[:100])
    return root


def log_lines(out):
    return [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def trained(chairs, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = TrainConfig(model="flownets", dataset=f"chairs:{chairs}:train", val=f"chairs:{chairs}:test", out=str(out),
                      steps=50, lr=1e-3, augment="none", val_every=25, ckpt_every=10, **TINY)
    card = train(cfg)
    return out, card


def fixed_batch_loss(model, chairs):
    """The multi-scale loss on the readable training pairs (centre crops), in eval mode."""
    from miburi.errors import DataError
    from miburi.flow.data import parse_dataset_spec
    from miburi.flow.losses import multiscale_loss

    ds = parse_dataset_spec(f"chairs:{chairs}:train")
    items = []
    for i in range(len(ds)):
        try:
            items.append(ds[i])
        except DataError:  # the truncated pair
            pass
    img1, img2, flow, valid = (torch.stack([it[k][..., 16:80, 16:112] for it in items]) for k in range(4))
    with torch.no_grad():
        return float(multiscale_loss(model.eval()(img1, img2), flow, valid)[0])


@pytest.mark.slow
def test_fifty_steps_lower_the_loss_and_skip_the_bad_sample(trained, chairs):
    from miburi.flow.models import create_model

    out, card = trained
    assert len([r for r in log_lines(out) if "loss" in r]) == 50
    torch.manual_seed(0)  # train() seeds the initial weights with the run's seed (0)
    before = fixed_batch_loss(create_model("flownets", width=0.25), chairs)
    after = fixed_batch_loss(load_method(weights=str(out / "model.safetensors")), chairs)
    assert after < 0.7 * before, (before, after)
    assert card["skipped_samples"] >= 1  # the truncated .flo was reported, not fatal
    assert card["steps"] == 50 and card["epe"] is not None


def test_export_card_and_weights_alone_rebuild_the_model(trained, tmp_path):
    out, card = trained
    for key in ("model", "width", "dataset", "steps", "epe", "crop", "lr", "schedule", "date", "machine"):
        assert key in card
    assert card["crop"] == "64x96" and card["schedule"] == "scaled"
    code = main(["flow", "export", "--checkpoint", str(out / "last.ckpt"), "--out", str(tmp_path / "f.safetensors")])
    assert code == 0
    exported = json.loads((tmp_path / "f.json").read_text())
    assert exported["model"] == "flownets" and exported["width"] == 0.25 and exported["steps"] == 50
    a, b = load_method(weights=str(out / "model.safetensors")), load_method(weights=str(tmp_path / "f.safetensors"))
    x1, x2 = torch.rand(1, 3, 64, 64), torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        fa, fb = a(x1, x2)["flow"], b(x1, x2)["flow"]
    assert torch.equal(fa, fb) and float(fa.abs().mean()) > 0


def test_resume_with_another_model_is_a_clear_error(trained, capsys):
    out, _ = trained
    assert main(["flow", "train", "--out", str(out), "--resume", "--model", "flownext32"]) == 2
    err = capsys.readouterr().err
    assert "checkpoint is for flownets width 0.25, not flownext32" in err and "Traceback" not in err
    assert main(["flow", "train", "--out", str(out), "--resume", "--width", "0.5"]) == 2
    assert main(["flow", "train", "--out", str(out), "--model", "flownets", "--dataset", "chairs:x"]) == 2
    assert "pass --resume" in capsys.readouterr().err


def test_weight_init_is_recorded_and_fixed_on_resume(trained, capsys):
    out, _ = trained
    assert json.loads((out / "model.json").read_text())["weight_init"] == "flownet"  # the default
    assert main(["flow", "train", "--out", str(out), "--resume", "--weight-init", "torch"]) == 2
    assert "weight_init" in capsys.readouterr().err


def test_loss_reduction_and_weight_train_and_are_recorded(chairs, tmp_path):
    out = tmp_path / "mean"
    assert main(["flow", "train", "--model", "flownets", "--width", "0.25", "--dataset", f"chairs:{chairs}:train",
                 "--steps", "2", "--batch", "2", "--crop", "64x96", "--augment", "none", "--workers", "0",
                 "--loss-reduction", "mean", "--loss-weight", "motion", "--quiet", "--out", str(out)]) == 0
    card = json.loads((out / "model.json").read_text())
    assert card["loss_reduction"] == "mean" and card["loss_weight"] == "motion" and card["steps"] == 2


def test_architecture_options_train_go_in_the_card_and_rebuild_the_model(chairs, tmp_path, capsys):
    out = tmp_path / "gw"
    base = ["flow", "train", "--out", str(out), "--quiet"]
    assert main([*base, "--model", "flownext32", "--width", "0.25", "--group-width", "4", "--stem", "plain-conv2",
                 "--norm", "group", "--plain-from", "conv6", "--dataset", f"chairs:{chairs}:train", "--steps", "4", "--stop-at", "2", "--batch", "2",
                 "--crop", "64x96", "--augment", "none", "--workers", "0"]) == 0
    card = json.loads((out / "model.json").read_text())
    assert card["arch"] == {"group_width": 4, "stem": "plain-conv2", "norm": "group", "plain_from": "conv6"}
    net = load_method(weights=str(out / "model.safetensors"))  # the card alone rebuilds it
    assert net.arch == card["arch"] and net.encoder.conv1[0].kernel_size == (7, 7)
    assert main([*base, "--resume", "--group-width", "8"]) == 2
    assert "group_width=4" in capsys.readouterr().err
    assert main([*base, "--resume"]) == 0
    assert json.loads((out / "model.json").read_text())["steps"] == 4
    tuned = tmp_path / "tuned"  # --init alone: the weights' card gives the network and its options
    assert main(["flow", "train", "--out", str(tuned), "--quiet", "--init", str(out / "model.safetensors"),
                 "--dataset", f"chairs:{chairs}:train", "--steps", "1", "--batch", "2", "--crop", "64x96",
                 "--augment", "none", "--workers", "0"]) == 0
    assert json.loads((tuned / "model.json").read_text())["arch"] == card["arch"]
    (tmp_path / "bad.json").write_text(json.dumps({**card, "arch": {"stem": "spiral"}}))
    (tmp_path / "bad.safetensors").write_bytes((out / "model.safetensors").read_bytes())
    with pytest.raises(MiburiError, match="unknown stem"):
        load_method(weights=str(tmp_path / "bad.safetensors"))


def test_init_fine_tunes_from_weights_whose_card_names_the_network(trained, chairs, tmp_path, capsys):
    from miburi.flow.models import create_model

    out, _ = trained
    init = str(out / "model.safetensors")
    tune = tmp_path / "tune"
    args = ["flow", "train", "--init", init, "--dataset", f"chairs:{chairs}:train", "--steps", "2", "--lr", "1e-9",
            "--batch", "4", "--crop", "64x96", "--augment", "none", "--workers", "0", "--quiet", "--out"]
    assert main([*args, str(tune)]) == 0  # no --model / --width: the card of the weights names them
    card = json.loads((tune / "model.json").read_text())
    assert (card["model"], card["width"], card["init"], card["steps"]) == ("flownets", 0.25, init, 2)
    torch.manual_seed(0)
    scratch = fixed_batch_loss(create_model("flownets", width=0.25), chairs)
    start = fixed_batch_loss(load_method(weights=init), chairs)
    tuned = fixed_batch_loss(load_method(weights=str(tune / "model.safetensors")), chairs)
    assert tuned == pytest.approx(start, rel=1e-3) and tuned < 0.7 * scratch  # began at the init, not at random

    capsys.readouterr()
    assert main([*args, str(tmp_path / "other"), "--model", "flownext32"]) == 2
    assert "--init weights are for 'flownets', not 'flownext32'" in capsys.readouterr().err
    assert main([*args, str(tmp_path / "wide"), "--width", "0.5"]) == 2
    assert "--init weights are for width 0.25, not 0.5" in capsys.readouterr().err
    assert main(["flow", "train", "--init", str(tmp_path / "none.safetensors"), "--out", str(tmp_path / "n")]) == 2
    assert "none.safetensors: --init weights not found" in capsys.readouterr().err


@pytest.mark.slow
def test_kill_minus_nine_then_resume_continues_at_the_checkpoint_step(chairs, tmp_path):
    out = tmp_path / "killed"
    argv = ["flow", "train", "--model", "flownets", "--width", "0.25", "--dataset", f"chairs:{chairs}:train",
            "--steps", "20", "--batch", "4", "--crop", "64x96", "--workers", "0", "--log-every", "1",
            "--ckpt-every", "3", "--threads", "1", "--out", str(out), "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "miburi", *argv], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.time() + 90
        while time.time() < deadline and proc.poll() is None:
            if (out / "log.jsonl").exists() and len(log_lines(out)) >= 7:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read().decode()[-2000:]
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    before = {r["step"]: r["loss"] for r in log_lines(out)}
    saved = load_checkpoint(out / "last.ckpt")["step"]
    assert 3 <= saved <= max(before) and saved % 3 == 0
    assert main([*argv[:2], "--out", str(out), "--resume", "--quiet"]) == 0
    after = log_lines(out)
    steps = [r["step"] for r in after]
    assert steps == list(range(1, 21))  # no gap, no duplicate: the redone steps replaced their lines
    redone = {r["step"]: r["loss"] for r in after if saved < r["step"] <= max(before)}
    assert redone, "the kill should leave steps after the checkpoint to redo"
    for step, loss in redone.items():  # same data, same augmentation, same weights: same loss
        assert loss == pytest.approx(before[step], rel=1e-3)
    assert load_checkpoint(out / "last.ckpt")["step"] == 20
    assert (out / "model.safetensors").exists()


def test_stop_at_pauses_exports_and_resume_finishes_the_same_schedule(chairs, tmp_path):
    out = tmp_path / "paused"
    argv = ["flow", "train", "--model", "flownets", "--width", "0.25", "--dataset", f"chairs:{chairs}:train",
            "--val", f"chairs:{chairs}:test", "--val-limit", "2", "--steps", "8", "--batch", "4", "--crop", "64x96",
            "--workers", "0", "--log-every", "1", "--ckpt-every", "100", "--val-every", "100", "--threads", "1",
            "--lr", "1e-3", "--out", str(out), "--quiet"]
    assert main([*argv, "--stop-at", "5"]) == 0
    assert load_checkpoint(out / "last.ckpt")["step"] == 5
    card = json.loads((out / "model.json").read_text())
    assert card["steps"] == 5 and card["epe"] is not None  # usable weights at the pause point
    assert main([*argv[:2], "--out", str(out), "--resume", "--stop-at", "5", "--quiet"]) == 0  # nothing to do
    assert [r["step"] for r in log_lines(out) if "loss" in r] == [1, 2, 3, 4, 5]
    assert main([*argv[:2], "--out", str(out), "--resume", "--quiet"]) == 0
    assert [r["step"] for r in log_lines(out) if "loss" in r] == list(range(1, 9))
    assert json.loads((out / "model.json").read_text())["steps"] == 8
    lrs = {r["step"]: r["lr"] for r in log_lines(out) if "lr" in r}
    assert lrs[4] == lrs[1] and lrs[8] < lrs[1]  # the 8-step schedule's halvings, not a 5-step one's


def test_nan_loss_stops_with_a_message_and_keeps_the_last_good_checkpoint(chairs, tmp_path, monkeypatch):
    from miburi.flow.train import module

    real = module.multiscale_loss
    calls = {"n": 0}

    def poisoned(*a, **kw):
        calls["n"] += 1
        loss, logs = real(*a, **kw)
        return (loss * float("nan") if calls["n"] > 5 else loss), logs

    monkeypatch.setattr(module, "multiscale_loss", poisoned)
    cfg = TrainConfig(model="flownets", dataset=f"chairs:{chairs}:train", out=str(tmp_path), steps=20, ckpt_every=2, **TINY)
    with pytest.raises(MiburiError, match=r"loss is nan at step 5.*last good checkpoint .*step 4"):
        train(cfg)
    assert load_checkpoint(tmp_path / "last.ckpt")["step"] == 4
    assert not (tmp_path / "model.safetensors").exists()


def test_sampler_order_depends_only_on_the_step():
    full = list(StepBatchSampler(10, batch=4, seed=3, start=0, stop=8))
    resumed = list(StepBatchSampler(10, batch=4, seed=3, start=5, stop=8))
    assert resumed == full[5:]
    flat = [i for batch in full for _, i in batch]
    assert sorted(flat[:10]) == list(range(10)) and sorted(flat[10:20]) == list(range(10))  # one pass = a permutation
    ranks = [list(StepBatchSampler(10, batch=4, seed=3, start=0, stop=8, rank=r, world=2)) for r in (0, 1)]
    assert [sorted(a + b) for a, b in zip(*ranks)] == [sorted(b) for b in full]


def test_schedules_and_precision():
    short = make_schedule("short", lr=1e-4)
    assert short.steps == 600_000 and short.lr_at(299_999) == 1e-4 and short.lr_at(300_000) == 5e-5
    assert short.lr_at(599_999) == 1.25e-5
    long = make_schedule("long", lr=1e-4)
    assert long.steps == 1_200_000 and long.milestones == (400_000, 600_000, 800_000, 1_000_000)
    scaled = make_schedule("scaled", lr=1e-4, steps=600)
    assert scaled.milestones == (300, 400, 500)
    with pytest.raises(MiburiError):
        make_schedule("forever", lr=1e-4)
    assert resolve_precision("fp32", accelerator="cpu") == "32-true"
    assert resolve_precision("bf16", accelerator="cpu") == "bf16-mixed"
    with pytest.raises(MiburiError, match="needs a GPU"):
        resolve_precision("16-mixed", accelerator="cpu")
    from miburi.flow import precision

    for has, want in ((True, "bf16-mixed"), (False, "32-true")):
        orig = precision.cpu_has_bf16
        precision.cpu_has_bf16 = lambda has=has: has
        try:
            assert resolve_precision("auto", accelerator="cpu") == want
        finally:
            precision.cpu_has_bf16 = orig


def test_no_bf16_environment_makes_auto_fp32_on_any_cpu_and_says_so(monkeypatch):
    from miburi.flow import precision
    from miburi.flow.train.export import machine_description

    monkeypatch.setattr(precision, "cpu_flags", lambda: frozenset({"avx2", "avx512_bf16"}))
    monkeypatch.delenv(precision.NO_BF16, raising=False)
    assert precision.cpu_has_bf16() and resolve_precision("auto", accelerator="cpu") == "bf16-mixed"
    assert "bf16 units," in machine_description()
    monkeypatch.setenv(precision.NO_BF16, "1")
    assert not precision.cpu_has_bf16() and resolve_precision("auto", accelerator="cpu") == "32-true"
    assert precision.cpu_bf16_units() and "bf16 units unused (MIBURI_NO_BF16)" in machine_description()
    monkeypatch.setenv(precision.NO_BF16, "0")
    assert precision.cpu_has_bf16()


@pytest.mark.slow
def test_two_ddp_ranks_on_the_cpu_train_the_same_weights_as_one_device(tmp_path):
    """DDP (gloo, two CPU processes) splits each global batch across ranks; every rank draws the
    global batch's augmentation and keeps its share, so the run is one device's run."""
    from safetensors.torch import load_file

    root = tmp_path / "clean"
    generate_chairs(root, pairs=8, width=128, height=96, seed=2, workers=1, test_fraction=0.25, progress=False)
    weights = {}
    for devices in (2, 1):
        out = tmp_path / f"run{devices}"
        argv = ["flow", "train", "--model", "flownets", "--width", "0.25", "--dataset", f"chairs:{root}:train",
                "--steps", "4", "--batch", "4", "--crop", "64x96", "--workers", "0", "--threads", "1",
                "--devices", str(devices), "--precision", "fp32",  # bf16 (auto on AMX CPUs) rounds
                "--out", str(out), "--quiet"]                        # each rank's half-batch gradient
        proc = subprocess.run([sys.executable, "-m", "miburi", *argv], capture_output=True, text=True, timeout=240,
                              env={**os.environ, "OMP_NUM_THREADS": "1"})
        assert proc.returncode == 0, proc.stderr[-2000:]
        weights[devices] = load_file(str(out / "model.safetensors"))
    for k, w in weights[1].items():  # FlowNetS has no BatchNorm: nothing is per-rank
        assert torch.allclose(weights[2][k], w, rtol=1e-4, atol=1e-6), k
    with pytest.raises(MiburiError, match="multiple of the device count"):
        train(TrainConfig(model="flownets", dataset=f"chairs:{root}:train", out=str(tmp_path / "odd"), steps=2,
                          devices=2, **{**TINY, "batch": 3}))


def test_a_run_whose_every_sample_is_skipped_fails_and_exports_nothing(chairs, tmp_path):
    """A crop larger than every image: each sample is skipped; that is an error, not a model."""
    for steps, msg in ((3, "every sample was skipped"), (6, "none trained on")):
        out = tmp_path / f"run{steps}"
        cfg = TrainConfig(model="flownets", dataset=f"chairs:{chairs}:train", out=str(out), steps=steps, lr=1e-3,
                          augment="none", ckpt_every=10, **{**TINY, "crop": (200, 256)})
        with pytest.raises(MiburiError, match=msg):
            train(cfg)
        assert not list(out.glob("*.safetensors"))


def test_norm_defaults_to_groupnorm_for_bottleneck_networks_and_to_the_init_weights_own(chairs, tmp_path):
    common = ["--dataset", f"chairs:{chairs}:train", "--steps", "1", "--batch", "2", "--crop", "64x96",
              "--augment", "none", "--workers", "0", "--quiet"]

    def arch(name: str, *args: str) -> dict:
        assert main(["flow", "train", "--out", str(tmp_path / name), *args, *common]) == 0
        return json.loads((tmp_path / name / "model.json").read_text()).get("arch") or {}

    assert arch("next", "--model", "flownext32", "--width", "0.25") == {"norm": "group"}  # off the plateau
    assert arch("inc", "--model", "flownetinc", "--width", "0.25") == {"norm": "group"}
    assert arch("res", "--model", "flownetres", "--width", "0.25") == {}  # dense blocks: BatchNorm
    assert arch("bn", "--model", "flownext32", "--width", "0.25", "--norm", "batch") == {}  # asked for
    # fine-tuning keeps the norm of the weights it starts from, either way
    assert arch("from-bn", "--init", str(tmp_path / "bn" / "model.safetensors")) == {}
    assert arch("from-gn", "--init", str(tmp_path / "next" / "model.safetensors")) == {"norm": "group"}
