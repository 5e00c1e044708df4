"""Pose from image points. First version: two-view triangulation (OpenCV and pycolmap).

Both triangulators receive *undistorted normalized* coordinates, so neither library's pixel
convention enters (pycolmap puts pixel (0, 0)'s centre at (0.5, 0.5), OpenCV at (0, 0)).
"""

from __future__ import annotations

import cv2
import numpy as np
import pycolmap

from .camera import Camera


def triangulate_cv2(cam0: Camera, cam1: Camera, uv0: np.ndarray, uv1: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation with ``cv2.triangulatePoints``.

    Parameters
    ----------
    cam0, cam1 : cameras whose ``T_cam_world`` place them in a common world frame.
    uv0, uv1 : (N, 2) distorted pixels of the same points in each camera.

    Returns
    -------
    (N, 3) points in the world frame.
    """
    x0 = cam0.normalize(uv0).T  # (2, N)
    x1 = cam1.normalize(uv1).T
    X = cv2.triangulatePoints(cam0.T_cam_world[:3], cam1.T_cam_world[:3], x0, x1)  # (4, N)
    return (X[:3] / X[3]).T


def triangulate_colmap(cam0: Camera, cam1: Camera, uv0: np.ndarray,
                       uv1: np.ndarray) -> np.ndarray:
    """Two-view triangulation with ``pycolmap.triangulate_point``; (N, 3) world points.

    A point pycolmap cannot triangulate (e.g. behind a camera) comes back NaN.
    """
    x0 = cam0.normalize(uv0)
    x1 = cam1.normalize(uv1)
    P0, P1 = cam0.T_cam_world[:3], cam1.T_cam_world[:3]
    out = np.full((len(x0), 3), np.nan)
    for i, (a, b) in enumerate(zip(x0, x1, strict=True)):
        X = pycolmap.triangulate_point(P0, P1, a.reshape(2, 1), b.reshape(2, 1))
        if X is not None:
            out[i] = np.asarray(X).ravel()
    return out

# PnP lives in pnp.py; re-exported here, where DESIGN.md places it
from kpwork.pnp import PnPError, PnPResult, crlb, solve_colmap, solve_pnp, solve_pnp_all, solve_pnp_recommended  # noqa: E402,F401,E501,I001
