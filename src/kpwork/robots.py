"""Robot descriptions: URDF, the joints that move, marker placements, and the robot in pybullet.

Specs are data (``assets/robots.yaml``, ``assets/markers.yaml``); this module turns them into
typed objects and places a robot and its markers in a :class:`~kpwork.render.Scene`.
Angles are radians, lengths metres. ``q`` is always the vector of a robot's *active* joints,
in the order of ``RobotSpec.active_joints``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb
import pybullet_data
import yaml
from scipy.spatial.transform import Rotation

from . import geometry as geo

ASSETS = Path(__file__).resolve().parent / "assets"


class RobotError(ValueError):
    """A robot or marker spec that cannot be used (unknown robot, link, joint or id)."""


@dataclass(frozen=True)
class MarkerSpec:
    """One ArUco marker fixed to a robot link.

    ``T_link_marker`` places the marker's centre frame in the link frame: the marker lies in
    its x-y plane (x along the marker's top edge, y down its left edge, as the image of the
    marker is read) and is seen from its ``-z`` side. ``side_m`` is the black square's side;
    a white quiet zone of ``border_cells`` cells surrounds it.
    """

    name: str
    link: str
    aruco_id: int
    side_m: float
    T_link_marker: np.ndarray
    border_cells: int = 1


@dataclass(frozen=True)
class RobotSpec:
    """A robot: URDF, the joints that move, held joints, sampling ranges and markers."""

    name: str
    urdf: Path
    active_joints: tuple[str, ...]
    held: dict[str, float]
    sample_range: np.ndarray  # (n_active, 2) rad
    T_world_base: np.ndarray
    markers: tuple[MarkerSpec, ...] = field(default=())
    aruco_dict: str = "DICT_4X4_50"
    render_overhead_px: float = 20000.0

    @property
    def dof(self) -> int:
        return len(self.active_joints)

    @property
    def keypoint_names(self) -> list[str]:
        return [m.name for m in self.markers]

    def sample_q(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """(n, dof) configurations drawn uniformly inside ``sample_range``."""
        lo, hi = self.sample_range[:, 0], self.sample_range[:, 1]
        return lo + (hi - lo) * rng.random((n, self.dof))


def _resolve_urdf(path: str) -> Path:
    if path.startswith("pybullet_data/"):
        return Path(pybullet_data.getDataPath()) / path[len("pybullet_data/") :]
    return ASSETS / path


def _pose(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()  # URDF's fixed-axis roll-pitch-yaw
    T[:3, 3] = xyz
    return T


@functools.cache
def _yaml(name: str) -> dict:
    return yaml.safe_load((ASSETS / name).read_text())


def load_spec(name: str, base_xyz=None, base_rpy=None) -> RobotSpec:
    """The robot ``name`` from ``assets/robots.yaml`` with its markers from ``assets/markers.yaml``.

    ``base_xyz`` / ``base_rpy`` override the default base pose in the world frame.
    """
    robots, markers = _yaml("robots.yaml"), _yaml("markers.yaml")
    if name not in robots:
        raise RobotError(f"unknown robot {name!r}; known: {sorted(robots)}")
    r = robots[name]
    rng = np.asarray(r["sample_range"], dtype=float)
    if rng.shape != (len(r["active_joints"]), 2) or np.any(rng[:, 0] >= rng[:, 1]):
        raise RobotError(
            f"robot {name!r}: sample_range {r['sample_range']} must give one "
            f"[low, high] with low < high per active joint"
        )
    T = _pose(
        base_xyz if base_xyz is not None else r["base_xyz"],
        base_rpy if base_rpy is not None else r["base_rpy"],
    )
    ms = []
    for m in markers.get(name, {}).get("markers", []):
        ms.append(
            MarkerSpec(
                name=m["name"],
                link=m["link"],
                aruco_id=int(m["id"]),
                side_m=float(m["side_m"]),
                T_link_marker=_pose(m["xyz"], m["rpy"]),
                border_cells=int(m.get("border_cells", 1)),
            )
        )
    ids = [m.aruco_id for m in ms]
    if len(set(ids)) != len(ids):
        raise RobotError(f"robot {name!r}: duplicate ArUco ids {ids}")
    return RobotSpec(
        name=name,
        urdf=_resolve_urdf(r["urdf"]),
        active_joints=tuple(r["active_joints"]),
        held=dict(r["held"]),
        sample_range=rng,
        T_world_base=T,
        markers=tuple(ms),
        aruco_dict=markers.get(name, {}).get("dictionary", "DICT_4X4_50"),
        render_overhead_px=float(r.get("render_overhead_px", 20000.0)),
    )


class PybulletRobot:
    """A robot loaded into a pybullet client: set ``q``, read link and marker poses (world)."""

    def __init__(self, spec: RobotSpec, client: int) -> None:
        self.spec, self.client = spec, client
        pos, quat = (
            spec.T_world_base[:3, 3].tolist(),
            Rotation.from_matrix(spec.T_world_base[:3, :3]).as_quat().tolist(),
        )
        self.body = pb.loadURDF(
            str(spec.urdf),
            pos,
            quat,
            useFixedBase=True,
            flags=pb.URDF_USE_MATERIAL_COLORS_FROM_MTL,
            physicsClientId=client,
        )
        self.joint_index: dict[str, int] = {}
        self.link_index: dict[str, int] = {
            pb.getBodyInfo(self.body, physicsClientId=client)[0].decode(): -1
        }
        for j in range(pb.getNumJoints(self.body, physicsClientId=client)):
            info = pb.getJointInfo(self.body, j, physicsClientId=client)
            self.joint_index[info[1].decode()] = j
            self.link_index[info[12].decode()] = j
        for n in list(spec.active_joints) + list(spec.held):
            if n not in self.joint_index:
                raise RobotError(f"robot {spec.name!r}: no joint {n!r} in {spec.urdf.name}")
        for m in spec.markers:
            if m.link not in self.link_index:
                raise RobotError(
                    f"robot {spec.name!r}: marker {m.name!r} on unknown link "
                    f"{m.link!r}; links: {sorted(self.link_index)}"
                )
        for n, v in spec.held.items():
            pb.resetJointState(self.body, self.joint_index[n], float(v), physicsClientId=client)
        self._active = [self.joint_index[n] for n in spec.active_joints]

    def set_q(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float).ravel()
        if q.shape != (self.spec.dof,):
            raise RobotError(
                f"robot {self.spec.name!r} has {self.spec.dof} active joints, "
                f"got q of shape {q.shape}"
            )
        for j, v in zip(self._active, q, strict=True):
            pb.resetJointState(self.body, j, float(v), physicsClientId=self.client)

    def T_world_link(self, link: str) -> np.ndarray:
        """(4, 4) pose of a link frame (the URDF link frame, not its inertial frame)."""
        j = self.link_index[link]
        if j < 0:  # fixed base: loadURDF put the base link frame at T_world_base
            return self.spec.T_world_base.copy()
        s = pb.getLinkState(
            self.body, j, computeForwardKinematics=True, physicsClientId=self.client
        )
        T = np.eye(4)
        T[:3, :3] = Rotation.from_quat(s[5]).as_matrix()
        T[:3, 3] = s[4]
        return T

    def T_world_markers(self) -> np.ndarray:
        """(M, 4, 4) marker centre frames in the world frame, in spec order."""
        return np.stack([self.T_world_link(m.link) @ m.T_link_marker for m in self.spec.markers])


def marker_corners_local(side_m: float) -> np.ndarray:
    """(4, 3) black-square corners in the marker frame: top-left, top-right, bottom-right,
    bottom-left (ArUco's corner order), z = 0."""
    h = side_m / 2
    return np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]], dtype=float)


def marker_points_world(T_world_markers: np.ndarray, specs) -> tuple[np.ndarray, np.ndarray]:
    """Centres (M, 3) and corners (M, 4, 3) of markers in the world frame."""
    centres = T_world_markers[:, :3, 3].copy()
    corners = np.stack(
        [
            geo.transform_points(T, marker_corners_local(m.side_m))
            for T, m in zip(T_world_markers, specs, strict=True)
        ]
    )
    return centres, corners
