"""ArUco markers: textures, detection, centre labels and inpainting masks.

The keypoint label of a marker is its *projective* centre: the intersection of the diagonals
of its four detected corners. A plane's centre maps to the diagonals' intersection under any
perspective projection, while the mean of the corners drifts towards the nearer edge. With a
lens the projection is no longer projective, so when a camera is given the corners are first
undistorted, intersected, and the intersection distorted back.
"""

from __future__ import annotations

import functools

import cv2
import numpy as np

from .camera import Camera


class MarkerError(ValueError):
    """Bad input to a marker function (unknown dictionary, degenerate corners, bad image)."""


@functools.cache
def dictionary(name: str = "DICT_4X4_50"):
    if not hasattr(cv2.aruco, name):
        raise MarkerError(f"unknown ArUco dictionary {name!r}")
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def texture(
    aruco_id: int, dict_name: str = "DICT_4X4_50", border_cells: int = 1, cell_px: int = 16
) -> np.ndarray:
    """(S, S, 3) uint8 marker image with a white quiet zone of ``border_cells`` cells.

    S = (bits + 2 + 2 * border_cells) * cell_px; the black square spans the inner
    (bits + 2) * cell_px pixels.
    """
    d = dictionary(dict_name)
    n_cells = d.markerSize + 2
    if not 0 <= aruco_id < d.bytesList.shape[0]:
        raise MarkerError(
            f"ArUco id {aruco_id} is not in {dict_name} (0..{d.bytesList.shape[0] - 1})"
        )
    img = cv2.aruco.generateImageMarker(d, int(aruco_id), n_cells * cell_px)
    pad = border_cells * cell_px
    img = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return np.repeat(img[..., None], 3, axis=2)


def quad_side(side_m: float, dict_name: str = "DICT_4X4_50", border_cells: int = 1) -> float:
    """Side of the textured quad (black square plus quiet zone) for a black side ``side_m``."""
    n = dictionary(dict_name).markerSize + 2
    return side_m * (n + 2 * border_cells) / n


@functools.lru_cache(maxsize=8)
def detector(dict_name: str = "DICT_4X4_50", refinement: str = "CONTOUR"):
    """A cached ``cv2.aruco.ArucoDetector``.

    CONTOUR refinement: on 1x TinyRenderer renders it measured about 0.1 px mean centre error,
    against 0.5 px for SUBPIX and 0.6 px for APRILTAG (NOTES.md).
    """
    p = cv2.aruco.DetectorParameters()
    methods = {
        "NONE": cv2.aruco.CORNER_REFINE_NONE,
        "SUBPIX": cv2.aruco.CORNER_REFINE_SUBPIX,
        "CONTOUR": cv2.aruco.CORNER_REFINE_CONTOUR,
        "APRILTAG": cv2.aruco.CORNER_REFINE_APRILTAG,
    }
    if refinement not in methods:
        raise MarkerError(f"unknown corner refinement {refinement!r}; one of {sorted(methods)}")
    p.cornerRefinementMethod = methods[refinement]
    return cv2.aruco.ArucoDetector(dictionary(dict_name), p)


def detect(
    image_rgb: np.ndarray, dict_name: str = "DICT_4X4_50", refinement: str = "CONTOUR"
) -> dict[int, np.ndarray]:
    """Detect markers; returns ``{id: (4, 2) corners}`` in pixels (ArUco order: TL, TR, BR, BL).

    An id found more than once (a false positive or a reflection) is dropped: no label is
    better than a wrong one.
    """
    img = np.asarray(image_rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise MarkerError(f"image must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    corners, ids, _ = detector(dict_name, refinement).detectMarkers(gray)
    if len(corners) == 0:  # OpenCV 5 returns an empty tuple, not None
        return {}
    ids = np.asarray(ids).ravel()
    out = {}
    for i in np.unique(ids):
        hits = np.flatnonzero(ids == i)
        if len(hits) == 1:
            out[int(i)] = np.asarray(corners[hits[0]], dtype=float).reshape(4, 2)
    return out


def diagonal_intersection(corners: np.ndarray) -> np.ndarray:
    """Intersection of the diagonals (0-2 and 1-3) of quadrilaterals.

    corners : (..., 4, 2). Returns (..., 2). Raises MarkerError for parallel diagonals.
    """
    c = np.asarray(corners, dtype=float)
    h = np.concatenate([c, np.ones(c.shape[:-1] + (1,))], axis=-1)  # (..., 4, 3)
    d1 = np.cross(h[..., 0, :], h[..., 2, :])  # homogeneous lines through opposite corners
    d2 = np.cross(h[..., 1, :], h[..., 3, :])
    x = np.cross(d1, d2)
    if np.any(np.abs(x[..., 2]) < 1e-12 * np.maximum(1.0, np.abs(x[..., :2]).max(axis=-1))):
        raise MarkerError("degenerate marker corners: the diagonals are parallel")
    return x[..., :2] / x[..., 2:3]


def centre(corners: np.ndarray, camera: Camera | None = None) -> np.ndarray:
    """Projective centre of a marker from its (4, 2) pixel corners; (2,) pixels.

    With ``camera`` the corners are undistorted first (the diagonals of the *pinhole* image
    meet at the centre's projection) and the result distorted back.
    """
    c = np.asarray(corners, dtype=float).reshape(4, 2)
    if camera is None or not camera.has_distortion:
        return diagonal_intersection(c)
    und = camera.undistort(c)
    return camera.distort(diagonal_intersection(und)[None])[0]


def mask(shape_hw: tuple[int, int], corner_sets, scale: float = 1.5) -> np.ndarray:
    """Inpainting mask: each marker polygon scaled by ``scale`` about its centre, filled.

    corner_sets : iterable of (4, 2) pixel corners. Returns (H, W) uint8 with 255 inside.
    """
    if scale <= 0:
        raise MarkerError(f"mask scale must be > 0, got {scale}")
    m = np.zeros(shape_hw, dtype=np.uint8)
    for c in corner_sets:
        c = np.asarray(c, dtype=float).reshape(4, 2)
        ctr = diagonal_intersection(c)
        poly = ctr + scale * (c - ctr)
        # fillPoly takes fixed-point vertices: 4 fractional bits keep sub-pixel placement, and
        # OpenCV's vertex (0, 0) is the centre of the top-left pixel, as in our convention
        cv2.fillPoly(m, [np.round(poly * 16).astype(np.int32)], 255, lineType=cv2.LINE_8, shift=4)
    return m


def marker_map(
    shape_hw: tuple[int, int], markers, ids, scale: float = 1.5, grow_px: int = 4
) -> np.ndarray:
    """What each detected marker says about the surface under its inpainting mask.

    markers : iterable of (aruco_id, (4, 2) pixel corners) as detected; ids : the marker ids
    the map encodes, in order. Returns (H, W, 2 + len(ids)) float32: at every pixel of the
    marker's polygon scaled by ``scale`` about its centre (its part of the mask) or within
    ``grow_px`` pixels of it (the cells of a net at 1/4 that a masked pixel touches lie within
    3), the pixel's coordinates in the marker's plane (the homography of its corners; the
    black square spans [-1, 1], x along corner 0 -> 1, y along 1 -> 2), divided by
    ``scale``, and a one-hot of its id among ``ids``; zero elsewhere.
    The mask alone says only where the marker was. Its plane coordinates also give the
    sub-pixel centre (the keypoint), the marker's turn and the perspective of the surface it
    sits on, and its id which part that is: the rigid part under a marker looks the same in
    its frame whatever the robot's pose. In a trial the fill came no closer for it (README,
    "The markers' pose does not improve the fill").
    A pixel two markers reach takes the later one's. Lens distortion is ignored (the mask
    is built without it too).
    """
    ids = list(ids)
    H, W = shape_hw
    out = np.zeros((H, W, 2 + len(ids)), np.float32)
    unit = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], np.float32)
    kernel = np.ones((2 * grow_px + 1, 2 * grow_px + 1), np.uint8)
    for mid, c in markers:
        c = np.asarray(c, dtype=float).reshape(4, 2)
        ctr = diagonal_intersection(c)
        poly = ctr + scale * (c - ctr)
        x0, y0 = np.floor(poly.min(0)).astype(int) - grow_px - 1
        x1, y1 = np.ceil(poly.max(0)).astype(int) + grow_px + 2
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, W), min(y1, H)
        if x1 <= x0 or y1 <= y0:
            continue
        # the mask and its growth within the polygon's box (a whole-image pass per marker
        # took three times as long)
        reg = mask((y1 - y0, x1 - x0), [c - [x0, y0]], scale)
        ys, xs = np.nonzero(cv2.dilate(reg, kernel) > 0)
        if not len(xs):
            continue
        ys, xs = ys + y0, xs + x0
        Hm = cv2.getPerspectiveTransform(c.astype(np.float32), unit)  # image -> marker plane
        p = np.stack([xs, ys, np.ones(len(xs))], 1) @ Hm.T
        out[ys, xs] = 0
        out[ys, xs, :2] = p[:, :2] / p[:, 2:3] / scale
        if mid in ids:
            out[ys, xs, 2 + ids.index(mid)] = 1
    return out
