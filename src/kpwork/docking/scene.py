"""Seed 004's docking scene: the logo board, a C920-like camera on a mobile base, the six
test locations, rendering, box corners from segmentation, and pose-error bookkeeping.

Frames (``T_a_b`` maps b into a):

* world ``W``: on the floor directly below the board centre; x to the right along the board
  (as a robot facing it sees it), y into the board, z up.
* board ``B`` (seed 004's ``K_logo``): origin at the board's upper-left corner, x right, y down,
  z into the board; the logos lie in z = 0 (a raised logo at z = -raise), the board face at
  z = +1 mm behind them. This is OpenCV's object convention, so ``solvePnP``'s ``tvec`` is the
  board origin in camera coordinates.
* base: x forward, y left, z up (REP 103), its origin on the floor under the camera, so the
  docking pose (lateral x, range, yaw) of base and camera coincide. The husky body is drawn
  behind that point.
* camera: OpenCV (x right, y down, z ahead) at ``cam_height_m``, looking along base x.

Docking pose: ``lateral`` = world x of the base, ``range`` = its distance in front of the board
plane (-y), ``yaw`` = heading, 0 facing the board squarely, positive turning left.
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import dataclass

import cv2
import numpy as np
import pybullet as pb

from .. import geometry as geo
from ..camera import Camera
from ..render import Frame, Scene

LOCATIONS = ("dock", "amcl", "left_close", "left_far", "right_close", "right_far")
_R_W_B = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # columns: board x, y, z in W
_R_BASE_CAM = np.array([[0.0, 0, 1], [-1.0, 0, 0], [0, -1.0, 0]])  # columns: cam x, y, z
_HUSKY_BEHIND_M = 0.52  # husky base_link spans x in [-0.505, 0.505]: its front stays behind


@dataclass(frozen=True)
class Target:
    """The board with three logos (seed 004 Fig. 1); sizes in m.

    ``logo_xy_m`` (3, 2): upper-left corner of each logo in the board frame, in the order the
    PnP correspondences use (upper-left logo, upper-right logo, lower logo).
    ``raised`` : index of the logo raised ``raise_m`` off the board towards the camera (seed
    004 raised the upper-right one), or -1 for the coplanar target.
    """

    board_w_m: float = 0.20
    board_h_m: float = 0.15
    logo_w_m: float = 0.09
    logo_h_m: float = 0.03
    logo_xy_m: tuple = ((0.005, 0.02), (0.105, 0.02), (0.055, 0.10))
    raised: int = 1
    raise_m: float = 0.02
    board_top_m: float = 0.47

    def scaled(self, s: float) -> Target:
        """The same layout ``s`` times larger (board, logos and the raise)."""
        return Target(
            self.board_w_m * s,
            self.board_h_m * s,
            self.logo_w_m * s,
            self.logo_h_m * s,
            tuple((x * s, y * s) for x, y in self.logo_xy_m),
            self.raised,
            self.raise_m * s,
            self.board_top_m,
        )

    def coplanar(self) -> Target:
        return Target(
            self.board_w_m,
            self.board_h_m,
            self.logo_w_m,
            self.logo_h_m,
            self.logo_xy_m,
            -1,
            0.0,
            self.board_top_m,
        )

    def logo_corners(self) -> np.ndarray:
        """(3, 4, 3) logo corners in the board frame: upper-left, upper-right, lower-right,
        lower-left of each logo."""
        out = np.zeros((3, 4, 3))
        w, h = self.logo_w_m, self.logo_h_m
        for i, (x, y) in enumerate(self.logo_xy_m):
            z = -self.raise_m if i == self.raised else 0.0
            out[i] = [[x, y, z], [x + w, y, z], [x + w, y + h, z], [x, y + h, z]]
        return out

    def object_points(self, kind: str) -> np.ndarray:
        """Object points (N, 3): ``"box"`` the upper-left and lower-right corner of each logo
        (seed 004's six), ``"corners"`` all four corners of each logo (twelve)."""
        c = self.logo_corners()
        if kind == "box":
            return c[:, [0, 2]].reshape(-1, 3)
        if kind == "corners":
            return c.reshape(-1, 3)
        raise ValueError(f"unknown point kind {kind!r}; choose 'box' or 'corners'")

    @property
    def centre_B(self) -> np.ndarray:
        return np.array([self.board_w_m / 2, self.board_h_m / 2, 0.0])

    def T_world_board(self) -> np.ndarray:
        return geo.make_transform(_R_W_B, [-self.board_w_m / 2, 0.0, self.board_top_m])


# ---------------------------------------------------------------------- robot and camera
def c920(fx_px, fy_px, cx_px, cy_px, dist=(0, 0, 0, 0, 0), width=960, height=720) -> Camera:
    """A Logitech C920-like camera at 960 x 720 (pixel-centre convention)."""
    K = np.array([[fx_px, 0.0, cx_px], [0.0, fy_px, cy_px], [0.0, 0.0, 1.0]])
    return Camera(K=K, dist=np.asarray(dist, dtype=float), width=width, height=height, name="c920")


def T_base_cam(height_m: float, pitch_up_deg: float = 0.0) -> np.ndarray:
    """Camera on the base: ``height_m`` above the floor, looking forward, tilted up."""
    a = np.radians(pitch_up_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return geo.make_transform(_R_BASE_CAM @ Rx, [0.0, 0.0, height_m])


def T_world_base(lateral_m: float, range_m: float, yaw_rad: float) -> np.ndarray:
    """Base pose from the docking pose (see the module docstring)."""
    th = yaw_rad + np.pi / 2
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1.0]])
    return geo.make_transform(R, [lateral_m, -range_m, 0.0])


def docking_pose(T_world_base_: np.ndarray) -> np.ndarray:
    """(lateral_m, range_m, yaw_rad) of a base pose; inverse of :func:`T_world_base`."""
    T = np.asarray(T_world_base_)
    yaw = np.arctan2(T[1, 0], T[0, 0]) - np.pi / 2
    return np.array([T[0, 3], -T[1, 3], (yaw + np.pi) % (2 * np.pi) - np.pi])


def facing_yaw(lateral_m: float, range_m: float) -> float:
    """Yaw that points the base (and camera) at the board centre."""
    return float(np.arctan2(range_m, -lateral_m) - np.pi / 2)


def docking_from_estimate(
    T_cam_board: np.ndarray, target: Target, T_base_cam_: np.ndarray
) -> np.ndarray:
    """Docking pose (3,) implied by an estimated ``T_cam_board`` and the known mount."""
    T_wb = target.T_world_board() @ geo.inverse(T_cam_board) @ geo.inverse(T_base_cam_)
    return docking_pose(T_wb)


@dataclass(frozen=True)
class Location:
    name: str
    lateral_m: float
    range_m: float
    yaw_rad: float


def locations(lateral_m, range_m, yaw_offset_deg) -> list[Location]:
    """The six test locations; each yaw faces the board centre plus its offset."""
    if not len(lateral_m) == len(range_m) == len(yaw_offset_deg) == len(LOCATIONS):
        raise ValueError(
            f"need {len(LOCATIONS)} lateral, range and yaw values ({LOCATIONS}), "
            f"got {len(lateral_m)}, {len(range_m)}, {len(yaw_offset_deg)}"
        )
    return [
        Location(n, float(x), float(r), facing_yaw(x, r) + np.radians(dy))
        for n, x, r, dy in zip(LOCATIONS, lateral_m, range_m, yaw_offset_deg, strict=True)
    ]


def T_cam_board_at(loc_pose: np.ndarray, target: Target, T_base_cam_: np.ndarray) -> np.ndarray:
    """True ``T_cam_board`` for a base pose ``T_world_base`` (4, 4)."""
    return geo.inverse(loc_pose @ T_base_cam_) @ target.T_world_board()


# ---------------------------------------------------------------------- rendering
def _logo_texture(seed_text: str = "KP") -> np.ndarray:
    tex = np.full((90, 270, 3), (30, 60, 160), np.uint8)
    cv2.putText(tex, seed_text, (60, 72), cv2.FONT_HERSHEY_DUPLEX, 2.6, (255, 255, 255), 5)
    cv2.circle(tex, (225, 45), 28, (240, 190, 40), -1)
    return tex


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level stdout (pybullet's URDF warnings bypass Python's sys.stdout)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


class DockScene:
    """pybullet scene with the board, the logos and a husky; renders through the C920.

    Use as a context manager. ``logo_ids`` are the logos' body ids in segmentation order.
    """

    def __init__(self, target: Target, husky: bool = True) -> None:
        self.target = target
        self.scene = Scene(background_rgb=(200, 205, 210))
        T_wb = target.T_world_board()
        # board face 1 mm behind the logo plane, so coplanar logos never z-fight with it
        half = [target.board_w_m / 2, target.board_h_m / 2, 0.002]
        T_board_box = geo.make_transform(np.eye(3), [half[0], half[1], 0.001 + half[2]])
        self.board_id = self.scene.add_box(half, T_wb @ T_board_box, rgba=(0.93, 0.93, 0.9, 1))
        post = [0.01, 0.01, (target.board_top_m - target.board_h_m) / 2]
        self.scene.add_box(
            post, geo.make_transform(np.eye(3), [0, 0.01, post[2]]), rgba=(0.3, 0.3, 0.3, 1)
        )
        tex = _logo_texture()
        self.logo_ids = []
        for c in target.logo_corners():
            T_b_logo = geo.make_transform(np.eye(3), c[0])
            self.logo_ids.append(
                self.scene.add_textured_quad(
                    tex, (target.logo_w_m, target.logo_h_m), T_wb @ T_b_logo
                )
            )
        self.husky_id = None
        if husky:
            import pybullet_data

            with _quiet_stdout():  # the husky URDF lacks inertials; pybullet says so per link
                self.husky_id = pb.loadURDF(
                    os.path.join(pybullet_data.getDataPath(), "husky/husky.urdf"),
                    useFixedBase=True,
                    physicsClientId=self.scene.client,
                )

    def __enter__(self) -> DockScene:
        return self

    def __exit__(self, *exc) -> None:
        self.scene.close()

    def place_base(self, T_world_base_: np.ndarray) -> None:
        if self.husky_id is not None:
            T = T_world_base_ @ geo.make_transform(np.eye(3), [-_HUSKY_BEHIND_M, 0, 0])
            self.scene.set_pose(self.husky_id, T)

    def render(self, camera: Camera, T_world_cam: np.ndarray, supersample: int = 1) -> Frame:
        return self.scene.render(
            camera.copy(T_cam_world=geo.inverse(T_world_cam)), supersample=supersample, far=6.0
        )


def boxes_from_segmentation(seg: np.ndarray, logo_ids: list[int]) -> np.ndarray:
    """Axis-aligned box of each logo's mask: (n_logos, 2, 2) upper-left and lower-right
    corners in pixels, on the mask's outer pixel edges (a pixel's centre is its coordinate,
    so its edges are half a pixel away). A logo with no pixel gives NaN."""
    out = np.full((len(logo_ids), 2, 2), np.nan)
    for i, b in enumerate(logo_ids):
        m = seg == b
        # the mask's occupied columns and rows (the same extremes as its pixels' coordinates,
        # without listing every pixel: 5x faster on a 960x720 frame)
        u, v = np.flatnonzero(m.any(axis=0)), np.flatnonzero(m.any(axis=1))
        if len(u):
            out[i] = [[u[0] - 0.5, v[0] - 0.5], [u[-1] + 0.5, v[-1] + 0.5]]
    return out


def projected_boxes(
    camera: Camera, T_cam_board: np.ndarray, target: Target, samples_per_edge: int = 64
) -> np.ndarray:
    """Boxes (n_logos, 2, 2) of the logos' projected outlines, without rendering.

    The outline is sampled densely because distortion bends straight edges; this is the box a
    perfect detector would draw, and what the Monte-Carlo runs use instead of renders.
    """
    c = target.logo_corners()  # (3, 4, 3)
    s = np.linspace(0, 1, samples_per_edge, endpoint=False)[:, None]
    out = np.zeros((len(c), 2, 2))
    for i, q in enumerate(c):
        edge = np.concatenate([q[k] + s * (q[(k + 1) % 4] - q[k]) for k in range(4)])
        uv = camera.project_cam(geo.transform_points(T_cam_board, edge))
        out[i] = [uv.min(axis=0), uv.max(axis=0)]
    return out


# ---------------------------------------------------------------------- image points
def image_points(
    kind: str,
    camera: Camera,
    T_cam_board: np.ndarray,
    target: Target,
    boxes: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Object points (N, 3) and their image points (N, 2) for one view.

    kind : ``"true_box_corners"`` the true projections of the upper-left and lower-right logo
    corners (issue input a); ``"box"`` the upper-left and lower-right corners of each logo's
    axis-aligned box (b; ``boxes`` from a render, else :func:`projected_boxes`); ``"corners"``
    all four true corners of each logo (d). Noise (c) is added by the caller.
    """
    if kind == "box":
        b = projected_boxes(camera, T_cam_board, target) if boxes is None else boxes
        return target.object_points("box"), b.reshape(-1, 2)
    pts = {"true_box_corners": "box", "corners": "corners"}.get(kind)
    if pts is None:
        raise ValueError(f"unknown image-point kind {kind!r}")
    P = target.object_points(pts)
    return P, camera.project_cam(geo.transform_points(T_cam_board, P))
