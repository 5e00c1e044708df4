import numpy as np
import pytest

from kpwork import geometry as geo
from kpwork import pose
from kpwork import triangulation as tri
from kpwork.camera import Camera


def _rig(n=4, dist=(-0.1, 0.02, 0.0, 0.0, 0.0)):
    K = np.array([[250.0, 0, 159.5], [0, 251.0, 119.5], [0, 0, 1]])
    cams = []
    for i in range(n):
        a = 2 * np.pi * i / n + 0.3
        eye = np.array([3 * np.cos(a), 3 * np.sin(a), 2.0])
        cams.append(
            Camera(
                K=K,
                dist=list(dist),
                width=320,
                height=240,
                name=f"c{i}",
                T_cam_world=geo.inverse(geo.look_at(eye, [0, 0, 0.8])),
            )
        )
    return cams


def _points(rng, n=17):
    return rng.uniform([-0.4, -0.4, 0.1], [0.4, 0.4, 1.6], (n, 3))


def test_dlt_recovers_exact_points_through_distortion(rng):
    cams, X = _rig(), _points(rng)
    uv = np.stack([c.project(X) for c in cams])
    np.testing.assert_allclose(tri.triangulate_dlt(cams, uv), X, atol=1e-9)
    assert tri.reprojection_errors(cams, X, uv).max() < 1e-9


def test_dlt_agrees_with_opencv_on_two_views(rng):
    cams, X = _rig(2), _points(rng)
    uv = np.stack([c.project(X) for c in cams]) + rng.normal(0, 1.0, (2, len(X), 2))
    ours = tri.triangulate_dlt(cams, uv)
    ref = pose.triangulate_cv2(cams[0], cams[1], uv[0], uv[1])
    np.testing.assert_allclose(ours, ref, atol=1e-6)


def test_missing_views_and_weights(rng):
    cams, X = _rig(), _points(rng, 5)
    uv = np.stack([c.project(X) for c in cams])
    uv[0, 0] = np.nan  # point 0 seen by three cameras
    uv[1:, 1] = np.nan  # point 1 by one camera: not triangulable
    w = np.ones((4, 5))
    w[2, 2] = 0.0  # a zero weight drops the view too
    out = tri.triangulate_dlt(cams, uv, w)
    assert np.isnan(out[1]).all()
    np.testing.assert_allclose(out[[0, 2, 3, 4]], X[[0, 2, 3, 4]], atol=1e-9)
    with pytest.raises(ValueError, match="cameras"):
        tri.triangulate_dlt(cams[:3], uv)


def test_robust_drops_an_outlier_view_and_linear_does_not(rng):
    cams, X = _rig(), _points(rng)
    uv = np.stack([c.project(X) for c in cams]) + rng.normal(0, 0.3, (4, len(X), 2))
    uv[2, :5] += 40.0  # camera 2 misplaces five keypoints (e.g. a left-right swap)
    s = np.ones((4, len(X)))
    lin = tri.triangulate_dlt(cams, uv)
    rob, used = tri.triangulate_robust(cams, uv, s, max_reproj_px=5.0)
    assert tri.mpjpe_mm(rob[:5], X[:5]) < 10 < tri.mpjpe_mm(lin[:5], X[:5])
    assert not used[2, :5].any() and used[:, 5:].all()


def test_robust_keeps_two_views_and_ignores_low_scores(rng):
    cams, X = _rig(2), _points(rng, 3)
    uv = np.stack([c.project(X) for c in cams])
    uv[1, 0] += 30
    rob, used = tri.triangulate_robust(cams, uv, np.ones((2, 3)), max_reproj_px=1.0)
    assert used.all()  # never fewer than two views
    s = np.ones((2, 3))
    s[0, 2] = 0.05
    rob, used = tri.triangulate_robust(cams, uv, s, min_score=0.1)
    assert np.isnan(rob[2]).all() and not used[0, 2]


def test_mpjpe_mm():
    X = np.zeros((2, 3))
    T = np.array([[0.003, 0.004, 0.0], [0.0, 0.0, 0.001]])
    assert tri.mpjpe_mm(X, T) == pytest.approx(3.0)
    assert tri.mpjpe_mm(X, T, [True, False]) == pytest.approx(5.0)
    assert np.isnan(tri.mpjpe_mm(np.full((2, 3), np.nan), T))
