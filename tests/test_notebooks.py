"""Smoke execution of every notebook in the smoke profile, through the same runner as make."""

import json
import os
from pathlib import Path

import pytest
import yaml

from kpwork import params, run

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))

# the metric keys each stage's issue requires (a stage that forgets one fails here)
REQUIRED = {
    "01_camera_calibration": [
        "fx_rel_err",
        "fy_rel_err",
        "cx_rel_err",
        "cy_rel_err",
        "rms_reproj_px",
        "stereo_baseline_err_mm",
        "stereo_rot_err_deg",
        "extrinsic_trans_err_mm",
        "extrinsic_rot_err_deg",
        "photo_fx_rel_err",
        "photo_detect_rate",
        "photo_fx_rel_err_classic11",
        "photo_fx_rel_err_sb",
        "fx_rel_diff_vs_opencv",
        "elapsed_s",
    ],
    "02_synthetic_pairs": [
        "label_err_mean_px",
        "label_err_p99_px",
        "marker_detect_rate",
        "marker_detect_rate_all",
        "pairs_per_s",
        "render_only_per_s",
        "corner_mean_offset_mean_px",
        "n_unpaired_panda",
        "n_unpaired_excavator",
        "clutter",
        "unpaired_min_config_dist_rad",
        "pair_max_diff_outside_mask",
        "pairs_with_unmasked_marker_frac",
        "pair_time_s_clutter",
        "elapsed_s",
    ],
    "03_inpainting": [
        *(
            f"{m}_{k}"
            for k in ("telea", "ns", "learned", "paired_exemplar")
            for m in (
                "psnr_mask_db",
                "ssim_mask",
                "l1_mask",
                "psnr_ring_db",
                "ssim_ring",
                "l1_ring",
                "inpaint_images_per_s",
            )
        ),
        "train_s",
        "steps_planned",
        "steps_done",
        "train_s_paired_exemplar",
        "steps_planned_paired_exemplar",
        "steps_done_paired_exemplar",
        "learned_protocol",
        "elapsed_s",
    ],
    "04_train_keypoints": [
        *(
            f"{m}_{c}"
            for c in ("markers", "telea", "learned", "paired_exemplar", "clean")
            for m in ("err_mean_px", "within5", "within10", "oks_ap", "pck02", "pdj005")
        ),
        *(
            f"steps_{k}_{c}"
            for c in (
                "markers",
                "telea",
                "learned",
                "paired_exemplar",
                "clean",
                "learned_excavator",
            )
            for k in ("planned", "done")
        ),
        "err_mean_px_learned_excavator",
        "err_mean_px_learned_plain",
        "err_mean_px_clean_plain",
        "err_mean_px_paired_exemplar_plain",
        "err_mean_px_learned_std",  # the smoke profile trains two seeds
        "learned_over_clean_err_ratio",
        "learned_protocol",
        "labelled_clean_reads_learned",
        "infer_ms_per_frame",
        "train_s_per_condition",
        "elapsed_s",
    ],
    "06_solvepnp_failure": [
        *(
            f"repro_lateral_err_cm_paper_setup_{loc}"
            for loc in (
                "dock",
                "amcl",
                "left_close",
                "left_far",
                "right_close",
                "right_far",
                "mean",
            )
        ),
        "repro_flip_rate_iterative",
        "recommended_flip_rate",
        "recommended_lateral_rmse_over_crlb",
        "recommended_lateral_rmse_cm_1px_0p5m",
        "recommended_lateral_rmse_cm_1px_1p5m",
        "elapsed_s",
    ],
    "05_pose_recovery": [
        "fk_max_err_m",
        "jacobian_max_rel_err",
        "excavator_mae_deg_noise1px",
        "excavator_mae_deg_noise1px_j1",
        "excavator_mae_deg_noise1px_j4",
        "excavator_mae_over_crlb_noise1px",
        "panda_mae_deg_noise1px",
        "panda_mae_over_crlb_noise1px",
        "excavator_traj4_mae_deg_unfiltered",
        "excavator_traj4_mae_deg_filtered",
        "filter_delay_s",
        "solve_ms_median",
        *(f"traj_mae_deg_latency_{n}joints" for n in range(1, 5)),
        "solve_ms_p99",
        "butterworth_coeff_max_abs_err",
        "elapsed_s",
    ],
    "07_control_simulation": [
        "vs_success_rate",
        "vs_overshoot_pct_mean",
        "vs_rise_s_mean",
        "vs_settling_s_mean",
        "vs_success_rate_gt",
        "vs_overshoot_pct_mean_gt",
        "vs_rise_s_mean_gt",
        "vs_settling_s_mean_gt",
        "vs_settling_s_std",
        "pid_success_rate",
        "pid_success_rate_latency_aware",
        "pid_ee_err_cm_mean",
        "dock_success_rate_recommended",
        "dock_pos_err_cm_mean",
        "dock_yaw_err_deg_mean",
        "dock_success_rate_paper_pipeline",
        "loop_hz",
        "perception_vs_detector",
        "perception_pid_detector",
        "motor_rate_source",
        "pid_success_rate_heldout_per_degree",
        "pid_success_rate_heldout_per_radian",
        "pid_ee_err_cm_mean_heldout_per_degree",
        "pid_ee_err_cm_mean_heldout_per_radian",
        "pid_time_s_mean_heldout_per_degree",
        "pid_time_s_mean_heldout_per_radian",
        "pid_success_rate_latency_aware_heldout",
        "vs_success_rate_prior",
        "vs_success_rate_proposed",
        "vs_overshoot_pct_mean_prior",
        "vs_overshoot_pct_mean_proposed",
        "vs_rise_s_mean_prior",
        "vs_rise_s_mean_proposed",
        "vs_settling_s_mean_prior",
        "vs_settling_s_mean_proposed",
        "vs_final_rms_px_mean_prior",
        "vs_final_rms_px_mean_proposed",
        "vs_rise_s_std_prior",
        "vs_rise_s_std_proposed",
        "vs_settling_s_std_prior",
        "vs_settling_s_std_proposed",
        "vs_overshoot_pct_std_prior",
        "vs_overshoot_pct_std_proposed",
        "perception_vs_prior_detector",
        "elapsed_s",
    ],
    "08_operator_localisation": [
        "oks_ap_2d",
        "pdj_005",
        "pckh_05",
        "oks_ap_2d_multiview",
        "mpjpe_mm_4cams",
        "mpjpe_mm_2cams",
        "mpjpe_mm_occluded",
        "safety_missed_alarms",
        "safety_false_alarm_rate",
        "safety_latency_frames_mean",
        "pipeline_fps",
        "elapsed_s",
    ],
    "09_keypoint_discovery": [
        "segm_ap",
        "bbox_ap",
        "rel_rot_err_deg_median",
        "rel_rot_err_deg_median_baseline",
        "rel_rot_err_deg_median_identity",
        "rel_rot_err_deg_median_oracle",
        "seg_flip_chosen",
        "distinct_keypoints",
        "depth_loss_final_without",
        "depth_loss_final_with",
        "depth_loss_early_without",
        "depth_loss_early_with",
        "seg_vote_thresh_chosen",
        "seg_score_chosen",
        "val_segm_ap_chosen",
        "val_rot_err_deg_median_seed_sd",
        "ablations_beyond_seed_spread",
        "elapsed_s",
    ],
}


# a later stage's inputs are an earlier stage's outputs: (stage, output key) per input key
INPUTS = {
    "02_synthetic_pairs": {"camera_dir": ("01_camera_calibration", "out_dir")},
    "03_inpainting": {"dataset_root": ("02_synthetic_pairs", "out_root")},
    "04_train_keypoints": {
        "dataset_root": ("02_synthetic_pairs", "out_root"),
        "inpainted_root": ("03_inpainting", "out_root"),
    },
    "05_pose_recovery": {"calibration_dir": ("01_camera_calibration", "out_dir")},
    "07_control_simulation": {"calibration_dir": ("01_camera_calibration", "out_dir")},
}


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory):
    """Runs a stage in the smoke profile once per session (its upstream stages first), with
    outputs in a temporary data folder; returns (params values, metrics doc)."""
    root = tmp_path_factory.mktemp("smoke")
    done: dict[str, tuple[dict, dict]] = {}

    def run_one(stem: str):
        if stem in done:
            return done[stem]
        values = yaml.safe_load(params.params_path(stem, "smoke").read_text())
        for k, spec in params.schemas()[stem].items():  # every other path into the tmp folder
            if spec["type"] == "path" and k not in INPUTS.get(stem, {}):
                values[k] = str(root / "data" / stem / k)
        for k, (up, up_key) in INPUTS.get(stem, {}).items():
            values[k] = run_one(up)[0][up_key]
        pfile = root / f"{stem}.yaml"
        pfile.write_text(yaml.safe_dump(values))
        os.environ["KPWORK_REPORTS"] = str(root / "reports")
        out = run.run_stage(stem, "smoke", pfile)
        assert out.exists() and (root / "reports" / f"{stem}.html").exists()
        doc = json.loads((root / "reports" / "metrics" / f"{stem}.json").read_text())
        done[stem] = (values, doc)
        return done[stem]

    old = os.environ.get("KPWORK_REPORTS")
    yield run_one
    if old is None:
        os.environ.pop("KPWORK_REPORTS", None)
    else:
        os.environ["KPWORK_REPORTS"] = old


@pytest.mark.notebook
@pytest.mark.parametrize("stem", NOTEBOOKS)
def test_notebook_runs_in_smoke_profile(stem, smoke_run):
    values, doc = smoke_run(stem)
    assert doc["stage"] == stem and doc["profile"] == "smoke"
    missing = [k for k in REQUIRED.get(stem, []) if doc["metrics"].get(k) is None]
    assert not missing, f"metrics missing or not finite: {missing}"
    short = {
        k: v
        for k, v in doc["metrics"].items()
        if k.startswith("steps_done")
        and v != doc["metrics"][k.replace("steps_done", "steps_planned")]
    }
    assert not short, f"trainings that stopped before their planned steps: {short}"
    if stem == "04_train_keypoints":  # seed 000's protocol: the audit of what each training read
        m = doc["metrics"]
        assert m["learned_protocol"] == "unpaired" and m["labelled_clean_reads_learned"] == 0
        assert m["labelled_clean_reads_clean"] > 0  # the audit sees clean reads where they are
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
    if stem == "02_synthetic_pairs":
        from kpwork import datasets

        for robot in values["robots"]:
            path = Path(values["out_root"]) / robot
            man = datasets.load_manifest(path)
            for split in datasets.SPLITS:
                if split == "test_plain":  # the test configurations again, without clutter
                    n = values[f"{robot}_n_test"] if values["clutter"] else 0
                else:
                    n = values.get(f"{robot}_n_{split}", 0)
                assert len(man["images"].get(split, [])) == n
            assert datasets.verify(path) == []


@pytest.mark.notebook
@pytest.mark.parametrize("stem", NOTEBOOKS)
def test_smoke_run_reproduces_the_reference(stem, smoke_run):
    """A change that moves a smoke figure fails here unless its commit updates the reference."""
    from kpwork import verify

    _, doc = smoke_run(stem)
    ref_file = ROOT / "reference" / "smoke" / f"{stem}.json"
    ref = verify.read_reference_file(ref_file) if ref_file.exists() else None  # None: all fail
    rows = verify.compare_stage(stem, doc, ref)
    if not all(r.ok for r in rows):
        metrics_dir = Path(os.environ["KPWORK_REPORTS"]) / "metrics"
        pytest.fail(
            f"{stem}: the smoke run differs from {ref_file.relative_to(ROOT)}:\n"
            f"{verify.format_table(rows, failures_only=True)}\n"
            "If the change is meant, update the reference in the same commit, saying why:\n"
            f"  python -m kpwork.verify --profile smoke --metrics {metrics_dir} "
            "--update --why '...'\n"
            "(the metrics of this run, whose 05 and 07 read no detector, unlike `make smoke`)",
            pytrace=False,
        )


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
