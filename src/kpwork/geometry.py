"""Rigid-body geometry: so(3) and SE(3) in the notation of Modern Robotics.

Pure numpy. ``T_a_b`` is a 4x4 homogeneous transform mapping coordinates in frame b into
frame a (``p_a = T_a_b @ p_b``). Twists are ordered ``(omega, v)`` as in Modern Robotics.

scipy.spatial.transform covers SO(3) but not SE(3) exp/log, hat/vee of twists or the adjoint
that the kinematics stages need, so this small module holds them; SO(3) results are tested
against scipy.
"""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def hat(w: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix of a 3-vector.

    Parameters
    ----------
    w : (3,) array

    Returns
    -------
    (3, 3) array ``W`` with ``W @ x == np.cross(w, x)``.
    """
    w = np.asarray(w, dtype=float)
    if w.shape != (3,):
        raise ValueError(f"hat expects a 3-vector, got shape {w.shape}")
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(W: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat`: the 3-vector of a skew-symmetric (3, 3) matrix."""
    W = np.asarray(W, dtype=float)
    if W.shape != (3, 3):
        raise ValueError(f"vee expects a (3, 3) matrix, got shape {W.shape}")
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def hat_twist(xi: np.ndarray) -> np.ndarray:
    """4x4 se(3) matrix of a twist ``xi = (omega, v)`` (6,)."""
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (6,):
        raise ValueError(f"hat_twist expects a 6-vector (omega, v), got shape {xi.shape}")
    X = np.zeros((4, 4))
    X[:3, :3] = hat(xi[:3])
    X[:3, 3] = xi[3:]
    return X


def vee_twist(X: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat_twist`: (4, 4) se(3) matrix -> twist (6,) ``(omega, v)``."""
    X = np.asarray(X, dtype=float)
    if X.shape != (4, 4):
        raise ValueError(f"vee_twist expects a (4, 4) matrix, got shape {X.shape}")
    return np.concatenate([vee(X[:3, :3]), X[:3, 3]])


def exp_so3(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector ``w`` (3,) in rad (Rodrigues' formula)."""
    w = np.asarray(w, dtype=float)
    theta = np.linalg.norm(w)
    W = hat(w)
    if theta < 1e-8:  # second-order Taylor expansion keeps orthogonality to ~1e-16
        return np.eye(3) + W + 0.5 * W @ W
    return np.eye(3) + np.sin(theta) / theta * W + (1 - np.cos(theta)) / theta**2 * W @ W


def log_so3(R: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) of a rotation matrix, angle in [0, pi].

    Raises ``ValueError`` when ``R`` is not a rotation matrix (tolerance 1e-6).
    """
    R = _check_rotation(R)
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos)
    if theta < 1e-8:
        return vee(R - R.T) / 2.0
    if np.pi - theta < 1e-4:
        # Near pi the antisymmetric part vanishes; take the axis from R + I (largest column).
        B = (R + np.eye(3)) / 2.0
        i = int(np.argmax(np.diag(B)))
        axis = B[:, i] / np.sqrt(max(B[i, i], _EPS))
        # resolve the sign so that small antisymmetric parts agree
        s = vee(R - R.T)
        if np.dot(s, axis) < 0:
            axis = -axis
        return axis / np.linalg.norm(axis) * theta
    return theta / (2.0 * np.sin(theta)) * vee(R - R.T)


def _left_jacobian_so3(w: np.ndarray) -> np.ndarray:
    """Left Jacobian V of SO(3): ``exp(hat_twist(w, v))`` translation is ``V @ v``."""
    theta = np.linalg.norm(w)
    W = hat(w)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * W + W @ W / 6.0
    return (
        np.eye(3) + (1 - np.cos(theta)) / theta**2 * W + (theta - np.sin(theta)) / theta**3 * W @ W
    )


def exp_se3(xi: np.ndarray) -> np.ndarray:
    """Homogeneous transform (4, 4) of the twist ``xi = (omega, v)`` (6,) applied for unit time."""
    xi = np.asarray(xi, dtype=float)
    if xi.shape != (6,):
        raise ValueError(f"exp_se3 expects a 6-vector (omega, v), got shape {xi.shape}")
    T = np.eye(4)
    T[:3, :3] = exp_so3(xi[:3])
    T[:3, 3] = _left_jacobian_so3(xi[:3]) @ xi[3:]
    return T


def log_se3(T: np.ndarray) -> np.ndarray:
    """Twist (6,) ``(omega, v)`` with ``exp_se3(log_se3(T)) == T``; rotation angle in [0, pi]."""
    T = _check_transform(T)
    w = log_so3(T[:3, :3])
    v = np.linalg.solve(_left_jacobian_so3(w), T[:3, 3])
    return np.concatenate([w, v])


def make_transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4x4 transform from a rotation (3, 3) and a translation (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(t, dtype=float).reshape(3)
    return T


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform: ``inverse(T_a_b) == T_b_a`` (uses R^T, not a matrix solve)."""
    T = np.asarray(T, dtype=float)
    R, t = T[:3, :3], T[:3, 3]
    return make_transform(R.T, -R.T @ t)


def compose(*Ts: np.ndarray) -> np.ndarray:
    """Product ``T_1 @ T_2 @ ...``: ``compose(T_a_b, T_b_c) == T_a_c``."""
    out = np.eye(4)
    for T in Ts:
        out = out @ np.asarray(T, dtype=float)
    return out


def adjoint(T: np.ndarray) -> np.ndarray:
    """6x6 adjoint of ``T_a_b``: maps a twist ``(omega, v)`` in frame b to frame a."""
    T = np.asarray(T, dtype=float)
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[3:, :3] = hat(p) @ R
    return Ad


def transform_points(T_a_b: np.ndarray, P_b: np.ndarray) -> np.ndarray:
    """Map points (N, 3) in frame b into frame a."""
    P_b = np.asarray(P_b, dtype=float)
    return P_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def rvec_tvec_to_transform(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    """OpenCV ``(rvec, tvec)`` (object -> camera) to ``T_cam_obj`` (4, 4)."""
    return make_transform(exp_so3(np.asarray(rvec, dtype=float).reshape(3)), tvec)


def transform_to_rvec_tvec(T_cam_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`rvec_tvec_to_transform`: returns ``rvec`` (3,), ``tvec`` (3,)."""
    return log_so3(T_cam_obj[:3, :3]), np.asarray(T_cam_obj[:3, 3], dtype=float).copy()


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Geodesic angle between two rotations, in degrees."""
    R = np.asarray(R_a, dtype=float).T @ np.asarray(R_b, dtype=float)
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` of an OpenCV camera (x right, y down, z ahead) at ``eye`` facing ``target``.

    World and camera frames both right-handed; image up is as close to ``up`` as possible.

    Raises ``ValueError`` when ``eye == target`` or the viewing direction is parallel to ``up``.
    """
    eye, target, up = (np.asarray(a, dtype=float) for a in (eye, target, up))
    z = target - eye
    if np.linalg.norm(z) < _EPS:
        raise ValueError(f"look_at: eye {eye} and target {target} coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)  # = cross(-up, z): image y (down) opposes up, and x = y cross z
    if np.linalg.norm(x) < 1e-9:
        raise ValueError(f"look_at: viewing direction {z} is parallel to up {up}")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.column_stack([x, y, z]), eye)


def _check_rotation(R: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f"expected a (3, 3) rotation, got shape {R.shape}")
    if np.abs(R.T @ R - np.eye(3)).max() > tol or np.linalg.det(R) < 0:
        raise ValueError("matrix is not a rotation (R^T R != I or det < 0)")
    return R


def _check_transform(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"expected a (4, 4) transform, got shape {T.shape}")
    _check_rotation(T[:3, :3])
    if np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9:
        raise ValueError(f"last row of a transform must be [0, 0, 0, 1], got {T[3]}")
    return T
