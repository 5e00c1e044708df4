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


def test_marker_map_gives_plane_coordinates_ids_and_nothing_beyond_its_reach():
    c = np.array([[100, 100], [160, 108], [152, 170], [96, 160]], float)  # in perspective
    M = mk.marker_map((300, 300), [(7, c)], ids=[3, 7], scale=1.5)
    assert M.shape == (300, 300, 4) and M.dtype == np.float32
    # the plane's points land where the homography of the corners puts them
    Hm = cv2.getPerspectiveTransform(
        np.float32([[-1, -1], [1, -1], [1, 1], [-1, 1]]), c.astype(np.float32)
    )
    for a, b in [(0, 0), (0.5, -0.25), (-0.9, 0.8), (1.2, 0)]:
        p = Hm @ [a, b, 1]
        x, y = np.round(p[:2] / p[2]).astype(int)  # the nearest pixel centre
        q = np.linalg.inv(Hm) @ [x, y, 1]
        np.testing.assert_allclose(M[y, x, :2], q[:2] / q[2] / 1.5, atol=1e-5)
        np.testing.assert_array_equal(M[y, x, 2:], [0, 1])  # id 7 is the second
    # it covers the mask and stops grow_px (4) beyond it
    inside = np.abs(M).sum(-1) > 0
    m = mk.mask((300, 300), [c], 1.5)
    assert inside[m > 0].all()
    np.testing.assert_array_equal(inside, cv2.dilate(m, np.ones((9, 9), np.uint8)) > 0)
    # an id it does not encode keeps the coordinates and no one-hot; no markers, no map
    M2 = mk.marker_map((300, 300), [(9, c)], ids=[3, 7])
    np.testing.assert_array_equal(M2[..., :2], M[..., :2])
    assert M2[..., 2:].sum() == 0
    assert mk.marker_map((50, 50), [], ids=[1]).sum() == 0
