"""Product-of-exponentials (POE) kinematics of a robot's keypoints (seed 002 eqs. 4.12-4.23).

Modern Robotics notation: ``Slist`` (6, n) holds the screw axes ``(omega, v)`` of the active
joints *in the base frame at the home configuration* (all active joints at 0, held joints at
their held values); ``M`` (K, 4, 4) holds the home poses of the K keypoint frames in the base
frame; ``thetalist`` (n,) are the active joint angles in rad. The pose of keypoint k is

    T_base_kp_k(theta) = exp([S_1] theta_1) ... exp([S_a] theta_a) M_k

where joints 1..a are the active joints that move keypoint k's link (seed 002 eq. 4.22). A
keypoint is a marker centre, a fixed offset from its link's joint (seed 002 §4.4.2), so ``M_k``
already carries that offset: no joint-centre assumption is made anywhere.

The chain is read from the robot loaded in pybullet at its home configuration, so it follows
whatever URDF a :class:`~kpwork.robots.RobotSpec` names; tests check it against pybullet's
``getLinkState`` over random configurations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from . import geometry as geo
from .camera import Camera
from .robots import PybulletRobot, RobotError, RobotSpec


@dataclass(frozen=True)
class PoeChain:
    """POE model of a serial robot's keypoints.

    Attributes
    ----------
    names : (K,) keypoint names (the spec's marker names, in spec order).
    joint_names : (n,) active joint names, root to tip.
    Slist : (6, n) screw axes ``(omega, v)``, base frame, home configuration.
    M : (K, 4, 4) home pose of each keypoint frame in the base frame (``T_base_kp`` at q=0).
    last_joint : (K,) index of the last active joint that moves keypoint k (-1: none).
    lower, upper : (n,) URDF joint limits, rad.
    """

    names: tuple[str, ...]
    joint_names: tuple[str, ...]
    Slist: np.ndarray
    M: np.ndarray
    last_joint: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @property
    def dof(self) -> int:
        return self.Slist.shape[1]

    @property
    def n_keypoints(self) -> int:
        return self.M.shape[0]

    @property
    def moves(self) -> np.ndarray:
        """(K, n) bool: joint j moves keypoint k."""
        return np.arange(self.dof)[None, :] <= self.last_joint[:, None]

    @property
    def _omega(self) -> np.ndarray:  # (n, 3) unit axes
        return self.Slist[:3].T

    @property
    def _q_axis(self) -> np.ndarray:  # (n, 3) a point on each axis: v = -omega x q
        w, v = self.Slist[:3].T, self.Slist[3:].T
        return np.cross(w, v)  # for |w| = 1 and q orthogonal to w: w x (-w x q) = q


def chain_from_spec(spec: RobotSpec) -> PoeChain:
    """Build the POE chain of ``spec``'s active joints and marker keypoints from its URDF.

    Raises
    ------
    RobotError
        An active joint that is not revolute, or active joints that are not one serial chain
        in ``spec.active_joints`` order (a keypoint moved by joint j but not by an earlier one).
    """
    client = pb.connect(pb.DIRECT)
    try:
        robot = PybulletRobot(spec, client)
        robot.set_q(np.zeros(spec.dof))
        T_base_world = geo.inverse(spec.T_world_base)
        body = robot.body
        # parent of every link index, to find which active joints move which link
        parent = {}
        infos = {}
        for j in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, j, physicsClientId=client)
            parent[j] = info[16]
            infos[info[1].decode()] = info
        active_idx = []
        S, lower, upper = [], [], []
        for name in spec.active_joints:
            info = infos[name]
            if info[2] != pb.JOINT_REVOLUTE:
                raise RobotError(
                    f"robot {spec.name!r}: active joint {name!r} is not revolute "
                    f"(pybullet type {info[2]}); only revolute joints are modelled"
                )
            j = info[0]
            active_idx.append(j)
            # pybullet's joint axis is given in the child link frame (the URDF joint frame)
            T_base_link = T_base_world @ robot.T_world_link(info[12].decode())
            w = T_base_link[:3, :3] @ np.asarray(info[13], dtype=float)
            w /= np.linalg.norm(w)
            q = T_base_link[:3, 3]
            S.append(np.concatenate([w, -np.cross(w, q)]))
            lower.append(info[8])
            upper.append(info[9])

        def ancestors(link: int) -> set[int]:
            out = set()
            while link >= 0:
                out.add(link)  # joint index == child link index in pybullet
                link = parent[link]
            return out

        M, last = [], []
        for m in spec.markers:
            li = robot.link_index[m.link]
            anc = ancestors(li)
            moving = [k for k, j in enumerate(active_idx) if j in anc]
            a = max(moving) if moving else -1
            if moving != list(range(a + 1)):
                raise RobotError(
                    f"robot {spec.name!r}: keypoint {m.name!r} on {m.link!r} is "
                    f"moved by active joints {moving}, not a prefix of "
                    f"{list(spec.active_joints)}; only serial chains are modelled"
                )
            M.append(T_base_world @ robot.T_world_link(m.link) @ m.T_link_marker)
            last.append(a)
    finally:
        pb.disconnect(client)
    return PoeChain(
        names=tuple(spec.keypoint_names),
        joint_names=tuple(spec.active_joints),
        Slist=np.array(S).T,
        M=np.array(M),
        last_joint=np.array(last, dtype=int),
        lower=np.array(lower),
        upper=np.array(upper),
    )


def _check_theta(chain: PoeChain, thetalist) -> np.ndarray:
    th = np.asarray(thetalist, dtype=float).ravel()
    if th.shape != (chain.dof,):
        raise ValueError(
            f"thetalist must have {chain.dof} angles "
            f"({', '.join(chain.joint_names)}), "
            f"got shape {np.shape(thetalist)}"
        )
    if not np.all(np.isfinite(th)):
        raise ValueError(f"thetalist has non-finite values: {th}")
    return th


def _prefix_transforms(chain: PoeChain, th: np.ndarray) -> np.ndarray:
    """(n + 1, 4, 4): identity, then exp([S_1]t_1) ... exp([S_j]t_j) for j = 1..n."""
    n = chain.dof
    w, qa = chain._omega, chain._q_axis  # (n, 3)
    s, c = np.sin(th), np.cos(th)
    W = np.zeros((n, 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    R = np.eye(3) + s[:, None, None] * W + (1 - c)[:, None, None] * (W @ W)  # Rodrigues (n,3,3)
    E = np.zeros((n, 4, 4))
    E[:, :3, :3] = R
    E[:, :3, 3] = qa - np.einsum("nij,nj->ni", R, qa)  # rotation about an axis through qa
    E[:, 3, 3] = 1.0
    out = np.empty((n + 1, 4, 4))
    out[0] = np.eye(4)
    for j in range(n):
        out[j + 1] = out[j] @ E[j]
    return out


def fk(chain: PoeChain, thetalist) -> np.ndarray:
    """Keypoint frames ``T_base_kp`` (K, 4, 4) at ``thetalist`` (n,) rad (seed 002 eq. 4.22)."""
    pre = _prefix_transforms(chain, _check_theta(chain, thetalist))
    return pre[chain.last_joint + 1] @ chain.M


def keypoints(chain: PoeChain, thetalist) -> np.ndarray:
    """Keypoint positions ``P_base`` (K, 3) in m at ``thetalist`` (n,) rad."""
    return fk(chain, thetalist)[:, :3, 3]


def keypoint_jacobian(chain: PoeChain, thetalist) -> tuple[np.ndarray, np.ndarray]:
    """Keypoint positions and their analytic Jacobian.

    Returns
    -------
    P_base : (K, 3) keypoint positions, base frame, m.
    J : (K, 3, n) ``dP_base_k / dtheta_j`` in m/rad: ``omega'_j x (P_k - q'_j)`` for each joint
        j that moves k (its axis ``omega'_j`` through ``q'_j`` moved by the joints before it,
        i.e. the space-Jacobian column), zero otherwise.
    """
    return ProjectionModel(Camera(K=np.eye(3)), np.eye(4), chain).keypoints(thetalist)


_EPS = np.zeros((3, 3, 3))  # Levi-Civita symbol: cross products as one einsum
_EPS[0, 1, 2] = _EPS[1, 2, 0] = _EPS[2, 0, 1] = 1.0
_EPS[0, 2, 1] = _EPS[2, 1, 0] = _EPS[1, 0, 2] = -1.0


class ProjectionModel:
    """Keypoint projections of a robot seen by a camera, with their analytic Jacobian.

    Parameters
    ----------
    camera : intrinsics and distortion (its ``T_cam_world`` is not used).
    T_cam_base : (4, 4) base frame -> camera frame.
    chain : the robot's :class:`PoeChain`.

    The chain is moved into the camera frame once here (screw axes ``Ad(T_cam_base) S``, home
    poses ``T_cam_base M``), so a call is a few dozen small numpy operations: the solver calls
    it once per iteration in the real-time tracking path, where numpy's per-call overhead, not
    arithmetic, is the cost.
    """

    def __init__(self, camera: Camera, T_cam_base: np.ndarray, chain: PoeChain) -> None:
        T_cam_base = np.asarray(T_cam_base, dtype=float)
        if T_cam_base.shape != (4, 4):
            raise ValueError(f"T_cam_base must be (4, 4), got {T_cam_base.shape}")
        self.camera, self.chain, self.T_cam_base = camera, chain, T_cam_base
        R, t = T_cam_base[:3, :3], T_cam_base[:3, 3]
        w = chain._omega @ R.T  # (n, 3) joint axes at home, camera frame
        qa = chain._q_axis @ R.T + t  # (n, 3) a point on each
        W = np.einsum("abc,nb->nac", _EPS, w)  # (n, 3, 3) hat(w): hat(w) x = w x x
        self._W, self._W2, self._qa = W, W @ W, qa
        self._w_h = np.concatenate([w, np.zeros((len(w), 1))], axis=1)  # (n, 4) directions
        self._qa_h = np.concatenate([qa, np.ones((len(w), 1))], axis=1)  # (n, 4) points
        self._m_h = (T_cam_base @ chain.M)[:, :, 3]  # (K, 4) home keypoints, camera frame
        self._sel = chain.last_joint + 1  # (K,) index into the prefix products
        self._mask = chain.moves[:, None, :].astype(float)  # (K, 1, n)
        self._E0 = np.zeros((chain.dof, 4, 4))
        self._E0[:, 3, 3] = 1.0
        self._A = camera.K[:2, :2]
        self._c = camera.K[:2, 2]
        self._dist = camera.dist if camera.has_distortion else None
        self._eye3 = np.eye(3)

    def _camera_points(self, th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Keypoints ``P_cam`` (K, 3) m and ``dP_cam/dtheta`` (K, 3, n) m/rad."""
        n = th.size
        s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
        E = self._E0.copy()  # (n, 4, 4) exp([S_j] t_j): rotation about an axis through qa_j
        E[:, :3, :3] = Rj = self._eye3 + s * self._W + (1.0 - c) * self._W2  # Rodrigues
        E[:, :3, 3] = self._qa - np.einsum("nij,nj->ni", Rj, self._qa)
        Tp = np.empty((n + 1, 4, 4))  # prefix products exp([S_1]t_1) ... exp([S_j]t_j)
        Tp[0] = np.eye(4)
        for j in range(n):
            Tp[j + 1] = Tp[j] @ E[j]
        P = np.einsum("kij,kj->ki", Tp[self._sel], self._m_h)[:, :3]  # (K, 3)
        w = np.einsum("nij,nj->ni", Tp[:-1, :3], self._w_h)  # (n, 3) current axes
        qa = np.einsum("nij,nj->ni", Tp[:-1, :3], self._qa_h)  # (n, 3) points on them
        # dP_k/dt_j = w_j x (P_k - qa_j), zero where joint j does not move keypoint k
        J = np.einsum("abc,jb,kjc->kaj", _EPS, w, P[:, None, :] - qa[None, :, :])
        return P, J * self._mask

    def keypoints(self, thetalist) -> tuple[np.ndarray, np.ndarray]:
        """Keypoints ``P_base`` (K, 3) m and ``dP_base/dtheta`` (K, 3, n) m/rad."""
        Pc, Jc = self._camera_points(_check_theta(self.chain, thetalist))
        R, t = self.T_cam_base[:3, :3], self.T_cam_base[:3, 3]
        return (Pc - t) @ R, R.T @ Jc

    def __call__(self, thetalist) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Project at ``thetalist`` (n,) rad.

        Returns
        -------
        uv : (K, 2) distorted pixels (OpenCV convention); NaN where the keypoint is behind
            the camera (Z <= 0).
        Z : (K,) camera-frame depth, m.
        J : (K, 2, n) ``d uv / d theta`` in px/rad (NaN where Z <= 0).
        """
        th = np.asarray(thetalist, dtype=float)
        if th.shape != (self.chain.dof,):
            th = _check_theta(self.chain, thetalist)
        Pc, Jc = self._camera_points(th)
        Z = Pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.where(Z > 0, 1.0 / Z, np.nan)[:, None]
        xn = Pc[:, :2] * inv  # (K, 2)
        dxn = (Jc[:, :2, :] - xn[:, :, None] * Jc[:, 2:, :]) * inv[:, :, None]  # (K, 2, n)
        if self._dist is None:
            return xn @ self._A.T + self._c, Z, self._A @ dxn
        # camera._distort_normalized and its Jacobian, fused (same formulas, tested against it)
        k1, k2, p1, p2, k3 = self._dist
        x, y = xn[:, 0], xn[:, 1]
        xx, yy, xy = x * x, y * y, x * y
        r2 = xx + yy
        radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        drad = k1 + r2 * (2 * k2 + 3 * k3 * r2)
        xd = np.stack(
            [
                x * radial + 2 * p1 * xy + p2 * (r2 + 2 * xx),
                y * radial + p1 * (r2 + 2 * yy) + 2 * p2 * xy,
            ],
            axis=1,
        )
        off = 2 * xy * drad + 2 * p1 * x + 2 * p2 * y
        D = np.stack(
            [
                radial + 2 * xx * drad + 2 * p1 * y + 6 * p2 * x,
                off,
                off,
                radial + 2 * yy * drad + 6 * p1 * y + 2 * p2 * x,
            ],
            axis=1,
        ).reshape(-1, 2, 2)
        return xd @ self._A.T + self._c, Z, (self._A @ D) @ dxn


def project_with_jacobian(
    camera: Camera, T_cam_base: np.ndarray, chain: PoeChain, thetalist
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One-off :class:`ProjectionModel` call: ``(uv (K, 2), Z (K,), J (K, 2, n))``."""
    return ProjectionModel(camera, T_cam_base, chain)(thetalist)


def joint_trajectory(
    lo: np.ndarray,
    hi: np.ndarray,
    n_moving: int,
    n_frames: int,
    fs_hz: float,
    segment_s: float,
    hold_s: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """A smooth joint trajectory with ``n_moving`` joints moving at once (seed 002 Tables 4.2-4.5).

    Each segment picks ``n_moving`` joints at random (all joints take turns when
    ``n_moving`` = 1: "successive actuation"), moves them to new targets drawn in ``[lo, hi]``
    along a cosine (zero-velocity ends) profile lasting ``segment_s``, then holds ``hold_s``.

    Returns
    -------
    (n_frames, n) joint angles, rad, sampled at ``fs_hz``.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = lo.size
    if not 1 <= n_moving <= n:
        raise ValueError(f"n_moving must be in 1..{n}, got {n_moving}")
    if n_frames < 1 or fs_hz <= 0 or segment_s <= 0 or hold_s < 0:
        raise ValueError(
            f"bad trajectory timing: n_frames={n_frames}, fs_hz={fs_hz}, "
            f"segment_s={segment_s}, hold_s={hold_s}"
        )
    q = lo + (hi - lo) * (0.3 + 0.4 * rng.random(n))
    out = []
    turn = 0
    n_seg, n_hold = max(1, round(segment_s * fs_hz)), round(hold_s * fs_hz)
    while len(out) < n_frames:
        if n_moving == 1:
            joints = [turn % n]
            turn += 1
        else:
            joints = rng.choice(n, size=n_moving, replace=False)
        target = q.copy()
        target[joints] = lo[joints] + (hi[joints] - lo[joints]) * rng.random(len(joints))
        s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n_seg + 1) / n_seg)  # (n_seg,)
        out.extend(q + s[:, None] * (target - q))
        out.extend([target] * n_hold)
        q = target
    return np.array(out[:n_frames])
