"""Photo-like views of a checkerboard rendered through a known camera, and how well each
corner detector calibrates that camera from them (the fidelity table of notebook 01).

Degradations (:class:`Degradation`): defocus blur, vignetting, sensor noise, JPEG, greyscale.
Detectors (:data:`VARIANTS`): kpwork's classic pipeline (:func:`~kpwork.photo_calibration.
detect_board`, half-window by :func:`~kpwork.photo_calibration.subpix_window`), the same
with OpenCV's fixed 11 px half-window, and ``findChessboardCornersSB``; OpenCV's tutorial
pipeline as written is the outside reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .calibration import CalibrationError, Checkerboard
from .camera import Camera
from .photo_calibration import (
    SUBPIX_CRITERIA,
    Views,
    calib_flags,
    calibrate_detections,
    detect,
    to_gray,
)

# The detectors photo_fidelity compares: name -> (detector, cornerSubPix half-window).
VARIANTS = {"classic": ("classic", "auto"), "classic11": ("classic", 11), "sb": ("sb", "auto")}


@dataclass(frozen=True)
class Degradation:
    """Photo-like degradations of a rendered view, applied in this order: defocus blur
    (Gaussian, ``blur_sigma_px``), vignetting (brightness ``1 - vignette * r^2``, r = 1 at
    the image corners), sensor noise (Gaussian, ``noise_dn`` grey levels), JPEG at
    ``jpeg_quality`` (0: none), greyscale."""

    blur_sigma_px: float = 0.8
    vignette: float = 0.35
    noise_dn: float = 3.0
    jpeg_quality: int = 75
    gray: bool = True


def degrade(rgb: np.ndarray, d: Degradation, rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> degraded (H, W) grey (``d.gray``) or (H, W, 3) uint8 RGB."""
    img = np.asarray(rgb, dtype=np.float64)
    if d.blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), d.blur_sigma_px)
    H, W = img.shape[:2]
    if d.vignette > 0:
        y, x = np.mgrid[0:H, 0:W]
        r2 = ((x - (W - 1) / 2) ** 2 + (y - (H - 1) / 2) ** 2) / (
            ((W - 1) / 2) ** 2 + ((H - 1) / 2) ** 2
        )
        img = img * (1.0 - d.vignette * r2)[..., None]
    if d.noise_dn > 0:
        img = img + rng.normal(0.0, d.noise_dn, img.shape)
    out = np.clip(img, 0, 255).round().astype(np.uint8)
    if d.jpeg_quality:
        ok, buf = cv2.imencode(
            ".jpg", out[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(d.jpeg_quality)]
        )
        out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]
    return to_gray(out) if d.gray else np.ascontiguousarray(out)


def photo_fidelity(
    true: Camera,
    board: Checkerboard,
    n_views: int,
    rng: np.random.Generator,
    degradation: Degradation | None = None,
    detectors=tuple(VARIANTS),
    default: str = "classic",
    model: str = "plumb_bob",
    fix_k3: bool = True,
    distance_m: tuple[float, float] = (0.3, 0.5),
    max_tilt_deg: float = 50.0,
    supersample: int = 3,
) -> dict[str, float]:
    """How well photo-like views of a checkerboard calibrate the camera that rendered them.

    ``n_views`` poses drawn by :func:`kpwork.calibration.sample_board_poses`, rendered through
    ``true`` (:func:`kpwork.calibration.render_board_views`), each degraded by
    :func:`degrade`; every detector in ``detectors`` (:data:`VARIANTS`: ``classic`` with
    :func:`subpix_window`, ``classic11`` with OpenCV's 11 px, ``sb``) finds the corners and
    :func:`calibrate_detections` calibrates (k3 held at 0 with ``fix_k3``).

    Returns
    -------
    dict: per detector ``photo_fx_rel_err_<det>`` (|fx - fx_true| / fx_true),
    ``photo_fy_rel_err_<det>``, ``photo_detect_rate_<det>`` (share of views where the board was
    found), ``photo_rms_px_<det>``; the same without suffix for ``default``; and
    ``photo_fx_rel_err_opencv`` and ``photo_detect_rate_opencv``: OpenCV's tutorial pipeline
    as written (:func:`opencv_tutorial_fx`) on the same views; ``fx_rel_diff_vs_opencv``:
    kpwork's calibration (:func:`calibrate_detections`) against a plain
    ``cv2.calibrateCamera`` (default criteria, the same flags) on the ``default`` detector's
    corners, relative to the latter. NaN where a detector found the board in fewer than 3
    views.
    """
    from .calibration import render_board_views, sample_board_poses

    degradation = degradation or Degradation()
    poses = sample_board_poses(board, true, n_views, rng, distance_m, max_tilt_deg)
    rendered = render_board_views(board, [true], poses, supersample, 0.0, rng, desc="photo")[0]
    views = Views(
        [v.name for v in rendered],
        [to_gray(degrade(v.rgb, degradation, rng)) for v in rendered],
        (true.width, true.height),
    )
    out: dict[str, float] = {}
    dets = {}
    for name in detectors:
        if name not in VARIANTS:
            raise ValueError(f"detector {name!r}: one of {sorted(VARIANTS)}")
        det = detect(board, views, *VARIANTS[name])
        dets[name] = det
        out[f"photo_detect_rate_{name}"] = len(det) / len(views.names)
        try:
            res = calibrate_detections(board, det, views.size, model, fix_k3)
            c = res.camera
            out[f"photo_fx_rel_err_{name}"] = abs(c.fx - true.fx) / true.fx
            out[f"photo_fy_rel_err_{name}"] = abs(c.fy - true.fy) / true.fy
            out[f"photo_rms_px_{name}"] = res.rms_px
        except CalibrationError:
            for k in ("fx_rel_err", "fy_rel_err", "rms_px"):
                out[f"photo_{k}_{name}"] = float("nan")
    for k in ("fx_rel_err", "fy_rel_err", "detect_rate", "rms_px"):
        out[f"photo_{k}"] = out[f"photo_{k}_{default}"]
    fx_tut, rate_tut = opencv_tutorial_fx(board, views)
    out["photo_fx_rel_err_opencv"] = abs(fx_tut - true.fx) / true.fx
    out["photo_detect_rate_opencv"] = rate_tut
    det = dets[default]
    if len(det) >= 3:
        obj_all = board.object_points()
        obj = [obj_all[i].astype(np.float32) for i in det.ids]
        img = [u.astype(np.float32).reshape(-1, 1, 2) for u in det.uv]
        _, K_cv, *_ = cv2.calibrateCamera(
            obj, img, views.size, None, None, flags=calib_flags(model, fix_k3)
        )
        ours = calibrate_detections(board, det, views.size, model, fix_k3).camera
        out["fx_rel_diff_vs_opencv"] = abs(ours.fx - K_cv[0, 0]) / K_cv[0, 0]
    else:
        out["fx_rel_diff_vs_opencv"] = float("nan")
    return out


def opencv_tutorial_fx(board: Checkerboard, views: Views) -> tuple[float, float]:
    """(fx, detection rate) of OpenCV's calibration tutorial run as it is written:
    ``findChessboardCorners`` with default flags, ``cornerSubPix`` (11, 11) to (30, 0.001),
    ``calibrateCamera`` with no flags and default criteria (k3 free); fx NaN below 3 views.
    Kept apart from :func:`detect_board` on purpose: it is the reference, not the pipeline."""
    objp = np.zeros((board.rows * board.cols, 3), np.float32)
    objp[:, :2] = np.mgrid[0 : board.cols, 0 : board.rows].T.reshape(-1, 2) * board.square_m
    obj, img = [], []
    for g in views.gray:
        ok, c = cv2.findChessboardCorners(g, (board.cols, board.rows), None)
        if ok:
            img.append(cv2.cornerSubPix(g, c, (11, 11), (-1, -1), SUBPIX_CRITERIA))
            obj.append(objp)
    rate = len(obj) / len(views.gray)
    if len(obj) < 3:
        return float("nan"), rate
    _, K, *_ = cv2.calibrateCamera(obj, img, views.size, None, None)
    return float(K[0, 0]), rate


def fidelity_table(metrics: dict[str, float]):
    """DataFrame of :func:`photo_fidelity`'s figures: one row per detector (and ``opencv``,
    the tutorial as written), columns ``fx_rel_err``, ``fy_rel_err``, ``detect_rate``,
    ``rms_px`` (NaN where a detector does not report one)."""
    import pandas as pd

    rows = [*VARIANTS, "opencv"]
    cols = ("fx_rel_err", "fy_rel_err", "detect_rate", "rms_px")
    return pd.DataFrame(
        {c: [metrics.get(f"photo_{c}_{r}", float("nan")) for r in rows] for c in cols},
        index=pd.Index(rows, name="detector"),
    )
