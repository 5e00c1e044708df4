"""pybullet's DeepMimic humanoid driven by its motion clips, with COCO-17 keypoints on its links.

The humanoid (``pybullet_data/humanoid/humanoid.urdf``, loaded at ``SCALE`` = 0.25 as DeepMimic
does, about 1.6 m tall) is y-up; its clips (``pybullet_data/data/motions/humanoid3d_*.txt``)
hold per frame a duration, the root position and quaternion and one quaternion per spherical
joint (one angle per knee and elbow). A :class:`Person` places a clip pose in the z-up world
(the robot base frame) at a position and heading of our choosing: the clip's horizontal root
travel is dropped (a treadmill), its root height and rotation are kept.

COCO-17 keypoints are link-frame origins (shoulders, elbows, wrists, hips, knees, ankles) and,
for the face, fixed offsets on the head sphere of the ``neck`` link. The body is dressed so
that what a camera sees can tell left from right and front from back, as a real person's face
and clothes do: left limbs red, right limbs green, and painted eyes, nose and ears (small
visual-only spheres that follow the head).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data
from scipy.spatial.transform import Rotation

from . import geometry as geo

SCALE = 0.25
URDF = Path(pybullet_data.getDataPath()) / "humanoid" / "humanoid.urdf"
MOTIONS = Path(pybullet_data.getDataPath()) / "data" / "motions"

COCO_NAMES = (
    "nose",
    "left_eye",
    "right_eye",
    "left_ear",
    "right_ear",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
)
#: pycocotools' person keypoint sigmas (COCO order)
COCO_SIGMAS = (
    np.array(
        [
            0.26,
            0.25,
            0.25,
            0.35,
            0.35,
            0.79,
            0.79,
            0.72,
            0.72,
            0.62,
            0.62,
            1.07,
            1.07,
            0.87,
            0.87,
            0.89,
            0.89,
        ]
    )
    / 10.0
)
#: COCO's skeleton (0-based)
SKELETON = (
    (15, 13),
    (13, 11),
    (16, 14),
    (14, 12),
    (11, 12),
    (5, 11),
    (6, 12),
    (5, 6),
    (5, 7),
    (6, 8),
    (7, 9),
    (8, 10),
    (1, 2),
    (0, 1),
    (0, 2),
    (1, 3),
    (2, 4),
    (3, 5),
    (4, 6),
)
K = len(COCO_NAMES)
FACE = np.arange(5)

# clip layout after the duration: root pos (3), root quat (4), then per joint in this order
_CLIP_JOINTS = (
    ("chest", 4),
    ("neck", 4),
    ("right_hip", 4),
    ("right_knee", 1),
    ("right_ankle", 4),
    ("right_shoulder", 4),
    ("right_elbow", 1),
    ("left_hip", 4),
    ("left_knee", 1),
    ("left_ankle", 4),
    ("left_shoulder", 4),
    ("left_elbow", 1),
)
# keypoints 5..16 sit at the frame origins of the links of the same names
_KP_LINKS = COCO_NAMES[5:]
# the head sphere of the neck link (URDF units: centre 0.7 up, radius 0.41); +x is forward,
# -z is the body's left
_HEAD_C = np.array([0.0, 0.70, 0.0])
_HEAD_R = 0.41
_FACE_DIRS = np.array(
    [[1.0, -0.05, 0.0], [0.88, 0.3, -0.36], [0.88, 0.3, 0.36], [0.0, 0.1, -1.0], [0.0, 0.1, 1.0]]
)
_FACE_DIRS /= np.linalg.norm(_FACE_DIRS, axis=1, keepdims=True)
#: depth below the rendered surface a keypoint may lie and count as seen: joints lie inside
#: limbs (their radius and a margin), face points on the head's surface
VIS_DEPTH_TOL_M = np.where(np.isin(np.arange(K), FACE), 0.05, 0.12)
# y-up clip frame -> z-up world: +90 deg about x
_T_ZUP_YUP = geo.make_transform(geo.exp_so3(np.array([np.pi / 2, 0.0, 0.0])), np.zeros(3))

SIDE_RGBA = {
    "left": (0.80, 0.25, 0.20, 1.0),
    "right": (0.20, 0.65, 0.30, 1.0),
    "head": (0.86, 0.70, 0.56, 1.0),
}


class MotionError(ValueError):
    """A motion clip that cannot be read or has the wrong layout."""


def clip_names() -> list[str]:
    """The humanoid clips pybullet_data ships (``walk``, ``run``, ``dance_a``, ...)."""
    return sorted(p.stem.removeprefix("humanoid3d_") for p in MOTIONS.glob("humanoid3d_*.txt"))


@dataclass
class MotionClip:
    """A DeepMimic clip: ``frames`` (F, 43) poses after the duration column, ``times`` (F,) s."""

    name: str
    frames: np.ndarray
    times: np.ndarray

    @classmethod
    def load(cls, name: str) -> MotionClip:
        path = MOTIONS / f"humanoid3d_{name}.txt"
        if not path.exists():
            raise MotionError(f"no motion clip {name!r} ({path}); known: {clip_names()}")
        F = np.asarray(json.loads(path.read_text())["Frames"], float)
        if F.ndim != 2 or F.shape[1] != 44 or len(F) < 2:
            raise MotionError(f"{path}: frames must be (F >= 2, 44), got {F.shape}")
        return cls(name, F[:, 1:], np.concatenate([[0.0], np.cumsum(F[:-1, 0])]))

    @property
    def duration_s(self) -> float:
        return float(self.times[-1])

    def pose(self, t_s: float) -> np.ndarray:
        """(43,) pose at time ``t_s`` (wrapped into the clip), interpolated between frames:
        linear for positions and angles, normalised linear for quaternions (frames are 1/30 s
        apart, where nlerp and slerp differ by far less than a millimetre)."""
        t = float(t_s) % self.duration_s
        i = int(np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2))
        a = (t - self.times[i]) / (self.times[i + 1] - self.times[i])
        f0, f1 = self.frames[i], self.frames[i + 1]
        out = (1 - a) * f0 + a * f1
        o = 3
        for n in (4,) + tuple(d for _, d in _CLIP_JOINTS):
            if n == 4:
                q1 = f1[o : o + 4] if np.dot(f0[o : o + 4], f1[o : o + 4]) >= 0 else -f1[o : o + 4]
                q = (1 - a) * f0[o : o + 4] + a * q1
                out[o : o + 4] = q / np.linalg.norm(q)
            o += n
        return out


def _joint_offsets() -> dict[str, tuple[int, int]]:
    """Each clip joint's (start, length) in a (43,) pose: after the root's 3 + 4 values."""
    out, o = {}, 7
    for name, n in _CLIP_JOINTS:
        out[name] = (o, n)
        o += n
    return out


#: the clip joints of each limb a mixed pose may take from another frame
LIMBS = {
    "left_arm": ("left_shoulder", "left_elbow"),
    "right_arm": ("right_shoulder", "right_elbow"),
    "left_leg": ("left_hip", "left_knee", "left_ankle"),
    "right_leg": ("right_hip", "right_knee", "right_ankle"),
    "head": ("neck",),
}


def mix_pose(pose: np.ndarray, donors: dict[str, np.ndarray]) -> np.ndarray:
    """(43,) ``pose`` with the joints of each limb in ``donors`` (limb name -> (43,) pose)
    taken from its donor: new combinations of the clips' limb poses (training renders only).
    The root and every other joint stay ``pose``'s."""
    out = np.array(pose, float, copy=True)
    off = _joint_offsets()
    for limb, donor in donors.items():
        if limb not in LIMBS:
            raise ValueError(f"unknown limb {limb!r}; known: {sorted(LIMBS)}")
        for j in LIMBS[limb]:
            o, n = off[j]
            out[o : o + n] = donor[o : o + n]
    return out


def jitter_pose(pose: np.ndarray, rng: np.random.Generator, sigma_deg: float) -> np.ndarray:
    """(43,) ``pose`` with every spherical joint turned by a random rotation (a rotation
    vector of N(0, ``sigma_deg``) per axis) after its clip rotation; the root, knees and
    elbows are kept (their single angles have hard limits a random turn would cross)."""
    out = np.array(pose, float, copy=True)
    for _, (o, n) in _joint_offsets().items():
        if n != 4:
            continue
        w, x, y, z = out[o : o + 4]
        R = Rotation.from_quat([x, y, z, w]) * Rotation.from_rotvec(
            np.radians(sigma_deg) * rng.normal(0, 1, 3)
        )
        q = R.as_quat()
        out[o : o + 4] = [q[3], q[0], q[1], q[2]]
    return out


def placement(x_m: float, y_m: float, heading_rad: float) -> np.ndarray:
    """``T_world_place``: a person's floor frame at (x, y) facing ``heading_rad`` (about z)."""
    return geo.make_transform(geo.exp_so3(np.array([0.0, 0.0, heading_rad])), [x_m, y_m, 0.0])


class Person:
    """One humanoid in a pybullet client: ``set_pose(pose, T_world_place)``, then
    :meth:`keypoints` (17, 3) in the world frame, :attr:`bodies` (ids in segmentation)."""

    def __init__(self, client: int, torso_rgba=(0.35, 0.45, 0.62, 1.0)) -> None:
        self.client = client
        self.body = pb.loadURDF(
            str(URDF), [0, 0, -10], useFixedBase=True, globalScaling=SCALE, physicsClientId=client
        )
        self.joint = {
            pb.getJointInfo(self.body, j, physicsClientId=client)[12].decode(): j
            for j in range(pb.getNumJoints(self.body, physicsClientId=client))
        }
        self._kp_links = [self.joint[n] for n in _KP_LINKS]
        for name, j in self.joint.items():
            side = name.split("_")[0]
            rgba = SIDE_RGBA.get(side, SIDE_RGBA["head"] if name == "neck" else torso_rgba)
            pb.changeVisualShape(self.body, j, rgbaColor=list(rgba), physicsClientId=client)
        # painted face: dark eyes, a red nose, skin-toned ears a little out of the sphere
        radii = (0.022, 0.016, 0.016, 0.03, 0.03)
        cols = (
            (0.7, 0.1, 0.1, 1),
            (0.05, 0.05, 0.05, 1),
            (0.05, 0.05, 0.05, 1),
            (0.75, 0.55, 0.42, 1),
            (0.75, 0.55, 0.42, 1),
        )
        self.face = []
        for r, c in zip(radii, cols, strict=True):
            vs = pb.createVisualShape(
                pb.GEOM_SPHERE, radius=r, rgbaColor=list(c), physicsClientId=client
            )
            self.face.append(pb.createMultiBody(0, -1, vs, [0, 0, -10], physicsClientId=client))
        self.bodies = (self.body, *self.face)

    def set_pose(self, pose: np.ndarray, T_world_place: np.ndarray) -> None:
        """Apply a clip pose (43,) with its root placed at ``T_world_place``."""
        c = self.client
        T_clip_root = geo.make_transform(
            Rotation.from_quat(np.r_[pose[4:7], pose[3]]).as_matrix(), [0.0, pose[1], 0.0]
        )
        T = T_world_place @ _T_ZUP_YUP @ T_clip_root
        quat = Rotation.from_matrix(T[:3, :3]).as_quat().tolist()
        pb.resetBasePositionAndOrientation(self.body, T[:3, 3].tolist(), quat, physicsClientId=c)
        o = 7
        for name, n in _CLIP_JOINTS:
            j = self.joint[name]
            if n == 4:  # clip quaternions are (w, x, y, z), pybullet's (x, y, z, w)
                pb.resetJointStateMultiDof(
                    self.body,
                    j,
                    targetValue=list(pose[o + 1 : o + 4]) + [pose[o]],
                    physicsClientId=c,
                )
            else:
                pb.resetJointState(self.body, j, float(pose[o]), physicsClientId=c)
            o += n
        T_head = self._T_world_link(self.joint["neck"])
        P_face = self._face_points(T_head, outward_m=(0.01, 0.0, 0.0, 0.012, 0.012))
        for b, p in zip(self.face, P_face, strict=True):
            pb.resetBasePositionAndOrientation(b, p.tolist(), [0, 0, 0, 1], physicsClientId=c)

    def hide(self) -> None:
        """Move the person far below the floor (out of every view)."""
        for b in self.bodies:
            pb.resetBasePositionAndOrientation(
                b, [0, 0, -10], [0, 0, 0, 1], physicsClientId=self.client
            )

    def _T_world_link(self, j: int) -> np.ndarray:
        s = pb.getLinkState(
            self.body, j, computeForwardKinematics=True, physicsClientId=self.client
        )
        return geo.make_transform(Rotation.from_quat(s[5]).as_matrix(), s[4])

    @staticmethod
    def _face_points(T_world_head: np.ndarray, outward_m=0.0) -> np.ndarray:
        r = _HEAD_R * SCALE + np.asarray(outward_m, float)[..., None]
        P = _HEAD_C * SCALE + _FACE_DIRS * r
        return geo.transform_points(T_world_head, P)

    def keypoints(self) -> np.ndarray:
        """(17, 3) COCO keypoints in the world frame (m)."""
        st = pb.getLinkStates(
            self.body, self._kp_links, computeForwardKinematics=True, physicsClientId=self.client
        )
        P = np.empty((K, 3))
        P[5:] = [s[4] for s in st]
        P[FACE] = self._face_points(self._T_world_link(self.joint["neck"]))
        return P

    def head_top(self) -> np.ndarray:
        """(3,) the top of the head sphere in the world frame (the PCKh head segment's end)."""
        T = self._T_world_link(self.joint["neck"])
        return geo.transform_points(T, (_HEAD_C + [0, _HEAD_R, 0])[None] * SCALE)[0]

    def neck(self) -> np.ndarray:
        """(3,) the neck joint in the world frame (the PCKh head segment's other end)."""
        return self._T_world_link(self.joint["neck"])[:3, 3]


def visibility(
    P_world: np.ndarray, camera, depth: np.ndarray, seg: np.ndarray, bodies
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COCO visibility of keypoints in one rendered view, from its depth and segmentation.

    Parameters
    ----------
    P_world : (K, 3) keypoints (world frame). camera : the camera that rendered the view.
    depth, seg : (H, W) the render's camera-frame depth (m) and body ids.
    bodies : the person's body ids (its links and face).

    Returns
    -------
    uv : (K, 2) true projections (px). v : (K,) int, COCO flag: 2 seen, 1 in the image but
    hidden (by another body, or by the person's own body for a joint), 0 outside the image or
    a face point on the far side of the head (unlabelled, as COCO leaves it).
    hidden_other : (K,) bool, hidden by another body (the robot, the other person).
    """
    uv = camera.project(P_world)
    z = geo.transform_points(camera.T_cam_world, P_world)[:, 2]
    H, W = seg.shape
    px = np.round(np.nan_to_num(uv, nan=-1.0, posinf=-1.0, neginf=-1.0)).astype(int)
    inside = (
        (z > 0)
        & np.isfinite(uv).all(1)
        & (px[:, 0] >= 0)
        & (px[:, 0] < W)
        & (px[:, 1] >= 0)
        & (px[:, 1] < H)
    )
    v = np.zeros(len(P_world), int)
    hidden_other = np.zeros(len(P_world), bool)
    for k in np.flatnonzero(inside):
        s, d = seg[px[k, 1], px[k, 0]], depth[px[k, 1], px[k, 0]]
        in_front = d < z[k] - VIS_DEPTH_TOL_M[k]
        if s in bodies or s < 0 or not in_front:
            v[k] = 1 if (in_front and s in bodies) else 2
            if v[k] == 1 and k in FACE:
                v[k] = 0
        else:
            v[k], hidden_other[k] = 1, True
    return uv, v, hidden_other
