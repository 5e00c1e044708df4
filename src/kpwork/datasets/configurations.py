"""Robot configurations for each split: random valid ones, seed 000's spread-out evaluation set
(farthest-point sampling of keypoint positions) and a continuous trajectory."""

from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..camera import Camera
from ..robots import PybulletRobot, RobotSpec
from .config import _SPLIT_CODE, DatasetError, GenConfig


# ---------------------------------------------------------------------- configurations
class ConfigChecker:
    """Accepts a configuration when every keypoint and link origin projects inside the image
    (with a margin), no link is below the base plane, and no two non-adjacent links touch."""

    def __init__(self, spec: RobotSpec, cam: Camera, margin_px: float) -> None:
        import pybullet as pb

        self.pb, self.spec, self.cam, self.margin = pb, spec, cam, margin_px
        self.client = pb.connect(pb.DIRECT)
        self.robot = PybulletRobot(spec, self.client)
        n = pb.getNumJoints(self.robot.body, physicsClientId=self.client)
        parent = {
            j: pb.getJointInfo(self.robot.body, j, physicsClientId=self.client)[16]
            for j in range(n)
        }
        links = list(range(-1, n))
        self.pairs = [
            (a, b)
            for i, a in enumerate(links)
            for b in links[i + 1 :]
            if parent.get(b) != a and parent.get(a) != b and parent.get(parent.get(b, -9), -9) != a
        ]  # skip neighbours and next
        self.links = [k for k in self.robot.link_index if self.robot.link_index[k] >= 0]

    def close(self) -> None:
        self.pb.disconnect(self.client)

    def ok(self, q: np.ndarray) -> bool:
        self.robot.set_q(q)
        T_wm = self.robot.T_world_markers()
        P = np.concatenate(
            [T_wm[:, :3, 3]] + [self.robot.T_world_link(k)[None, :3, 3] for k in self.links]
        )
        P_base = geo.transform_points(geo.inverse(self.spec.T_world_base), P)
        if np.any(P_base[:, 2] < 0.02):
            return False
        P_cam = geo.transform_points(self.cam.T_cam_world, P)
        if np.any(P_cam[:, 2] < 0.05):
            return False
        uv = self.cam.project(P)
        m = self.margin
        W, H = self.cam.width, self.cam.height
        if np.any(uv < m) or np.any(uv[:, 0] > W - 1 - m) or np.any(uv[:, 1] > H - 1 - m):
            return False
        body, c = self.robot.body, self.client
        for a, b in self.pairs:
            if self.pb.getClosestPoints(body, body, 0.0, a, b, physicsClientId=c):
                return False
        return True

    def keypoints_px(self, q: np.ndarray) -> np.ndarray:
        self.robot.set_q(q)
        return self.cam.project(self.robot.T_world_markers()[:, :3, 3])


def sample_configurations(spec: RobotSpec, cam: Camera, cfg: GenConfig) -> dict[str, np.ndarray]:
    """(n, dof) configurations per split, deterministic in ``cfg.seed``.

    ``unpaired`` is drawn last, by the random sampler on its own stream, rejecting every
    configuration within ``cfg.unpaired_min_dist_rad`` (largest joint difference) of any
    labelled one; ``test_plain`` (clutter on) is the test split's configurations.
    """
    out = {}
    checker = ConfigChecker(spec, cam, cfg.margin_px)
    try:
        for split, n in cfg.splits.items():
            if split == "unpaired":
                continue
            rng = np.random.default_rng([cfg.seed, _SPLIT_CODE[split], 7])
            if split == "eval":
                out[split] = _spread(checker, spec, rng, n)
            elif split == "trajectory":
                out[split] = _trajectory(checker, spec, rng, n, cfg.trajectory_waypoints)
            else:
                out[split] = _random_valid(checker, spec, rng, n)
        if cfg.splits.get("unpaired"):
            labelled = np.concatenate([np.zeros((0, spec.dof))] + list(out.values()))
            thr = cfg.unpaired_min_dist_rad
            rng = np.random.default_rng([cfg.seed, _SPLIT_CODE["unpaired"], 7])
            out["unpaired"] = _random_valid(
                checker,
                spec,
                rng,
                cfg.splits["unpaired"],
                accept=lambda q: config_distance(q[None], labelled).min(initial=np.inf) > thr,
            )
            d = config_distance(out["unpaired"], labelled).min(initial=np.inf)
            if not d > thr:  # the guarantee the unpaired split rests on, checked once more
                raise DatasetError(
                    f"{spec.name}: an unpaired configuration lies {d:.4f} rad from a labelled "
                    f"one (threshold {thr})"
                )
        if cfg.clutter and "test" in out:
            out["test_plain"] = out["test"].copy()
    finally:
        checker.close()
    return out


def config_distance(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(len(A),) the distance of each configuration of A to its nearest in B: the largest
    absolute joint difference (rad); inf when B is empty."""
    A, B = np.atleast_2d(A), np.atleast_2d(B)
    if not len(B):
        return np.full(len(A), np.inf)
    out = np.empty(len(A))
    for i in range(0, len(A), 256):  # (256, len(B), dof) at a time
        out[i : i + 256] = np.abs(A[i : i + 256, None] - B[None]).max(-1).min(1)
    return out


def _random_valid(
    checker: ConfigChecker, spec: RobotSpec, rng, n: int, max_tries: int = 200, accept=None
) -> np.ndarray:
    qs = []
    tries = 0
    while len(qs) < n:
        q = spec.sample_q(rng, 1)[0]
        tries += 1
        if (accept is None or accept(q)) and checker.ok(q):
            qs.append(q)
        elif tries > max_tries * max(n, 1):
            raise DatasetError(
                f"{spec.name}: only {len(qs)} of {n} configurations found valid "
                f"in {tries} draws; widen sample_range or the camera view"
            )
    return np.array(qs).reshape(n, spec.dof)


def _spread(checker, spec, rng, n: int, pool: int = 1500) -> np.ndarray:
    """n valid configurations whose keypoints cover the image: farthest-point sampling over the
    stacked keypoint positions of a pool of valid random configurations."""
    if n == 0:
        return np.zeros((0, spec.dof))
    cand = _random_valid(checker, spec, rng, max(pool, n))
    feats = np.stack([checker.keypoints_px(q).ravel() for q in cand])
    chosen = [int(np.argmin(np.linalg.norm(feats - feats.mean(0), axis=1)))]
    d = np.linalg.norm(feats - feats[chosen[0]], axis=1)
    while len(chosen) < n:
        i = int(np.argmax(d))
        chosen.append(i)
        d = np.minimum(d, np.linalg.norm(feats - feats[i], axis=1))
    return cand[chosen]


def _trajectory(checker, spec, rng, n: int, n_way: int) -> np.ndarray:
    """A continuous motion through random valid waypoints (cosine-eased straight segments in
    joint space), every frame checked; an invalid segment is redrawn."""
    if n == 0:
        return np.zeros((0, spec.dof))
    n_way = max(2, n_way)
    per = max(1, int(np.ceil((n - 1) / (n_way - 1))))
    way = [_random_valid(checker, spec, rng, 1)[0]]
    frames = [way[0]]
    while len(frames) < n:
        for _ in range(200):
            nxt = _random_valid(checker, spec, rng, 1)[0]
            s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, per + 1) / per)
            seg = way[-1] + s[:, None] * (nxt - way[-1])
            if all(checker.ok(q) for q in seg):
                break
        else:
            raise DatasetError(f"{spec.name}: no valid trajectory segment found")
        way.append(nxt)
        frames.extend(seg)
    return np.array(frames[:n])
