"""Clutter around a robot: a textured backdrop and floor, and pybullet_data objects, arranged at
random per image so that nothing of it can hide the robot from the camera.

The guarantee is geometric, not checked after the fact: every object and the backdrop lie
wholly beyond the robot's farthest point along the camera axis (camera-frame Z; along one
pixel's ray the depth grows with Z, so a surface at larger Z everywhere is never in front of
the robot on any ray), and the floor is a horizontal plane below the robot's lowest point with
the camera above it (a ray from the camera to a point above the floor stays above it). Both
use boxes that hold the robot's visual geometry (:func:`~kpwork.render.urdf_visual_boxes`),
so they hold for the markers glued to it within :data:`MARGIN_M`. Tests render the scene with
and without clutter and compare the robot's segmentation.

Textures are procedural (numpy: smooth noise of a few octaves, stripes and checks, mapped
through random palettes), a bank of them made once per :class:`Clutter` from its seed.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pybullet as pb

from .. import geometry as geo
from ..camera import Camera
from .scene import Scene

# pybullet_data objects: (file, global scaling). Their meshes are a few thousand triangles at
# most (the Panda's are ~120k), so they are always loaded and parked out of view.
OBJECTS = (
    ("table/table.urdf", 0.8),
    ("table_square/table_square.urdf", 1.0),
    ("tray/traybox.urdf", 0.8),
    ("duck_vhacd.urdf", 3.0),
    ("teddy_vhacd.urdf", 4.0),
    ("lego/lego.urdf", 6.0),
    ("sphere2.urdf", 0.25),
    ("cube.urdf", 0.2),
    ("random_urdfs/000/000.urdf", 2.5),
    ("random_urdfs/001/001.urdf", 2.5),
    ("random_urdfs/002/002.urdf", 2.5),
    ("random_urdfs/003/003.urdf", 2.5),
)
MARGIN_M = 0.03  # clearance between the robot's boxes and any clutter (markers stand ~5 mm off)
_PARK = np.array([0.0, 0.0, -1000.0])


def procedural_texture(rng: np.random.Generator, size: int = 256) -> np.ndarray:
    """(size, size, 3) uint8: a random pattern (smooth noise, stripes or checks, or a mix)
    mapped through a random palette of three colours."""
    y, x = np.mgrid[0:size, 0:size].astype(np.float32) / size
    kind = int(rng.integers(0, 4))
    # smooth noise: random grids of a few scales, upsampled bicubically and summed
    noise = np.zeros((size, size), np.float32)
    for octave in range(int(rng.integers(2, 5))):
        n = 2 ** (octave + 2)
        g = rng.standard_normal((n, n)).astype(np.float32)
        noise += cv2.resize(g, (size, size), interpolation=cv2.INTER_CUBIC) / 2**octave
    noise = (noise - noise.min()) / max(float(np.ptp(noise)), 1e-6)
    th = rng.uniform(0, np.pi)
    f = rng.uniform(3, 24)
    stripes = 0.5 + 0.5 * np.sin(2 * np.pi * f * (np.cos(th) * x + np.sin(th) * y))
    k = int(rng.integers(2, 12))
    checks = ((np.floor(x * k) + np.floor(y * k)) % 2).astype(np.float32)
    t = [noise, stripes, checks, 0.6 * noise + 0.4 * stripes][kind]
    pal = rng.uniform(0, 255, (3, 3)).astype(np.float32)
    t = np.clip(t, 0, 1)[..., None]
    rgb = np.where(
        t < 0.5, pal[0] + 2 * t * (pal[1] - pal[0]), pal[1] + (2 * t - 1) * (pal[2] - pal[1])
    )
    return np.clip(rgb, 0, 255).astype(np.uint8)


def robot_extent(scene: Scene, boxes: list[tuple[int, int, np.ndarray]], camera: Camera):
    """(farthest camera Z, lowest world Z) of the corners of ``boxes`` ((body, link, (8, 3)
    corners in the link frame)) as the bodies are posed now."""
    by_body: dict[int, list[int]] = {}
    for b, k, _ in boxes:
        by_body.setdefault(b, []).append(k)
    pts = []
    for b, links in by_body.items():
        T = scene._link_poses(b, links)
        it = iter(T)
        for b2, _k, box in boxes:
            if b2 == b:
                pts.append(geo.transform_points(next(it), box))
    P = np.concatenate(pts)
    z_cam = geo.transform_points(camera.T_cam_world, P)[:, 2]
    return float(z_cam.max()), float(P[:, 2].min())


class Clutter:
    """A backdrop, a floor and a pool of objects in ``scene``, rearranged per image.

    seed : the texture bank's seed (the arrangement's randomness is :meth:`arrange`'s ``rng``).
    """

    def __init__(self, scene: Scene, seed: int, n_textures: int = 24) -> None:
        import pybullet_data

        self.scene, c = scene, scene.client
        trng = np.random.default_rng([int(seed), 9301])
        self.textures = []
        for i in range(n_textures):
            path = Path(scene._tmp) / f"clutter{i}.png"
            cv2.imwrite(str(path), cv2.cvtColor(procedural_texture(trng), cv2.COLOR_RGB2BGR))
            self.textures.append(pb.loadTexture(str(path), physicsClientId=c))
        blank = np.full((4, 4, 3), 255, np.uint8)
        self.backdrop = scene.add_textured_quad(blank, (12.0, 9.0), _parked())
        self.floor = scene.add_textured_quad(blank, (8.0, 8.0), _parked())
        root = Path(pybullet_data.getDataPath())
        from .pairs import urdf_visual_boxes

        self.objects = []  # (body, [(link, box)], n visual shapes)
        for f, scale in OBJECTS:
            body = pb.loadURDF(
                str(root / f),
                _PARK.tolist(),
                useFixedBase=True,
                globalScaling=scale,
                physicsClientId=c,
            )
            names = {pb.getBodyInfo(body, physicsClientId=c)[0].decode(): -1}
            for j in range(pb.getNumJoints(body, physicsClientId=c)):
                names[pb.getJointInfo(body, j, physicsClientId=c)[12].decode()] = j
            boxes = [
                (names[n], scale * box)
                for n, box in urdf_visual_boxes(root / f).items()
                if box is not None and n in names
            ]
            if not boxes:
                raise RuntimeError(f"clutter object {f}: no visual box to place it by")
            self.objects.append((body, boxes))
        self.shown: list[int] = []

    def clear(self) -> None:
        """Everything out of view: the plain scene."""
        for b in [self.backdrop, self.floor] + [o[0] for o in self.objects]:
            self.scene.set_pose(b, _parked())
        self.shown = []

    def arrange(
        self,
        rng: np.random.Generator,
        camera: Camera,
        robot_far_z: float,
        robot_low_z: float,
        max_objects: int = 4,
    ) -> dict:
        """Place the backdrop, the floor and 1 to ``max_objects`` objects for one image; all
        beyond camera Z ``robot_far_z + MARGIN_M``, the floor below world Z ``robot_low_z``.
        Returns what was placed (for tests and records)."""
        self.clear()
        c = self.scene.client
        R_wc = camera.T_cam_world[:3, :3].T
        C = -R_wc @ camera.T_cam_world[:3, 3]
        fwd = R_wc[:, 2]
        fwd_h = np.array([fwd[0], fwd[1], 0.0]) / max(np.linalg.norm(fwd[:2]), 1e-9)
        right_h = np.array([fwd_h[1], -fwd_h[0], 0.0])  # image right for an upright camera
        z_min = robot_far_z + MARGIN_M
        floor_z = min(robot_low_z, C[2]) - 0.003
        if not floor_z < C[2]:
            raise ValueError("the camera must be above the floor for clutter")
        # floor: a horizontal quad in front of the camera
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2] = right_h, fwd_h, np.array([0.0, 0.0, 1.0])
        T[:3, 3] = C + 0.2 * fwd_h - 4.0 * right_h
        T[2, 3] = floor_z
        self._show(self.floor, T, rng)
        placed = []
        n = int(rng.integers(1, max_objects + 1))
        far = z_min
        for i in rng.choice(len(self.objects), size=n, replace=False):
            body, boxes = self.objects[int(i)]
            depth = z_min + rng.uniform(0.05, 1.2)
            lateral = rng.uniform(-0.5, 0.5) * 2 * depth * camera.cx / camera.fx
            yaw = rng.uniform(-np.pi, np.pi)
            T = np.eye(4)
            T[:3, :3] = _rz(yaw)
            T[:3, 3] = C + depth * fwd_h + lateral * right_h
            T[2, 3] = 0.0
            self.scene.set_pose(body, T)
            for _ in range(3):  # onto the floor, then back until wholly beyond the robot
                P = self._corners(body, boxes)
                zc = geo.transform_points(camera.T_cam_world, P)[:, 2]
                dz = floor_z - P[:, 2].min()
                push = max(0.0, z_min - zc.min()) / max(float(fwd_h @ fwd), 1e-3)
                T[:3, 3] += push * fwd_h + np.array([0.0, 0.0, dz])
                self.scene.set_pose(body, T)
            zc = geo.transform_points(camera.T_cam_world, self._corners(body, boxes))[:, 2]
            if zc.min() < z_min - 1e-6:
                raise RuntimeError("clutter object could not be placed beyond the robot")
            far = max(far, float(zc.max()))
            tint = rng.uniform(0.4, 1.0, 3)
            for v in pb.getVisualShapeData(body, physicsClientId=c):
                pb.changeVisualShape(body, v[1], rgbaColor=[*tint.tolist(), 1.0], physicsClientId=c)
            self.shown.append(body)
            placed.append(int(i))
        # backdrop: facing the camera, beyond the robot (and mostly beyond the objects)
        d = max(z_min + rng.uniform(0.3, 1.5), min(far, z_min + 2.5) + 0.05)
        T = np.eye(4)
        T[:3, :3] = R_wc @ _rz(rng.uniform(-0.15, 0.15))
        T[:3, 3] = C + d * fwd / max(float(fwd @ R_wc[:, 2]), 1e-3)
        T[:3, 3] -= T[:3, :3] @ np.array([6.0, 4.5, 0.0])
        self._show(self.backdrop, T, rng)
        return {"objects": placed, "backdrop_z": d, "floor_z": floor_z}

    def _show(self, body: int, T: np.ndarray, rng) -> None:
        tex = self.textures[int(rng.integers(len(self.textures)))]
        tint = rng.uniform(0.6, 1.0, 3)
        pb.changeVisualShape(
            body,
            -1,
            textureUniqueId=tex,
            rgbaColor=[*tint.tolist(), 1.0],
            physicsClientId=self.scene.client,
        )
        self.scene.set_pose(body, T)
        self.shown.append(body)

    def _corners(self, body: int, boxes) -> np.ndarray:
        T = self.scene._link_poses(body, [k for k, _ in boxes])
        return np.concatenate(
            [geo.transform_points(t, b) for t, (_, b) in zip(T, boxes, strict=True)]
        )


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _parked() -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = _PARK
    return T


def defocus(rgb: np.ndarray, sigma_px: float) -> np.ndarray:
    """A slight Gaussian defocus (kernel radius ``ceil(2 sigma)``, borders replicated); the
    image itself for ``sigma_px == 0``."""
    if sigma_px <= 0:
        return rgb
    r = int(np.ceil(2 * sigma_px))
    return cv2.GaussianBlur(rgb, (2 * r + 1, 2 * r + 1), sigma_px, borderType=cv2.BORDER_REPLICATE)


def blur_radius(sigma_px: float) -> int:
    """The pixels :func:`defocus` reaches beyond a changed pixel."""
    return int(np.ceil(2 * sigma_px)) if sigma_px > 0 else 0
