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
    # keep_two: the point keeps its two views, the others are unchanged
    rob2, used2 = tri.triangulate_robust(cams, uv, s, min_score=0.1, keep_two=True)
    np.testing.assert_allclose(rob2[2], X[2], atol=1e-9)
    assert used2.all()
    np.testing.assert_allclose(rob2[:2], rob[:2], atol=1e-12)


def test_keep_two_keeps_the_best_scored_views(rng):
    cams, X = _rig(4), _points(rng, 4)
    uv = np.stack([c.project(X) for c in cams])
    uv[0, 0] += 30.0  # the worst-scored view of point 0 is off
    s = np.array([[0.1] * 4, [0.3] * 4, [0.4] * 4, [0.9] * 4])
    uv[1, 1] = np.nan  # point 1: seen by three cameras
    _, used = tri.triangulate_robust(cams, uv, s, min_score=0.95, keep_two=True)
    np.testing.assert_array_equal(used[:, 0], [False, False, True, True])
    np.testing.assert_array_equal(used[:, 1], [False, False, True, True])
    X2, used = tri.triangulate_robust(cams, uv, s, min_score=0.35, keep_two=True)
    np.testing.assert_array_equal(used[:, 0], [False, False, True, True])  # 0.4 and 0.9 pass
    np.testing.assert_allclose(X2, X, atol=1e-9)


def test_mpjpe_mm():
    X = np.zeros((2, 3))
    T = np.array([[0.003, 0.004, 0.0], [0.0, 0.0, 0.001]])
    assert tri.mpjpe_mm(X, T) == pytest.approx(3.0)
    assert tri.mpjpe_mm(X, T, [True, False]) == pytest.approx(5.0)
    assert np.isnan(tri.mpjpe_mm(np.full((2, 3), np.nan), T))


def test_refine_points_agrees_with_scipy_least_squares(rng):
    """From a perturbed start, the batched Gauss-Newton lands where scipy does on the same
    residuals (least_squares weighted; BFGS on the Cauchy objective), and exactly on the
    truth without noise."""
    from scipy.optimize import least_squares, minimize

    cams, X = _rig(), _points(rng, 6)
    uv0 = np.stack([c.project(X) for c in cams])
    w = rng.uniform(0.3, 1.0, (4, 6))
    start = X + rng.normal(0, 0.05, X.shape)
    np.testing.assert_allclose(tri.refine_points(cams, start, uv0, w), X, atol=1e-8)
    uv = uv0 + rng.normal(0, 1.0, uv0.shape)
    uv[2, 3] += 25.0  # one gross outlier
    xn = np.stack([c.normalize(uv[i]) for i, c in enumerate(cams)])
    for cauchy in (None, 3.0):
        ours = tri.refine_points(cams, start, uv, w, cauchy_px=cauchy, iters=50)
        for n in range(len(X)):

            def res(p, n=n):
                out = []
                for i, c in enumerate(cams):
                    Pc = geo.transform_points(c.T_cam_world, p[None])[0]
                    out.append(np.sqrt(w[i, n]) * c.fx * (Pc[:2] / Pc[2] - xn[i, n]))
                return np.concatenate(out)

            if cauchy is None:
                ref = least_squares(res, start[n], xtol=1e-12, ftol=1e-12).x
            else:  # sum_i w_i c^2 / 2 log(1 + |r_i|^2 / c^2): the IRLS weights' objective

                def cost(p, n=n, c=cauchy):
                    r = res(p).reshape(-1, 2) / np.sqrt(w[:, n])[:, None]
                    return (w[:, n] * c**2 / 2 * np.log1p((r**2).sum(1) / c**2)).sum()

                ref = minimize(cost, start[n], method="BFGS", options={"gtol": 1e-10}).x
            np.testing.assert_allclose(ours[n], ref, atol=2e-5)
    # the Cauchy loss keeps the outlier's point nearer the truth than the plain one
    plain = tri.refine_points(cams, start, uv, w)
    robust = tri.refine_points(cams, start, uv, w, cauchy_px=3.0, iters=50)
    assert np.linalg.norm(robust[3] - X[3]) < 0.5 * np.linalg.norm(plain[3] - X[3])
    # NaN starts and points seen once stay NaN
    s2 = start.copy()
    s2[0] = np.nan
    uv1 = uv.copy()
    uv1[1:, 1] = np.nan
    out = tri.refine_points(cams, s2, uv1, w)
    assert np.isnan(out[:2]).all() and np.isfinite(out[2:]).all()


def test_peaks_that_agree_in_3d_beat_a_stronger_wrong_peak(rng):
    cams, X = _rig(), _points(rng, 6)
    uv = np.stack([c.project(X) for c in cams])  # (C, N, 2)
    # three peaks per view: the truth, a decoy and an empty slot
    peaks = np.full((4, 6, 3, 2), np.nan)
    score = np.zeros((4, 6, 3))
    peaks[:, :, 1], score[:, :, 1] = uv, 0.6
    peaks[:, :, 0] = uv + rng.uniform(15, 30, (4, 6, 2)) * rng.choice([-1, 1], (4, 6, 2))
    score[:, :, 0] = 0.9  # the decoy is each view's strongest peak
    Xp, used, w = tri.triangulate_peaks(cams, peaks, score, max_reproj_px=1.0)
    np.testing.assert_allclose(Xp, X, atol=1e-9)
    np.testing.assert_allclose(used, uv, atol=1e-12)
    assert np.allclose(w, 0.6)
    # two views: the epipolar constraint alone rejects a stronger peak off the epipolar
    # line (in view 0, 20 px across the line that view 1's ray through the truth draws)
    C1 = geo.inverse(cams[1].T_cam_world)[:3, 3]
    along = cams[0].project(X + 0.3 * (X - C1)) - uv[0]
    across = np.stack([-along[:, 1], along[:, 0]], 1) / np.linalg.norm(along, axis=1)[:, None]
    p2, s2 = peaks[:2].copy(), score[:2].copy()
    p2[0, :, 0], p2[1, :, 0], s2[1, :, 0] = uv[0] + 20 * across, np.nan, 0.0
    X2, used2, _ = tri.triangulate_peaks(cams[:2], p2, s2, max_reproj_px=1.0)
    np.testing.assert_allclose(X2, X, atol=1e-9)
    # where the strongest peaks agree they are kept: the score-weighted DLT of them
    good = np.stack([uv, uv + 5.0], 2)
    Xg, used_g, wg = tri.triangulate_peaks(cams, good, np.full((4, 6, 2), 0.5), 1.0)
    np.testing.assert_allclose(Xg, X, atol=1e-9)
    # peaks below min_score are unused; no agreeing pair gives NaN
    Xn, _, wn = tri.triangulate_peaks(cams, peaks, score, 1.0, min_score=0.95)
    assert np.isnan(Xn).all() and (wn == 0).all()
    with pytest.raises(ValueError, match="cameras"):
        tri.triangulate_peaks(cams[:3], peaks, score)
