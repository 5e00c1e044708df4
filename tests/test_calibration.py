import numpy as np
import pytest

from kpwork import calibration as cal
from kpwork import geometry as geo
from kpwork.camera import Camera


def _synthetic_detections(board, camera, poses, rng, noise_px=0.0):
    obj = board.object_points()
    det = cal.Detections()
    for k, T in enumerate(poses):
        uv = camera.project_cam(geo.transform_points(T, obj))
        det.names.append(f"{camera.name}_view{k:03d}")
        det.uv.append(uv + rng.normal(0, noise_px, uv.shape) if noise_px else uv)
        det.ids.append(np.arange(len(obj)))
    return det


@pytest.fixture
def board():
    return cal.CharucoBoard()


def test_mono_recovers_synthetic_truth(board, camera, rng):
    cam = camera.copy(dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0])
    poses = cal.sample_board_poses(board, cam, 15, rng)
    res = cal.calibrate_mono(board, _synthetic_detections(board, cam, poses, rng), (640, 480))
    assert res.rms_px < 1e-3
    e = cal.intrinsics_errors(res.camera, cam)
    assert max(e["fx_rel_err"], e["fy_rel_err"], e["cx_rel_err"], e["cy_rel_err"]) < 1e-6
    assert np.allclose(res.camera.dist, cam.dist, atol=1e-6)
    for T_est, T in zip(res.T_cam_boards, poses, strict=True):
        assert np.allclose(T_est, T, atol=1e-6)
    noisy = cal.calibrate_mono(
        board, _synthetic_detections(board, cam, poses, rng, 0.2), (640, 480)
    )
    assert cal.intrinsics_errors(noisy.camera, cam)["fx_rel_err"] < 0.003


def test_too_few_views_is_an_error_naming_counts(board, camera, rng):
    poses = cal.sample_board_poses(board, camera, 2, rng)
    det = _synthetic_detections(board, camera, poses, rng)
    det.skipped.append("cam0_view009")
    msg = r"found in 2 view\(s\).*cam0_view009.*at least 5"
    with pytest.raises(cal.CalibrationError, match=msg):
        cal.calibrate_mono(board, det, (640, 480), min_views=5)


def test_rendered_board_detection_accuracy_and_skipped_view(board, camera, rng):
    """Rendered, distorted ChArUco views: corners within 0.3 px mean of the true projection;
    a view without the board is listed by name and skipped."""
    poses = cal.sample_board_poses(board, camera, 3, rng)
    views = cal.render_board_views(board, [camera], poses, supersample=3, noise_std=2.0, rng=rng)[0]
    views.append(cal.BoardView("cam0_blank", np.full_like(views[0].rgb, 128), np.eye(4)))
    det = cal.detect_views(board, views)
    assert det.skipped == ["cam0_blank"] and len(det) == 3
    obj = board.object_points()
    errs = np.concatenate(
        [
            np.linalg.norm(
                uv - camera.project_cam(geo.transform_points(v.T_cam_board, obj[ids])), axis=1
            )
            for v, uv, ids in zip(views, det.uv, det.ids, strict=False)
        ]
    )
    assert errs.mean() < 0.3 and np.percentile(errs, 95) < 0.6, (errs.mean(), errs.max())


def test_checkerboard_texture_and_object_points_agree():
    b = cal.Checkerboard(cols=4, rows=3, square_m=0.01, margin_squares=1, px_per_square=10)
    tex = b.texture()
    assert tex.shape == (60, 70, 3)  # (rows+1+2)*10 x (cols+1+2)*10
    P = b.object_points()
    assert P.shape == (12, 3)
    # first inner corner: two squares in from the texture's corner (margin + one square)
    assert np.allclose(P[0], [0.02, 0.02, 0.0]) and np.allclose(P[1] - P[0], [0.01, 0, 0])
    # the square up-left of the first inner corner is black, the one to its right white
    assert tex[15, 15, 0] == 0 and tex[15, 25, 0] == 255


def test_stereo_recovers_synthetic_truth(board, camera, rng):
    cam0 = camera.copy(name="cam0")
    cam1 = cal.stereo_rig(cam0, 0.12, 4.0, 1.01)
    poses = cal.sample_board_poses(board, [cam0, cam1], 8, rng, distance_m=(0.35, 0.6))
    det0 = _synthetic_detections(board, cam0, poses, rng)
    T_cam1_cam0 = cam1.T_cam_world @ cam0.T_world_cam
    det1 = _synthetic_detections(
        board, cam1.copy(T_cam_world=np.eye(4)), [T_cam1_cam0 @ T for T in poses], rng
    )
    st = cal.calibrate_stereo(board, det0, det1, cam0, cam1)
    t_err_m, r_err_deg = cal.pose_errors(st.T_cam1_cam0, T_cam1_cam0)
    assert t_err_m < 1e-6 and r_err_deg < 1e-4
    assert np.isclose(np.linalg.norm(T_cam1_cam0[:3, 3]), 0.12)


def test_camera_to_base_recovers_synthetic_truth(camera, rng):
    board = cal.CharucoBoard(8, 6, 0.05, 0.03)
    T_base_cam = geo.look_at([0.0, -1.3, 0.5], [0, 0, 0.45])
    cam = camera.copy(T_cam_world=geo.inverse(T_base_cam))
    poses = cal.sample_board_poses(board, cam, 3, rng, distance_m=(0.7, 1.3))
    det = _synthetic_detections(board, cam.copy(T_cam_world=np.eye(4)), poses, rng)
    T_base_boards = {n: T_base_cam @ T for n, T in zip(det.names, poses, strict=True)}
    T, rms = cal.camera_to_base(board, det, T_base_boards, cam)
    t_err_m, r_err_deg = cal.pose_errors(T, cam.T_cam_world)
    assert rms < 1e-6 and t_err_m < 1e-7 and r_err_deg < 1e-5


def test_max_distortion_displacement(camera):
    assert cal.max_distortion_displacement_px(camera, camera) < 1e-6
    other = camera.copy(dist=camera.dist + [0.001, 0, 0, 0, 0])
    assert cal.max_distortion_displacement_px(other, camera) > 0.05


def test_make_board_rejects_unknown_kind():
    with pytest.raises(ValueError, match="unknown board kind 'circles'"):
        cal.make_board("circles")


def test_sample_board_poses_gives_up_with_a_clear_error(rng):
    cam = Camera(K=[[100, 0, 32], [0, 100, 24], [0, 0, 1]], width=64, height=48)
    with pytest.raises(cal.CalibrationError, match="could place only 0 of 3"):
        cal.sample_board_poses(
            cal.CharucoBoard(), cam, 3, rng, distance_m=(0.05, 0.06), max_tries=200
        )
