import cv2
import numpy as np
import pytest

from kpwork import geometry as geo
from kpwork import markers as mk
from kpwork.camera import Camera
from kpwork.robots import marker_corners_local


def _marker_pose(rng):
    R = geo.exp_so3(rng.normal(size=3) * 0.5) @ np.diag([1.0, -1.0, -1.0])  # facing the camera
    t = [rng.uniform(-0.2, 0.2), rng.uniform(-0.15, 0.15), rng.uniform(0.5, 1.2)]
    return geo.make_transform(R, t)


def test_diagonal_intersection_is_the_projected_centre_under_perspective(rng):
    cam = Camera(K=np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), width=640, height=480)
    for _ in range(20):
        T = _marker_pose(rng)
        corners = cam.project_cam(geo.transform_points(T, marker_corners_local(0.08)))
        centre = cam.project_cam(T[None, :3, 3])[0]
        np.testing.assert_allclose(mk.diagonal_intersection(corners), centre, atol=1e-9)
        # while the mean of the corners is not, in general
    assert np.linalg.norm(corners.mean(0) - centre) > 1e-4


def test_centre_with_camera_undoes_the_lens(rng, camera):
    for _ in range(20):
        T = _marker_pose(rng)
        P = geo.transform_points(T, marker_corners_local(0.08))
        corners = camera.project_cam(P)
        centre = camera.project_cam(T[None, :3, 3])[0]
        np.testing.assert_allclose(mk.centre(corners, camera), centre, atol=1e-6)


def test_parallel_diagonals_raise():
    with pytest.raises(mk.MarkerError, match="parallel"):
        mk.diagonal_intersection(np.array([[0, 0], [1, 1], [2, 2], [3, 3]], float))


def test_mask_area_scales_with_the_square_of_the_scale():
    c = np.array([[100, 100], [160, 105], [155, 165], [98, 158]], float)
    a1 = (mk.mask((300, 300), [c], 1.0) > 0).sum()
    a2 = (mk.mask((300, 300), [c], 1.5) > 0).sum()
    assert abs(a2 / a1 - 2.25) < 0.05
    assert mk.mask((300, 300), [], 1.5).sum() == 0
    with pytest.raises(mk.MarkerError):
        mk.mask((10, 10), [c], 0.0)


def test_texture_has_a_quiet_zone_and_is_detected():
    tex = mk.texture(7, border_cells=1, cell_px=10)
    assert tex.shape == (80, 80, 3) and tex.dtype == np.uint8
    assert (tex[:10] == 255).all() and (tex[:, -10:] == 255).all()
    img = np.full((200, 200, 3), 128, np.uint8)
    img[60:140, 60:140] = tex
    found = mk.detect(img)
    assert list(found) == [7]
    # the black square spans pixels 70..129: its corners lie on those pixels' outer edges
    np.testing.assert_allclose(mk.diagonal_intersection(found[7]), [99.5, 99.5], atol=0.3)
    with pytest.raises(mk.MarkerError, match="not in DICT_4X4_50"):
        mk.texture(50)


def test_detect_rejects_bad_images_and_finds_nothing_on_blank():
    with pytest.raises(mk.MarkerError, match="uint8"):
        mk.detect(np.zeros((10, 10), np.uint8))
    assert mk.detect(np.full((50, 50, 3), 200, np.uint8)) == {}
    with pytest.raises(mk.MarkerError, match="unknown ArUco dictionary"):
        mk.dictionary("DICT_9X9_1")
    with pytest.raises(mk.MarkerError, match="refinement"):
        mk.detector("DICT_4X4_50", "BEST")


def test_quad_side_includes_the_quiet_zone():
    assert mk.quad_side(0.06, border_cells=1) == pytest.approx(0.08)
    assert cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50).markerSize == 4
