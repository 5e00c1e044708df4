"""A robot cell with operators: the Panda at the base-frame origin, up to two humanoids driven
by motion clips, and the cameras that watch them (world frame = the robot base frame).

A frame is a plain, picklable *state* ``{"q": (7,) Panda joints, "people": [(clip, t_s, x_m,
y_m, heading_rad), ...]}``; :class:`Cell` applies it and renders :class:`View` s with the truth
a view needs: per person the box of its visible pixels, its segment area, the true keypoints
and projections, COCO visibility and which keypoints another body hides. Renders run in worker
processes through :func:`render_states` (``kpwork.parallel``: each worker builds its own cell).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from . import geometry as geo
from . import humanoid as hu
from . import parallel, robots
from . import posenet_hr as hr
from .camera import Camera
from .posenet import NetConfig, apply_affine, crop_transform, mask_box
from .render import Light, Scene

PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))
# a working range of the arm (rad): its motion and random configurations stay inside
PANDA_MID = np.array([0.0, 0.1, 0.0, -1.9, 0.0, 1.9, 0.8])
PANDA_AMP = np.array([1.2, 0.6, 0.6, 0.6, 1.0, 0.5, 1.0])
BACKGROUND = (118, 122, 126)
TORSO_RGBA = ((0.35, 0.45, 0.62, 1.0), (0.62, 0.52, 0.25, 1.0))


def hull_urdf(urdf: Path, folder: Path) -> Path:
    """A copy of the Panda's URDF in ``folder`` that draws each link as its convex collision
    mesh: the robot looks like the shapes the safety distances are computed on, and a
    render costs about half (the detailed visual meshes took 25 of 45 ms of CPU per frame)."""
    text = urdf.read_text()
    mesh = urdf.parent / "meshes"
    text = text.replace("package://meshes/visual/", f"{mesh}/collision/")
    text = text.replace("package://meshes/", f"{mesh}/")
    out = Path(folder) / "panda_hulls.urdf"
    out.write_text(text)
    return out


def panda_q(t_s: float, phase: np.ndarray, period_s: float = 6.0) -> np.ndarray:
    """(7,) the arm's joints at time ``t_s`` of a smooth motion set by ``phase`` (7,)."""
    return PANDA_MID + PANDA_AMP * np.sin(
        2 * np.pi * t_s / period_s * (1 + 0.3 * phase) + 2 * np.pi * phase
    )


def random_q(rng: np.random.Generator) -> np.ndarray:
    return PANDA_MID + PANDA_AMP * rng.uniform(-1, 1, 7)


def look_camera(eye, target, K: np.ndarray, dist, width: int, height: int, name: str) -> Camera:
    return Camera(
        K=K,
        dist=dist,
        width=width,
        height=height,
        name=name,
        T_cam_world=geo.inverse(geo.look_at(np.asarray(eye, float), np.asarray(target, float))),
    )


def ring_eye(azimuth_rad: float, radius_m: float, height_m: float, centre) -> np.ndarray:
    c = np.asarray(centre, float)
    return np.array(
        [c[0] + radius_m * np.cos(azimuth_rad), c[1] + radius_m * np.sin(azimuth_rad), height_m]
    )


@dataclass
class PersonView:
    """One person in one view: ``box`` (4,) of its visible pixels, ``area`` (px), ``P`` (17, 3)
    world keypoints, ``uv`` (17, 2) true projections, ``v`` (17,) COCO flags, ``hidden``
    (17,) hidden by another body, ``image`` its crop or training patch, ``A`` (2, 3) the
    image-to-crop affine, ``uv_img`` the truth in the crop or patch, ``head`` (2, 2) the
    projected neck and head top (PCKh)."""

    pid: int
    box: np.ndarray
    area: float
    P: np.ndarray
    uv: np.ndarray
    v: np.ndarray
    hidden: np.ndarray
    image: np.ndarray
    A: np.ndarray
    uv_img: np.ndarray
    head: np.ndarray


@dataclass
class View:
    camera: str
    people: list[PersonView] = field(default_factory=list)
    rgb: np.ndarray | None = None


class Cell:
    """The Panda and two humanoids in a pybullet DIRECT world (see the module doc)."""

    def __init__(self) -> None:
        self.scene = Scene(background_rgb=BACKGROUND)
        c = self.client = self.scene.client
        spec = robots.load_spec("panda")
        self.robot = robots.PybulletRobot(
            dataclasses.replace(spec, urdf=hull_urdf(spec.urdf, self.scene._tmp)), c
        )
        for j in range(-1, pb.getNumJoints(self.robot.body, physicsClientId=c)):
            rgba = (0.25, 0.25, 0.27, 1) if j in (0, 8, 9, 10) else (0.88, 0.88, 0.9, 1)
            pb.changeVisualShape(self.robot.body, j, rgbaColor=list(rgba), physicsClientId=c)
        self._arm = [self.robot.joint_index[n] for n in PANDA_JOINTS]
        self.people = [hu.Person(c, torso_rgba=t) for t in TORSO_RGBA]
        floor = np.eye(4)
        floor[2, 3] = -0.01
        self.scene.add_box([3.0, 3.0, 0.01], floor, rgba=(0.55, 0.55, 0.52, 1))
        self._clips: dict[str, hu.MotionClip] = {}
        self.light = Light(ambient=0.55, diffuse=0.5)

    def close(self) -> None:
        self.scene.close()

    def clip(self, name: str) -> hu.MotionClip:
        if name not in self._clips:
            self._clips[name] = hu.MotionClip.load(name)
        return self._clips[name]

    def set_state(self, state: dict) -> None:
        for j, v in zip(self._arm, state["q"], strict=True):
            pb.resetJointState(self.robot.body, j, float(v), physicsClientId=self.client)
        for i, person in enumerate(self.people):
            if i < len(state["people"]):
                name, t, x, y, h, *pose = state["people"][i]
                pose = pose[0] if pose else self.clip(name).pose(t)
                person.set_pose(pose, hu.placement(x, y, h))
            else:
                person.hide()

    def keypoints(self, n: int) -> np.ndarray:
        """(n, 17, 3) world keypoints of the first ``n`` people."""
        return np.stack([p.keypoints() for p in self.people[:n]])

    def view(
        self,
        camera: Camera,
        n_people: int,
        mode: str,
        cfg: NetConfig,
        min_pixels: int = 150,
        keep_rgb: bool = False,
    ) -> View:
        """Render ``camera`` and cut each person seen by at least ``min_pixels`` pixels:
        ``mode`` ``"train"`` keeps a training patch (``posenet_hr.make_patch``), ``"test"`` the
        net's crop of the person's box (both low-passed when ``cfg.antialias`` is set)."""
        f = self.scene.render(camera, light=self.light)
        out = View(camera.name, rgb=f.rgb if keep_rgb else None)
        for i, person in enumerate(self.people[:n_people]):
            mask = np.isin(f.seg, person.bodies)
            box = mask_box(mask)
            if box is None or mask.sum() < min_pixels:
                continue
            P = person.keypoints()
            uv, v, hidden = hu.visibility(P, camera, f.depth, f.seg, person.bodies)
            head = camera.project(np.stack([person.neck(), person.head_top()]))
            aa = getattr(cfg, "antialias", False)  # posenet_hr.NetConfig: low-passed crops
            if mode == "train":
                img, uv_img = hr.make_patch(
                    f.rgb, box, uv, hr.NetConfig(size=cfg.size, pad=cfg.pad, antialias=aa)
                )
                A = np.zeros((2, 3))
            else:
                A = crop_transform(box, cfg.size, cfg.pad)
                img, uv_img = hr.crop(f.rgb, A, cfg.size, aa), apply_affine(A, uv)
            out.people.append(
                PersonView(i, box, float(mask.sum()), P, uv, v, hidden, img, A, uv_img, head)
            )
        return out


# ------------------------------------------------------------------ workers
def _init_cell() -> Cell:
    return Cell()


def _close_cell(cell: Cell) -> None:
    cell.close()


def _render_item(cell: Cell, item):
    state, cameras, mode, cfg, keep_rgb = item
    cell.set_state(state)
    return [cell.view(cam, len(state["people"]), mode, cfg, keep_rgb=keep_rgb) for cam in cameras]


def render_states(
    states: list[dict],
    cameras: list[list[Camera]] | list[Camera],
    mode: str,
    cfg: NetConfig,
    workers: int = 1,
    keep_rgb: bool = False,
) -> list[list[View]]:
    """Render every state through its cameras (one list for all states, or one list per
    state); returns ``views[state][camera]``."""
    per = cameras if cameras and isinstance(cameras[0], list) else [cameras] * len(states)
    items = [(s, c, mode, cfg, keep_rgb) for s, c in zip(states, per, strict=True)]
    return parallel.map_ordered(
        _render_item,
        items,
        workers=workers,
        init=_init_cell,
        teardown=_close_cell,
        chunksize=max(1, len(items) // (8 * max(workers, 1))),
    )


# ------------------------------------------------------------------ frames
def random_states(
    rng: np.random.Generator,
    n: int,
    clips: list[str],
    area,
    p_second: float,
    min_gap_m: float = 0.45,
    p_mix: float = 0.0,
    jitter_deg: float = 0.0,
) -> list[dict]:
    """``n`` random frames: the arm anywhere in its range, one person, a second one with
    probability ``p_second`` at least ``min_gap_m`` from the first (they may overlap in a
    view, not in space).

    With ``p_mix`` or ``jitter_deg`` above 0 (training renders), each limb of a person takes,
    with probability ``p_mix``, the pose of a random frame of a random clip among ``clips``
    (``humanoid.mix_pose``), and every spherical joint turns by ``jitter_deg``
    (``humanoid.jitter_pose``); the person's entry then carries its (43,) pose after the clip
    name and time. Both at 0 draw nothing extra: the same frames as before."""
    out = []
    cache: dict[str, hu.MotionClip] = {}

    def clip(name):
        if name not in cache:
            cache[name] = hu.MotionClip.load(name)
        return cache[name]

    def person():
        name = str(rng.choice(clips))
        base = (
            name,
            float(rng.uniform(0, clip(name).duration_s)),
            float(rng.uniform(area[0], area[1])),
            float(rng.uniform(area[2], area[3])),
            float(rng.uniform(-np.pi, np.pi)),
        )
        if p_mix <= 0 and jitter_deg <= 0:
            return base
        donors = {}
        for limb in hu.LIMBS:
            if rng.uniform() < p_mix:
                d = clip(str(rng.choice(clips)))
                donors[limb] = d.pose(rng.uniform(0, d.duration_s))
        pose = hu.mix_pose(clip(name).pose(base[1]), donors)
        if jitter_deg > 0:
            pose = hu.jitter_pose(pose, rng, jitter_deg)
        return (*base, pose)

    for _ in range(n):
        people = [person()]
        if rng.uniform() < p_second:
            for _ in range(50):
                p2 = person()
                if np.hypot(p2[2] - people[0][2], p2[3] - people[0][3]) >= min_gap_m:
                    people.append(p2)
                    break
        out.append({"q": random_q(rng), "people": people})
    return out
