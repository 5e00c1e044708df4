"""Multi-view triangulation of keypoints: linear (weighted DLT) and a robust variant.

Every function takes calibrated :class:`~kpwork.camera.Camera` s whose ``T_cam_world`` maps the
common frame (here the robot base) into each camera, and distorted pixels as the images have
them; pixels are undistorted into normalised coordinates first, so the lens and the
pixel-centre convention never enter the linear system.

OpenCV's ``triangulatePoints`` and ``kpwork.pose.triangulate_cv2`` take two views; the
N-view DLT here is the same linear system stacked over all cameras and solved for every
keypoint at once (one batched SVD), which is what a per-frame monitor needs; the tests check it
against OpenCV on two views.
"""

from __future__ import annotations

import numpy as np

from . import geometry as geo
from .camera import Camera


def _normalised(cameras: list[Camera], uv: np.ndarray) -> np.ndarray:
    """(C, N, 2) undistorted normalised coordinates of (C, N, 2) pixels (NaN stays NaN)."""
    out = np.full(uv.shape, np.nan)
    for c, cam in enumerate(cameras):
        ok = np.isfinite(uv[c]).all(1)
        if ok.any():
            out[c, ok] = cam.normalize(uv[c, ok])
    return out


def triangulate_dlt(
    cameras: list[Camera], uv: np.ndarray, weights: np.ndarray | None = None
) -> np.ndarray:
    """Linear triangulation of N points seen by C cameras.

    Parameters
    ----------
    cameras : C calibrated cameras (``T_cam_world``: world into camera).
    uv : (C, N, 2) pixels, NaN where a camera has no observation.
    weights : (C, N) >= 0 row weights (detector scores), 0 or NaN drops the observation.

    Returns
    -------
    (N, 3) points in the world frame; NaN where fewer than two cameras observe a point.
    """
    uv = np.asarray(uv, float)
    C, N = uv.shape[:2]
    if len(cameras) != C:
        raise ValueError(f"{len(cameras)} cameras but observations for {C}")
    w = np.ones((C, N)) if weights is None else np.nan_to_num(np.asarray(weights, float))
    xn = _normalised(cameras, uv)
    w = np.where(np.isfinite(xn).all(-1), w, 0.0)
    xn = np.nan_to_num(xn)
    P = np.stack([cam.T_cam_world[:3] for cam in cameras])  # (C, 3, 4)
    # rows x * P3 - P1 and y * P3 - P2 per camera: (N, 2C, 4)
    A = np.concatenate(
        [
            xn[..., 0:1] * P[:, None, 2] - P[:, None, 0],
            xn[..., 1:2] * P[:, None, 2] - P[:, None, 1],
        ],
        axis=0,
    )  # (2C, N, 4)
    A = A * np.concatenate([w, w])[..., None]
    A = A.transpose(1, 0, 2)
    _, _, Vt = np.linalg.svd(A)
    X = Vt[:, -1]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = X[:, :3] / X[:, 3:4]
    out[(w > 0).sum(0) < 2] = np.nan
    return out


def reprojection_errors(cameras: list[Camera], X: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(C, N) pixel distance between ``uv`` (C, N, 2) and the projections of ``X`` (N, 3);
    NaN where either is missing or the point is behind a camera."""
    out = np.full(uv.shape[:2], np.nan)
    ok = np.isfinite(X).all(1)
    for c, cam in enumerate(cameras):
        z = geo.transform_points(cam.T_cam_world, np.nan_to_num(X))[:, 2]
        good = ok & (z > 0)
        if good.any():
            out[c, good] = np.linalg.norm(cam.project(X[good]) - uv[c, good], axis=1)
    return out


def triangulate_robust(
    cameras: list[Camera],
    uv: np.ndarray,
    scores: np.ndarray,
    min_score: float = 0.1,
    max_reproj_px: float = 8.0,
    keep_two: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Score-weighted DLT that drops, point by point, the camera whose reprojection error is
    largest while it exceeds ``max_reproj_px`` and more than two cameras remain.

    Parameters
    ----------
    uv : (C, N, 2) pixels; scores : (C, N) detector scores (observations below
    ``min_score`` are not used).
    keep_two : a point left with fewer than two observations at or above ``min_score``
    keeps its two best-scored ones (when it has two): the threshold then never removes a
    point, so an error averaged over points compares thresholds on the same points.

    Returns
    -------
    X : (N, 3) world points (NaN where fewer than two usable cameras).
    used : (C, N) bool, the observations the final solve used.
    """
    uv = np.asarray(uv, float)
    s = np.nan_to_num(np.asarray(scores, float))
    seen = np.isfinite(uv).all(-1)
    used = (s >= min_score) & seen
    if keep_two:
        few = (used.sum(0) < 2) & (seen.sum(0) >= 2)
        if few.any():
            top2 = np.argsort(-np.where(seen, s, -np.inf), axis=0)[:2]  # (2, N)
            for r in top2:
                used[r[few], np.flatnonzero(few)] = True
    for _ in range(len(cameras) - 2):
        X = triangulate_dlt(cameras, uv, np.where(used, s, 0.0))
        e = np.where(used, reprojection_errors(cameras, X, uv), -np.inf)
        e = np.nan_to_num(e, nan=np.inf)  # a used view behind the camera is the worst
        worst = np.argmax(e, axis=0)
        bad = (e[worst, np.arange(e.shape[1])] > max_reproj_px) & (used.sum(0) > 2)
        if not bad.any():
            return X, used
        used[worst[bad], np.flatnonzero(bad)] = False
    return triangulate_dlt(cameras, uv, np.where(used, s, 0.0)), used


def triangulate_peaks(
    cameras: list[Camera],
    uv: np.ndarray,
    scores: np.ndarray,
    max_reproj_px: float = 3.0,
    min_score: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point, the peaks of the views that agree in 3D: a heat map's strongest peak can
    sit on the wrong limb or the other person, and a weaker one on the right place.

    Every pair of cameras and every pair of their peaks gives a two-view DLT point; each
    camera backs it with its best-scored peak within ``max_reproj_px`` of its projection.
    The hypothesis whose own two peaks back it and whose backing scores sum highest (ties: the
    smaller summed reprojection error) wins; its backing peaks are solved together by
    score-weighted DLT. With one peak per view this is a consensus (RANSAC-like) choice of
    views; with two cameras it keeps the best-scored pair of peaks that meets the epipolar
    constraint.

    Parameters
    ----------
    uv : (C, N, M, 2) pixels of the M peaks of each camera and point (NaN: none).
    scores : (C, N, M) their scores (peaks below ``min_score`` or with score 0 are unused).

    Returns
    -------
    X : (N, 3) world points, NaN where no pair of peaks agrees.
    uv_used : (C, N, 2) the peaks the final solve used (NaN: none), w : (C, N) their weights.
    """
    uv = np.asarray(uv, float)
    C, N, M = uv.shape[:3]
    if len(cameras) != C:
        raise ValueError(f"{len(cameras)} cameras but peaks for {C}")
    s = np.nan_to_num(np.asarray(scores, float))
    s = np.where(np.isfinite(uv).all(-1) & (s >= min_score) & (s > 0), s, 0.0)
    Xh, ok, own = [], [], []
    for i in range(C):
        for j in range(i + 1, C):
            ua = np.broadcast_to(uv[i][:, :, None], (N, M, M, 2)).reshape(-1, 2)
            ub = np.broadcast_to(uv[j][:, None, :], (N, M, M, 2)).reshape(-1, 2)
            good = ((s[i][:, :, None] > 0) & (s[j][:, None, :] > 0)).reshape(-1)
            X = np.full((N * M * M, 3), np.nan)
            if good.any():
                X[good] = triangulate_dlt([cameras[i], cameras[j]], np.stack([ua, ub])[:, good])
            Xh.append(X.reshape(N, M * M, 3))
            ok.append(good.reshape(N, M * M))
            a, b = np.divmod(np.arange(M * M), M)
            own += [(i, j, aa, bb) for aa, bb in zip(a, b, strict=True)]
    Xh = np.concatenate(Xh, 1)
    ok = np.concatenate(ok, 1) & np.isfinite(Xh).all(-1)
    H = Xh.shape[1]
    pick = np.full((C, N, H), -1)
    sup, err = np.zeros((N, H)), np.zeros((N, H))
    flat = np.nan_to_num(Xh).reshape(-1, 3)
    for c, cam in enumerate(cameras):
        z = geo.transform_points(cam.T_cam_world, flat)[:, 2].reshape(N, H)
        front = ok & (z > 1e-6)
        proj = np.full((N * H, 2), np.nan)
        if front.any():
            proj[front.reshape(-1)] = cam.project(flat[front.reshape(-1)])
        d = np.linalg.norm(proj.reshape(N, H, 1, 2) - uv[c][:, None], axis=-1)  # (N, H, M)
        inl = np.nan_to_num(d, nan=np.inf) <= max_reproj_px
        inl &= (s[c] > 0)[:, None, :]
        k = np.argmax(np.where(inl, s[c][:, None, :], -1.0), -1)  # (N, H)
        has = np.take_along_axis(inl, k[..., None], -1)[..., 0]
        pick[c] = np.where(has, k, -1)
        sup += np.where(has, np.take_along_axis(s[c][:, None, :], k[..., None], -1)[..., 0], 0.0)
        err += np.where(has, np.take_along_axis(np.nan_to_num(d), k[..., None], -1)[..., 0], 0.0)
    own = np.array(own)  # (H, 4): i, j, a, b
    hs = np.arange(H)
    valid = ok & (pick[own[:, 0], :, hs].T == own[:, 2]) & (pick[own[:, 1], :, hs].T == own[:, 3])
    rank = np.where(valid, sup - 1e-6 * err / max(max_reproj_px, 1e-9) / C, -np.inf)
    best = np.argmax(rank, 1)  # (N,)
    found = np.isfinite(rank[np.arange(N), best])
    uv_used, w = np.full((C, N, 2), np.nan), np.zeros((C, N))
    for c in range(C):
        k = pick[c, np.arange(N), best]
        use = found & (k >= 0)
        kk = np.clip(k, 0, M - 1)
        uv_used[c, use] = uv[c, np.arange(N), kk][use]
        w[c, use] = s[c, np.arange(N), kk][use]
    return triangulate_dlt(cameras, uv_used, w), uv_used, w


def mpjpe_mm(X: np.ndarray, X_true: np.ndarray, mask: np.ndarray | None = None) -> float:
    """Mean per-joint position error in mm over finite estimates (and ``mask``)."""
    e = np.linalg.norm(np.asarray(X, float) - np.asarray(X_true, float), axis=-1)
    ok = np.isfinite(e) if mask is None else np.isfinite(e) & np.asarray(mask, bool)
    return float(1000.0 * e[ok].mean()) if ok.any() else float("nan")


def refine_points(
    cameras: list[Camera],
    X0: np.ndarray,
    uv: np.ndarray,
    weights: np.ndarray,
    cauchy_px: float | None = None,
    iters: int = 10,
) -> np.ndarray:
    """Gauss-Newton on the weighted reprojection error of every point from ``X0``: the DLT
    minimises an algebraic error that weighs near and far cameras alike, this the error each
    image has (Hartley and Zisserman's gold standard), optionally under a Cauchy loss of scale
    ``cauchy_px`` (iteratively reweighted: an observation ``r`` px off weighs
    ``1 / (1 + (r / cauchy_px)^2)``).

    Residuals are measured in undistorted normalised coordinates times each camera's focal
    length (pixels up to the lens distortion's local stretch), which gives a closed-form
    Jacobian; the points are independent, so all are solved at once (a 3 x 3 system each)
    instead of one ``scipy.optimize.least_squares`` call per point, which the tests use as
    the reference.

    Parameters
    ----------
    X0 : (N, 3) starting points (world frame), NaN rows are returned as NaN.
    uv : (C, N, 2) distorted pixels (NaN: no observation); weights : (C, N) >= 0.

    Returns
    -------
    (N, 3) refined points; NaN where ``X0`` is NaN or fewer than two observations weigh > 0.
    """
    uv = np.asarray(uv, float)
    w0 = np.nan_to_num(np.asarray(weights, float))
    xn = _normalised(cameras, uv)
    w0 = np.where(np.isfinite(xn).all(-1), w0, 0.0)
    xn = np.nan_to_num(xn)
    f = np.array([cam.fx for cam in cameras])[:, None, None]  # (C, 1, 1) px per unit
    R = np.stack([cam.T_cam_world[:3, :3] for cam in cameras])  # (C, 3, 3)
    t = np.stack([cam.T_cam_world[:3, 3] for cam in cameras])  # (C, 3)
    X = np.array(X0, float, copy=True)
    ok = np.isfinite(X).all(1) & ((w0 > 0).sum(0) >= 2)
    X[~ok] = 0.0
    for _ in range(iters):
        Pc = np.einsum("cij,nj->cni", R, X) + t[:, None]  # (C, N, 3)
        z = np.where(Pc[..., 2] > 1e-6, Pc[..., 2], np.nan)
        proj = Pc[..., :2] / z[..., None]
        r = f * (proj - xn)  # (C, N, 2)
        w = w0.copy()
        if cauchy_px is not None:
            w = w / (1.0 + (np.linalg.norm(r, axis=-1) / cauchy_px) ** 2)
        w = np.where(np.isfinite(z), np.nan_to_num(w), 0.0)
        r = np.nan_to_num(r)
        # d proj / d Pc = [[1/z, 0, -x/z^2], [0, 1/z, -y/z^2]], d Pc / d X = R
        zz = np.nan_to_num(z, nan=1.0)
        dproj = np.zeros(Pc.shape[:2] + (2, 3))
        dproj[..., 0, 0] = dproj[..., 1, 1] = 1.0 / zz
        dproj[..., 0, 2] = -np.nan_to_num(proj[..., 0]) / zz
        dproj[..., 1, 2] = -np.nan_to_num(proj[..., 1]) / zz
        dproj = np.nan_to_num(dproj)
        J = f[..., None] * np.einsum("cnij,cjk->cnik", dproj, R)  # (C, N, 2, 3)
        H = np.einsum("cn,cnij,cnik->njk", w, J, J) + 1e-9 * np.eye(3)
        g = np.einsum("cn,cnij,cni->nj", w, J, r)
        step = np.linalg.solve(H, -g[..., None])[..., 0]
        X = X + np.where(ok[:, None], step, 0.0)
        if np.abs(step).max(initial=0.0) < 1e-9:
            break
    X[~ok] = np.nan
    return X
