"""Smoke execution of every notebook in the smoke profile, through the same runner as make."""
import json
from pathlib import Path

import pytest
import yaml

from kpwork import params, run

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))

# the metric keys each stage's issue requires (a stage that forgets one fails here)
REQUIRED = {
    "01_camera_calibration": [
        "fx_rel_err", "fy_rel_err", "cx_rel_err", "cy_rel_err", "rms_reproj_px",
        "stereo_baseline_err_mm", "stereo_rot_err_deg", "extrinsic_trans_err_mm",
        "extrinsic_rot_err_deg", "elapsed_s"],
    "05_pose_recovery": [
        "fk_max_err_m", "jacobian_max_rel_err", "excavator_mae_deg_noise1px",
        "excavator_mae_deg_noise1px_j1", "excavator_mae_deg_noise1px_j4",
        "excavator_mae_over_crlb_noise1px", "panda_mae_deg_noise1px",
        "panda_mae_over_crlb_noise1px", "excavator_traj4_mae_deg_unfiltered",
        "excavator_traj4_mae_deg_filtered", "filter_delay_s", "solve_ms_median",
        "solve_ms_p99", "butterworth_coeff_max_abs_err", "elapsed_s"],
}


def _smoke_cameras(folder: Path) -> None:
    """camera.json / camera_true.json as stage 01 writes them, from 01's smoke ground truth
    (notebook 05 reads them; its smoke test must not depend on another test's outputs)."""
    from kpwork import geometry as geo
    from kpwork.camera import Camera

    v = yaml.safe_load(params.params_path("01_camera_calibration", "smoke").read_text())
    K = [[v["fx_px"], 0, v["cx_px"]], [0, v["fy_px"], v["cy_px"]], [0, 0, 1]]
    T_base_cam = geo.look_at([v["cam_eye_x_m"], v["cam_eye_y_m"], v["cam_eye_z_m"]],
                             [v["cam_target_x_m"], v["cam_target_y_m"], v["cam_target_z_m"]])
    true = Camera(K=K, dist=[v[k] for k in ("k1", "k2", "p1", "p2", "k3")],
                  width=v["image_width_px"], height=v["image_height_px"],
                  T_cam_world=geo.inverse(T_base_cam))
    true.save(folder / "camera_true.json")
    K_cal = true.K.copy()
    K_cal[0, 0] *= 1.001  # a calibration error of the size stage 01 reaches
    true.copy(K=K_cal).save(folder / "camera.json")


@pytest.mark.notebook
@pytest.mark.parametrize("stem", NOTEBOOKS)
def test_notebook_runs_in_smoke_profile(stem, tmp_path, monkeypatch):
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path / "reports"))
    # outputs of the smoke run go to a temporary data folder, not the checkout's
    values = yaml.safe_load(params.params_path(stem, "smoke").read_text())
    for k, spec in params.schemas()[stem].items():
        if spec["type"] == "path" and k.startswith("out"):
            values[k] = str(tmp_path / "data" / k)
    if "calibration_dir" in values:
        (tmp_path / "calibration").mkdir()
        _smoke_cameras(tmp_path / "calibration")
        values["calibration_dir"] = str(tmp_path / "calibration")
    pfile = tmp_path / f"{stem}.yaml"
    pfile.write_text(yaml.safe_dump(values))
    out = run.run_stage(stem, "smoke", pfile)
    assert out.exists() and (tmp_path / "reports" / f"{stem}.html").exists()
    doc = json.loads((tmp_path / "reports" / "metrics" / f"{stem}.json").read_text())
    assert doc["profile"] == "smoke" and doc["stage"] == stem
    missing = [k for k in REQUIRED.get(stem, []) if doc["metrics"].get(k) is None]
    assert not missing, f"metrics missing or not finite: {missing}"
    if stem == "05_pose_recovery":
        m = doc["metrics"]
        assert m["fk_max_err_m"] <= 1e-6 and m["jacobian_max_rel_err"] <= 1e-5
        assert m["butterworth_coeff_max_abs_err"] <= 5e-5
        assert m["excavator_mae_deg_noise0px"] < 1e-6  # exact keypoints, exact angles
    if stem == "01_camera_calibration":
        from kpwork.calibration import load_stereo
        from kpwork.camera import Camera

        cam = Camera.load(Path(values["out_dir"]) / "camera.json")
        assert cam.width == values["image_width_px"]
        assert abs(cam.fx - values["fx_px"]) / values["fx_px"] < 0.01
        cam0, cam1 = load_stereo(Path(values["out_dir"]) / "stereo.json")
        assert abs(abs(cam1.T_cam_world[0, 3]) - values["stereo_baseline_m"]) < 0.01


@pytest.mark.notebook
def test_params_typo_stops_the_run_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setenv("KPWORK_REPORTS", str(tmp_path / "reports"))
    values = yaml.safe_load(params.params_path("01_camera_calibration", "smoke").read_text())
    values["n_veiws"] = values.pop("n_views")
    pfile = tmp_path / "typo.yaml"
    pfile.write_text(yaml.safe_dump(values))
    with pytest.raises(params.ParamsError, match="unknown key 'n_veiws'"):
        run.run_stage("01_camera_calibration", "smoke", pfile)
    assert not (tmp_path / "reports").exists() or not any((tmp_path / "reports").iterdir())
