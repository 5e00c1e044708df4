"""kpwork.report: the metrics contract of a stage, the index beside the anchors, targets, and
the record of a reproduce run."""

import json
import os
import time

import numpy as np
import pytest

from kpwork import params, report, verify


def test_metrics_contract_and_index(tmp_path, monkeypatch):
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path))
    monkeypatch.setenv("KPWORK_PROFILE", "smoke")
    P = params.load("01_camera_calibration", profile="smoke")
    st = report.Stage("01_camera_calibration", P)
    doc = st.finish({"fx_rel_err": 0.001, "rms_reproj_px": 0.5, "nan_metric": float("nan")})
    on_disk = json.loads((tmp_path / "metrics" / "01_camera_calibration.json").read_text())
    assert on_disk == doc
    assert set(doc) == {
        "stage",
        "profile",
        "git_commit",
        "machine",
        "params",
        "elapsed_s",
        "peak_rss_mib",
        "metrics",
    }
    assert doc["machine"] == verify.machine()
    assert set(doc["peak_rss_mib"]) == {"process", "largest_child"}
    assert doc["profile"] == "smoke" and doc["params"]["seed"] == P.seed
    assert doc["metrics"]["nan_metric"] is None
    page = report.build_index().read_text()
    assert "fx_rel_err" in page and "seed 002 eq. 4.7" in page
    assert "class='ok'>0.001<" in page and "class='bad'>0.5<" in page
    table = report.comparison_table(doc).set_index("metric")
    assert table.loc["rms_reproj_px", "meets"] is False  # 0.5 against "<= 0.3"
    assert table.loc["fx_rel_err", "meets"] is True  # 0.001 against "<= 0.002"
    assert table.loc["nan_metric", "meets"] is None  # no anchor, no value: nothing judged
    assert table.loc["fx_rel_err", "kind"] == "workbook"
    assert table.loc["fx_rel_err", "source"] == "seed 002 eq. 4.7"


def test_peak_memory_is_the_processs_own_not_its_parents():
    # a fresh interpreter that touches 300 MiB, started from a parent holding 900 MiB, peaks
    # above 300 and well below 900 (ru_maxrss alone would carry the parent's size over exec)
    import subprocess
    import sys

    held = np.ones(900 * 2**20, np.uint8)
    code = (
        "import json, numpy as np; from kpwork import report; "
        "a = np.ones(300 * 2**20, np.uint8); print(json.dumps(report.peak_rss_mib()))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    peak = json.loads(out.stdout)
    assert 300 <= peak["process"] < 700
    assert peak["largest_child"] < 300
    del held


@pytest.mark.parametrize(
    "value, target, ok",
    [
        (0.001, "<= 0.002", True),
        (0.003, "<= 0.002", False),
        (0.99, ">= 0.95", True),
        (None, "<= 1", None),
        (1.0, None, None),
    ],
)
def test_check_target(value, target, ok):
    assert report.check_target(value, target) is ok


def test_a_reproduce_run_is_recorded_with_the_stages_it_ran(tmp_path, monkeypatch):
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path))
    (tmp_path / "metrics").mkdir()
    old = tmp_path / "metrics" / "01_camera_calibration.json"
    old.write_text(
        json.dumps(
            {"stage": "01_camera_calibration", "elapsed_s": 5.0, "metrics": {"elapsed_s": 5.0}}
        )
    )
    os.utime(old, (time.time() - 100, time.time() - 100))  # from an earlier run
    started = time.time() - 50
    (tmp_path / "metrics" / "02_synthetic_pairs.json").write_text(
        json.dumps(
            {"stage": "02_synthetic_pairs", "elapsed_s": 40.0, "metrics": {"elapsed_s": 40.0}}
        )
    )
    doc = report.record_run(started)
    assert doc["stages_run"] == {"02_synthetic_pairs": 40.0}
    assert 49 < doc["wall_s"] < 120
    page = report.build_index().read_text()
    assert "took <b>" in page and "02_synthetic_pairs</td><td>40</td>" in page


def test_a_string_metric_is_kept_and_shown(tmp_path, monkeypatch):
    from kpwork import report_html

    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path))
    P = params.load("07_control_simulation", profile="smoke")
    doc = report.Stage("07_control_simulation", P).finish(
        {"motor_rate_source": "urdf_velocity", "vs_success_rate": 1.0}
    )
    assert doc["metrics"]["motor_rate_source"] == "urdf_velocity"
    assert "urdf_velocity" in report.build_index().read_text()
    assert "urdf_velocity" in report_html.results_html(doc, "07_control_simulation")
