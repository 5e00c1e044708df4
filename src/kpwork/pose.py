"""Pose from image points: two-view triangulation (OpenCV and pycolmap), and joint angles from
2D keypoints by least squares over product-of-exponentials kinematics (seed 002 §4.3) with its
alternatives and the Cramér–Rao bound.

Both triangulators receive *undistorted normalized* coordinates, so neither library's pixel
convention enters (pycolmap puts pixel (0, 0)'s centre at (0.5, 0.5), OpenCV at (0, 0)).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pycolmap
from scipy.optimize import least_squares

from . import kinematics as kin
from .camera import Camera


def triangulate_cv2(cam0: Camera, cam1: Camera, uv0: np.ndarray, uv1: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation with ``cv2.triangulatePoints``.

    Parameters
    ----------
    cam0, cam1 : cameras whose ``T_cam_world`` place them in a common world frame.
    uv0, uv1 : (N, 2) distorted pixels of the same points in each camera.

    Returns
    -------
    (N, 3) points in the world frame.
    """
    x0 = cam0.normalize(uv0).T  # (2, N)
    x1 = cam1.normalize(uv1).T
    X = cv2.triangulatePoints(cam0.T_cam_world[:3], cam1.T_cam_world[:3], x0, x1)  # (4, N)
    return (X[:3] / X[3]).T


def triangulate_colmap(cam0: Camera, cam1: Camera, uv0: np.ndarray, uv1: np.ndarray) -> np.ndarray:
    """Two-view triangulation with ``pycolmap.triangulate_point``; (N, 3) world points.

    A point pycolmap cannot triangulate (e.g. behind a camera) comes back NaN.
    """
    x0 = cam0.normalize(uv0)
    x1 = cam1.normalize(uv1)
    P0, P1 = cam0.T_cam_world[:3], cam1.T_cam_world[:3]
    out = np.full((len(x0), 3), np.nan)
    for i, (a, b) in enumerate(zip(x0, x1, strict=True)):
        X = pycolmap.triangulate_point(P0, P1, a.reshape(2, 1), b.reshape(2, 1))
        if X is not None:
            out[i] = np.asarray(X).ravel()
    return out


# ---------------------------------------------------------------------------------------------
# Joint angles from 2D keypoints (seed 002 §4.3): LM over POE forward kinematics
# ---------------------------------------------------------------------------------------------


class PoseError(ValueError):
    """Keypoints that cannot determine the joint angles (too few, non-finite, behind camera)."""


@dataclass
class JointSolution:
    """Result of a joint-angle solve.

    Attributes
    ----------
    theta : (n,) joint angles, rad.
    residuals_px : (K, 2) observed minus model pixels at ``theta``; NaN for keypoints not used.
    cov : (n, n) covariance of ``theta`` in rad^2, ``sigma_px^2 (J^T J)^-1`` at the solution
        (the Cramér–Rao bound when the noise is Gaussian with that sigma); inf where
        under-determined.
    underdetermined : the visible keypoints leave a joint direction unobserved (the Jacobian's
        condition number exceeds ``max_cond``); ``theta`` is then one of many fits.
    success : the solver reported convergence.
    n_iter : solver iterations (function evaluations for scipy).
    rms_px : RMS of the used residuals.
    """

    theta: np.ndarray
    residuals_px: np.ndarray
    cov: np.ndarray
    underdetermined: bool
    success: bool
    n_iter: int
    rms_px: float


def _check_keypoints(uv, visible, chain, init):
    uv = np.asarray(uv, dtype=float)
    K, n = chain.n_keypoints, chain.dof
    if uv.shape != (K, 2):
        raise PoseError(
            f"uv must be ({K}, 2) pixels for keypoints {list(chain.names)}, got shape {uv.shape}"
        )
    vis = np.ones(K, bool) if visible is None else np.asarray(visible, dtype=bool).ravel()
    if vis.shape != (K,):
        raise PoseError(f"visible must be ({K},) bools, got shape {np.shape(visible)}")
    bad = [chain.names[k] for k in np.flatnonzero(vis & ~np.all(np.isfinite(uv), axis=1))]
    if bad:
        raise PoseError(f"visible keypoints {bad} have non-finite pixels {uv[vis][:, 0]}")
    moved = chain.moves[vis].any(axis=0)  # (n,)
    if 2 * vis.sum() < n or not moved.all():
        unseen = [chain.joint_names[j] for j in np.flatnonzero(~moved)]
        raise PoseError(
            f"under-determined: {int(vis.sum())} visible keypoints "
            f"({[chain.names[k] for k in np.flatnonzero(vis)]}) for {n} joints"
            + (f"; no visible keypoint moves joint(s) {unseen}" if unseen else "")
        )
    th0 = np.asarray(init, dtype=float).ravel()
    if th0.shape != (n,) or not np.all(np.isfinite(th0)):
        raise PoseError(f"init must be {n} finite angles (rad), got {init!r}")
    return uv, vis, th0


def _check_front(Z, vis, chain, where):
    behind = vis & ~(Z > 0)
    if behind.any():
        names = [chain.names[k] for k in np.flatnonzero(behind)]
        raise PoseError(
            f"keypoint(s) {names} behind the camera at the {where} "
            f"(depth Z = {Z[behind]} m): the projection is undefined there"
        )


def _bounds(chain, bounds):
    if bounds is None:
        return None
    if isinstance(bounds, str):
        if bounds != "limits":
            raise ValueError(f"bounds must be None, 'limits' or (lower, upper), got {bounds!r}")
        return chain.lower.copy(), chain.upper.copy()
    lo, hi = (np.asarray(b, dtype=float).ravel() for b in bounds)
    return lo, hi


def _whiten(W, x):
    """Each keypoint's rows of ``x`` ((K, 2) residuals or (K, 2, n) Jacobians) times its
    (2, 2) whitening matrix in ``W``; ``x`` itself when ``W`` is None."""
    return x if W is None else np.einsum("kab,kb...->ka...", W, x)


def _finish(model, uv, vis, theta, sigma_px, max_cond, success, n_iter, ev=None, W=None):
    chain = model.chain
    uv_m, Z, J = model(theta) if ev is None else ev
    _check_front(Z, vis, chain, "solution")
    res = np.full_like(uv, np.nan)
    res[vis] = uv[vis] - uv_m[vis]
    if W is not None:  # whitened residuals are in units of their own sigmas
        sigma_px = 1.0
    Jv = _whiten(None if W is None else W[vis], J[vis]).reshape(-1, chain.dof)
    A = Jv.T @ Jv  # (n, n) Gauss-Newton normal matrix, px^2/rad^2 (whitened: 1/rad^2)
    eig = np.linalg.eigvalsh(A)  # ascending; cond(J) = sqrt(cond(A))
    under = bool(eig[0] <= 0 or eig[-1] / eig[0] > max_cond**2)
    cov = np.full((chain.dof, chain.dof), np.inf)
    if not under:
        try:
            cov = sigma_px**2 * np.linalg.inv(A)
        except np.linalg.LinAlgError:  # singular in floating point despite its eigenvalues
            under = True
    rms = float(np.sqrt(np.mean(res[vis] ** 2)))
    return JointSolution(
        theta=theta,
        residuals_px=res,
        cov=cov,
        underdetermined=under,
        success=bool(success),
        n_iter=int(n_iter),
        rms_px=rms,
    )


def joint_angles(
    uv,
    visible,
    camera: Camera,
    T_cam_base: np.ndarray,
    chain,
    init,
    *,
    bounds=None,
    loss: str = "linear",
    f_scale_px: float = 1.0,
    sigma_px: float = 1.0,
    solver: str = "scipy",
    xtol: float = 1e-10,
    max_nfev: int = 350,
    max_cond: float = 1e8,
    sqrt_info: np.ndarray | None = None,
    model: kin.ProjectionModel | None = None,
) -> JointSolution:
    """Joint angles from 2D keypoints by minimising the reprojection error (seed 002 §4.3.3.1).

    Parameters
    ----------
    uv : (K, 2) observed keypoints, distorted pixels (OpenCV convention), in chain order.
    visible : (K,) bools, or None for all; invisible rows of ``uv`` are ignored (may be NaN).
    camera : intrinsics and distortion (its ``T_cam_world`` is not used).
    T_cam_base : (4, 4) robot base frame -> camera frame.
    chain : :class:`kpwork.kinematics.PoeChain`.
    init : (n,) starting angles, rad (the previous frame's solution when tracking).
    bounds : None (unbounded: Levenberg–Marquardt), ``"limits"`` (the URDF joint limits) or
        ``(lower, upper)`` (n,) rad: bounded problems use scipy's ``trf``.
    loss : scipy robust loss (``"linear"``, ``"huber"``, ``"soft_l1"``, ``"cauchy"``, ...) with
        scale ``f_scale_px``; anything but linear uses ``trf``.
    sigma_px : pixel noise standard deviation assumed by the returned covariance.
    solver : ``"scipy"`` (``least_squares``, the reference) or ``"numpy"`` (the LM of
        :func:`_lm_numpy`; unbounded, linear loss: the real-time tracking path).
    xtol, max_nfev : stopping rules (seed 002 used xtol 1e-10, maxfev 350).
    max_cond : a Jacobian condition number above this flags the result under-determined.
    sqrt_info : optional (K, 2, 2) whitening matrices: keypoint k's residual ``r_k`` enters
        the cost as ``sqrt_info[k] @ r_k`` (``inv(L_k)`` for an error covariance
        ``L_k L_k^T``; :class:`LinkErrorModel` builds them). The returned ``cov`` is then
        ``(J_w^T J_w)^-1`` and ``sigma_px`` is not used.
    model : optional prebuilt :class:`~kpwork.kinematics.ProjectionModel` of this camera,
        ``T_cam_base`` and chain (a tracking loop builds it once); rebuilt if it does not match.

    Returns
    -------
    :class:`JointSolution`.

    Raises
    ------
    PoseError
        Fewer visible keypoints than needed (``2 K_visible < n``, or a joint that moves no
        visible keypoint); a visible keypoint with non-finite pixels; a visible keypoint
        behind the camera at ``init`` or at the solution.
    """
    uv, vis, th0 = _check_keypoints(uv, visible, chain, init)
    W = None
    if sqrt_info is not None:
        W = np.asarray(sqrt_info, dtype=float)
        if W.shape != (chain.n_keypoints, 2, 2) or not np.all(np.isfinite(W[vis])):
            raise PoseError(
                f"sqrt_info must be ({chain.n_keypoints}, 2, 2) finite whitening "
                f"matrices, got shape {W.shape}"
            )
    if model is None or not (
        model.chain is chain
        and model.camera is camera
        and np.array_equal(model.T_cam_base, T_cam_base)
    ):
        model = kin.ProjectionModel(camera, T_cam_base, chain)
    ev0 = model(th0)
    _check_front(ev0[1], vis, chain, "initial angles")
    b = _bounds(chain, bounds)
    if solver == "numpy":
        if b is not None or loss != "linear":
            raise ValueError(
                "solver='numpy' is unbounded least squares; use solver='scipy' "
                f"for bounds={bounds!r} or loss={loss!r}"
            )
        th, ok, it, ev = _lm_numpy(model, uv, vis, th0, xtol, max_nfev, ev0=ev0, W=W)
        return _finish(model, uv, vis, th, sigma_px, max_cond, ok, it, ev, W)
    if solver != "scipy":
        raise ValueError(f"solver must be 'scipy' or 'numpy', got {solver!r}")

    Wv = None if W is None else W[vis]

    def fun(th):
        return _whiten(Wv, model(th)[0][vis] - uv[vis]).ravel()

    def jac(th):
        return _whiten(Wv, model(th)[2][vis]).reshape(-1, chain.dof)

    kw = dict(jac=jac, xtol=xtol, ftol=1e-12, gtol=1e-12, max_nfev=max_nfev, x_scale=1.0)
    if b is None and loss == "linear":
        r = least_squares(fun, th0, method="lm", **kw)
    else:
        th0c = th0 if b is None else np.clip(th0, b[0] + 1e-9, b[1] - 1e-9)
        r = least_squares(
            fun,
            th0c,
            method="trf",
            bounds=b or (-np.inf, np.inf),
            loss=loss,
            f_scale=f_scale_px,
            **kw,
        )
    th = r.x
    if not np.all(np.isfinite(th)):
        raise PoseError(f"solver diverged (theta = {th}); keypoints {uv[vis].tolist()}")
    return _finish(model, uv, vis, th, sigma_px, max_cond, r.success, r.nfev, W=W)


def _lm_numpy(model, uv, vis, th, xtol, max_iter, ftol=1e-12, ev0=None, W=None):
    """Levenberg–Marquardt in numpy for the warm-started tracking path.

    Written by hand because scipy's ``least_squares`` costs about a millisecond per call in
    Python overhead alone (argument checks, wrappers, its trust-region bookkeeping) on a
    4-joint, 8-residual problem, the whole real-time budget; here one iteration is one
    :class:`~kpwork.kinematics.ProjectionModel` call and an (n, n) solve. Marquardt's diagonal
    damping; stops when the step is below ``xtol`` relative to ``|theta|`` or the cost falls
    by less than ``ftol`` relative. Tested against the scipy reference
    (tests/test_pose_joint.py). ``W``: optional (K, 2, 2) whitening of each keypoint's
    residual. Returns ``theta, converged, iterations, (uv, Z, J)`` at theta.
    """
    n = model.chain.dof
    target = uv[vis]
    Wv = None if W is None else W[vis]

    def white(ev):
        return _whiten(Wv, ev[0][vis] - target).ravel(), _whiten(Wv, ev[2][vis]).reshape(-1, n)

    lam = 1e-3
    ev = model(th) if ev0 is None else ev0
    r, J = white(ev)
    cost = r @ r
    for it in range(1, max_iter + 1):
        A, g = J.T @ J, J.T @ r
        step = np.linalg.solve(A + lam * np.diag(np.diag(A) + 1e-12), -g)
        if np.sqrt(step @ step) <= xtol * (np.sqrt(th @ th) + xtol):
            return th, True, it, ev
        th_new = th + step
        ev_new = model(th_new)
        r_new, J_new = white(ev_new)
        cost_new = r_new @ r_new if np.all(ev_new[1][vis] > 0) else np.inf
        if cost_new < cost:
            done = cost - cost_new <= ftol * cost
            th, ev, r, J, cost = th_new, ev_new, r_new, J_new, cost_new
            lam = max(lam * 0.1, 1e-12)
            if done:
                return th, True, it, ev
        else:
            lam *= 10.0
            if lam > 1e12:
                return th, False, it, ev
    return th, False, max_iter, ev


def track_joint_angles(
    uv,
    visible,
    model: kin.ProjectionModel,
    init,
    *,
    limit_margin_rad: float = np.inf,
    sqrt_info: np.ndarray | None = None,
) -> JointSolution | None:
    """One tracking solve (the numpy LM from the previous estimate) that refuses an answer the
    robot cannot take.

    A solution beyond the joint limits by more than ``limit_margin_rad`` means a misdetected
    keypoint pulled the solve into another basin (the excavator loop of notebook 07 once
    followed one to hundreds of degrees, and tracked from there). The solve is then repeated
    without one visible keypoint at a time, the largest residual first, and the first
    solution within the margin is returned; ``None`` when there is none (the caller keeps its
    last estimate). With the default infinite margin this is :func:`joint_angles`.
    ``sqrt_info`` weights the keypoints as in :func:`joint_angles`.

    Raises :class:`PoseError` as :func:`joint_angles` for the full keypoint set.
    """
    chain = model.chain
    lo, hi = chain.lower - limit_margin_rad, chain.upper + limit_margin_rad

    def solve(vis):
        return joint_angles(
            uv,
            vis,
            model.camera,
            model.T_cam_base,
            chain,
            init,
            solver="numpy",
            sqrt_info=sqrt_info,
            model=model,
        )

    def inside(sol):
        return bool(np.all((sol.theta >= lo) & (sol.theta <= hi)))

    sol = solve(visible)
    if inside(sol):
        return sol
    vis = np.ones(len(uv), bool) if visible is None else np.asarray(visible, bool)
    worst = np.argsort(-np.nan_to_num(np.linalg.norm(sol.residuals_px, axis=1), nan=-1.0))
    for k in worst[vis[worst]]:
        fewer = vis.copy()
        fewer[k] = False
        try:
            alt = solve(fewer)
        except PoseError:  # without keypoint k a joint is unobserved
            continue
        if inside(alt) and not alt.underdetermined:
            return alt
    return None


def link_frames(model: kin.ProjectionModel, theta) -> np.ndarray:
    """(K, 2, 2) image directions of each keypoint's link at ``theta``: row 0 along the link,
    row 1 across it.

    "Across" is the direction keypoint k moves when its own joint (the last that moves it)
    turns; "along" is perpendicular to it in the image. A keypoint on a plain bar is found
    well across the bar and poorly along it (notebook 07's table of the excavator's errors).
    A keypoint no joint moves gets the image axes.
    """
    J = model(np.asarray(theta, dtype=float))[2]  # (K, 2, n)
    F = np.tile(np.eye(2), (len(J), 1, 1))
    for k, j in enumerate(model.chain.last_joint):
        d = J[k, :, j] if j >= 0 else np.zeros(2)
        norm = np.linalg.norm(d)
        if norm > 1e-9:
            d = d / norm
            F[k] = [[-d[1], d[0]], d]
    return F


@dataclass(frozen=True)
class LinkErrorModel:
    """A detector's keypoint errors as independent Gaussians along and across each link.

    ``sigma_px`` (K, 2): standard deviations along and across (:func:`link_frames`), measured
    by :meth:`fit` against ground truth on frames of their own. :meth:`sqrt_info` turns them
    into the whitening matrices of :func:`joint_angles`, so that a solve trusts each keypoint
    in the direction it is found well.
    """

    sigma_px: np.ndarray

    @classmethod
    def fit(
        cls, model: kin.ProjectionModel, thetas, uv, visible, floor_px: float = 0.25
    ) -> LinkErrorModel:
        """RMS along/across errors of detections ``uv`` (N, K, 2) (``visible`` (N, K)) at the
        true angles ``thetas`` (N, n); each floored at ``floor_px``. Raises ``ValueError``
        when a keypoint was never visible."""
        thetas, uv = np.asarray(thetas, float), np.asarray(uv, float)
        vis = np.asarray(visible, bool)
        K = model.chain.n_keypoints
        if uv.shape != (len(thetas), K, 2) or vis.shape != (len(thetas), K):
            raise ValueError(
                f"uv must be (N, {K}, 2) and visible (N, {K}) for N = "
                f"{len(thetas)} angle sets, got {uv.shape} and {vis.shape}"
            )
        sq, cnt = np.zeros((K, 2)), vis.sum(axis=0)
        if (cnt == 0).any():
            raise ValueError(
                f"keypoints {[model.chain.names[k] for k in np.flatnonzero(cnt == 0)]}"
                " were never visible: no error model for them"
            )
        for th, u, v in zip(thetas, uv, vis, strict=True):
            e = _whiten(link_frames(model, th), u - model(th)[0])
            sq[v] += e[v] ** 2
        return cls(np.maximum(np.sqrt(sq / cnt[:, None]), floor_px))

    def sqrt_info(self, model: kin.ProjectionModel, theta) -> np.ndarray:
        """(K, 2, 2) whitening matrices at ``theta`` (the previous estimate when tracking)."""
        return link_frames(model, theta) / self.sigma_px[:, :, None]


def joint_angles_3d(
    uv,
    visible,
    camera: Camera,
    T_cam_base: np.ndarray,
    chain,
    init,
    *,
    xtol: float = 1e-10,
    max_nfev: int = 350,
) -> JointSolution:
    """The 3D distance method (seed 002 §4.3.2): fit the keypoints to their back-projected rays.

    Each keypoint's unknown depth ``Z_k`` places it at ``Z_k * ray_k`` (eq. 4.15); the joint
    angles and depths are chosen to minimise the 3D distances between those points and the
    forward-kinematics keypoints. The depths are eliminated in closed form (the nearest point
    of each ray), so the residual of keypoint k is the part of ``P_cam_k(theta)`` perpendicular
    to its ray, in metres. (The thesis's link-length equations 4.16-4.17 assume keypoints at
    joint centres a fixed distance apart; ours are markers whose mutual distances change with
    the joints, so the depths are solved jointly with the angles instead.) Distances in space
    weight far keypoints more per pixel than the reprojection error does, so this estimator is
    not the maximum-likelihood one under pixel noise.

    Parameters and result as :func:`joint_angles` (``cov`` is still the pixel-space
    ``(J^T J)^-1`` at the solution, ``residuals_px`` the reprojection residuals).
    """
    uv, vis, th0 = _check_keypoints(uv, visible, chain, init)
    model = kin.ProjectionModel(camera, T_cam_base, chain)
    _, Z0, _ = model(th0)
    _check_front(Z0, vis, chain, "initial angles")
    rays = camera.rays(uv[vis])  # (V, 3) unit, camera frame
    Pperp = np.eye(3)[None] - rays[:, :, None] * rays[:, None, :]  # (V, 3, 3)
    R, t = T_cam_base[:3, :3], T_cam_base[:3, 3]

    def fun(th):
        Pc = model.keypoints(th)[0][vis] @ R.T + t
        return np.einsum("vij,vj->vi", Pperp, Pc).ravel()

    def jac(th):
        _, JP = model.keypoints(th)
        return np.einsum("vij,jk,vkn->vin", Pperp, R, JP[vis]).reshape(-1, chain.dof)

    r = least_squares(
        fun, th0, jac=jac, method="lm", xtol=xtol, ftol=1e-15, gtol=1e-15, max_nfev=max_nfev
    )
    return _finish(model, uv, vis, r.x, 1.0, 1e8, r.success, r.nfev)


def joint_angles_oks(
    uv,
    visible,
    camera: Camera,
    T_cam_base: np.ndarray,
    chain,
    init,
    *,
    k_px: float = 5.0,
    xtol: float = 1e-10,
    max_nfev: int = 350,
) -> JointSolution:
    """OKS-weighted pixel matching (seed 002 §4.3.3.2): maximise the summed keypoint similarity.

    Minimises ``sum_k 1 - exp(-d_k^2 / (2 k_px^2))`` with ``d_k`` keypoint k's pixel distance,
    i.e. ``least_squares`` on ``d_k / k_px`` with a redescending (Welsch) loss. ``k_px`` is the
    free scale the thesis found it had to retune with the robot's pose: far below the noise
    level the loss ignores most keypoints, far above it the method is plain least squares.
    """
    if not k_px > 0:
        raise ValueError(f"k_px must be > 0, got {k_px}")
    uv, vis, th0 = _check_keypoints(uv, visible, chain, init)
    model = kin.ProjectionModel(camera, T_cam_base, chain)
    _, Z0, _ = model(th0)
    _check_front(Z0, vis, chain, "initial angles")
    eps2 = 1e-12  # keeps d_k differentiable at exactly zero residual

    def fun(th):
        e = model(th)[0][vis] - uv[vis]
        return np.sqrt((e**2).sum(axis=1) + eps2) / k_px

    def jac(th):
        uv_m, _, J = model(th)
        e = uv_m[vis] - uv[vis]
        d = np.sqrt((e**2).sum(axis=1) + eps2)
        return np.einsum("vi,vin->vn", e, J[vis]) / (d[:, None] * k_px)

    def welsch(z):
        w = np.exp(-z / 2)
        return np.stack([1 - w, 0.5 * w, -0.25 * w])

    r = least_squares(
        fun,
        th0,
        jac=jac,
        method="trf",
        loss=welsch,
        xtol=xtol,
        ftol=1e-15,
        gtol=1e-15,
        max_nfev=max_nfev,
    )
    return _finish(model, uv, vis, r.x, 1.0, 1e8, r.success, r.nfev)


def joint_crlb(
    camera: Camera, T_cam_base: np.ndarray, chain, theta, sigma_px: float, visible=None
) -> np.ndarray:
    """Cramér–Rao bound (n, n) in rad^2 of any unbiased joint-angle estimate.

    For keypoints observed with independent Gaussian pixel noise of standard deviation
    ``sigma_px`` per coordinate, the Fisher information is ``J^T J / sigma_px^2`` with ``J``
    the (2 K_visible, n) reprojection Jacobian at the true ``theta``; the bound is its
    inverse. Returns inf everywhere when ``J`` is rank-deficient (a joint is unobservable).
    """
    vis = np.ones(chain.n_keypoints, bool) if visible is None else np.asarray(visible, bool)
    _, Z, J = kin.ProjectionModel(camera, T_cam_base, chain)(theta)
    _check_front(Z, vis, chain, "true angles")
    Jv = J[vis].reshape(-1, chain.dof)
    if np.linalg.matrix_rank(Jv) < chain.dof:
        return np.full((chain.dof, chain.dof), np.inf)
    return sigma_px**2 * np.linalg.inv(Jv.T @ Jv)


# PnP lives in pnp.py; re-exported here, where DESIGN.md places it
from kpwork.pnp import (  # noqa: E402,F401,I001
    PnPError,
    PnPResult,
    crlb,
    solve_colmap,
    solve_pnp,
    solve_pnp_all,
    solve_pnp_recommended,
)
