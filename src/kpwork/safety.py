"""Separation monitoring between an operator and the robot (beyond seed 001: its stated next step).

The operator's body is a set of capsules between 3D keypoints (limbs, torso, shoulders, hips)
and a sphere on the head; the robot is its own collision shapes. Distances come from pybullet's
``getClosestPoints`` (GJK on the Panda's convex collision meshes), with each capsule passed as
a collision shape at a pose, so nothing is added to the world per frame.

ISO/TS 15066 (clause 5.5.4, after ISO 13855) gives the protective separation distance

    S_p = S_h + S_r + S_s + C + Z_d + Z_r,
    S_h = v_h (T_r + T_s),   S_r = v_r T_r,   S_s = v_s T_s (the robot's stopping distance),

with v_h the operator's speed towards the robot (1.6 m/s in ISO 13855), v_r the robot's speed
towards the operator, T_r the system's reaction time (sensing, processing, the stop command),
T_s the robot's stopping time, C the intrusion distance (how far a body part can reach past the
sensed surface), Z_d the sensing uncertainty and Z_r the robot's position uncertainty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation

# extra points appended to the 17 COCO keypoints: mid-shoulder, mid-hip, head centre
MID_SHOULDER, MID_HIP, HEAD = 17, 18, 19
#: (point a, point b, part) of each body capsule; a == b is a sphere
CAPSULES = (
    (5, 7, "limb"),
    (7, 9, "limb"),
    (6, 8, "limb"),
    (8, 10, "limb"),
    (11, 13, "limb"),
    (13, 15, "limb"),
    (12, 14, "limb"),
    (14, 16, "limb"),
    (5, 6, "limb"),
    (11, 12, "limb"),
    (MID_SHOULDER, MID_HIP, "torso"),
    (HEAD, HEAD, "head"),
)


def iso_separation_distance(
    v_h_mps: float,
    v_r_mps: float,
    t_r_s: float,
    t_s_s: float,
    stop_dist_m: float,
    intrusion_m: float,
    z_d_m: float,
    z_r_m: float,
) -> dict[str, float]:
    """ISO/TS 15066's protective separation distance and its terms (m), see the module doc."""
    if min(v_h_mps, v_r_mps, t_r_s, t_s_s, stop_dist_m, intrusion_m, z_d_m, z_r_m) < 0:
        raise ValueError("every term of the separation distance must be >= 0")
    parts = {
        "S_h": v_h_mps * (t_r_s + t_s_s),
        "S_r": v_r_mps * t_r_s,
        "S_s": stop_dist_m,
        "C": intrusion_m,
        "Z_d": z_d_m,
        "Z_r": z_r_m,
    }
    parts["S_p"] = float(sum(parts.values()))
    return parts


def body_points(P: np.ndarray) -> np.ndarray:
    """(20, 3): the 17 keypoints, mid-shoulder, mid-hip and the head centre (mean of the ears
    and the nose pulled back by half the ear-to-ear distance's worth, i.e. the ears' mean)."""
    P = np.asarray(P, float)
    return np.concatenate([P, [(P[5] + P[6]) / 2, (P[11] + P[12]) / 2, (P[3] + P[4]) / 2]])


def _quat_z_to(d: np.ndarray) -> list[float]:
    """Quaternion (x, y, z, w) turning +z onto the unit vector ``d``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return [0.0, 0.0, 0.0, 1.0] if d[2] > 0 else [1.0, 0.0, 0.0, 0.0]
    ang = np.arctan2(s, float(np.dot(z, d)))
    return Rotation.from_rotvec(axis / s * ang).as_quat().tolist()


@dataclass
class CapsuleMonitor:
    """Minimum distance (m) between the capsule body of a keypoint set and a robot body.

    radii_m : radius per capsule part (``limb``, ``torso``, ``head``); they should cover the
    flesh around the keypoints (a capsule fatter than the body errs on the safe side).
    """

    client: int
    robot_body: int
    radii_m: dict
    max_distance_m: float = 5.0

    def __post_init__(self) -> None:
        self._shapes: dict[tuple[int, int], int] = {}

    def _shape(self, radius_m: float, length_m: float) -> int:
        # capsule lengths vary frame to frame with the estimate: shapes made once per 5 mm
        key = (round(radius_m * 1000), round(length_m * 200))
        if key not in self._shapes:
            r, h = key[0] / 1000.0, key[1] / 200.0
            geom = (
                dict(shapeType=pb.GEOM_SPHERE, radius=r)
                if h <= 0
                else dict(shapeType=pb.GEOM_CAPSULE, radius=r, height=h)
            )
            self._shapes[key] = pb.createCollisionShape(**geom, physicsClientId=self.client)
        return self._shapes[key]

    def distances(self, P: np.ndarray) -> np.ndarray:
        """(len(CAPSULES),) distance of each capsule to the robot (NaN where an end is NaN)."""
        B = body_points(P)
        out = np.full(len(CAPSULES), np.nan)
        for i, (a, b, part) in enumerate(CAPSULES):
            pa, pb_ = B[a], B[b]
            if not (np.isfinite(pa).all() and np.isfinite(pb_).all()):
                continue
            d = pb_ - pa
            L = float(np.linalg.norm(d))
            shape = self._shape(self.radii_m[part], L)
            quat = _quat_z_to(d / L) if L > 1e-9 else [0.0, 0.0, 0.0, 1.0]
            pts = pb.getClosestPoints(
                bodyA=self.robot_body,
                bodyB=-1,
                distance=self.max_distance_m,
                collisionShapeB=shape,
                collisionShapePositionB=((pa + pb_) / 2).tolist(),
                collisionShapeOrientationB=quat,
                physicsClientId=self.client,
            )
            out[i] = min((p[8] for p in pts), default=self.max_distance_m)
        return out

    def distance(self, P: np.ndarray) -> float:
        """Minimum over the capsules; NaN when no capsule could be placed (fail-safe: the
        caller alarms)."""
        d = self.distances(P)
        return float(np.nanmin(d)) if np.isfinite(d).any() else float("nan")


def body_distance(client: int, body_a: int, body_b: int, max_distance_m: float = 5.0) -> float:
    """Minimum distance (m) between two bodies' collision shapes (negative: penetration)."""
    pts = pb.getClosestPoints(body_a, body_b, max_distance_m, physicsClientId=client)
    return float(min((p[8] for p in pts), default=max_distance_m))


def alarms(distance_m: np.ndarray, threshold_m: float) -> np.ndarray:
    """Per-frame alarm: the distance is below the threshold, or unknown (NaN: fail-safe)."""
    d = np.asarray(distance_m, float)
    return ~(d >= threshold_m)


def score_approaches(
    d_est: list[np.ndarray], d_true: list[np.ndarray], threshold_m: float, margin_m: float = 0.0
) -> dict[str, float]:
    """Missed and false alarms over approaches, and the alarm latency.

    An approach is hazardous when its true distance falls below ``threshold_m`` in some frame;
    the monitor alarms when its estimate falls below ``threshold_m + margin_m``. Missed: a
    hazardous approach without an alarm; false: a safe approach with one; latency (frames):
    first alarm minus first true crossing, over the hazardous approaches that alarmed
    (negative: the monitor warned before the crossing).
    """
    missed = false = n_haz = n_safe = 0
    lat = []
    for de, dt in zip(d_est, d_true, strict=True):
        truth = np.asarray(dt) < threshold_m
        alarm = alarms(de, threshold_m + margin_m)
        if truth.any():
            n_haz += 1
            if not alarm.any():
                missed += 1
            else:
                lat.append(int(np.argmax(alarm)) - int(np.argmax(truth)))
        else:
            n_safe += 1
            false += int(alarm.any())
    return {
        "missed_alarms": float(missed),
        "false_alarms": float(false),
        "false_alarm_rate": false / n_safe if n_safe else float("nan"),
        "latency_frames_mean": float(np.mean(lat)) if lat else float("nan"),
        "latency_frames_max": float(np.max(lat)) if lat else float("nan"),
        "n_hazardous": float(n_haz),
        "n_safe": float(n_safe),
    }
