import numpy as np
import pytest

from kpwork import docking as dk
from kpwork import geometry as geo


def test_docking_pose_round_trip(rng):
    for _ in range(20):
        q = np.array([rng.uniform(-1, 1), rng.uniform(0.2, 2), rng.uniform(-1, 1)])
        np.testing.assert_allclose(dk.docking_pose(dk.T_world_base(*q)), q, atol=1e-12)


def test_facing_yaw_points_the_camera_at_the_board_centre():
    target = dk.Target()
    Tbc = dk.T_base_cam(target.board_top_m - target.board_h_m / 2)  # camera at centre height
    for lat, r in [(0.0, 0.5), (0.3, 0.8), (-0.45, 1.3)]:
        T_wc = dk.T_world_base(lat, r, dk.facing_yaw(lat, r)) @ Tbc
        c_cam = geo.transform_points(
            geo.inverse(T_wc), geo.transform_points(target.T_world_board(), target.centre_B)
        )
        assert abs(c_cam[0]) < 1e-9 and abs(c_cam[1]) < 1e-9 and c_cam[2] > 0


def test_board_frame_is_opencv_object_convention():
    T = dk.Target().T_world_board()
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    np.testing.assert_allclose(T[:3, 2], [0, 1, 0])  # z into the board, away from the robot
    np.testing.assert_allclose(T[:3, 1], [0, 0, -1])  # y down


def test_estimate_from_truth_gives_zero_error():
    target, Tbc = dk.Target(), dk.T_base_cam(0.45)
    T_wb = dk.T_world_base(0.2, 0.7, 0.1)
    T_cb = dk.T_cam_board_at(T_wb, target, Tbc)
    np.testing.assert_allclose(
        dk.docking_from_estimate(T_cb, target, Tbc), dk.docking_pose(T_wb), atol=1e-12
    )
    # seed 004's reading: tvec is the board origin in the camera, not the camera in the board
    assert not np.allclose(dk.read_position(T_cb, "tvec"), dk.read_position(T_cb, "camera"))


def test_rendered_boxes_match_projected_outlines():
    cam = dk.c920(935.0, 933.0, 482.0, 357.5, (0.08, -0.2, 0.001, -0.0005, 0.0))
    target, Tbc = dk.Target(), dk.T_base_cam(0.45)
    locs = dk.locations(
        [0.0, 0.05, -0.2, -0.45, 0.2, 0.45], [0.5, 1.5, 0.7, 1.3, 0.7, 1.3], [0] * 6
    )
    shots = dk.render_shots(
        target,
        cam,
        Tbc,
        locs[:3],
        1,
        0.0,
        0.0,
        np.random.default_rng(0),
        husky=False,
        progress=False,
    )
    for s in shots:
        diff = np.abs(dk.projected_boxes(cam, s.T_cam_board, target) - s.boxes)
        assert diff.max() <= 1.0, (s.location, diff)  # mask quantisation only


def test_box_corners_are_not_projected_corners_when_oblique():
    cam = dk.c920(935.0, 933.0, 482.0, 357.5)
    target, Tbc = dk.Target().coplanar(), dk.T_base_cam(0.45)
    T_cb = dk.T_cam_board_at(dk.T_world_base(-0.3, 0.6, dk.facing_yaw(-0.3, 0.6)), target, Tbc)
    _, box = dk.image_points("box", cam, T_cb, target)
    _, true = dk.image_points("true_box_corners", cam, T_cb, target)
    assert np.abs(box - true).max() > 1.0


def test_locations_need_six_values():
    with pytest.raises(ValueError, match="need 6 lateral, range and yaw values"):
        dk.locations([0.0], [0.5], [0.0])
