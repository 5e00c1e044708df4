"""anchors.yaml: every entry says which seed, where, and whether it is comparable; the index
judges only what is comparable (or the workbook's own bar) and counts the kinds."""

import json
import os
import re
from pathlib import Path

import pytest
import yaml

from kpwork import report
from kpwork.fileio import repo_root

RAW = yaml.safe_load(report._ANCHORS.read_text())


def entries():
    return [
        (stage, metric, spec) for stage, metrics in RAW.items() for metric, spec in metrics.items()
    ]


def test_every_anchor_names_its_seed_source_kind_and_reason():
    assert report.anchors() == RAW  # the committed file passes the schema check
    assert len(entries()) > 50
    for stage, metric, spec in entries():
        where = f"{stage}/{metric}"
        assert spec["seed"] in (*report.SEEDS, "none"), where
        assert str(spec["source"]).strip(), where
        assert spec["kind"] in report.ANCHOR_KINDS, where
        assert str(spec["reason"]).strip(), where
        if spec["kind"] != "workbook":
            assert str(spec["paper"]).strip(), where
            assert not str(spec["paper"]).startswith("not reported"), where
        if spec["seed"] == "none":
            assert spec["kind"] == "workbook", where


def test_the_misquotes_of_issue_34_are_gone():
    a = report.anchors()
    baxter = a["05_pose_recovery"]["panda_mae_deg_noise1px"]
    assert baxter["source"] == "Table 4.1" and baxter["kind"] == "context"
    assert "VECTOR 3.997 / 5.758 / 6.515 / 3.233" in baxter["paper"]
    assert "DREAM 4.548 / 3.328 / 6.251 / 4.491" in baxter["paper"]
    solve = a["05_pose_recovery"]["solve_ms_median"]
    assert solve["source"] == "§5.5.1" and "joint computation" in solve["paper"]
    assert solve["kind"] == "context"
    vs = a["07_control_simulation"]["vs_success_rate"]
    assert vs["paper"].startswith("not reported") and vs["kind"] == "workbook"
    dock = a["07_control_simulation"]["dock_success_rate_paper_pipeline"]
    assert dock["paper"].startswith("not reported") and dock["kind"] == "workbook"
    text = report._ANCHORS.read_text()
    for wrong in (
        "3.23-6.52",
        "1.33 s per frame",
        "(detection and solve)",
        "20 of 20",
        "0 (never docked)",
    ):
        assert wrong not in text


def _seed_texts() -> dict[str, str] | None:
    for d in (os.environ.get("KPWORK_SEEDS"), repo_root().parent / "shared" / "seeds"):
        if d and Path(d).is_dir():
            files = sorted(Path(d).glob("0*.txt"))
            return {f.name[:3]: f.read_text() for f in files}
    return None


def test_every_number_an_anchor_quotes_is_in_its_seed():
    seeds = _seed_texts()
    if not seeds:
        pytest.skip("seed texts not found (set KPWORK_SEEDS to shared/seeds)")
    for stage, metric, spec in entries():
        if spec["seed"] == "none":
            continue
        text = seeds[spec["seed"]]
        for num in re.findall(r"\d+(?:\.\d+)?", str(spec.get("paper", ""))):
            found = re.search(rf"(?<![\d.]){re.escape(num)}(?!\d)", text)
            assert found, f"{stage}/{metric}: {num} not in seed {spec['seed']}"


def test_counts_of_each_kind():
    counts = report.anchor_counts()
    kinds = [spec["kind"] for _, _, spec in entries()]
    assert counts == {
        "anchors_comparable": kinds.count("comparable"),
        "anchors_context": kinds.count("context"),
        "anchors_workbook": kinds.count("workbook"),
    }
    assert sum(counts.values()) == len(entries())
    assert counts["anchors_comparable"] >= 1 and counts["anchors_context"] >= 1


def _row(page: str, metric: str) -> str:
    return next(r for r in page.split("<tr>") if f"<td>{metric}</td>" in r)


def test_the_index_judges_comparable_and_workbook_rows_and_marks_context(tmp_path, monkeypatch):
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path))
    (tmp_path / "metrics").mkdir()
    for stage, metrics in {
        # 1.0 px would meet "<= 1.5", but 2.19 px is a real-photograph figure: context
        "04_train_keypoints": {"err_mean_px_learned": 1.0, "learned_over_clean_err_ratio": 1.5},
        "05_pose_recovery": {"butterworth_coeff_max_abs_err": 1e-5, "solve_ms_median": 9.0},
    }.items():
        (tmp_path / "metrics" / f"{stage}.json").write_text(
            json.dumps({"stage": stage, "profile": "smoke", "metrics": metrics})
        )
    page = report.build_index().read_text()
    ctx = _row(page, "err_mean_px_learned")
    assert "class='context'>1<" in ctx and "class='ok'" not in ctx.split("</td>")[2]
    assert "<td class='kind-context'>context</td>" in ctx
    assert "not judged: context" in ctx and "seed 000 §IV-A" in ctx and "2.19 pixels" in ctx
    assert "class='context'>9<" in _row(page, "solve_ms_median")  # 9 ms would fail "<= 1"
    assert "class='ok'>1e-05<" in _row(page, "butterworth_coeff_max_abs_err")  # comparable
    assert "class='bad'>1.5<" in _row(page, "learned_over_clean_err_ratio")  # workbook bar
    counts = report.anchor_counts()
    for key, n in counts.items():
        assert f"<b id='{key}'>{n}</b>" in page and f"({key})" in page

    table = report.comparison_table(
        json.loads((tmp_path / "metrics" / "04_train_keypoints.json").read_text())
    ).set_index("metric")
    assert table.loc["err_mean_px_learned", "meets"] is None
    assert table.loc["err_mean_px_learned", "kind"] == "context"
    assert table.loc["learned_over_clean_err_ratio", "meets"] is False


GOOD = {
    "seed": "002",
    "source": "Table 4.1",
    "kind": "context",
    "reason": "real robot",
    "paper": "3.997",
}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"kind": "comparible"}, "unknown kind 'comparible'"),
        ({"seed": None}, "missing seed"),
        ({"seed": "007"}, "unknown seed '007'"),
        ({"reason": ""}, "missing reason"),
        ({"paper": ""}, "a context anchor needs the paper's figure"),
        ({"seed": "none"}, "kind context needs a seed"),
        ({"target": "about 2"}, "target 'about 2'"),
        ({"sorce": "x"}, "unknown field(s) sorce"),
    ],
)
def test_a_malformed_anchor_is_a_clear_error(tmp_path, monkeypatch, change, message):
    spec = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    bad = tmp_path / "anchors.yaml"
    bad.write_text(yaml.safe_dump({"05_pose_recovery": {"panda_mae_deg_noise1px": spec}}))
    with pytest.raises(report.AnchorError) as e:
        report.anchors(bad)
    assert "stage 05_pose_recovery, metric panda_mae_deg_noise1px" in str(e.value)
    assert message in str(e.value)
    monkeypatch.setattr(report, "_ANCHORS", bad)  # the notebooks and the index load it too
    with pytest.raises(report.AnchorError):
        report.comparison_table({"stage": "05_pose_recovery", "metrics": {}})
