import cv2
import numpy as np
import pybullet as pb
import pytest

from conftest import random_transform
from kpwork import geometry as geo
from kpwork.camera import Camera
from kpwork.render import Scene


def _points_in_view(camera, rng, n=200, depth=(0.3, 3.0)):
    uv = rng.uniform([0, 0], [camera.width - 1, camera.height - 1], size=(n, 2))
    return camera.unproject(uv, rng.uniform(*depth, size=n))


def test_project_agrees_with_opencv(camera, rng):
    for _ in range(5):
        cam = camera.copy(T_cam_world=random_transform(rng, 0.5))
        P = _points_in_view(cam, rng)
        rvec, tvec = geo.transform_to_rvec_tvec(cam.T_cam_world)
        ref, _ = cv2.projectPoints(P, rvec, tvec, cam.K, cam.dist)
        assert np.allclose(cam.project(P), ref.reshape(-1, 2), atol=1e-6)


def test_undistort_agrees_with_opencv_and_round_trips(camera, rng):
    uv = rng.uniform([0, 0], [639, 479], size=(300, 2))
    ideal = camera.undistort(uv)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    ref = cv2.undistortPoints(
        uv.reshape(-1, 1, 2), camera.K, camera.dist, P=camera.K, criteria=crit
    )
    assert np.allclose(ideal, ref.reshape(-1, 2), atol=1e-4)
    assert np.allclose(camera.distort(ideal), uv, atol=1e-8)


def test_unproject_project_round_trip(camera, rng):
    cam = camera.copy(T_cam_world=random_transform(rng))
    uv = rng.uniform([0, 0], [639, 479], size=(100, 2))
    depth = rng.uniform(0.2, 5.0, size=100)
    P = cam.unproject(uv, depth)
    assert np.allclose(cam.project(P), uv, atol=1e-7)
    assert np.allclose(geo.transform_points(cam.T_cam_world, P)[:, 2], depth)


def test_points_behind_camera_are_nan(camera):
    assert np.isnan(camera.project(np.array([[0.0, 0.0, -1.0]]))).all()


def test_json_round_trip(camera, rng, tmp_path):
    cam = camera.copy(T_cam_world=random_transform(rng), name="x")
    cam.save(tmp_path / "c.json")
    back = Camera.load(tmp_path / "c.json")
    assert np.allclose(back.K, cam.K) and np.allclose(back.dist, cam.dist)
    assert np.allclose(back.T_cam_world, cam.T_cam_world) and back.name == "x"
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="bad.json"):
        Camera.load(tmp_path / "bad.json")


def test_pybullet_matrices_round_trip(camera, rng):
    cam = camera.copy(dist=np.zeros(5), T_cam_world=random_transform(rng))
    back = Camera.from_pybullet(
        cam.pybullet_view_matrix(), cam.pybullet_projection_matrix(), cam.width, cam.height
    )
    assert np.allclose(back.K, cam.K, atol=1e-9)
    assert np.allclose(back.T_cam_world, cam.T_cam_world, atol=1e-9)


def test_from_pybullet_fov_matrix_projects_like_opengl():
    view = pb.computeViewMatrix([0.5, -1.0, 0.6], [0, 0, 0.4], [0, 0, 1])
    proj = pb.computeProjectionMatrixFOV(60, 640 / 480, 0.01, 10)
    cam = Camera.from_pybullet(view, proj, 640, 480)
    assert np.isclose(cam.fy, 240 / np.tan(np.radians(30)))
    assert np.isclose(cam.fx, cam.fy)


def test_scaled_camera_is_pixel_centre_exact(camera, rng):
    cam = camera.copy(dist=np.zeros(5))
    P = _points_in_view(cam, rng, 20)
    uv1, uv3 = cam.project(P), cam.scaled(3).project(P)
    assert np.allclose(uv3, 3 * (uv1 + 0.5) - 0.5)


@pytest.mark.parametrize("distorted", [False, True])
@pytest.mark.parametrize("size", [(640, 480), (321, 239)])
def test_rendered_sphere_lands_where_project_says(camera, rng, distorted, size):
    """Centroid of a small sphere's segmentation mask within 0.5 px of Camera.project.

    Rendered with supersample=3: with distortion the mask is resampled (nearest) from the
    pinhole render, and a finer raster keeps that second quantisation small.
    """
    W, H = size
    cam = camera.copy(width=W, height=H, K=camera.K * [[W / 640], [H / 480], [1]])
    if not distorted:
        cam = cam.copy(dist=np.zeros(5))
    cam = cam.copy(T_cam_world=geo.inverse(geo.look_at([0.1, -0.9, 0.4], [0, 0, 0.35])))
    errs = []
    with Scene() as scene:
        body = scene.add_sphere(0.012, np.eye(4))
        for _ in range(15):
            uv = rng.uniform([0.1 * W, 0.1 * H], [0.9 * W, 0.9 * H])
            P = cam.unproject(uv[None], np.array([rng.uniform(0.6, 1.2)]))[0]
            scene.set_pose(body, geo.make_transform(np.eye(3), P))
            seg = scene.render(cam, supersample=3).seg
            ys, xs = np.nonzero(seg == body)
            errs.append(np.hypot(xs.mean() - uv[0], ys.mean() - uv[1]))
    assert max(errs) < 0.5, errs
    assert np.mean(errs) < 0.2, errs


def test_render_rejects_even_supersample_and_is_deterministic(camera):
    cam = camera.copy(T_cam_world=geo.inverse(geo.look_at([0, -0.8, 0.3], [0, 0, 0.3])))
    with Scene() as scene:
        scene.add_box([0.05, 0.05, 0.05], geo.make_transform(np.eye(3), [0, 0, 0.3]))
        with pytest.raises(ValueError, match="odd integer"):
            scene.render(cam, supersample=2)
        a, b = scene.render(cam, supersample=3), scene.render(cam, supersample=3)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.seg, b.seg)
    assert (a.seg >= 0).any() and np.isclose(a.depth[a.seg >= 0].min(), 0.75, atol=0.01)


# ---------------------------------------------------------------- the rational model
RATIONAL = [-0.2, 0.05, 0.0008, -0.0005, 0.01, 0.1, 0.02, 0.003]


def test_rational_model_projects_and_undistorts_as_opencv_does(camera, rng):
    cam = camera.copy(dist=RATIONAL, T_cam_world=random_transform(rng, 0.5))
    assert cam.dist.size == 8 and cam.distortion_model == "rational_polynomial"
    assert camera.distortion_model == "plumb_bob"
    P = _points_in_view(cam, rng)
    rvec, tvec = geo.transform_to_rvec_tvec(cam.T_cam_world)
    ref, _ = cv2.projectPoints(P, rvec, tvec, cam.K, cam.dist)
    np.testing.assert_allclose(cam.project(P), ref.reshape(-1, 2), atol=1e-6)
    uv = rng.uniform([0, 0], [639, 479], size=(200, 2))
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    ref = cv2.undistortPoints(uv.reshape(-1, 1, 2), cam.K, cam.dist, P=cam.K, criteria=crit)
    np.testing.assert_allclose(cam.undistort(uv), ref.reshape(-1, 2), atol=1e-4)
    np.testing.assert_allclose(cam.distort(cam.undistort(uv)), uv, atol=1e-8)


def test_rational_distortion_jacobian_matches_finite_differences(rng):
    from kpwork.camera import _distort_jacobian, _distort_normalized

    xn = rng.uniform(-0.6, 0.6, (50, 2))
    d = np.array(RATIONAL)
    J = _distort_jacobian(xn, d)
    h = 1e-7
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd = (_distort_normalized(xn + e, d) - _distort_normalized(xn - e, d)) / (2 * h)
        np.testing.assert_allclose(J[..., :, i], fd, atol=1e-7)


def test_five_and_eight_terms_keep_their_size_and_too_many_are_refused(camera):
    assert Camera(K=camera.K, dist=[0.1, 0.01]).dist.tolist() == [0.1, 0.01, 0, 0, 0]
    assert Camera(K=camera.K, dist=[0.1] * 6).dist.size == 8
    with pytest.raises(ValueError, match="at most 8"):
        Camera(K=camera.K, dist=[0.0] * 9)
