"""The classical baseline of notebook 09: relative rotation of two RGB-D views from ORB matches.

ORB (OpenCV) finds and describes corners inside each view's object mask; cross-checked Hamming
matches are lifted to 3D with each view's depth image (an RGB-D sensor's, as seed 003's data
has) and pycolmap's LO-RANSAC fits the rigid transform between the two point sets. This is
what one would do without a learned keypoint: the same masks, the same depth, the same pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import pycolmap


@dataclass
class BaselineConfig:
    """ORB and RANSAC settings. ORB's default 31 px patch leaves few corners on a 128 px
    object, hence the smaller patch and edge margins."""

    n_features: int = 500
    patch_px: int = 15
    fast_threshold: int = 5
    ransac_max_error_m: float = 0.01
    min_matches: int = 3
    seed: int = 0


def lift(uv: np.ndarray, depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(n, 2) pixels and the (H, W) depth image (camera Z, m) -> (n, 3) camera-frame points,
    depth read at the nearest pixel."""
    ui = np.clip(np.rint(uv[:, 0]).astype(int), 0, depth.shape[1] - 1)
    vi = np.clip(np.rint(uv[:, 1]).astype(int), 0, depth.shape[0] - 1)
    z = depth[vi, ui].astype(float)
    return np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0] * z, (uv[:, 1] - K[1, 2]) / K[1, 1] * z, z], 1)


def relative_pose(
    rgb_l: np.ndarray,
    depth_l: np.ndarray,
    mask_l: np.ndarray,
    rgb_r: np.ndarray,
    depth_r: np.ndarray,
    mask_r: np.ndarray,
    K: np.ndarray,
    cfg: BaselineConfig,
) -> tuple[np.ndarray | None, int]:
    """``R_R_L`` (3, 3) from ORB matches with depth and robust rigid fitting, and the number of
    RANSAC inliers; (None, n) when fewer than ``cfg.min_matches`` matches or no fit."""
    orb = cv2.ORB_create(
        nfeatures=cfg.n_features,
        patchSize=cfg.patch_px,
        edgeThreshold=cfg.patch_px,
        fastThreshold=cfg.fast_threshold,
    )

    def detect(rgb, mask):
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        m = cv2.erode(mask.astype(np.uint8) * 255, np.ones((3, 3), np.uint8))
        return orb.detectAndCompute(grey, m)

    kl, dl = detect(rgb_l, mask_l)
    kr, dr = detect(rgb_r, mask_r)
    if dl is None or dr is None or len(kl) < cfg.min_matches or len(kr) < cfg.min_matches:
        return None, 0
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(dl, dr)
    if len(matches) < cfg.min_matches:
        return None, len(matches)
    uv_l = np.array([kl[m.queryIdx].pt for m in matches])
    uv_r = np.array([kr[m.trainIdx].pt for m in matches])
    P_l, P_r = lift(uv_l, depth_l, K), lift(uv_r, depth_r, K)
    opts = pycolmap.RANSACOptions()
    opts.max_error = cfg.ransac_max_error_m
    opts.random_seed = cfg.seed
    fit = pycolmap.estimate_rigid3d_robust(P_l, P_r, opts)
    if fit is None:
        return None, len(matches)
    return np.asarray(fit["tgt_from_src"].rotation.matrix()), int(fit["num_inliers"])
