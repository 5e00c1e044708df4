"""kpwork.stages.camera_calibration: notebook 01's sections, studies and metrics."""

import numpy as np
import pandas as pd
import pytest

from kpwork import calibration as cal
from kpwork import geometry as geo
from kpwork import params
from kpwork.stages import camera_calibration as st

STEM = "01_camera_calibration"


def _params(**changes) -> params.Params:
    values = dict(params.load(STEM, profile="smoke")._values)
    values.update(changes)
    return params.Params(STEM, values, "test")


@pytest.fixture(scope="module")
def P():
    return _params()


def test_the_true_camera_is_the_params_camera(P):
    cam = st.true_camera(P)
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (P.fx_px, P.fy_px, P.cx_px, P.cy_px)
    assert list(cam.dist) == [P.k1, P.k2, P.p1, P.p2, P.k3]
    assert (cam.width, cam.height) == (P.image_width_px, P.image_height_px)
    np.testing.assert_array_equal(cam.T_cam_world, np.eye(4))


@pytest.mark.parametrize(
    "changes, pattern",
    [
        (
            {"view_distance_min_m": 0.6},
            "view_distance_min_m = 0.6 must be below view_distance_max_m",
        ),
        ({"triang_depth_max_m": 0.4}, "triang_depth_min_m = 0.5 must be below triang_depth_max_m"),
        ({"ext_marker_m": 0.05}, "ext_marker_m = 0.05 must be smaller than ext_square_m = 0.05"),
        ({"min_views": 11}, "min_views = 11 exceeds n_views = 10"),
    ],
)
def test_cross_key_checks_name_both_keys(changes, pattern):
    st.check_stage_params(_params())  # the smoke profile passes
    with pytest.raises(params.ParamsError, match=pattern):
        st.check_stage_params(_params(**changes))


def test_a_board_calibration_recovers_the_true_camera_and_repeats_with_the_seed(P):
    true = st.true_camera(P)
    charuco, _ = st.boards(P)
    a = st.calibrate_board(charuco, true, P, np.random.default_rng(0))
    assert len(a.views) == P.n_views and len(a.det) >= P.min_views
    m = st.mono_metrics(a.result, true)
    assert m["fx_rel_err"] < 2e-3 and m["rms_reproj_px"] < 0.3
    assert m["n_views_used"] + m["n_views_skipped"] <= P.n_views
    b = st.calibrate_board(charuco, true, P, np.random.default_rng(0))
    np.testing.assert_array_equal(a.result.camera.K, b.result.camera.K)
    assert "ChArUco: board found in" in a.summary("ChArUco")
    # the draws the notebook's section made inline (poses, then renders) in that order
    rng = np.random.default_rng(0)
    poses = cal.sample_board_poses(
        charuco, true, P.n_views, rng, st.view_distances(P), P.max_tilt_deg
    )
    views = cal.render_board_views(charuco, [true], poses, P.supersample, P.image_noise_std, rng)[0]
    np.testing.assert_array_equal(views[0].rgb, a.views[0].rgb)


def test_mono_metrics_of_the_truth_are_zero(P):
    true = st.true_camera(P)
    res = cal.MonoResult(true, 0.05, np.zeros(3), [np.eye(4)] * 3, ["a", "b", "c"], ["d"])
    m = st.mono_metrics(res, true, suffix="_x")
    assert m["fx_rel_err_x"] == m["cy_rel_err_x"] == 0.0
    assert m["lens_max_disp_px_x"] < 1e-9 and m["rms_reproj_px_x"] == 0.05
    assert (m["n_views_used_x"], m["n_views_skipped_x"]) == (3, 1)


def test_stereo_errors_separate_baseline_translation_and_rotation():
    T_true = geo.make_transform(np.eye(3), [0.12, 0.0, 0.0])
    R = geo.exp_so3(np.radians([0.0, 0.0, 0.1]))
    T_est = geo.make_transform(R, [0.121, 0.0, 0.0])  # 1 mm longer, 0.1 deg turned
    e = st.stereo_errors(T_est, T_true)
    assert e["stereo_baseline_err_mm"] == pytest.approx(1.0)
    assert e["stereo_trans_err_mm"] == pytest.approx(1.0)
    assert e["stereo_rot_err_deg"] == pytest.approx(0.1)
    side = geo.make_transform(np.eye(3), [0.12, 0.001, 0.0])  # 1 mm sideways: the same length
    assert st.stereo_errors(side, T_true)["stereo_baseline_err_mm"] < 1e-2


def test_a_turn_about_the_camera_centre_moves_the_extrinsic_translation_not_the_centre():
    T_cam_base = geo.inverse(geo.look_at([0.0, -1.3, 0.5], [0.0, 0.0, 0.45]))
    T_est = geo.make_transform(geo.exp_so3(np.radians([0.5, 0.0, 0.0])), np.zeros(3)) @ T_cam_base
    e = st.extrinsic_errors(T_est, T_cam_base)
    assert e["extrinsic_rot_err_deg"] == pytest.approx(0.5)
    assert e["extrinsic_trans_err_mm"] > 5.0  # the translation rotates with the camera
    assert e["extrinsic_cam_centre_err_mm"] < 1e-9


def test_triangulation_exact_without_noise_and_libraries_agree(camera, rng):
    cam1 = cal.stereo_rig(camera, 0.12, 4.0, 1.0)
    df = st.triangulation_study(camera, cam1, camera, cam1, 100, (0.5, 1.5), [0.0, 1.0], rng)
    assert df.mean_mm_cv2[0] < 1e-6 and df.mean_mm_colmap[0] < 1e-6
    assert np.isclose(df.mean_mm_cv2[1], df.mean_mm_colmap[1], rtol=0.05)
    assert df.failed_cv2.sum() == 0 and df.failed_colmap.sum() == 0


def test_triangulation_metrics_read_the_level_nearest_1px_and_the_largest():
    df = pd.DataFrame(
        {
            "noise_px": [0.0, 0.5, 1.2, 3.0],
            "mean_mm_cv2": [0.0, 1.0, 2.0, 5.0],
            "mean_mm_colmap": [0.0, 1.1, 2.1, 5.1],
        }
    )
    assert st.triangulation_metrics(df) == {
        "triang_err_mm_cv2_at_1p2px": 2.0,
        "triang_err_mm_cv2_at_3px": 5.0,
        "triang_err_mm_colmap_at_1p2px": 2.1,
        "triang_err_mm_colmap_at_3px": 5.1,
    }


def test_the_views_study_subsamples_and_error_falls_with_views(camera, rng):
    board = cal.CharucoBoard()
    obj = board.object_points()
    poses = cal.sample_board_poses(board, camera, 12, rng, distance_m=(0.3, 0.5))
    det = cal.Detections()
    for k, T in enumerate(poses):
        uv = camera.project_cam(geo.transform_points(T, obj))
        det.names.append(f"view{k:03d}")
        det.uv.append(uv + rng.normal(0, 0.5, uv.shape))
        det.ids.append(np.arange(len(obj)))
    df = st.views_study(board, det, camera, [4, 12, 20], 3, rng)
    assert list(df.n_views) == [4, 4, 4, 12]  # all views: one repeat; more than there are: none
    assert df[df.n_views == 12].fx_rel_err.iloc[0] < df[df.n_views == 4].fx_rel_err.max()
    noise = st.noise_study(board, det, camera, [0.0, 2.0], 2, rng)
    assert list(noise.noise_px) == [0.0, 2.0, 2.0]
    assert noise.rms_px[noise.noise_px == 2.0].min() > noise.rms_px[0]


def test_stage_metrics_keep_the_photo_study_headline_keys_only(P):
    true = st.true_camera(P)
    res = cal.MonoResult(true, 0.1, np.zeros(1), [np.eye(4)], ["a"], [])
    stereo = st.Stereo(
        true, res, cal.StereoResult(np.eye(4), 0.1, 1), {"stereo_trans_err_mm": 0.5}, true, true
    )
    ext = st.Extrinsics(true, np.eye(4), 0.2, {"extrinsic_trans_err_mm": 0.3}, 2, 2)
    df = pd.DataFrame(
        {"noise_px": [0.0, 1.0], "mean_mm_cv2": [0.0, 1.0], "mean_mm_colmap": [0.0, 1.0]}
    )
    photo = {
        "photo_fx_rel_err": 1e-4,
        "photo_fx_rel_err_sb": 2e-3,
        "photo_detect_rate": 1.0,
        "photo_rms_px": 0.2,
        "fx_rel_diff_vs_opencv": 0.0,
        "photo_fy_rel_err": 1e-4,
    }
    m = st.stage_metrics(res, res, true, stereo, df, ext, photo)
    assert m["extrinsic_rms_px"] == 0.2 and m["stereo_trans_err_mm"] == 0.5
    assert "rms_reproj_px" in m and "rms_reproj_px_checkerboard" in m
    assert {
        "photo_fx_rel_err",
        "photo_fx_rel_err_sb",
        "photo_detect_rate",
        "fx_rel_diff_vs_opencv",
    } <= set(m)
    assert "photo_rms_px" not in m and "photo_fy_rel_err" not in m


def test_no_user_photos_without_images_dir(P):
    assert st.calibrate_user_photos(P) is None
