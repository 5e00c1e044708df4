"""Docking trials: views of the target, their estimates by each method under pixel noise, the
summaries, rendered shots and the Cramer-Rao bound of a view."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pandas as pd
from tqdm.auto import tqdm

from .. import geometry as geo
from .. import parallel as par
from .. import pnp
from ..camera import Camera
from .scene import (  # noqa: F401
    DockScene,
    Location,
    T_cam_board_at,
    T_world_base,
    Target,
    boxes_from_segmentation,
    docking_from_estimate,
    docking_pose,
    facing_yaw,
    image_points,
)


# ---------------------------------------------------------------------- trials and errors
@dataclass
class View:
    """One view to estimate from: truth, object points and clean image points."""

    location: str
    T_cam_board: np.ndarray  # true
    P_obj: np.ndarray  # (N, 3)
    uv: np.ndarray  # (N, 2) before detector noise
    docking_true: np.ndarray  # (3,) lateral, range, yaw


def read_position(T_cam_board: np.ndarray, reading: str) -> np.ndarray:
    """What a reader takes as the camera position in the board frame (x, y, range), m.

    ``"tvec"``: seed 004's reading, OpenCV's ``tvec`` (the board origin in camera
    coordinates) taken as the camera position, range = its z. ``"camera"``: ``-R^T t``, the
    camera centre in the board frame, range = its distance in front of the board (-z).
    """
    if reading == "tvec":
        return np.asarray(T_cam_board[:3, 3], dtype=float).copy()
    if reading == "camera":
        c = geo.inverse(T_cam_board)[:3, 3]
        return np.array([c[0], c[1], -c[2]])
    raise ValueError(f"unknown reading {reading!r}; choose 'tvec' or 'camera'")


def estimate_views(
    views: list[View],
    methods: list[str],
    camera: Camera,
    target: Target,
    T_base_cam_: np.ndarray,
    noise_px: float,
    draws: int,
    rng: np.random.Generator,
    reading: str = "camera",
    permute: str = "none",
    progress: bool = False,
    workers: int = 1,
) -> pd.DataFrame:
    """Solve every view ``draws`` times with fresh detector noise; one row per solve.

    camera : the intrinsics the *solver* is given (may differ from the rendering camera).
    permute : ``"none"``; ``"confidence"`` the logos' boxes in a random order per image (a
    detector sorted by confidence); ``"swap_upper"`` the two upper logos exchanged.
    workers : processes for the solves (:mod:`kpwork.parallel`: a Dask cluster instead when
    ``$KPWORK_DASK_SCHEDULER`` names one). The noise is drawn here first, in the order a serial
    run draws it, so the rows are the same whatever runs the solves.
    Columns: location, method, draw, lateral/range/yaw errors (m, m, rad), flipped (centroid
    behind the camera), in_front, failed, and the read position (x, y, range) with its truth.
    """
    drawn = [(v, d, noisy_uv(v, noise_px, rng, permute)) for v in views for d in range(draws)]
    rows = solve_drawn(drawn, methods, camera, target, T_base_cam_, reading, workers, progress)
    return pd.DataFrame([r for rs in rows for r in rs])


def noisy_uv(
    v: View, noise_px: float, rng: np.random.Generator, permute: str = "none"
) -> np.ndarray:
    """(N, 2) px: one detection of view ``v``, its clean points plus Gaussian noise of
    ``noise_px`` (none at 0), the logos reordered as ``permute`` says (see
    :func:`estimate_views`)."""
    uv = v.uv + rng.normal(scale=noise_px, size=v.uv.shape) if noise_px > 0 else v.uv
    k = len(v.P_obj) // 3  # points per logo
    if permute == "confidence":
        order = rng.permutation(3)
        uv = uv.reshape(3, k, 2)[order].reshape(-1, 2)
    elif permute == "swap_upper":
        uv = uv.reshape(3, k, 2)[[1, 0, 2]].reshape(-1, 2)
    elif permute != "none":
        raise ValueError(f"unknown permute {permute!r}")
    return uv


def solve_drawn(
    drawn: list[tuple[View, int, np.ndarray]],
    methods: list[str],
    camera: Camera,
    target: Target,
    T_base_cam_: np.ndarray,
    reading: str = "camera",
    workers: int = 1,
    progress: bool = False,
) -> list[list[dict]]:
    """The rows of :func:`estimate_views` (one per method) of each (view, draw, noisy uv),
    in order; the solves are independent, so they run through :mod:`kpwork.parallel`."""
    fn = functools.partial(
        _solve_one,
        methods=tuple(methods),
        camera=camera,
        target=target,
        T_base_cam_=T_base_cam_,
        reading=reading,
    )
    # 64 solves (about 0.1 s) a task: few enough round trips to a cluster, chunks enough to
    # share among workers
    it = par.imap_ordered(fn, drawn, workers=workers, chunksize=64)
    return list(tqdm(it, total=len(drawn), desc="PnP", disable=not progress, leave=False))


def _solve_one(
    item: tuple[View, int, np.ndarray],
    methods: tuple[str, ...],
    camera: Camera,
    target: Target,
    T_base_cam_: np.ndarray,
    reading: str,
) -> list[dict]:
    v, d, uv = item
    P = v.P_obj
    truth = read_position(v.T_cam_board, "camera")
    rows = []
    for m in methods:
        # seed 004's P3P: OpenCV's takes four points, so the first four of the six
        Pm, um = (P[:4], uv[:4]) if m in ("p3p", "ap3p") else (P, uv)
        row = dict(location=v.location, method=m, draw=d, failed=False)
        try:
            r = pnp.solve_pnp(Pm, um, camera, m, T_init=v.T_cam_board)
        except pnp.PnPError:
            row.update(
                failed=True,
                flipped=False,
                in_front=False,
                lateral_err_m=np.nan,
                range_err_m=np.nan,
                yaw_err_rad=np.nan,
            )
            rows.append(row)
            continue
        est = docking_from_estimate(r.T_cam_obj, target, T_base_cam_)
        read = read_position(r.T_cam_obj, reading)
        dyaw = (est[2] - v.docking_true[2] + np.pi) % (2 * np.pi) - np.pi
        row.update(
            flipped=pnp.is_point_reflected(r.T_cam_obj, P),
            in_front=r.in_front,
            lateral_err_m=read[0] - truth[0],
            range_err_m=read[2] - truth[2],
            yaw_err_rad=dyaw,
            reproj_px=r.reproj_rms_px,
            x_m=read[0],
            y_m=read[1],
            range_m=read[2],
            x_true_m=truth[0],
            y_true_m=truth[1],
            range_true_m=truth[2],
        )
        rows.append(row)
    return rows


def summarize(df: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Lateral / range / yaw error and flip rate per group, in cm and deg (report edge)."""

    def agg(g: pd.DataFrame) -> pd.Series:
        ok = ~g["failed"]
        lat, rng_, yaw = (g.loc[ok, c] for c in ("lateral_err_m", "range_err_m", "yaw_err_rad"))
        return pd.Series(
            {
                "lateral_rmse_cm": 100 * np.sqrt(np.mean(lat**2)) if ok.any() else np.nan,
                "lateral_bias_cm": 100 * lat.mean() if ok.any() else np.nan,
                "lateral_mae_cm": 100 * lat.abs().mean() if ok.any() else np.nan,
                "range_rmse_cm": 100 * np.sqrt(np.mean(rng_**2)) if ok.any() else np.nan,
                "yaw_rmse_deg": np.degrees(np.sqrt(np.mean(yaw**2))) if ok.any() else np.nan,
                "flip_rate": g.loc[ok, "flipped"].mean() if ok.any() else np.nan,
                "fail_rate": (~ok).mean(),
                "n": len(g),
            }
        )

    return df.groupby(by, sort=False)[list(df.columns)].apply(agg).reset_index()


@dataclass
class Shot:
    """One rendered image at a location: true poses and the logos' boxes from segmentation."""

    location: str
    T_world_base: np.ndarray
    T_cam_board: np.ndarray
    boxes: np.ndarray  # (3, 2, 2) px
    rgb: np.ndarray | None = None


def render_shots(
    target: Target,
    camera: Camera,
    T_base_cam_: np.ndarray,
    locs: list[Location],
    n_images: int,
    jitter_m: float,
    jitter_deg: float,
    rng: np.random.Generator,
    keep_rgb: int = 1,
    husky: bool = True,
    progress: bool = True,
) -> list[Shot]:
    """Render ``n_images`` per location with pybullet; boxes come from the segmentation masks.

    Each image jitters the base by ``jitter_m`` / ``jitter_deg`` (standard deviations) about
    the location, as a robot parked by hand is never twice in the same place; the truth of
    every shot is its jittered pose. ``keep_rgb`` images per location keep their pixels.
    """
    shots = []
    with DockScene(target, husky=husky) as sc:
        it = [(loc, i) for loc in locs for i in range(n_images)]
        for loc, i in tqdm(it, desc="render", disable=not progress, leave=False):
            dx, dy = rng.normal(scale=jitter_m, size=2)
            dyaw = np.radians(rng.normal(scale=jitter_deg))
            T_wb = T_world_base(loc.lateral_m + dx, loc.range_m + dy, loc.yaw_rad + dyaw)
            sc.place_base(T_wb)
            fr = sc.render(camera, T_wb @ T_base_cam_)
            boxes = boxes_from_segmentation(fr.seg, sc.logo_ids)
            if np.isnan(boxes).any():
                raise RuntimeError(
                    f"{loc.name} image {i}: a logo is not in view; "
                    "move the location or widen the camera"
                )
            shots.append(
                Shot(
                    loc.name,
                    T_wb,
                    T_cam_board_at(T_wb, target, T_base_cam_),
                    boxes,
                    fr.rgb if i < keep_rgb else None,
                )
            )
    return shots


def views_from_shots(shots: list[Shot], kind: str, camera: Camera, target: Target) -> list[View]:
    """The views of rendered shots with image points of ``kind`` (see :func:`image_points`).

    ``camera`` is the true (rendering) camera: it projects the true corners.
    """
    out = []
    for s in shots:
        P, uv = image_points(
            kind, camera, s.T_cam_board, target, boxes=s.boxes if kind == "box" else None
        )
        out.append(View(s.location, s.T_cam_board, P, uv, docking_pose(s.T_world_base)))
    return out


def projected_views(
    target: Target,
    camera: Camera,
    T_base_cam_: np.ndarray,
    poses: list[tuple[str, np.ndarray]],
    kind: str,
) -> list[View]:
    """Views without rendering: ``poses`` are (label, T_world_base); points projected."""
    out = []
    for label, T_wb in poses:
        T_cb = T_cam_board_at(T_wb, target, T_base_cam_)
        P, uv = image_points(kind, camera, T_cb, target)
        out.append(View(label, T_cb, P, uv, docking_pose(T_wb)))
    return out


def random_base_poses(
    n: int,
    range_m: tuple[float, float],
    lateral_frac: float,
    yaw_jitter_deg: float,
    rng: np.random.Generator,
) -> list[np.ndarray]:
    """``n`` base poses over the docking workspace: range uniform in ``range_m``, lateral
    uniform within ``lateral_frac`` x range, yaw facing the board plus Gaussian jitter."""
    out = []
    for _ in range(n):
        r = rng.uniform(*range_m)
        x = rng.uniform(-lateral_frac, lateral_frac) * r
        yaw = facing_yaw(x, r) + np.radians(rng.normal(scale=yaw_jitter_deg))
        out.append(T_world_base(x, r, yaw))
    return out


def docking_crlb(
    camera: Camera, view: View, target: Target, T_base_cam_: np.ndarray, sigma_px: float
) -> np.ndarray:
    """Cramer-Rao bound (3,) on lateral (m), range (m), yaw (rad) for one view's points."""
    return pnp.crlb(
        camera,
        view.T_cam_board,
        view.P_obj,
        sigma_px,
        lambda T: docking_from_estimate(T, target, T_base_cam_),
    )
