"""Camera pose from 2D-3D correspondences: OpenCV's PnP flags and pycolmap behind one interface.

Every estimator takes object points ``P_obj`` (N, 3) in the object frame, distorted pixels
``uv`` (N, 2) in the OpenCV convention (pixel (0, 0) is the centre of the top-left pixel) and a
:class:`~kpwork.camera.Camera` (its K and distortion; its pose is ignored), and returns a
:class:`PnPResult` with ``T_cam_obj``, the RMS reprojection error and whether every point lies
in front of the camera. Bad input (too few points for the method, collinear points, NaNs,
mismatched lengths) raises :class:`PnPError` naming the method and the count.

Also here: the analytic Jacobian of the projection with respect to the pose, and the
Cramer-Rao bound it gives for any function of the pose (the robot's docking pose in
:mod:`kpwork.docking`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np
import pycolmap

from . import geometry as geo
from .camera import Camera, _distort_jacobian


class PnPError(ValueError):
    """The correspondences cannot give a pose with the requested method."""


@dataclass(frozen=True)
class _Spec:
    flag: int | None
    min_pts: int
    max_pts: int | None = None
    coplanar: bool = False
    needs_guess: bool = False


_SPECS = {
    "iterative": _Spec(cv2.SOLVEPNP_ITERATIVE, 4),
    "iterative_guess": _Spec(cv2.SOLVEPNP_ITERATIVE, 3, needs_guess=True),
    "epnp": _Spec(cv2.SOLVEPNP_EPNP, 4),
    "p3p": _Spec(cv2.SOLVEPNP_P3P, 4, 4),
    "ap3p": _Spec(cv2.SOLVEPNP_AP3P, 4, 4),
    "sqpnp": _Spec(cv2.SOLVEPNP_SQPNP, 3),
    "ippe": _Spec(cv2.SOLVEPNP_IPPE, 4, coplanar=True),
    "colmap": _Spec(None, 4),
    "recommended": _Spec(None, 4),
}
METHODS = tuple(_SPECS)

# OpenCV's ITERATIVE calls points planar when the smallest eigenvalue of their scatter matrix
# is below 1e-3 of the middle one (cvFindExtrinsicCameraParams2, calib3d/calibration.cpp);
# planar points start from a homography, others from a DLT that needs >= 6 points.
OPENCV_PLANAR_RATIO = 1e-3
_COLLINEAR_TOL = 1e-6
_COPLANAR_TOL = 1e-6

# What the recommended estimator refuses as unable to fix a pose (:func:`check_determined`):
# points (object or image) whose second singular value about their centroid is below this
# share of the first lie so close to a line that the rotation about it is noise (0.1 mm off a
# 0.2 m line gives 2e-3; the docking target's twelve corners give about 0.3) ...
NEAR_COLLINEAR_RATIO = 1e-2
# ... two points within this share of the set's spread are one point ...
COINCIDENT_REL = 1e-9
# ... and a pixel this many image sizes away from the principal point was not measured.
MAX_PIXEL_IMAGES = 10.0
# A pose whose column-scaled Jacobian has a condition number above this is not determined.
MAX_CONDITION = 1e8


@dataclass
class PnPResult:
    """One pose estimate.

    method : estimator name. T_cam_obj : (4, 4) object -> camera (OpenCV's ``rvec, tvec``).
    reproj_rms_px : RMS distance between ``uv`` and the reprojected points.
    in_front : every object point has Z > 0 in the camera frame (cheirality).
    n_points : number of correspondences used.
    """

    method: str
    T_cam_obj: np.ndarray
    reproj_rms_px: float
    in_front: bool
    n_points: int
    # (6, 6) covariance of the pose error xi = (omega, v), a left perturbation
    # T_true = exp(xi) T_cam_obj in the camera frame (rad, m), from the projection Jacobian
    # at the solution: sigma_px^2 (J^T J)^-1 (:func:`solve_pnp_recommended` sets it)
    cov_xi: np.ndarray | None = None
    # the pixel noise std it is scaled by: the caller's, else the residual's estimate
    sigma_px: float | None = None
    # condition number of the Jacobian with unit-norm columns (unit-free: 1 is ideal; the
    # docking target's twelve corners at 0.5-1.5 m give tens to hundreds)
    condition: float | None = None

    def std_of(
        self, quantities: Callable[[np.ndarray], np.ndarray], step: float = 1e-6
    ) -> np.ndarray:
        """Standard deviations (k,) of ``quantities(T_cam_obj)`` under :attr:`cov_xi`
        (first order, the quantities' Jacobian by central differences, as :func:`crlb`)."""
        if self.cov_xi is None:
            raise PnPError(f"{self.method}: this result carries no covariance")
        G = _quantity_jacobian(self.T_cam_obj, quantities, step)
        return np.sqrt(np.diag(G @ self.cov_xi @ G.T))

    @property
    def tvec(self) -> np.ndarray:
        """OpenCV's ``tvec``: the object origin in camera coordinates (3,), m."""
        return self.T_cam_obj[:3, 3].copy()

    @property
    def camera_in_obj(self) -> np.ndarray:
        """The camera centre in object coordinates, ``-R^T t`` (3,), m."""
        return geo.inverse(self.T_cam_obj)[:3, 3]


def opencv_iterative_init(P_obj: np.ndarray) -> tuple[str, float]:
    """Which initialisation OpenCV's ITERATIVE uses for these object points.

    Returns ``("homography" | "dlt", ratio)`` with ``ratio`` the smallest over the middle
    eigenvalue of the centred scatter matrix, compared with :data:`OPENCV_PLANAR_RATIO`.
    """
    P = np.asarray(P_obj, dtype=float)
    c = P - P.mean(axis=0)
    w = np.sort(np.linalg.eigvalsh(c.T @ c))[::-1]
    ratio = float(w[2] / w[1]) if w[1] > 0 else 0.0
    return ("homography" if ratio < OPENCV_PLANAR_RATIO else "dlt"), ratio


def check_correspondences(P_obj, uv, method: str) -> tuple[np.ndarray, np.ndarray]:
    """Validate inputs for ``method``; returns float arrays (N, 3), (N, 2) or raises PnPError."""
    if method not in _SPECS:
        raise PnPError(f"unknown PnP method {method!r}; choose one of {', '.join(METHODS)}")
    spec = _SPECS[method]
    P = np.asarray(P_obj, dtype=float)
    x = np.asarray(uv, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or x.ndim != 2 or x.shape[1] != 2:
        raise PnPError(
            f"{method}: object points must be (N, 3) and image points (N, 2), got "
            f"{P.shape} and {x.shape}"
        )
    n = len(P)
    if len(x) != n:
        raise PnPError(f"{method}: {n} object points but {len(x)} image points")
    bad = ~(np.isfinite(P).all(axis=1) & np.isfinite(x).all(axis=1))
    if bad.any():
        raise PnPError(
            f"{method}: {int(bad.sum())} of {n} correspondences hold NaN or inf "
            f"(rows {np.flatnonzero(bad).tolist()})"
        )
    if n < spec.min_pts or (spec.max_pts is not None and n > spec.max_pts):
        need = (
            f"exactly {spec.min_pts}"
            if spec.max_pts == spec.min_pts
            else f"at least {spec.min_pts}"
        )
        hint = (
            " (OpenCV solves P3P from three and picks among its up-to-four solutions with "
            "the fourth; pass four points, as seed 004 did with four of its six)"
            if method in ("p3p", "ap3p")
            else ""
        )
        raise PnPError(f"{method} needs {need} points, got {n}{hint}")
    s = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    if s[0] <= 0 or s[1] / s[0] < _COLLINEAR_TOL:
        raise PnPError(
            f"{method}: the {n} object points are collinear (or coincide); "
            "a line does not fix the rotation about it"
        )
    if spec.coplanar and s[2] / s[0] > _COPLANAR_TOL:
        raise PnPError(
            f"{method} needs coplanar object points; the {n} given are not "
            f"(out-of-plane spread {s[2] / s[0]:.2g} of the in-plane one)"
        )
    if method == "iterative" and opencv_iterative_init(P)[0] == "dlt" and n < 6:
        raise PnPError(
            f"iterative: {n} non-coplanar points; OpenCV initialises them by DLT, "
            "which needs at least 6"
        )
    return P, x


def check_determined(P: np.ndarray, x: np.ndarray, camera: Camera, method: str) -> None:
    """PnPError when correspondences that passed :func:`check_correspondences` still cannot
    fix a pose: fewer than 4 distinct object points or pixels, object points or pixels
    nearly on a line (:data:`NEAR_COLLINEAR_RATIO`), pixels beyond
    :data:`MAX_PIXEL_IMAGES` image sizes (a scale error). Such inputs gave confident poses
    with a small reprojection error and the rotation tens of degrees off."""
    n = len(P)
    far = np.abs(x - [camera.cx, camera.cy]) > MAX_PIXEL_IMAGES * np.array(
        [camera.width, camera.height]
    )
    if far.any():
        rows = np.flatnonzero(far.any(axis=1))
        raise PnPError(
            f"{method}: {len(rows)} of {n} image points lie more than "
            f"{MAX_PIXEL_IMAGES:g} image sizes from the principal point (rows "
            f"{rows[:10].tolist()}, e.g. {x[rows[0]].tolist()}): pixels in another "
            "scale or unit?"
        )
    for name, a in (("object points", P), ("image points", x)):
        c = a - a.mean(axis=0)
        sv = np.linalg.svd(c, compute_uv=False)
        spread = sv[0] / np.sqrt(n)
        distinct = len(np.unique(np.round(c / max(spread * COINCIDENT_REL, 1e-300)), axis=0))
        if distinct < 4:
            raise PnPError(
                f"{method}: only {distinct} distinct {name} among {n} "
                "correspondences; a pose needs at least 4"
            )
        if sv[1] < NEAR_COLLINEAR_RATIO * sv[0]:
            raise PnPError(
                f"{method}: the {n} {name} lie nearly on a line (spread across it "
                f"{sv[1] / sv[0]:.2g} of the spread along it, below "
                f"{NEAR_COLLINEAR_RATIO:g}); the rotation about it is not fixed"
            )


def pose_covariance(
    camera: Camera,
    T_cam_obj: np.ndarray,
    P_obj: np.ndarray,
    uv: np.ndarray,
    sigma_px: float | None = None,
) -> tuple[np.ndarray, float, float]:
    """Covariance of the pose at a least-squares solution, with the pixel std and condition.

    ``cov_xi = sigma^2 (J^T J)^-1`` (6, 6) for the left perturbation ``xi = (omega, v)`` in the
    camera frame (:func:`projection_jacobian` at ``T_cam_obj``): first order, for i.i.d.
    Gaussian pixel noise of std ``sigma_px``, estimated from the residuals
    (``sum r^2 / (2N - 6)``) when None. Returns ``(cov_xi, sigma_px, condition)``, condition
    the condition number of J with unit-norm columns (unit-free).
    """
    J = projection_jacobian(camera, T_cam_obj, P_obj)  # (2N, 6)
    if sigma_px is None:
        r = (camera.project_cam(geo.transform_points(T_cam_obj, P_obj)) - uv).ravel()
        sigma_px = float(np.sqrt(r @ r / max(len(r) - 6, 1)))
    norms = np.linalg.norm(J, axis=0)
    sv = np.linalg.svd(J / np.where(norms > 0, norms, 1.0), compute_uv=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    cov = sigma_px**2 * np.linalg.pinv(J.T @ J)
    return cov, float(sigma_px), condition


def reprojection_rms_px(
    camera: Camera, T_cam_obj: np.ndarray, P_obj: np.ndarray, uv: np.ndarray
) -> float:
    """RMS pixel distance between ``uv`` (N, 2) and ``P_obj`` (N, 3) projected at the pose.

    Points behind the camera are projected as OpenCV does (through the plane Z = 0 mirrored),
    so a point-reflected pose has the same error as its twin; cheirality is reported apart.
    """
    P_cam = geo.transform_points(T_cam_obj, P_obj)
    mirrored = np.where(P_cam[:, 2:3] < 0, -P_cam, P_cam)
    d = camera.project_cam(mirrored) - uv
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def _result(method, camera, T, P, x) -> PnPResult:
    Z = geo.transform_points(T, P)[:, 2]
    return PnPResult(method, T, reprojection_rms_px(camera, T, P, x), bool(np.all(Z > 0)), len(P))


def _cv(camera: Camera):
    return camera.K, camera.dist


def solve_pnp_all(
    P_obj, uv, camera: Camera, method: str, T_init: np.ndarray | None = None
) -> list[PnPResult]:
    """Every solution ``method`` returns (``cv2.solvePnPGeneric``), best reprojection first.

    P3P / AP3P give up to four, IPPE two (the planar two-fold ambiguity), the others one.
    ``T_init`` (4, 4) is the starting pose of ``iterative_guess``.
    """
    P, x = check_correspondences(P_obj, uv, method)
    spec = _SPECS[method]
    if method == "colmap":
        return [solve_colmap(P, x, camera)]
    if method == "recommended":
        return [solve_pnp_recommended(P, x, camera)]
    K, dist = _cv(camera)
    kw = {}
    if spec.needs_guess:
        if T_init is None:
            raise PnPError(f"{method} needs T_init, the starting pose")
        r0, t0 = geo.transform_to_rvec_tvec(np.asarray(T_init, dtype=float))
        kw = dict(
            rvec=r0.reshape(3, 1).copy(), tvec=t0.reshape(3, 1).copy(), useExtrinsicGuess=True
        )
    try:
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(P, x, K, dist, flags=spec.flag, **kw)
    except cv2.error as e:
        raise PnPError(f"{method} on {len(P)} points: OpenCV refused: {e}") from e
    # OpenCV's P3P returns NaN poses for some configurations (e.g. four points of one small
    # rectangle) instead of failing: drop them, never hand on a silently wrong pose
    out = [
        _result(method, camera, geo.rvec_tvec_to_transform(r, t), P, x)
        for r, t in zip(rvecs, tvecs, strict=True)
        if np.isfinite(r).all() and np.isfinite(t).all()
    ]
    if not out:
        raise PnPError(f"{method}: OpenCV found no finite pose from {len(P)} points")
    return sorted(out, key=lambda r: r.reproj_rms_px)


def solve_pnp(
    P_obj, uv, camera: Camera, method: str = "recommended", T_init: np.ndarray | None = None
) -> PnPResult:
    """The pose ``method`` returns (for several solutions, the lowest reprojection error).

    Raises PnPError on bad input or when the method finds no pose.
    """
    sols = solve_pnp_all(P_obj, uv, camera, method, T_init)
    if not sols:
        raise PnPError(f"{method}: no pose from {len(np.asarray(P_obj))} points")
    return sols[0]


def colmap_camera(camera: Camera) -> pycolmap.Camera:
    """The pycolmap camera of ``camera``: COLMAP puts pixel (0, 0)'s centre at (0.5, 0.5),
    so its principal point is OpenCV's plus half a pixel (image points get the same shift)."""
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5
    k1, k2, p1, p2, k3 = camera.dist
    if k3 == 0.0:
        return pycolmap.Camera(
            model="OPENCV",
            width=camera.width,
            height=camera.height,
            params=[fx, fy, cx, cy, k1, k2, p1, p2],
        )
    # FULL_OPENCV is the rational model; with k4 = k5 = k6 = 0 it is OpenCV's plumb bob
    return pycolmap.Camera(
        model="FULL_OPENCV",
        width=camera.width,
        height=camera.height,
        params=[fx, fy, cx, cy, k1, k2, p1, p2, k3, 0.0, 0.0, 0.0],
    )


def solve_colmap(P_obj, uv, camera: Camera, max_error_px: float = 12.0, seed: int = 0) -> PnPResult:
    """``pycolmap.estimate_and_refine_absolute_pose`` (P3P LO-RANSAC + refinement).

    ``seed`` fixes COLMAP's RANSAC draws so that results repeat.
    """
    P, x = check_correspondences(P_obj, uv, "colmap")
    opts = pycolmap.AbsolutePoseEstimationOptions()
    opts.ransac.max_error = float(max_error_px)
    opts.ransac.random_seed = int(seed)
    ref = pycolmap.AbsolutePoseRefinementOptions()
    # COLMAP refines under a robust (Cauchy) loss of scale 1 px and stops at a loose gradient
    # tolerance; a large scale makes it least squares, the same cost as OpenCV's LM
    ref.gradient_tolerance = 1e-12
    ref.loss_function_scale = 1e4
    ans = pycolmap.estimate_and_refine_absolute_pose(x + 0.5, P, colmap_camera(camera), opts, ref)
    if ans is None:
        raise PnPError(f"colmap: no pose from {len(P)} points")
    T = np.eye(4)
    T[:3] = np.asarray(ans["cam_from_world"].matrix())
    return _result("colmap", camera, T, P, x)


def solve_pnp_recommended(P_obj, uv, camera: Camera, sigma_px: float | None = None) -> PnPResult:
    """The docking estimator: global candidates, LM refinement, cheirality, least error.

    Candidates come from SQPnP (a globally optimal solver with no planar special case), EPnP,
    and for coplanar points both IPPE solutions (the planar two-fold ambiguity); each is
    refined with ``cv2.solvePnPRefineLM`` (the maximum-likelihood pose under Gaussian pixel
    noise); any pose with a point at or behind the camera is rejected; the least reprojection
    error wins. The result carries the pose's covariance ``cov_xi`` (6, 6), the pixel std it
    is scaled by (``sigma_px``, else the residual's estimate) and the Jacobian's
    ``condition`` (:func:`pose_covariance`), so that a caller can refuse a pose less certain
    than it needs (``result.std_of(...)``).

    Raises PnPError when the points cannot fix a pose (:func:`check_determined`: fewer than 4
    distinct points or pixels, nearly collinear ones, pixels in another scale), when no
    candidate lies in front of the camera, or when the pose's condition exceeds
    :data:`MAX_CONDITION`.
    """
    P, x = check_correspondences(P_obj, uv, "recommended")
    check_determined(P, x, camera, "recommended")
    K, dist = _cv(camera)
    cands = []
    methods = ["sqpnp", "epnp"]
    if np.linalg.svd(P - P.mean(axis=0), compute_uv=False)[2] < _COPLANAR_TOL * np.abs(P).max():
        methods.append("ippe")
    for m in methods:
        try:
            _, rvecs, tvecs, _ = cv2.solvePnPGeneric(P, x, K, dist, flags=_SPECS[m].flag)
        except cv2.error:
            continue
        cands += list(zip(rvecs, tvecs, strict=True))
    best = None
    for r, t in cands:
        r, t = cv2.solvePnPRefineLM(P, x, K, dist, r.copy(), t.copy())
        res = _result("recommended", camera, geo.rvec_tvec_to_transform(r, t), P, x)
        if res.in_front and (best is None or res.reproj_rms_px < best.reproj_rms_px):
            best = res
    if best is None:
        raise PnPError(
            f"recommended: none of {len(cands)} candidate poses from {len(P)} points "
            "has every point in front of the camera"
        )
    best.cov_xi, best.sigma_px, best.condition = pose_covariance(
        camera, best.T_cam_obj, P, x, sigma_px
    )
    if not best.condition <= MAX_CONDITION:
        raise PnPError(
            f"recommended: the pose from {len(P)} points is not determined (its "
            f"Jacobian's condition number {best.condition:.3g} exceeds "
            f"{MAX_CONDITION:g})"
        )
    return best


def is_point_reflected(T_cam_obj: np.ndarray, P_obj: np.ndarray) -> bool:
    """Whether a pose puts the object's centroid behind the camera (solvePnP's 'sign flip')."""
    return bool(geo.transform_points(T_cam_obj, np.asarray(P_obj).mean(axis=0))[2] < 0)


def point_reflected_twin(T_cam_obj: np.ndarray) -> np.ndarray:
    """The pose that maps every point of the plane z = 0 to minus itself in the camera frame.

    ``R diag(-1, -1, 1)`` is a proper rotation and ``-t`` reflects the origin, so coplanar
    points (z = 0) project to the same pixels from behind the camera: the twin OpenCV's
    ITERATIVE lands on when it flips all three signs of ``tvec``.
    """
    T = np.asarray(T_cam_obj, dtype=float).copy()
    T[:3, :3] = T[:3, :3] @ np.diag([-1.0, -1.0, 1.0])
    T[:3, 3] = -T[:3, 3]
    return T


# ---------------------------------------------------------------------- Cramer-Rao bound
def projection_jacobian(camera: Camera, T_cam_obj: np.ndarray, P_obj: np.ndarray) -> np.ndarray:
    """d(uv)/d(xi) of distorted pixels w.r.t. a left perturbation ``exp(xi) T_cam_obj``.

    ``xi = (omega, v)`` in the camera frame. Returns (2N, 6), rows ``u0, v0, u1, ...``.
    """
    P_cam = geo.transform_points(T_cam_obj, P_obj)  # (N, 3)
    X, Y, Z = P_cam.T
    xn = P_cam[:, :2] / Z[:, None]
    n = len(P_cam)
    dxn = np.zeros((n, 2, 3))  # d(xn)/d(P_cam)
    dxn[:, 0, 0] = 1 / Z
    dxn[:, 0, 2] = -X / Z**2
    dxn[:, 1, 1] = 1 / Z
    dxn[:, 1, 2] = -Y / Z**2
    dP = np.zeros((n, 3, 6))  # d(P_cam)/d(xi): omega x P + v
    for i in range(n):
        dP[i, :, :3] = -geo.hat(P_cam[i])
        dP[i, :, 3:] = np.eye(3)
    J = camera.K[:2, :2] @ _distort_jacobian(xn, camera.dist) @ dxn @ dP  # (N, 2, 6)
    return J.reshape(2 * n, 6)


def pose_fisher(
    camera: Camera, T_cam_obj: np.ndarray, P_obj: np.ndarray, sigma_px: float
) -> np.ndarray:
    """Fisher information (6, 6) of the pose perturbation for i.i.d. Gaussian pixel noise."""
    if not sigma_px > 0:
        raise ValueError(f"sigma_px must be > 0, got {sigma_px}")
    J = projection_jacobian(camera, T_cam_obj, P_obj)
    return J.T @ J / sigma_px**2


def crlb(
    camera: Camera,
    T_cam_obj: np.ndarray,
    P_obj: np.ndarray,
    sigma_px: float,
    quantities: Callable[[np.ndarray], np.ndarray],
    step: float = 1e-6,
) -> np.ndarray:
    """Cramer-Rao lower bound on the standard deviations of ``quantities(T_cam_obj)`` (k,).

    ``quantities`` maps a pose (4, 4) to k numbers (e.g. lateral, range, yaw); its Jacobian
    w.r.t. the pose is taken by central differences (it is cheap and smooth), the projection's
    analytically. Returns the bound on each quantity's standard deviation, same units.
    """
    F = pose_fisher(camera, T_cam_obj, P_obj, sigma_px)
    G = _quantity_jacobian(T_cam_obj, quantities, step)
    cov = G @ np.linalg.solve(F, G.T)
    return np.sqrt(np.diag(cov))


def _quantity_jacobian(T_cam_obj: np.ndarray, quantities, step: float) -> np.ndarray:
    """(k, 6) d quantities / d xi at ``T_cam_obj`` by central differences (left
    perturbation ``exp(xi) T_cam_obj``)."""
    q0 = np.asarray(quantities(T_cam_obj), dtype=float)
    G = np.zeros((q0.size, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = step
        qp = np.asarray(quantities(geo.exp_se3(e) @ T_cam_obj))
        qm = np.asarray(quantities(geo.exp_se3(-e) @ T_cam_obj))
        G[:, j] = (qp - qm) / (2 * step)
    return G
