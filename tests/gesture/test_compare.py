"""Paired significance of two gesture evaluations: the numbers and the `gesture compare` command."""

import json

import pytest
from scipy.stats import binomtest, norm

from miburi.cli.main import main
from miburi.errors import MiburiError
from miburi.gesture.compare import compare, mcnemar_p, per_clip, two_proportion_p


@pytest.mark.parametrize("wins,losses", [(0, 0), (3, 0), (11, 11), (30, 10), (2, 9), (50, 1)])
def test_exact_mcnemar_is_a_two_sided_binomial_test_on_the_discordant_clips(wins, losses):
    expected = 1.0 if wins + losses == 0 else binomtest(wins, wins + losses, 0.5).pvalue
    assert mcnemar_p(wins, losses) == pytest.approx(expected, rel=1e-9)


def test_two_proportion_z_matches_the_normal_tail():
    pa, pb, n = 0.795, 0.644, 132
    pool = (pa + pb) / 2
    z = (pa - pb) / (pool * (1 - pool) * 2 / n) ** 0.5
    assert two_proportion_p(pa, n, pb, n) == pytest.approx(2 * norm.sf(z), rel=1e-9)
    assert two_proportion_p(1.0, 10, 1.0, 10) == 1.0


def test_compare_counts_only_the_shared_clips():
    a = {"c1": True, "c2": True, "c3": False, "c4": True, "only_a": True}
    b = {"c1": True, "c2": False, "c3": True, "c4": False, "only_b": False}
    c = compare(a, b)
    assert (c.clips, c.wins, c.losses) == (4, 2, 1)
    assert (c.accuracy_a, c.accuracy_b) == (0.75, 0.5)
    assert c.verdict == "no difference shown"
    strong = compare({f"c{i}": True for i in range(40)}, {f"c{i}": i < 10 for i in range(40)})
    assert strong.verdict == "A is better" and strong.p < 1e-6
    assert compare({f"c{i}": i < 10 for i in range(40)}, {f"c{i}": True for i in range(40)}).verdict == "B is better"
    with pytest.raises(MiburiError, match="share no clip"):
        compare({"x": True}, {"y": True})


def test_per_clip_reads_both_result_forms_and_skips_unlabelled_clips():
    ev = {"per_video": [{"clip_id": "yes/u01_r1", "label": "yes", "predicted": "yes"},
                        {"clip_id": "no/u01_r1", "label": "no", "predicted": "yes"},
                        {"clip_id": "free/u01", "label": None, "predicted": "yes"}]}
    idt = {"predictions": [{"clip": "yes/u01_r1", "label": "yes", "pred": "no"}]}
    assert per_clip(ev) == {"yes/u01_r1": True, "no/u01_r1": False}
    assert per_clip(idt) == {"yes/u01_r1": False}
    with pytest.raises(MiburiError, match="bad.json: no per-clip results"):
        per_clip({"accuracy": 0.5}, where="bad.json")


def _eval_json(path, right, dataset="miburi:data/x:test"):
    """A result in `gesture eval --json`'s form: clip i right when right[i]."""
    rows = [{"clip_id": f"g{i % 3}/u{i:02d}_r4", "label": f"g{i % 3}", "predicted": f"g{i % 3}" if ok else "none"}
            for i, ok in enumerate(right)]
    path.write_text(json.dumps({"accuracy": sum(right) / len(right), "dataset": dataset, "per_video": rows}))
    return str(path)


def test_the_compare_command_reports_the_paired_test_and_refuses_other_data(tmp_path, capsys):
    a = _eval_json(tmp_path / "a.json", [True] * 30)
    b = _eval_json(tmp_path / "b.json", [i % 3 != 0 for i in range(30)])
    assert main(["gesture", "compare", a, b, "--json", str(tmp_path / "c.json")]) == 0
    out = capsys.readouterr().out
    assert "100.0 %" in out and "66.7 %" in out and "A is better" in out
    saved = json.loads((tmp_path / "c.json").read_text())
    assert (saved["wins"], saved["losses"], saved["clips"]) == (10, 0, 30)
    assert saved["p"] == pytest.approx(2 / 2 ** 10)

    other = _eval_json(tmp_path / "other.json", [True] * 30, dataset="miburi:data/y:all")
    assert main(["gesture", "compare", a, other]) == 2
    err = capsys.readouterr().err
    assert "other.json on miburi:data/y:all" in err and "Traceback" not in err
    assert main(["gesture", "compare", a, other, "--any-data"]) == 0

    broken = tmp_path / "broken.json"
    broken.write_text('{"per_video": [')
    assert main(["gesture", "compare", a, str(broken)]) == 2
    assert "broken.json: not a readable JSON result" in capsys.readouterr().err
