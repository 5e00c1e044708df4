"""The pinhole camera with OpenCV lens distortion, and its conversion to pybullet matrices.

Conventions (binding for the whole workbook): OpenCV camera frame (x right, y down, z
forward); pixel (0, 0) is the *centre* of the top-left pixel; distortion ``(k1, k2, p1, p2, k3)``
is OpenCV's plumb-bob model, ``(k1, k2, p1, p2, k3, k4, k5, k6)`` its rational model (radial
factor ``(1 + k1 r^2 + k2 r^4 + k3 r^6) / (1 + k4 r^2 + k5 r^4 + k6 r^6)``, OpenCV's
``CALIB_RATIONAL_MODEL``). ``T_cam_world`` maps world coordinates into the camera frame (the
seeds' ``g_cw``).

Projection and distortion are written in numpy rather than called through ``cv2.projectPoints``
so that they batch over any leading shape and so that later stages get analytic Jacobians;
tests check them against OpenCV. This module is the only place that builds or reads pybullet
view and projection matrices.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import geometry as geo
from .fileio import atomic_write_text

# OpenGL eye frame (x right, y up, z backward) from the OpenCV camera frame.
_CV_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])

# Where pybullet's TinyRenderer samples a pixel, in OpenGL window coordinates (origin at the
# bottom-left image corner, y up): column i at x_w = i + _SAMPLE_X, image row r (from the top)
# at y_w = H - r - _SAMPLE_Y_FROM_TOP. OpenGL would sample pixel centres (0.5, 0.5); the
# TinyRenderer samples at integer window coordinates with its rows flipped, which shows up
# as a (+0.5, -0.5) px slip of rendered points if ignored (measured: tests/test_camera.py
# renders spheres and compares their mask centroids with Camera.project).
_SAMPLE_X = 0.0
_SAMPLE_Y_FROM_TOP = 1.0

# How far T_cam_world's rotation may be from orthonormal (and its last row from (0, 0, 0, 1)):
# a JSON round trip or pybullet's float32 view matrix stays far below it, a hand-edited or
# scaled matrix does not.
RIGID_TOL = 1e-6

# The fields a camera file must hold: a missing `dist` or `T_cam_world` is an error, not zero
# distortion or the identity pose (either would render a plausible, wrong dataset).
REQUIRED_FIELDS = ("K", "dist", "width", "height", "T_cam_world")

# Distortion models by their number of terms, named as ROS camera_info names them.
DISTORTION_MODELS = {5: "plumb_bob", 8: "rational_polynomial"}


class CameraError(ValueError):
    """A camera that cannot project: the message names the field (and the file, on load)."""


@dataclass
class Camera:
    """A calibrated camera.

    Attributes
    ----------
    K : (3, 3) intrinsic matrix in pixels.
    dist : (5,) OpenCV distortion ``(k1, k2, p1, p2, k3)``, or (8,) the rational model
        ``(k1, k2, p1, p2, k3, k4, k5, k6)``. Up to 5 given terms are padded with zeros to 5,
        6 to 8 terms to 8.
    width, height : image size in pixels.
    T_cam_world : (4, 4) transform from world to camera coordinates.
    name : free label (for reports and files).
    """

    K: np.ndarray
    dist: np.ndarray = field(default_factory=lambda: np.zeros(5))
    width: int = 640
    height: int = 480
    T_cam_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = "camera"

    def __post_init__(self) -> None:
        # Every check names the field, so that a camera file that fails names file and field
        # (:meth:`load` adds the file).
        self.K = _finite_array(self.name, "K", self.K, (3, 3))
        dist = _finite_array(self.name, "dist", self.dist, None).ravel()
        if dist.size > 8:
            raise CameraError(
                f"Camera {self.name!r}: field 'dist': at most 8 distortion terms "
                f"(OpenCV's rational model), got {dist.size}"
            )
        d = np.zeros(5 if dist.size <= 5 else 8)
        d[: dist.size] = dist
        self.dist = d
        self.T_cam_world = _finite_array(self.name, "T_cam_world", self.T_cam_world, (4, 4))
        self.width = _pixel_count(self.name, "width", self.width)
        self.height = _pixel_count(self.name, "height", self.height)
        K = self.K
        if K[1, 0] != 0.0 or K[2, 0] != 0.0 or K[2, 1] != 0.0 or K[2, 2] != 1.0:
            raise CameraError(
                f"Camera {self.name!r}: field 'K' must be upper triangular with "
                f"last row (0, 0, 1), got {K.tolist()}"
            )
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise CameraError(
                f"Camera {self.name!r}: field 'K': focal lengths must be > 0, "
                f"got fx={K[0, 0]}, fy={K[1, 1]}"
            )
        T = self.T_cam_world
        R = T[:3, :3]
        err = max(
            float(np.abs(R.T @ R - np.eye(3)).max()),
            float(np.abs(T[3] - [0.0, 0.0, 0.0, 1.0]).max()),
        )
        if err > RIGID_TOL or np.linalg.det(R) <= 0:
            raise CameraError(
                f"Camera {self.name!r}: field 'T_cam_world' is not a rigid "
                f"transform (|R^T R - I|, last row off (0, 0, 0, 1) by {err:.3g} "
                f"> {RIGID_TOL:g}, det R = {np.linalg.det(R):.6g})"
            )

    # ------------------------------------------------------------------ basic properties
    @property
    def fx(self) -> float:
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        return float(self.K[1, 2])

    @property
    def T_world_cam(self) -> np.ndarray:
        return geo.inverse(self.T_cam_world)

    @property
    def distortion_model(self) -> str:
        """``"plumb_bob"`` (5 terms) or ``"rational_polynomial"`` (8 terms), ROS's names."""
        return DISTORTION_MODELS[self.dist.size]

    @property
    def has_distortion(self) -> bool:
        return bool(np.any(self.dist != 0.0))

    def copy(self, **changes) -> Camera:
        """A deep copy with some attributes replaced."""
        kw = dict(
            K=self.K.copy(),
            dist=self.dist.copy(),
            width=self.width,
            height=self.height,
            T_cam_world=self.T_cam_world.copy(),
            name=self.name,
        )
        kw.update(changes)
        return Camera(**kw)

    # ------------------------------------------------------------------ projection
    def project(self, P_world: np.ndarray) -> np.ndarray:
        """Project world points (..., 3) to distorted pixels (..., 2).

        Points at or behind the camera plane (Z <= 0) give NaN.
        """
        return self.project_cam(geo.transform_points(self.T_cam_world, P_world))

    def project_cam(self, P_cam: np.ndarray) -> np.ndarray:
        """Project camera-frame points (..., 3) to distorted pixels (..., 2); NaN where Z <= 0."""
        P_cam = np.asarray(P_cam, dtype=float)
        Z = P_cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = np.where(Z[..., None] > 0, P_cam[..., :2] / Z[..., None], np.nan)
        return self._normalized_to_pixels(_distort_normalized(xn, self.dist))

    def distort(self, uv_ideal: np.ndarray) -> np.ndarray:
        """Ideal (pinhole) pixels (..., 2) -> distorted pixels (..., 2) of this camera."""
        return self._normalized_to_pixels(
            _distort_normalized(self._pixels_to_normalized(uv_ideal), self.dist)
        )

    def undistort(self, uv: np.ndarray, iterations: int = 20, tol_px: float = 1e-9) -> np.ndarray:
        """Distorted pixels (..., 2) -> ideal pinhole pixels (..., 2) of the same K.

        Gauss-Newton on the distortion model; converges to ``tol_px`` wherever the model is
        invertible (monotone over the image). Points where it did not converge come back NaN.
        """
        xn = _undistort_normalized(
            self._pixels_to_normalized(uv), self.dist, iterations, tol_px / max(self.fx, self.fy)
        )
        return self._normalized_to_pixels(xn)

    def normalize(self, uv: np.ndarray) -> np.ndarray:
        """Distorted pixels (..., 2) -> undistorted normalized coordinates (X/Z, Y/Z), (..., 2)."""
        return _undistort_normalized(self._pixels_to_normalized(uv), self.dist, 20, 1e-12)

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """Distorted pixels (..., 2) and camera-frame depth Z (...) in m -> world points (...,3)."""
        xn = self.normalize(uv)
        depth = np.asarray(depth, dtype=float)
        P_cam = np.concatenate([xn * depth[..., None], depth[..., None]], axis=-1)
        return geo.transform_points(self.T_world_cam, P_cam)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Unit bearing vectors (..., 3) in the camera frame for distorted pixels (..., 2)."""
        xn = self.normalize(uv)
        r = np.concatenate([xn, np.ones_like(xn[..., :1])], axis=-1)
        return r / np.linalg.norm(r, axis=-1, keepdims=True)

    def _pixels_to_normalized(self, uv: np.ndarray) -> np.ndarray:
        uv = np.asarray(uv, dtype=float)
        K = self.K
        y = (uv[..., 1] - K[1, 2]) / K[1, 1]
        x = (uv[..., 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
        return np.stack([x, y], axis=-1)

    def _normalized_to_pixels(self, xn: np.ndarray) -> np.ndarray:
        K = self.K
        u = K[0, 0] * xn[..., 0] + K[0, 1] * xn[..., 1] + K[0, 2]
        v = K[1, 1] * xn[..., 1] + K[1, 2]
        return np.stack([u, v], axis=-1)

    # ------------------------------------------------------------------ pybullet
    def pybullet_view_matrix(self) -> list[float]:
        """pybullet/OpenGL view matrix (16 floats, column-major) of this camera's pose."""
        V = _CV_TO_GL @ self.T_cam_world
        return V.flatten(order="F").tolist()

    def pybullet_projection_matrix(self, near: float = 0.01, far: float = 10.0) -> list[float]:
        """pybullet/OpenGL projection matrix (16 floats, column-major) of the pinhole part of K.

        Matched to where the TinyRenderer samples pixels (see ``_SAMPLE_X``), so that a point
        rendered by pybullet lands where :meth:`project` puts it when the camera has no
        distortion (checked in tests/test_camera.py). Distortion cannot be expressed by an OpenGL
        projection; :mod:`kpwork.render` applies it by resampling.
        """
        if not 0 < near < far:
            raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
        if abs(self.K[0, 1]) > 1e-12:
            raise ValueError("pybullet projection cannot represent a skewed K (K[0, 1] != 0)")
        W, H = self.width, self.height
        fx, fy, cx, cy = self.fx, self.fy, self.cx, self.cy
        P = np.array(
            [
                [2 * fx / W, 0.0, 1.0 - 2 * (cx + _SAMPLE_X) / W, 0.0],
                [0.0, 2 * fy / H, 2 * (cy + _SAMPLE_Y_FROM_TOP) / H - 1.0, 0.0],
                [0.0, 0.0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )
        return P.flatten(order="F").tolist()

    @classmethod
    def from_pybullet(
        cls, view_matrix, projection_matrix, width: int, height: int, name: str = "camera"
    ) -> Camera:
        """Inverse of :meth:`pybullet_view_matrix` / :meth:`pybullet_projection_matrix`.

        Accepts any pybullet matrices (e.g. from ``computeViewMatrix`` and
        ``computeProjectionMatrixFOV``); the result has no distortion.
        """
        V = np.asarray(view_matrix, dtype=float).reshape(4, 4, order="F")
        P = np.asarray(projection_matrix, dtype=float).reshape(4, 4, order="F")
        if abs(P[3, 2] + 1.0) > 1e-6 or abs(P[3, 3]) > 1e-6:
            raise ValueError("projection matrix is not a perspective OpenGL projection")
        W, H = int(width), int(height)
        fx = P[0, 0] * W / 2.0
        fy = P[1, 1] * H / 2.0
        cx = (1.0 - P[0, 2]) * W / 2.0 - _SAMPLE_X
        cy = (P[1, 2] + 1.0) * H / 2.0 - _SAMPLE_Y_FROM_TOP
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        return cls(K=K, width=W, height=H, T_cam_world=_CV_TO_GL @ V, name=name)

    # ------------------------------------------------------------------ derived cameras
    def scaled(self, s: float) -> Camera:
        """The same camera at an image ``s`` times larger in each axis (pixel-centre exact)."""
        K = self.K.copy()
        K[0, 0] *= s
        K[1, 1] *= s
        K[0, 1] *= s
        K[0, 2] = s * (K[0, 2] + 0.5) - 0.5
        K[1, 2] = s * (K[1, 2] + 0.5) - 0.5
        return self.copy(K=K, width=round(self.width * s), height=round(self.height * s))

    def crop(self, x0: int, y0: int, width: int, height: int) -> Camera:
        """The camera of the window ``[x0, x0 + width) x [y0, y0 + height)`` of this image.

        Pixel (u, v) of the crop is pixel (u + x0, v + y0) here; the distortion is the same
        function of normalized coordinates, so the crop sees exactly what this camera sees.
        """
        if width < 1 or height < 1:
            raise ValueError(f"crop size must be positive, got {width}x{height}")
        K = self.K.copy()
        K[0, 2] -= x0
        K[1, 2] -= y0
        return self.copy(K=K, width=int(width), height=int(height))

    # ------------------------------------------------------------------ I/O
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "K": self.K.tolist(),
            "dist": self.dist.tolist(),
            "T_cam_world": self.T_cam_world.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        """The camera of a :meth:`to_dict` dict; every field but ``name`` is required."""
        if not isinstance(d, dict):
            raise CameraError(f"a camera is a JSON object, got {type(d).__name__}")
        missing = [k for k in REQUIRED_FIELDS if k not in d]
        if missing:
            raise CameraError(f"camera lacks field(s) {missing}")
        return cls(
            K=d["K"],
            dist=d["dist"],
            width=d["width"],
            height=d["height"],
            T_cam_world=d["T_cam_world"],
            name=d.get("name", "camera"),
        )

    def save(self, path: str | Path) -> None:
        """Write the camera JSON atomically."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2))

    @classmethod
    def load(cls, path: str | Path) -> Camera:
        """Read and validate a camera JSON; :class:`CameraError` names the file and field."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise CameraError(f"cannot read camera JSON {path}: {e}") from e
        try:
            return cls.from_dict(d)
        except (ValueError, TypeError) as e:
            raise CameraError(f"bad camera JSON {path}: {e}") from e


def _finite_array(name: str, field_name: str, value, shape) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
        if shape is not None:
            a = a.reshape(shape)
    except (TypeError, ValueError) as e:
        want = "x".join(map(str, shape)) if shape else "numbers"
        raise CameraError(f"Camera {name!r}: field {field_name!r} is not {want}: {e}") from e
    if not np.all(np.isfinite(a)):
        raise CameraError(
            f"Camera {name!r}: field {field_name!r} holds non-finite values: {a.tolist()}"
        )
    return a


def _pixel_count(name: str, field_name: str, value) -> int:
    # An image size is a whole number: 640.9 is a typo, not 640 (int() would truncate it).
    try:
        f = float(value)
    except (TypeError, ValueError) as e:
        raise CameraError(
            f"Camera {name!r}: field {field_name!r} is not a number: {value!r}"
        ) from e
    if isinstance(value, bool) or not np.isfinite(f) or f != int(f) or f <= 0:
        raise CameraError(
            f"Camera {name!r}: field {field_name!r} must be a positive integer "
            f"pixel count, got {value!r}"
        )
    return int(f)


def depth_from_pybullet_buffer(buf: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric camera-frame depth Z (m) from pybullet's non-linear depth buffer in [0, 1]."""
    buf = np.asarray(buf, dtype=float)
    return far * near / (far - (far - near) * buf)


def _radial(r2: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The radial factor of the rational model and its derivative in r^2."""
    k1, k2, _, _, k3, k4, k5, k6 = dist
    a = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    b = 1 + r2 * (k4 + r2 * (k5 + r2 * k6))
    da = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    db = k4 + r2 * (2 * k5 + 3 * k6 * r2)
    return a / b, (da * b - a * db) / (b * b)


def _distort_normalized(xn: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """OpenCV plumb-bob (5 terms) or rational (8 terms) distortion of normalized coordinates
    (..., 2)."""
    x, y = xn[..., 0], xn[..., 1]
    r2 = x * x + y * y
    if len(dist) == 8:
        radial = _radial(r2, dist)[0]
        p1, p2 = dist[2], dist[3]
    else:  # the 5-term expression as it always was, so that its figures stay bit-identical
        k1, k2, p1, p2, k3 = dist
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    return np.stack([xd, yd], axis=-1)


def _distort_jacobian(xn: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """d(distorted)/d(normalized), shape (..., 2, 2)."""
    x, y = xn[..., 0], xn[..., 1]
    r2 = x * x + y * y
    if len(dist) == 8:
        radial, dradial_dr2 = _radial(r2, dist)
        p1, p2 = dist[2], dist[3]
    else:
        k1, k2, p1, p2, k3 = dist
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        dradial_dr2 = k1 + r2 * (2 * k2 + 3 * k3 * r2)
    J = np.empty(xn.shape[:-1] + (2, 2))
    J[..., 0, 0] = radial + 2 * x * x * dradial_dr2 + 2 * p1 * y + 6 * p2 * x
    J[..., 0, 1] = 2 * x * y * dradial_dr2 + 2 * p1 * x + 2 * p2 * y
    J[..., 1, 0] = 2 * x * y * dradial_dr2 + 2 * p1 * x + 2 * p2 * y
    J[..., 1, 1] = radial + 2 * y * y * dradial_dr2 + 6 * p1 * y + 2 * p2 * x
    return J


def _undistort_normalized(
    xd: np.ndarray, dist: np.ndarray, iterations: int, tol: float
) -> np.ndarray:
    # Gauss-Newton rather than cv2.undistortPoints' fixed-point loop: it converges to machine
    # precision in a few steps even for strong distortion and batches over any shape.
    xd = np.asarray(xd, dtype=float)
    if not np.any(dist):
        return xd.copy()
    x = xd.copy()
    for _ in range(iterations):
        r = _distort_normalized(x, dist) - xd
        J = _distort_jacobian(x, dist)
        step = np.linalg.solve(J, r[..., None])[..., 0]
        x = x - step
        if np.nanmax(np.abs(step), initial=0.0) < tol:
            break
    bad = np.abs(_distort_normalized(x, dist) - xd).max(axis=-1) > max(tol * 10, 1e-9)
    x[bad] = np.nan
    return x
