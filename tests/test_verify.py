import json
import math
from pathlib import Path

import pytest

from kpwork import isa, report, verify

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))


def metrics_doc(stage="01_camera_calibration", profile="smoke", **metrics):
    m = {
        "fx_rel_err": 0.0012,
        "rms_reproj_px": 0.075,
        "n_views_used": 25.0,
        "undefined_ratio": None,
        "elapsed_s": 12.5,
    }
    m.update(metrics)
    return {
        "stage": stage,
        "profile": profile,
        "git_commit": "abc123",
        "params": {},
        "elapsed_s": m["elapsed_s"],
        "metrics": m,
    }


def write_metrics(folder: Path, *docs) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for d in docs:
        (folder / f"{d['stage']}.json").write_text(json.dumps(d))
    return folder


@pytest.mark.parametrize(
    "ref, now, ta, tr, ok",
    [
        (1.0, 1.0, 0.0, 0.0, True),
        (1.0, 1.0 + 1e-7, 1e-9, 1e-6, True),  # within the relative part
        (1.0, 1.0 + 1e-5, 1e-9, 1e-6, False),
        (0.0, 5e-10, 1e-9, 1e-6, True),  # the absolute part near zero
        (0.0, 2e-9, 1e-9, 1e-6, False),
        (-2.0, -2.09, 0.0, 0.05, True),  # |ref| scales the relative part
        (-2.0, -2.11, 0.0, 0.05, False),
        (None, None, 0.0, 0.0, True),
        (None, float("nan"), 0.0, 0.0, True),
        (None, 0.0, 1.0, 1.0, False),
        (0.0, None, 1.0, 1.0, False),
        (float("nan"), 1.0, 1e9, 1e9, False),
        (math.inf, math.inf, 0.0, 0.0, True),
    ],
)
def test_passes(ref, now, ta, tr, ok):
    assert verify.passes(ref, now, ta, tr) is ok


@pytest.mark.parametrize(
    "name, timing",
    [
        ("elapsed_s", True),
        ("train_s", True),
        ("solve_ms_p99", True),
        ("solve_ms_median", True),
        ("pairs_per_s", True),
        ("render_only_per_s", True),
        ("infer_ms_per_frame", True),
        ("loop_hz", True),
        ("inpaint_images_per_s_learned", True),
        ("train_s_per_condition", True),
        ("train_s_markers", True),
        ("exemplar_s", True),
        ("pairs_per_s_panda", True),
        ("loop_hz_pid", True),
        ("passes_ms_clean_configured", True),
        ("pipeline_fps", True),
        ("filter_delay_s", False),
        ("filter_group_delay_s", False),
        ("speed_at_200_deg_s", False),
        ("rms_reproj_px", False),
        ("pid_time_s_mean", False),
        ("fx_rel_err", False),
        ("oks_ap_learned", False),
        ("vs_rise_s_mean", False),
        ("vs_settling_s_std", False),
        ("psnr_mask_db_telea", False),
        ("steps_done", False),
        ("pair_time_s_panda", True),
        ("pair_time_s_clutter", True),
    ],
)
def test_is_timing(name, timing):
    assert verify.is_timing(name) is timing


def test_a_moved_figure_fails_and_a_timing_never_does():
    ref = verify.reference_from(metrics_doc(), None, "initial")
    same = verify.compare_stage("01_camera_calibration", metrics_doc(elapsed_s=9999.0), ref)
    assert all(r.ok for r in same)
    assert {r.metric: r.status for r in same}["elapsed_s"] == "timing"
    moved = verify.compare_stage(
        "01_camera_calibration", metrics_doc(fx_rel_err=0.0012 * (1 + 1e-4)), ref
    )
    bad = [r for r in moved if not r.ok]
    assert [(r.metric, r.status) for r in bad] == [("fx_rel_err", "moved")]
    # a figure that becomes undefined (None) or defined moves too
    assert not all(
        r.ok
        for r in verify.compare_stage(
            "01_camera_calibration", metrics_doc(undefined_ratio=0.5), ref
        )
    )
    assert not all(
        r.ok
        for r in verify.compare_stage("01_camera_calibration", metrics_doc(rms_reproj_px=None), ref)
    )


def test_another_machine_is_held_to_the_cross_machine_tolerance():
    ref = verify.reference_from(metrics_doc(), None, "initial")
    assert ref["machine"] == verify.machine()
    ref["machine"] = "x86_64 avx512f avx2 fma avx sse4_2"  # made on another CPU
    ref["metrics"]["n_views_used"]["check_xm"] = False  # a figure that jumps across machines
    # 1e-4 relative: fails on the reference's machine, passes on another
    doc = metrics_doc(fx_rel_err=0.0012 * (1 + 1e-4), n_views_used=17.0)
    rows = {r.metric: r for r in verify.compare_stage("01_camera_calibration", doc, ref)}
    assert rows["fx_rel_err"].ok and rows["fx_rel_err"].status == "pass, other machine"
    assert rows["fx_rel_err"].tol_rel == verify.DEFAULT_TOL_REL_XM
    assert rows["n_views_used"].ok and rows["n_views_used"].status == (
        "not compared (other machine)"
    )
    assert "ok, other machine" in verify.format_table(list(rows.values()))
    # beyond the cross-machine tolerance it still fails
    far = metrics_doc(fx_rel_err=0.0012 * (1 + 1e-2))
    bad = [r for r in verify.compare_stage("01_camera_calibration", far, ref) if not r.ok]
    assert [(r.metric, r.status) for r in bad] == [("fx_rel_err", "moved, other machine")]
    # the same machine: the exact policy, and check_xm does not apply
    ref["machine"] = verify.machine()
    rows = {r.metric: r for r in verify.compare_stage("01_camera_calibration", doc, ref)}
    assert not rows["fx_rel_err"].ok and not rows["n_views_used"].ok
    # an entry's own cross-machine tolerance wins over the default
    ref["machine"] = "elsewhere"
    ref["metrics"]["fx_rel_err"]["tol_rel_xm"] = 1e-5
    assert not verify.compare_stage("01_camera_calibration", doc, ref)[0].ok


def test_machine_names_the_architecture_and_vector_instructions():
    import platform

    m = verify.machine()
    assert m.split()[0] == (platform.machine() or "unknown")
    assert all(f in (*isa.ISA_FLAGS, isa.CAPPED) for f in m.split()[1:])


def test_a_string_metric_passes_only_when_equal():
    ref = verify.reference_from(metrics_doc(source="thesis Table 5.2"), None, "initial")
    assert ref["metrics"]["source"]["value"] == "thesis Table 5.2"
    same = verify.compare_stage(
        "01_camera_calibration", metrics_doc(source="thesis Table 5.2"), ref
    )
    assert all(r.ok for r in same)
    other = verify.compare_stage("01_camera_calibration", metrics_doc(source="fitted"), ref)
    assert [r.metric for r in other if not r.ok] == ["source"]
    assert "thesis Table 5.2" in verify.format_table(other)


def test_missing_metric_new_metric_and_missing_stage_fail():
    ref = verify.reference_from(metrics_doc(), None, "initial")
    doc = metrics_doc()
    del doc["metrics"]["n_views_used"]
    rows = verify.compare_stage("01_camera_calibration", doc, ref)
    assert [(r.metric, r.status) for r in rows if not r.ok] == [("n_views_used", "missing")]
    rows = verify.compare_stage("01_camera_calibration", metrics_doc(new_err_px=1.0), ref)
    assert [(r.metric, r.status) for r in rows if not r.ok] == [("new_err_px", "not in reference")]
    # a new timing is shown, not failed
    assert all(
        r.ok
        for r in verify.compare_stage("01_camera_calibration", metrics_doc(render_ms_p99=3.0), ref)
    )
    # the reference has a stage the run lacks, and the run one the reference lacks
    rows = verify.compare({}, {"01_camera_calibration": ref})
    assert rows and not all(r.ok for r in rows)
    assert {r.status for r in rows if not r.ok} == {"stage not run"}
    rows = verify.compare({"02_synthetic_pairs": metrics_doc("02_synthetic_pairs")}, {})
    assert {r.status for r in rows if not r.ok} == {"no reference"}


def test_cli_pass_fail_and_table(tmp_path, capsys):
    mdir = write_metrics(tmp_path / "m", metrics_doc(), metrics_doc("02_synthetic_pairs"))
    rdir = tmp_path / "ref"
    args = ["--profile", "smoke", "--metrics", str(mdir), "--reference", str(rdir)]
    assert verify.main([*args, "--update", "--why", "first reference"]) == 0
    capsys.readouterr()
    assert verify.main(args) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[2].split() == [
        "stage",
        "metric",
        "reference",
        "now",
        "tolerance",
        "pass",
    ]
    assert "all pass" in out and "not compared" in out
    write_metrics(mdir, metrics_doc(rms_reproj_px=0.08, elapsed_s=1.0))
    assert verify.main(args) == 1
    cap = capsys.readouterr()
    line = next(ln for ln in cap.out.splitlines() if "rms_reproj_px" in ln)
    assert "0.075" in line and "0.08" in line and "FAIL (moved)" in line
    assert "--update --why" in cap.err
    (mdir / "02_synthetic_pairs.json").unlink()  # a stage that did not run
    write_metrics(mdir, metrics_doc())
    assert verify.main(args) == 1
    assert "FAIL (stage not run)" in capsys.readouterr().out
    assert verify.main([*args, "--stage", "01_camera_calibration"]) == 0


def test_update_round_trip_keeps_tolerances_and_records_why(tmp_path, capsys):
    mdir = write_metrics(tmp_path / "m", metrics_doc())
    rdir = tmp_path / "ref"
    args = ["--profile", "smoke", "--metrics", str(mdir), "--reference", str(rdir)]
    assert verify.main([*args, "--update"]) == 2  # no reason, no write
    assert "--why" in capsys.readouterr().err and not rdir.exists()
    assert verify.main([*args, "--update", "--why", "first"]) == 0
    path = rdir / "01_camera_calibration.json"
    ref = json.loads(path.read_text())
    assert ref["why"] == "first" and ref["profile"] == "smoke" and ref["git_commit"] == "abc123"
    assert ref["metrics"]["fx_rel_err"] == {
        "value": 0.0012,
        "tol_abs": verify.DEFAULT_TOL_ABS,
        "tol_rel": verify.DEFAULT_TOL_REL,
    }
    assert ref["metrics"]["elapsed_s"]["check"] is False
    # a hand-widened tolerance and a metric opted out survive an update
    ref["metrics"]["rms_reproj_px"].update(tol_abs=0.01, tol_rel=0.0, note="moves with threads")
    ref["metrics"]["n_views_used"] = {"value": 25.0, "check": False, "note": "shown only"}
    path.write_text(json.dumps(ref))
    write_metrics(mdir, metrics_doc(rms_reproj_px=0.09, n_views_used=24.0, fx_rel_err=0.002))
    assert verify.main(args) == 1
    assert verify.main([*args, "--update", "--why", "new optimiser"]) == 0
    new = json.loads(path.read_text())
    assert new["why"] == "new optimiser"
    assert new["metrics"]["rms_reproj_px"] == {
        "value": 0.09,
        "tol_abs": 0.01,
        "tol_rel": 0.0,
        "note": "moves with threads",
    }
    assert new["metrics"]["n_views_used"] == {"value": 24.0, "check": False, "note": "shown only"}
    assert new["metrics"]["fx_rel_err"]["value"] == 0.002
    assert new["metrics"]["undefined_ratio"]["value"] is None
    capsys.readouterr()
    assert verify.main(args) == 0
    write_metrics(mdir, metrics_doc(rms_reproj_px=0.099, n_views_used=3.0, fx_rel_err=0.002))
    assert verify.main(args) == 0  # within the widened tolerance; the opted-out one not compared


def test_update_writes_only_the_stages_that_moved(tmp_path, capsys):
    mdir = write_metrics(tmp_path / "m", metrics_doc(), metrics_doc("02_synthetic_pairs"))
    rdir = tmp_path / "ref"
    args = ["--profile", "smoke", "--metrics", str(mdir), "--reference", str(rdir)]
    assert verify.main([*args, "--update", "--why", "first"]) == 0
    assert sorted(p.name for p in rdir.iterdir()) == [
        "01_camera_calibration.json",
        "02_synthetic_pairs.json",
    ]
    write_metrics(
        mdir, metrics_doc(elapsed_s=99.0), metrics_doc("02_synthetic_pairs", fx_rel_err=0.5)
    )
    assert verify.main([*args, "--update", "--why", "second"]) == 0
    whys = {p.stem: json.loads(p.read_text())["why"] for p in rdir.iterdir()}
    assert whys == {"01_camera_calibration": "first", "02_synthetic_pairs": "second"}
    assert verify.main([*args, "--update", "--why", "third"]) == 0
    assert "nothing written" in capsys.readouterr().out
    assert (
        verify.main([*args, "--update", "--why", "forced", "--stage", "01_camera_calibration"]) == 0
    )
    ref1 = json.loads((rdir / "01_camera_calibration.json").read_text())
    assert ref1["why"] == "forced" and ref1["metrics"]["elapsed_s"]["value"] == 99.0
    assert verify.main([*args, "--update", "--why", "x", "--stage", "07_control"]) == 2


def test_unreadable_files_are_named(tmp_path, capsys):
    mdir = write_metrics(tmp_path / "m", metrics_doc())
    rdir = tmp_path / "ref"
    args = ["--profile", "smoke", "--metrics", str(mdir), "--reference", str(rdir)]
    assert verify.main([*args, "--update", "--why", "first"]) == 0
    (mdir / "02_synthetic_pairs.json").write_text('{"stage": "02_synth')
    assert verify.main(args) == 2
    assert "02_synthetic_pairs.json" in capsys.readouterr().err
    (mdir / "02_synthetic_pairs.json").unlink()
    ref = json.loads((rdir / "01_camera_calibration.json").read_text())
    ref["metrics"]["fx_rel_err"]["tol_rel"] = "1%"
    (rdir / "01_camera_calibration.json").write_text(json.dumps(ref))
    assert verify.main(args) == 2
    err = capsys.readouterr().err
    assert "01_camera_calibration.json" in err and "fx_rel_err" in err and "tol_rel" in err
    assert verify.main(["--profile", "smoke", "--metrics", str(tmp_path / "none")]) == 2
    assert "none" in capsys.readouterr().err


def test_a_run_of_another_profile_is_refused(tmp_path, capsys):
    mdir = write_metrics(tmp_path / "m", metrics_doc(profile="default"))
    assert (
        verify.main(
            ["--profile", "smoke", "--metrics", str(mdir), "--reference", str(tmp_path / "ref")]
        )
        == 2
    )
    assert "profile 'default'" in capsys.readouterr().err


def test_default_metrics_dir_follows_the_runner(monkeypatch, tmp_path):
    monkeypatch.delenv("KPWORK_REPORTS", raising=False)
    root = verify.repo_root()
    assert verify.default_metrics_dir("default") == root / "reports" / "metrics"
    assert verify.default_metrics_dir("smoke") == root / "reports" / "smoke" / "metrics"
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path))
    assert verify.default_metrics_dir("smoke") == tmp_path / "metrics"


def test_index_shows_reference_tolerance_and_verdict(tmp_path, monkeypatch):
    monkeypatch.setenv("KPWORK_ROOT", str(tmp_path))
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path / "reports"))
    ref = verify.reference_from(metrics_doc(), None, "initial")
    (tmp_path / "reference" / "smoke").mkdir(parents=True)
    (tmp_path / "reference" / "smoke" / "01_camera_calibration.json").write_text(json.dumps(ref))
    doc = metrics_doc(rms_reproj_px=0.5)
    del doc["metrics"]["n_views_used"]
    write_metrics(tmp_path / "reports" / "metrics", doc, metrics_doc("02_synthetic_pairs"))
    page = report.build_index().read_text()
    assert "<th>reference</th><th>tolerance</th>" in page

    def row(stage, metric):
        return next(r for r in page.split("<tr>") if f"<td>{metric}</td>" in r and stage in r)

    assert "class='ok'>pass<" in row("01_camera", "fx_rel_err")
    assert "0.075" in row("01_camera", "rms_reproj_px")
    assert "FAIL (moved)" in row("01_camera", "rms_reproj_px")
    assert "missing" in row("01_camera", "n_views_used")
    assert "FAIL (missing)" in row("01_camera", "n_views_used")
    assert "timing" in row("01_camera", "elapsed_s") and "not compared" in row(
        "01_camera", "elapsed_s"
    )
    assert "FAIL (no reference)" in row("02_synthetic", "fx_rel_err")


@pytest.mark.parametrize("profile", ["smoke"])
def test_committed_reference_covers_every_stage(profile):
    refs = verify.load_reference(ROOT / "reference" / profile)
    assert sorted(refs) == NOTEBOOKS
    for stem, ref in refs.items():
        assert ref["stage"] == stem and ref["profile"] == profile and ref["why"].strip()
        for name, e in ref["metrics"].items():
            if verify.is_timing(name):
                assert e.get("check") is False, f"{stem}: timing {name} must not be compared"
