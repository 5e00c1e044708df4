"""Notebook 01 (camera calibration): its setup from params, its studies, tables and metrics.

The calibration itself is :mod:`kpwork.calibration` (boards, rendered views, OpenCV's mono,
stereo and board-to-base solvers) and :mod:`kpwork.photo_fidelity` (photo-like views); this
module runs them as the notebook's sections do, each drawing from the notebook's one random
generator in the notebook's order, so the figures depend on the params and the seed alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import calibration as cal
from .. import geometry as geo
from .. import params, report
from .. import photo_calibration as pcal
from .. import photo_fidelity as pfid
from ..calibration import (
    INTRINSIC_ERRORS,
    Board,
    BoardView,
    Detections,
    MonoResult,
    StereoResult,
    calibrate_mono,
    intrinsics_errors,
    max_distortion_displacement_px,
    noisy_detections,
    pose_errors,
)
from ..camera import Camera
from ..fileio import atomic_dir, resolve
from ..params import ParamsError
from ..pose import triangulate_colmap, triangulate_cv2

INTRINSIC_COLUMNS = ["fx_rel_err", "fy_rel_err", "cx_rel_err", "cy_rel_err"]


def true_camera(P) -> Camera:
    """The ground-truth camera of notebook 01's params (pose: identity)."""
    K = np.array([[P.fx_px, 0.0, P.cx_px], [0.0, P.fy_px, P.cy_px], [0.0, 0.0, 1.0]])
    return Camera(
        K=K,
        dist=[P.k1, P.k2, P.p1, P.p2, P.k3],
        width=P.image_width_px,
        height=P.image_height_px,
        name="cam0",
    )


def _f_err(est: Camera, true: Camera) -> dict[str, float]:
    e = intrinsics_errors(est, true)
    return {k: e[k] for k in INTRINSIC_ERRORS}


def views_study(
    board: Board,
    det: Detections,
    true: Camera,
    ladder: list[int],
    repeats: int,
    rng: np.random.Generator,
    fix_k3: bool = True,
):
    """Intrinsic error against the number of views: random subsets of the detected views.

    Returns a DataFrame with one row per (n_views, repeat).
    """
    import pandas as pd

    rows = []
    size = (true.width, true.height)
    for n in ladder:
        if n > len(det):
            continue
        for r in range(repeats if n < len(det) else 1):
            idx = rng.choice(len(det), size=n, replace=False)
            res = calibrate_mono(board, det.subset(sorted(idx)), size, fix_k3=fix_k3)
            rows.append(
                {"n_views": n, "repeat": r, "rms_px": res.rms_px, **_f_err(res.camera, true)}
            )
    return pd.DataFrame(rows)


def noise_study(
    board: Board,
    det: Detections,
    true: Camera,
    ladder: list[float],
    repeats: int,
    rng: np.random.Generator,
    fix_k3: bool = True,
):
    """Intrinsic error against extra Gaussian corner noise added to the detected corners."""
    import pandas as pd

    rows = []
    size = (true.width, true.height)
    for s in ladder:
        for r in range(repeats if s > 0 else 1):
            res = calibrate_mono(board, noisy_detections(det, s, rng), size, fix_k3=fix_k3)
            rows.append(
                {"noise_px": s, "repeat": r, "rms_px": res.rms_px, **_f_err(res.camera, true)}
            )
    return pd.DataFrame(rows)


def triangulation_study(
    true0: Camera,
    true1: Camera,
    est0: Camera,
    est1: Camera,
    n_points: int,
    depth_m: tuple[float, float],
    ladder: list[float],
    rng: np.random.Generator,
):
    """3D error of two-view triangulation against pixel noise, OpenCV and pycolmap.

    Points are drawn in camera 0's view frustum at depths ``depth_m``, projected through the
    *true* cameras, perturbed, and triangulated through the *estimated* calibration, so the
    error includes what calibration got wrong. Returns a DataFrame with one row per noise
    level: mean / median / p95 error in mm per method.
    """
    import pandas as pd

    uv = rng.uniform([0, 0], [true0.width - 1, true0.height - 1], size=(n_points, 2))
    depth = rng.uniform(*depth_m, size=n_points)
    P_world = true0.unproject(uv, depth)
    uv0, uv1 = true0.project(P_world), true1.project(P_world)
    inside = (
        np.isfinite(uv1).all(1)
        & (uv1[:, 0] >= 0)
        & (uv1[:, 0] <= true1.width - 1)
        & (uv1[:, 1] >= 0)
        & (uv1[:, 1] <= true1.height - 1)
    )
    P_world, uv0, uv1 = P_world[inside], uv0[inside], uv1[inside]
    rows = []
    for s in ladder:
        n0 = uv0 + rng.normal(0, s, uv0.shape)
        n1 = uv1 + rng.normal(0, s, uv1.shape)
        row = {"noise_px": s, "n_points": len(P_world)}
        for name, fn in (("cv2", triangulate_cv2), ("colmap", triangulate_colmap)):
            err = np.linalg.norm(fn(est0, est1, n0, n1) - P_world, axis=1) * 1000.0
            row[f"mean_mm_{name}"] = float(np.nanmean(err))
            row[f"median_mm_{name}"] = float(np.nanmedian(err))
            row[f"p95_mm_{name}"] = float(np.nanpercentile(err, 95))
            row[f"failed_{name}"] = int(np.isnan(err).sum())
        rows.append(row)
    return pd.DataFrame(rows)


def check_stage_params(P) -> None:
    """Cross-key checks of notebook 01's params that a per-key schema cannot express."""
    for lo, hi in (
        ("view_distance_min_m", "view_distance_max_m"),
        ("stereo_distance_min_m", "stereo_distance_max_m"),
        ("triang_depth_min_m", "triang_depth_max_m"),
        ("ext_distance_min_m", "ext_distance_max_m"),
    ):
        if getattr(P, lo) >= getattr(P, hi):
            raise ParamsError(
                f"{P.source}: {lo} = {getattr(P, lo)} must be below {hi} = {getattr(P, hi)}"
            )
    for pre in ("charuco", "ext"):
        sq, mk = getattr(P, f"{pre}_square_m"), getattr(P, f"{pre}_marker_m")
        if mk >= sq:
            raise ParamsError(
                f"{P.source}: {pre}_marker_m = {mk} must be smaller than {pre}_square_m = {sq}"
            )
    if P.min_views > P.n_views:
        raise ParamsError(f"{P.source}: min_views = {P.min_views} exceeds n_views = {P.n_views}")


def intrinsics_table(results: dict[str, MonoResult], true: Camera):
    """DataFrame: true value and each calibration's estimate of fx, fy, cx, cy, k1..k3."""
    import pandas as pd

    names = ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]

    def vals(c: Camera) -> list[float]:
        return [c.fx, c.fy, c.cx, c.cy, *c.dist]

    df = pd.DataFrame({"true": vals(true)}, index=names)
    for label, r in results.items():
        df[label] = vals(r.camera)
        df[f"{label} error"] = df[label] - df["true"]
    return df


def mono_metrics(res: MonoResult, true: Camera, suffix: str = "") -> dict[str, float]:
    out = {f"{k}{suffix}": v for k, v in _f_err(res.camera, true).items()}
    out[f"rms_reproj_px{suffix}"] = res.rms_px
    out[f"lens_max_disp_px{suffix}"] = max_distortion_displacement_px(res.camera, true)
    out[f"n_views_used{suffix}"] = len(res.used)
    out[f"n_views_skipped{suffix}"] = len(res.skipped)
    return out


def stereo_errors(T_est: np.ndarray, T_true: np.ndarray) -> dict[str, float]:
    """Baseline length error (mm), translation vector error (mm), rotation error (deg)."""
    t_err, r_err = pose_errors(T_est, T_true)
    return {
        "stereo_baseline_err_mm": 1000.0
        * abs(np.linalg.norm(T_est[:3, 3]) - np.linalg.norm(T_true[:3, 3])),
        "stereo_trans_err_mm": 1000.0 * t_err,
        "stereo_rot_err_deg": r_err,
    }


def extrinsic_errors(T_cam_base_est: np.ndarray, T_cam_base_true: np.ndarray) -> dict[str, float]:
    """Errors of ``T_cam_base``: its translation (mm), rotation (deg), camera centre (mm)."""
    t_err, r_err = pose_errors(T_cam_base_est, T_cam_base_true)
    c_est = geo.inverse(T_cam_base_est)[:3, 3]
    c_true = geo.inverse(T_cam_base_true)[:3, 3]
    return {
        "extrinsic_trans_err_mm": 1000.0 * t_err,
        "extrinsic_rot_err_deg": r_err,
        "extrinsic_cam_centre_err_mm": 1000.0 * float(np.linalg.norm(c_est - c_true)),
    }


def triangulation_metrics(df) -> dict[str, float]:
    """Mean triangulation error at the noise level nearest 1 px, and at the largest level."""
    i1 = int((df.noise_px - 1.0).abs().idxmin())
    imax = int(df.noise_px.idxmax())
    out = {}
    for m in ("cv2", "colmap"):
        for i in (i1, imax):
            key = f"triang_err_mm_{m}_at_{df.noise_px[i]:g}px".replace(".", "p")
            out[key] = df[f"mean_mm_{m}"][i]
    return out


# ====================================================================== the notebook's sections
@dataclass
class BoardCalibration:
    """One board's mono calibration: its rendered views, detections and result."""

    board: Board
    views: list[BoardView]
    det: Detections
    result: MonoResult

    def summary(self, label: str) -> str:
        return (
            f"{label}: board found in {len(self.det)} of {len(self.views)} views; "
            f"skipped: {self.det.skipped or 'none'}"
        )


def boards(P) -> tuple[cal.CharucoBoard, cal.Checkerboard]:
    """The ChArUco board and the checkerboard of notebook 01's section a."""
    return (
        cal.CharucoBoard(
            P.charuco_squares_x, P.charuco_squares_y, P.charuco_square_m, P.charuco_marker_m
        ),
        cal.Checkerboard(P.checker_cols, P.checker_rows, P.checker_square_m),
    )


def view_distances(P) -> tuple[float, float]:
    return (P.view_distance_min_m, P.view_distance_max_m)


def calibrate_board(
    board: Board, true: Camera, P, rng: np.random.Generator, name: str = "cam0"
) -> BoardCalibration:
    """``P.n_views`` random poses of ``board`` (from ``rng``), rendered through ``true``
    (distorted, supersampled, noisy; from ``rng``), detected and calibrated."""
    poses = cal.sample_board_poses(board, true, P.n_views, rng, view_distances(P), P.max_tilt_deg)
    views = cal.render_board_views(board, [true], poses, P.supersample, P.image_noise_std, rng)[0]
    det = cal.detect_views(board, views)
    res = calibrate_mono(board, det, (true.width, true.height), P.min_views, P.fix_k3, name=name)
    return BoardCalibration(board, views, det, res)


def views_figure(c: BoardCalibration, n: int = 8):
    """The first ``n`` views where the board was found, its detected corners drawn."""
    shown = [v for v in c.views if v.name in c.det.names][:n]
    return report.image_grid(
        [v.rgb for v in shown],
        [v.name for v in shown],
        [c.det.uv[c.det.names.index(v.name)] for v in shown],
    )


def photo_study(P, true: Camera, checker: cal.Checkerboard) -> dict[str, float]:
    """:func:`kpwork.photo_fidelity.photo_fidelity` with notebook 01's params, from a
    generator of its own (seed ``[P.seed, 36]``): no later draw of the notebook moves."""
    deg = params.build(pfid.Degradation, P, gray=True)
    return pfid.photo_fidelity(
        true,
        checker,
        P.photo_n_views,
        np.random.default_rng([P.seed, 36]),
        deg,
        default=P.photo_detector,
        fix_k3=P.fix_k3,
        distance_m=view_distances(P),
        max_tilt_deg=P.max_tilt_deg,
        supersample=P.supersample,
    )


def calibrate_user_photos(P) -> pcal.PhotoCalibration | None:
    """With ``P.images_dir`` set, the user's photos of ``P.photo_board`` calibrated with the
    ``P.photo_detector`` pipeline and saved to ``<out_dir>/photo_camera.json``; else None."""
    if not P.images_dir:
        return None
    how, win = pfid.VARIANTS[P.photo_detector]
    photo = pcal.calibrate_photos(
        P.images_dir, P.photo_board, how, fix_k3=P.fix_k3, min_views=P.min_views, subpix_win=win
    )
    photo.camera.save(resolve(P.out_dir) / "photo_camera.json")
    print(
        f"{P.images_dir}: board in {len(photo.used)} views, none in "
        f"{photo.skipped or 'none'}; RMS {photo.rms_px:.3f} px"
    )
    return photo


def intrinsic_studies(P, c: BoardCalibration, true: Camera, rng: np.random.Generator):
    """(views study, noise study, their figure): :func:`views_study` over
    ``P.views_ladder`` and then :func:`noise_study` over ``P.noise_ladder_px``, both from
    ``rng``, in that order."""
    import matplotlib.pyplot as plt

    df_views = views_study(
        c.board, c.det, true, list(P.views_ladder), P.study_repeats, rng, P.fix_k3
    )
    df_noise = noise_study(
        c.board, c.det, true, list(P.noise_ladder_px), P.study_repeats, rng, P.fix_k3
    )
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    report.line_plot(
        df_views,
        "n_views",
        INTRINSIC_COLUMNS,
        "views",
        "relative error",
        "against the number of views",
        logy=True,
        ax=axes[0],
    )
    report.line_plot(
        df_noise,
        "noise_px",
        INTRINSIC_COLUMNS,
        "added corner noise (px)",
        "relative error",
        "against corner noise",
        logy=True,
        ax=axes[1],
    )
    return df_views, df_noise, fig


@dataclass
class Stereo:
    """Section b: the true camera 1, both calibrations, the pair's errors."""

    cam1_true: Camera
    mono1: MonoResult
    result: StereoResult
    errors: dict[str, float]
    est0: Camera  # calibrated camera 0 (pose: identity)
    est1: Camera  # calibrated camera 1, posed by the stereo calibration


def stereo_section(P, board: Board, true: Camera, cam0: Camera, rng: np.random.Generator) -> Stereo:
    """Camera 1 (:func:`kpwork.calibration.stereo_rig`), ``P.stereo_n_views`` views both
    cameras see (from ``rng``), camera 1 calibrated alone, then ``cv2.stereoCalibrate`` with
    both intrinsics fixed (camera 0's: ``cam0``, section a's)."""
    cam1_true = cal.stereo_rig(true, P.stereo_baseline_m, P.stereo_toe_in_deg, P.stereo_focal_scale)
    distances = (P.stereo_distance_min_m, P.stereo_distance_max_m)
    poses = cal.sample_board_poses(
        board, [true, cam1_true], P.stereo_n_views, rng, distances, P.max_tilt_deg
    )
    views0, views1 = cal.render_board_views(
        board, [true, cam1_true], poses, P.supersample, P.image_noise_std, rng
    )
    det0, det1 = cal.detect_views(board, views0), cal.detect_views(board, views1)
    mono1 = calibrate_mono(
        board, det1, (true.width, true.height), P.min_views, P.fix_k3, name="cam1"
    )
    res = cal.calibrate_stereo(board, det0, det1, cam0, mono1.camera, P.min_views)
    T_true = cam1_true.T_cam_world @ true.T_world_cam
    return Stereo(
        cam1_true,
        mono1,
        res,
        stereo_errors(res.T_cam1_cam0, T_true),
        cam0,
        mono1.camera.copy(T_cam_world=res.T_cam1_cam0),
    )


def triangulation(P, true: Camera, st: Stereo, rng: np.random.Generator):
    """(:func:`triangulation_study` of the calibrated pair with notebook 01's params, its
    figure)."""
    df = triangulation_study(
        true,
        st.cam1_true,
        st.est0,
        st.est1,
        P.triang_n_points,
        (P.triang_depth_min_m, P.triang_depth_max_m),
        list(P.triang_noise_ladder_px),
        rng,
    )
    ax = report.line_plot(
        df,
        "noise_px",
        ["mean_mm_cv2", "mean_mm_colmap"],
        "pixel noise (px)",
        "mean 3D error (mm)",
        "cv2.triangulatePoints vs pycolmap.triangulate_point",
    )
    return df, ax.figure


@dataclass
class Extrinsics:
    """Section c: the posed true camera, the board placements and the recovered pose."""

    cam_base_true: Camera  # the true camera with its true T_cam_world = T_cam_base
    T_cam_base: np.ndarray  # recovered
    rms_px: float
    errors: dict[str, float]
    n_found: int
    n_placements: int

    def summary(self) -> str:
        return (
            f"board found in {self.n_found} of {self.n_placements} placements; "
            f"PnP RMS {self.rms_px:.3f} px"
        )


def extrinsics(P, true: Camera, camera: Camera, rng: np.random.Generator) -> Extrinsics:
    """The camera placed where the later stages need it (``cam_eye_*`` looking at
    ``cam_target_*``), a larger ChArUco board at ``P.ext_n_placements`` known poses in the
    robot base frame (from ``rng``), and one PnP over every corner with the calibrated
    intrinsics ``camera``."""
    T_base_cam = geo.look_at(
        [P.cam_eye_x_m, P.cam_eye_y_m, P.cam_eye_z_m],
        [P.cam_target_x_m, P.cam_target_y_m, P.cam_target_z_m],
    )
    cam_base_true = true.copy(T_cam_world=geo.inverse(T_base_cam))
    board = cal.CharucoBoard(P.ext_squares_x, P.ext_squares_y, P.ext_square_m, P.ext_marker_m)
    poses = cal.sample_board_poses(
        board,
        cam_base_true,
        P.ext_n_placements,
        rng,
        (P.ext_distance_min_m, P.ext_distance_max_m),
        P.max_tilt_deg,
    )
    views = cal.render_board_views(
        board, [cam_base_true], poses, P.supersample, P.image_noise_std, rng
    )[0]
    T_base_boards = {v.name: T_base_cam @ v.T_cam_board for v in views}
    det = cal.detect_views(board, views)
    T_cam_base, rms = cal.camera_to_base(board, det, T_base_boards, camera)
    return Extrinsics(
        cam_base_true,
        T_cam_base,
        rms,
        extrinsic_errors(T_cam_base, cam_base_true.T_cam_world),
        len(det),
        len(views),
    )


def save_cameras(out_dir: str | Path, camera: Camera, ext: Extrinsics, st: Stereo) -> Path:
    """``camera.json`` (``camera`` with its estimated ``T_cam_world = T_cam_base``),
    ``camera_true.json`` and ``stereo.json`` into ``out_dir``, replaced as one folder."""
    out = resolve(out_dir)
    with atomic_dir(out) as tmp:
        camera.copy(T_cam_world=ext.T_cam_base).save(tmp / "camera.json")
        ext.cam_base_true.save(tmp / "camera_true.json")
        cal.save_stereo(tmp / "stereo.json", st.est0, st.est1)
    return out


PHOTO_METRICS = ("photo_fx_rel_err", "photo_detect_rate")


def stage_metrics(
    mono: MonoResult,
    mono_cb: MonoResult,
    true: Camera,
    st: Stereo,
    df_tri,
    ext: Extrinsics,
    photo: dict[str, float],
) -> dict[str, float]:
    """Notebook 01's metrics: the ChArUco calibration's without suffix, the checkerboard's
    with ``_checkerboard``, the stereo and extrinsic errors, triangulation at 1 px and at the
    largest noise, and the photo-like study's ``photo_fx_rel_err*``, ``photo_detect_rate*``
    and ``fx_rel_diff_vs_opencv``."""
    return {
        **mono_metrics(mono, true),
        **mono_metrics(mono_cb, true, suffix="_checkerboard"),
        **st.errors,
        **triangulation_metrics(df_tri),
        **ext.errors,
        "extrinsic_rms_px": ext.rms_px,
        **{
            k: v
            for k, v in photo.items()
            if k.startswith(PHOTO_METRICS) or k == "fx_rel_diff_vs_opencv"
        },
    }
