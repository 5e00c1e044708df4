"""Calibration boards, their detection, and mono / stereo / camera-to-base calibration.

All solvers are OpenCV's (``calibrateCamera``, ``stereoCalibrate``, ``solvePnP``); this module
supplies board models whose texture, object points and detector agree, renders views of them
through a ground-truth :class:`~kpwork.camera.Camera`, and compares what OpenCV recovers with
that truth.

Board frame (both kinds): origin at the top-left corner of the board's texture, x along its
columns, y along its rows (down the printed image), z into the board; the printed side faces
``-z``, the OpenCV convention in which a camera looking at the board sees it unmirrored.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from tqdm.auto import tqdm

from . import geometry as geo
from .camera import Camera
from .fileio import atomic_write_text
from .render import Light, Scene


class CalibrationError(RuntimeError):
    """Calibration cannot proceed (too few usable views, degenerate data)."""


# ====================================================================== boards
@dataclass(frozen=True)
class Checkerboard:
    """A chessboard with ``cols x rows`` *inner* corners and square side ``square_m``."""

    cols: int = 9
    rows: int = 6
    square_m: float = 0.03
    margin_squares: float = 1.0
    px_per_square: int = 64

    @property
    def size_m(self) -> tuple[float, float]:
        m = 2 * self.margin_squares * self.square_m
        return ((self.cols + 1) * self.square_m + m, (self.rows + 1) * self.square_m + m)

    @property
    def grid(self) -> tuple[int, int]:
        """Mesh cells with a vertex on every square corner (see ``Scene.add_textured_quad``)."""
        if self.margin_squares != int(self.margin_squares):
            return (1, 1)
        m = 2 * int(self.margin_squares)
        return (self.cols + 1 + m, self.rows + 1 + m)

    def object_points(self) -> np.ndarray:
        """Inner corners (N, 3) in the board frame, row-major as OpenCV returns them."""
        off = (self.margin_squares + 1.0) * self.square_m
        j, i = np.mgrid[0 : self.rows, 0 : self.cols]
        P = np.stack(
            [i.ravel() * self.square_m + off, j.ravel() * self.square_m + off, np.zeros(i.size)],
            axis=1,
        )
        return P

    def texture(self) -> np.ndarray:
        """The printed board, (H, W, 3) uint8, white margin included."""
        s = self.px_per_square
        m = round(self.margin_squares * s)
        nx, ny = self.cols + 1, self.rows + 1
        j, i = np.mgrid[0 : ny * s, 0 : nx * s]
        sq = (((i // s) + (j // s)) % 2 == 0).astype(np.uint8)  # top-left square black
        img = np.full((ny * s + 2 * m, nx * s + 2 * m), 255, np.uint8)
        img[m : m + ny * s, m : m + nx * s] = 255 * (1 - sq)
        return np.dstack([img] * 3)

    def detect(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Sub-pixel inner corners ``(uv (N, 2), ids (N,))`` or ``None`` when not found.

        Uses ``findChessboardCornersSB`` (exhaustive, accuracy). A chessboard is symmetric: the
        corner order may come back rotated by 180 deg, which is harmless for intrinsics but
        makes the board unfit for extrinsics or stereo (use :class:`CharucoBoard` there).
        """
        flags = cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY | cv2.CALIB_CB_NORMALIZE_IMAGE
        ok, corners = cv2.findChessboardCornersSB(gray, (self.cols, self.rows), flags=flags)
        if not ok:
            return None
        return corners.reshape(-1, 2).astype(np.float64), np.arange(self.cols * self.rows)


@dataclass(frozen=True)
class CharucoBoard:
    """A ChArUco board: ``squares_x x squares_y`` squares with ArUco markers in the white ones."""

    squares_x: int = 12
    squares_y: int = 9
    square_m: float = 0.025
    marker_m: float = 0.015
    dictionary: str = "DICT_4X4_100"
    px_per_square: int = 96

    @property
    def size_m(self) -> tuple[float, float]:
        return (self.squares_x * self.square_m, self.squares_y * self.square_m)

    @property
    def grid(self) -> tuple[int, int]:
        """Mesh cells with a vertex on every square corner (see ``Scene.add_textured_quad``)."""
        return (self.squares_x, self.squares_y)

    def cv_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board (built once per board definition)."""
        return _cv_charuco(self)

    def object_points(self) -> np.ndarray:
        """Chessboard corners (N, 3) in the board frame, indexed by ChArUco id."""
        return np.asarray(self.cv_board().getChessboardCorners(), dtype=np.float64)

    def texture(self) -> np.ndarray:
        s = self.px_per_square
        img = self.cv_board().generateImage(
            (self.squares_x * s, self.squares_y * s), marginSize=0, borderBits=1
        )
        return np.dstack([img] * 3)

    def detect(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Sub-pixel corners ``(uv (N, 2), ids (N,))``; ``None`` when fewer than 6 are found."""
        # The detector's own corner estimate is used as it is: an extra cv2.cornerSubPix with
        # a window that reaches the markers' black borders biased corners by 0.1-0.2 px here.
        corners, ids, _, _ = _charuco_detector(self).detectBoard(gray)
        if ids is None or len(ids) < 6:
            return None
        uv = corners.reshape(-1, 2)
        return uv.reshape(-1, 2).astype(np.float64), ids.ravel().astype(int)


@functools.lru_cache(maxsize=8)
def _cv_charuco(board: CharucoBoard) -> cv2.aruco.CharucoBoard:
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    return cv2.aruco.CharucoBoard(
        (board.squares_x, board.squares_y), board.square_m, board.marker_m, d
    )


@functools.lru_cache(maxsize=8)
def _charuco_detector(board: CharucoBoard) -> cv2.aruco.CharucoDetector:
    return cv2.aruco.CharucoDetector(_cv_charuco(board))


Board = Checkerboard | CharucoBoard


def make_board(kind: str, **kw) -> Board:
    """``make_board("checkerboard" | "charuco", ...)``."""
    kinds = {"checkerboard": Checkerboard, "charuco": CharucoBoard}
    if kind not in kinds:
        raise ValueError(f"unknown board kind {kind!r}; choose one of {sorted(kinds)}")
    return kinds[kind](**kw)


# ====================================================================== synthetic views
@dataclass
class BoardView:
    """A rendered view of a board with its ground truth."""

    name: str
    rgb: np.ndarray
    T_cam_board: np.ndarray


def sample_board_poses(
    board: Board,
    cameras: Camera | list[Camera],
    n: int,
    rng: np.random.Generator,
    distance_m: tuple[float, float] = (0.3, 0.5),
    max_tilt_deg: float = 50.0,
    margin_px: float = 8.0,
    max_tries: int = 20000,
) -> list[np.ndarray]:
    """``n`` poses ``T_cam0_board`` (4, 4) with the whole board inside every camera's image.

    Poses are in the frame of ``cameras[0]``; the others are placed by their ``T_cam_world``
    relative to it. Each pose: the board centre on a random ray through camera 0's image at a
    random distance, facing the camera, tilted about a random in-plane axis by up to
    ``max_tilt_deg`` and rolled at random. Raises ``CalibrationError`` if ``max_tries`` draws
    cannot give ``n`` valid poses (board too large for the distance range).
    """
    cams = [cameras] if isinstance(cameras, Camera) else list(cameras)
    w, h = board.size_m
    outline = np.array([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0]], float)
    centre = np.array([w / 2, h / 2, 0.0])
    T_world_cam0 = cams[0].T_world_cam
    W0, H0 = cams[0].width, cams[0].height
    poses: list[np.ndarray] = []
    for _ in range(max_tries):
        if len(poses) == n:
            break
        uv = rng.uniform([0.1 * W0, 0.1 * H0], [0.9 * W0, 0.9 * H0])
        ray = cams[0].rays(uv[None])[0]  # camera-frame ray: the camera's pose does not enter
        d = rng.uniform(*distance_m)
        axis = rng.normal(size=2)
        axis = np.array([*axis / np.linalg.norm(axis), 0.0])
        tilt = np.radians(rng.uniform(0, max_tilt_deg))
        roll = rng.uniform(-np.pi, np.pi)
        R = geo.exp_so3(axis * tilt) @ geo.exp_so3(np.array([0, 0, roll]))
        T = geo.make_transform(R, ray / ray[2] * d - R @ centre)
        P_world = geo.transform_points(T_world_cam0 @ T, outline)
        if all(_inside(c, c.project(P_world), margin_px) for c in cams):
            poses.append(T)
    if len(poses) < n:
        raise CalibrationError(
            f"could place only {len(poses)} of {n} board views inside the "
            f"image(s) at distances {distance_m} m"
        )
    return poses


def _inside(cam: Camera, px: np.ndarray, margin_px: float) -> bool:
    return bool(
        np.all(np.isfinite(px))
        and np.all(px >= margin_px)
        and np.all(px[:, 0] <= cam.width - 1 - margin_px)
        and np.all(px[:, 1] <= cam.height - 1 - margin_px)
    )


def render_board_views(
    board: Board,
    cameras: list[Camera],
    T_cam0_boards: list[np.ndarray],
    supersample: int = 2,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
    light: Light | None = None,
    desc: str = "render",
) -> list[list[BoardView]]:
    """Render each board pose through every camera of a rig.

    Poses are given in the first camera's frame; ``cameras[i].T_cam_world`` places camera i
    (the first camera's ``T_cam_world`` defines the world). Returns ``views[i][k]``: camera i,
    pose k. ``noise_std`` adds Gaussian sensor noise in grey levels.
    """
    rng = rng or np.random.default_rng(0)
    light = light or Light(ambient=0.85, diffuse=0.15)
    tex = board.texture()
    T_world_cam0 = cameras[0].T_world_cam
    out: list[list[BoardView]] = [[] for _ in cameras]
    with Scene(background_rgb=(110, 110, 110)) as scene:
        body = scene.add_textured_quad(tex, board.size_m, np.eye(4), grid=board.grid)
        for k, T_cam0_board in enumerate(tqdm(T_cam0_boards, desc=desc, leave=False)):
            T_world_board = T_world_cam0 @ T_cam0_board
            scene.set_pose(body, T_world_board)
            for i, cam in enumerate(cameras):
                rgb = scene.render(cam, supersample=supersample, light=light).rgb
                if noise_std > 0:
                    rgb = np.clip(rgb + rng.normal(0, noise_std, rgb.shape), 0, 255)
                    rgb = rgb.astype(np.uint8)
                out[i].append(
                    BoardView(
                        name=f"{cam.name}_view{k:03d}",
                        rgb=rgb,
                        T_cam_board=cam.T_cam_world @ T_world_board,
                    )
                )
    return out


# ====================================================================== detection
@dataclass
class Detections:
    """Board corners found in a set of views: per used view, ``uv`` (N_k, 2) and ``ids``."""

    names: list[str] = field(default_factory=list)
    uv: list[np.ndarray] = field(default_factory=list)
    ids: list[np.ndarray] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.names)

    def subset(self, idx) -> Detections:
        return Detections(
            [self.names[i] for i in idx],
            [self.uv[i] for i in idx],
            [self.ids[i] for i in idx],
            list(self.skipped),
        )


def detect_views(board: Board, views: list[BoardView], desc: str = "detect") -> Detections:
    """Detect the board in every view; views where it is not found are listed in ``skipped``."""
    det = Detections()
    for v in tqdm(views, desc=desc, leave=False):
        gray = cv2.cvtColor(v.rgb, cv2.COLOR_RGB2GRAY)
        found = board.detect(gray)
        if found is None:
            det.skipped.append(v.name)
            continue
        det.names.append(v.name)
        det.uv.append(found[0])
        det.ids.append(found[1])
    return det


# ====================================================================== mono
@dataclass
class MonoResult:
    camera: Camera
    rms_px: float
    per_view_rms_px: np.ndarray
    T_cam_boards: list[np.ndarray]
    used: list[str]
    skipped: list[str]


def calibrate_mono(
    board: Board,
    det: Detections,
    image_size: tuple[int, int],
    min_views: int = 3,
    fix_k3: bool = True,
    name: str = "camera",
) -> MonoResult:
    """``cv2.calibrateCamera`` on the detected corners.

    Parameters
    ----------
    image_size : (width, height) in pixels.
    min_views : fewer usable views raise ``CalibrationError`` naming how many were found.
    fix_k3 : hold k3 at 0. With 5 free distortion terms a moderate lens lets k3 absorb error
        from the intrinsics (NOTES.md: k3 took -0.15 with true zero distortion).
    """
    if len(det) < min_views:
        raise CalibrationError(
            f"the board was found in {len(det)} view(s) (skipped: {det.skipped}); "
            f"calibration needs at least {min_views}"
        )
    obj_all = board.object_points()
    obj = [obj_all[ids].astype(np.float32) for ids in det.ids]
    img = [uv.astype(np.float32).reshape(-1, 1, 2) for uv in det.uv]
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj, img, tuple(image_size), None, None, flags=flags, criteria=criteria
    )
    cam = Camera(
        K=K, dist=np.asarray(dist).ravel()[:5], width=image_size[0], height=image_size[1], name=name
    )
    Ts = [geo.rvec_tvec_to_transform(r, t) for r, t in zip(rvecs, tvecs, strict=True)]
    per_view = np.array(
        [
            np.sqrt(
                np.mean(
                    np.sum(
                        (cam.project_cam(geo.transform_points(T, o)) - u.reshape(-1, 2)) ** 2,
                        axis=1,
                    )
                )
            )
            for T, o, u in zip(Ts, obj, img, strict=True)
        ]
    )
    return MonoResult(cam, float(rms), per_view, Ts, list(det.names), list(det.skipped))


INTRINSIC_ERRORS = ("fx_rel_err", "fy_rel_err", "cx_rel_err", "cy_rel_err")


def intrinsics_errors(est: Camera, true: Camera) -> dict[str, float]:
    """Relative errors of fx, fy, cx, cy and absolute errors of the distortion terms."""
    out = {
        f"{k}_rel_err": abs(getattr(est, k) - getattr(true, k)) / abs(getattr(true, k))
        for k in ("fx", "fy", "cx", "cy")
    }
    for i, k in enumerate(("k1", "k2", "p1", "p2", "k3")):
        out[f"{k}_abs_err"] = float(abs(est.dist[i] - true.dist[i]))
    return out


def max_distortion_displacement_px(est: Camera, true: Camera, step: int = 8) -> float:
    """Largest pixel displacement between the two lens models over the image grid.

    Compares where the same ray lands in both cameras; the distortion terms are correlated, so
    this says more about the recovered lens than term-by-term errors.
    """
    u, v = np.meshgrid(np.arange(0, true.width, step), np.arange(0, true.height, step))
    uv = np.stack([u.ravel(), v.ravel()], axis=1).astype(float)
    rays = true.rays(uv)
    return float(np.nanmax(np.linalg.norm(est.project_cam(rays) - uv, axis=1)))


def noisy_detections(det: Detections, noise_px: float, rng: np.random.Generator) -> Detections:
    """Copy of ``det`` with isotropic Gaussian noise of ``noise_px`` added to every corner."""
    return Detections(
        list(det.names),
        [uv + rng.normal(0, noise_px, uv.shape) for uv in det.uv],
        [i.copy() for i in det.ids],
        list(det.skipped),
    )


# ====================================================================== stereo
@dataclass
class StereoResult:
    T_cam1_cam0: np.ndarray
    rms_px: float
    n_views: int


def calibrate_stereo(
    board: Board, det0: Detections, det1: Detections, cam0: Camera, cam1: Camera, min_views: int = 3
) -> StereoResult:
    """``cv2.stereoCalibrate`` with both intrinsics held fixed; views paired by name suffix.

    Only corners seen in both images of a pair are used (ChArUco ids make that possible).
    Returns ``T_cam1_cam0`` (maps camera-0 coordinates into camera 1).
    """

    def key(n: str) -> str:
        return n.split("_")[-1]

    by1 = {key(n): i for i, n in enumerate(det1.names)}
    obj_all = board.object_points()
    obj, img0, img1 = [], [], []
    for i, n in enumerate(det0.names):
        j = by1.get(key(n))
        if j is None:
            continue
        common, a, b = np.intersect1d(det0.ids[i], det1.ids[j], return_indices=True)
        if len(common) < 6:
            continue
        obj.append(obj_all[common].astype(np.float32))
        img0.append(det0.uv[i][a].astype(np.float32).reshape(-1, 1, 2))
        img1.append(det1.uv[j][b].astype(np.float32).reshape(-1, 1, 2))
    if len(obj) < min_views:
        raise CalibrationError(
            f"the board was found in both cameras in {len(obj)} view(s); "
            f"stereo calibration needs at least {min_views}"
        )
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, *_, R, T, _, _ = cv2.stereoCalibrate(
        obj,
        img0,
        img1,
        cam0.K,
        cam0.dist,
        cam1.K,
        cam1.dist,
        (cam0.width, cam0.height),
        flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=criteria,
    )
    return StereoResult(geo.make_transform(R, T.ravel()), float(rms), len(obj))


# ====================================================================== extrinsics
def camera_to_base(
    board: Board,
    det: Detections,
    T_base_boards: dict[str, np.ndarray],
    camera: Camera,
    min_points: int = 6,
) -> tuple[np.ndarray, float]:
    """``T_cam_base`` from boards at known poses in the robot base frame (seed 002 g_cw).

    All detected corners of all placements are mapped into the base frame and solved as one
    PnP problem (SQPnP, then Levenberg-Marquardt refinement): several placements at different
    depths constrain the pose better than any single board. Returns ``(T_cam_base, rms_px)``.
    """
    obj_all = board.object_points()
    P_base, uv = [], []
    for name, u, ids in zip(det.names, det.uv, det.ids, strict=True):
        P_base.append(geo.transform_points(T_base_boards[name], obj_all[ids]))
        uv.append(u)
    if not P_base or sum(len(p) for p in P_base) < min_points:
        raise CalibrationError(
            f"camera-to-base needs at least {min_points} corners; found "
            f"{sum(len(p) for p in P_base)} in {len(det)} view(s) "
            f"(skipped: {det.skipped})"
        )
    P = np.concatenate(P_base)
    U = np.concatenate(uv)
    ok, rvec, tvec = cv2.solvePnP(P, U, camera.K, camera.dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise CalibrationError("solvePnP failed for the camera-to-base extrinsics")
    rvec, tvec = cv2.solvePnPRefineLM(P, U, camera.K, camera.dist, rvec, tvec)
    T = geo.rvec_tvec_to_transform(rvec, tvec)
    res = camera.copy(T_cam_world=T).project(P) - U
    return T, float(np.sqrt(np.mean(np.sum(res**2, axis=1))))


def pose_errors(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(translation error in m, rotation error in deg) between two transforms."""
    return (
        float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])),
        geo.rotation_angle_deg(T_est[:3, :3], T_true[:3, :3]),
    )


def stereo_rig(cam0: Camera, baseline_m: float, toe_in_deg: float, focal_scale: float) -> Camera:
    """Camera 1 of a stereo pair: ``baseline_m`` to the right of camera 0 (its x axis),
    turned ``toe_in_deg`` towards it about its y axis, focal lengths scaled by ``focal_scale``.
    """
    K = cam0.K.copy()
    K[0, 0] *= focal_scale
    K[1, 1] *= focal_scale
    R = geo.exp_so3(np.array([0.0, -np.radians(toe_in_deg), 0.0]))
    T_cam0_cam1 = geo.make_transform(R, [baseline_m, 0.0, 0.0])
    T_cam1_world = geo.inverse(T_cam0_cam1) @ cam0.T_cam_world
    return cam0.copy(K=K, T_cam_world=T_cam1_world, name="cam1")


def save_stereo(path, cam0: Camera, cam1: Camera) -> None:
    """Write a stereo pair (both cameras, camera 0 at the origin) as one JSON, atomically."""
    atomic_write_text(path, json.dumps({"cam0": cam0.to_dict(), "cam1": cam1.to_dict()}, indent=2))


def load_stereo(path) -> tuple[Camera, Camera]:
    d = json.loads(Path(path).read_text())
    return Camera.from_dict(d["cam0"]), Camera.from_dict(d["cam1"])
