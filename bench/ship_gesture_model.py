"""Copy a trained gesture model folder into models/gesture with a model card (MODEL_CARD.md)
written from its evaluation JSONs, so the shipped default says what it was trained on and how
well it does on people it has never seen. Usage:
    .venv/bin/python bench/ship_gesture_model.py --model runs/tsn_dism \
        --test runs/results_gesture/eval/dis-medium.test.json --unseen runs/results_gesture/eval/dis-medium.unseen.json
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def replace_folder(src: Path, out: Path) -> None:
    """OUT becomes a copy of the model in SRC (not its training state or evaluations), swapped in
    whole: a TSN replaced by a fusion leaves no stale weights behind."""
    new, old = out.with_name(out.name + ".new"), out.with_name(out.name + ".old")
    for d in (new, old):
        shutil.rmtree(d, ignore_errors=True)
    shutil.copytree(src, new, ignore=shutil.ignore_patterns("train", "eval"))
    if out.exists():
        out.rename(old)
    new.rename(out)
    shutil.rmtree(old, ignore_errors=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", required=True)
    p.add_argument("--test", required=True, help="eval JSON on the held-out repetition")
    p.add_argument("--unseen", required=True, help="eval JSON on a set of unseen people")
    p.add_argument("--train-eval", help="eval JSON on the training clips (eval mode: does the model fit?)")
    p.add_argument("--out", default=str(REPO / "models" / "gesture"))
    p.add_argument("--title", default="Shipped gesture model (models/gesture)", help="the card's heading")
    p.add_argument("--note", default="", help="a paragraph under the heading")
    p.add_argument("--command", default="", help="the commands that trained and evaluated it, for the card")
    a = p.parse_args(argv)
    src, out = Path(a.model), Path(a.out)
    top = json.loads((src / "card.json").read_text())
    members = top.get("members") or []  # a fusion (gesture.tsn.fusion): the card's TSN facts are its members'
    card = {**json.loads((src / members[0] / "card.json").read_text()), **top} if members else top
    test, unseen = json.loads(Path(a.test).read_text()), json.loads(Path(a.unseen).read_text())
    if src.resolve() != out.resolve():
        replace_folder(src, out)
    for tag, res in (("test", a.test), ("unseen", a.unseen)):
        png = Path(res).with_suffix(".png")
        if png.exists():
            shutil.copyfile(png, out / f"confusion_{tag}.png")
    size_mb = sum(f.stat().st_size for f in out.rglob("*") if f.is_file() and f.suffix in (".json", ".safetensors")) / 1e6
    flow = card["flow"]
    per_class = "\n".join(f"| {c} | {100 * test['per_class'][c]:.0f} | {100 * unseen['per_class'][c]:.0f} |"
                          for c in card["classes"] if test["per_class"].get(c) is not None
                          and unseen["per_class"].get(c) is not None)
    fit = ""
    if a.train_eval:
        tr = json.loads(Path(a.train_eval).read_text())
        fit = (f"\n- **Fit**: {100 * tr['accuracy']:.1f} % of the {tr['videos']} training videos in eval mode "
               f"(`{tr['dataset']}`, the test pipeline: 25 snippets, centre crop).")
    consensus = card.get("consensus", "avg")
    fusion = ""
    if members:
        cons = [json.loads((src / m / "card.json").read_text()).get("consensus", "avg") for m in members]
        fusion = (f"\n**Late fusion of {len(members)} TSN models** (`miburi gesture fuse`: their class scores averaged "
                  f"with weights {top['weights']}; one flow computed for all): "
                  + "; ".join(f"`{s_}` ({c} consensus)" for s_, c in zip(top.get("sources", members), cons)) + ".\n")
    fam = card.get("familiarity")
    if fam:
        fusion += (f"\n**Familiarity** (`miburi gesture familiar`, open-set rejection): a live window whose feature is "
                   f"further than {fam['threshold']:.0f} (squared Mahalanobis distance to the nearest class, {fam['margin']:g} x "
                   f"the largest among {', '.join(f'`{x}`' for x in fam['calibrated_on'])}) names no gesture; fitted on "
                   f"{', '.join(f'`{x}`' for x in fam['fit_on'])}.\n")
    shipped = out.resolve() == (REPO / "models" / "gesture").resolve()
    default = "The default of `miburi run`, `miburi demo` and `miburi gesture eval`." if shipped else ""
    text = f"""# {a.title}
{(chr(10) + a.note + chr(10)) if a.note else ""}
TSN ({card['backbone']} backbone, {card['params']['tsn']:,} parameters, K={card['segments']} segments of {card['length']} flow fields, {card['input_size']} px crops,
{card['test_snippets']} snippets at test, {consensus} consensus) over **{flow['method']}** flow computed at {flow['size'][0]}x{flow['size'][1]}
and pooled by {flow.get('pool', 1)}; camera motion removed by a robust affine fit. Folder size {size_mb:.1f} MB.
{default}
{fusion}

- {'First member: t' if members else 'T'}rained on `{card['dataset']}` for {card['steps']} steps ({card['optimizer']}, lr {card['lr']}, batch {card['batch']},
  dropout {card['dropout']}, seed {card['seed']}); train accuracy at the end {100 * (card.get('train_accuracy') or 0):.0f} %
  (with augmentation and dropout on){(", starting from " + str(card['init'])) if card.get('init') else ""}.{fit}
- **Held-out repetition** (`{test['dataset']}`, same people): **{100 * test['accuracy']:.1f} %** of {test['videos']} videos,
  {test['seconds_per_video']:.2f} s per video (flow + TSN; 1 process, 2-core CPU).
- **Unseen people** (`{unseen['dataset']}`, another generator seed): **{100 * unseen['accuracy']:.1f} %** of
  {unseen['videos']} videos, {unseen['seconds_per_video']:.2f} s per video. This is the number that counts.
- Confusion matrices: confusion_test.png, confusion_unseen.png. Evaluated {dt.date.today().isoformat()}.

| class | held-out rep (%) | unseen people (%) |
|---|---:|---:|
{per_class}

Limits: trained on synthetic people only (`miburi data gestures`); real users, lighting and
cameras will differ. Retrain on your own recordings (`miburi record`, then `miburi gesture train`).

{a.command}
"""
    (out / "MODEL_CARD.md").write_text(text)
    print(f"wrote {out} ({size_mb:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
