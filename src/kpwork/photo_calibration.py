"""Calibration of real photos: folders of images in, a calibrated camera (or pair) out.

:mod:`kpwork.calibration` calibrates what notebook 01 renders; this module feeds it photos:

* images from a folder, a glob or a list of files, colour or greyscale (2-D arrays work), the
  image size read from the files (every view must agree);
* boards named on the command line (``checkerboard:9x6:0.025``, ``charuco:12x9:0.025:0.015``):
  the square size is always given, never a default;
* checkerboard corners found as OpenCV's classic pipeline finds them
  (``findChessboardCorners``, then ``cornerSubPix`` on an 11 x 11 half-window, the OpenCV
  tutorial's criteria), or by ``findChessboardCornersSB`` (``detector="sb"``, what
  :class:`kpwork.calibration.Checkerboard` uses on renders);
* the 5-term or OpenCV's rational 8-term distortion model;
* stereo pairs matched by a regular expression on the file names (default: the number in the
  name, so ``left01.png`` pairs with ``right01.png``), a symmetric board's corner order made
  the same in both views of a pair (:func:`consistent_orientation`);
* views without a board listed by name.

:mod:`kpwork.photo_fidelity` measures this pipeline on rendered views degraded like photos.
"""

from __future__ import annotations

import glob
import re
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from . import geometry as geo
from .calibration import Board, CalibrationError, CharucoBoard, Checkerboard, Detections
from .camera import Camera

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm", ".webp")
DETECTORS = ("classic", "sb")
MODELS = ("plumb_bob", "rational")
DEFAULT_PAIR_REGEX = r"(\d+)"

# OpenCV's calibration tutorial: corner refinement to 0.001 px or 30 iterations.
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
# kpwork's calibrateCamera stopping rule (as kpwork.calibration.calibrate_mono).
CALIB_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-12)


# ====================================================================== boards
def parse_board(spec: str) -> Board:
    """A board from ``kind:COLSxROWS:SQUARE_M[:MARKER_M[:DICTIONARY]]``.

    ``checkerboard:9x6:0.025`` (also ``checker:``): 9 x 6 *inner* corners, 25 mm squares.
    ``charuco:12x9:0.025:0.015[:DICT_4X4_100]``: 12 x 9 squares, 25 mm squares, 15 mm markers.
    Raises ``ValueError`` naming the part that is wrong.
    """
    parts = spec.split(":")
    kind = parts[0].lower()
    form = (
        "checkerboard:COLSxROWS:SQUARE_M"
        if kind.startswith("checker")
        else "charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M[:DICTIONARY]"
    )
    if kind not in ("checker", "checkerboard", "charuco"):
        raise ValueError(f"board {spec!r}: kind {parts[0]!r} is not checkerboard or charuco")
    m = re.fullmatch(r"(\d+)x(\d+)", parts[1]) if len(parts) > 1 else None
    if m is None:
        raise ValueError(f"board {spec!r}: give the grid as COLSxROWS, e.g. {form}")
    nx, ny = int(m.group(1)), int(m.group(2))
    try:
        sizes = [float(p) for p in parts[2 : 4 if kind == "charuco" else 3]]
    except ValueError as e:
        raise ValueError(f"board {spec!r}: sizes are metres, e.g. {form}: {e}") from None
    want = 2 if kind == "charuco" else 1
    if len(sizes) != want or any(not np.isfinite(s) or s <= 0 for s in sizes):
        raise ValueError(f"board {spec!r}: needs {want} positive size(s) in metres: {form}")
    if kind != "charuco":
        if len(parts) > 3 or nx < 2 or ny < 2:
            raise ValueError(f"board {spec!r}: {form} with at least 2x2 inner corners")
        return Checkerboard(cols=nx, rows=ny, square_m=sizes[0])
    if sizes[1] >= sizes[0]:
        raise ValueError(
            f"board {spec!r}: the marker ({sizes[1]} m) must be smaller than "
            f"the square ({sizes[0]} m)"
        )
    dictionary = parts[4] if len(parts) > 4 else CharucoBoard.dictionary
    if not hasattr(cv2.aruco, dictionary):
        raise ValueError(f"board {spec!r}: {dictionary!r} is not an OpenCV ArUco dictionary")
    return CharucoBoard(
        squares_x=nx, squares_y=ny, square_m=sizes[0], marker_m=sizes[1], dictionary=dictionary
    )


# ====================================================================== images
def list_images(source) -> list[Path]:
    """Image files of a folder, a glob pattern, one file, or a list of any of these; sorted
    by name within each. Raises ``FileNotFoundError`` naming the source that gave none."""
    if isinstance(source, (list, tuple)):
        out = []
        for s in source:
            out += list_images(s)
        if not out:
            raise FileNotFoundError("no images given")
        return out
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise FileNotFoundError(f"no images ({', '.join(IMAGE_SUFFIXES)}) in folder {p}")
        return files
    if p.is_file():
        return [p]
    files = sorted(Path(f) for f in glob.glob(str(source)) if Path(f).is_file())
    if not files:
        raise FileNotFoundError(f"no image file, folder or glob match: {source}")
    return files


def to_gray(img: np.ndarray, bgr: bool = False) -> np.ndarray:
    """(H, W) uint8 grey from an (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) image.

    Colour arrays are RGB(A) (kpwork's renders), BGR(A) with ``bgr`` (``cv2.imread``);
    16-bit images are scaled to 8 bits, float images are taken in [0, 1].
    """
    a = np.asarray(img)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.dtype == np.uint16:
        a = (a / 257.0).round().astype(np.uint8)
    elif a.dtype.kind == "f":
        a = np.clip(a * 255.0, 0, 255).round().astype(np.uint8)
    elif a.dtype != np.uint8:
        raise ValueError(f"image of dtype {a.dtype}: expected uint8, uint16 or float")
    if a.ndim == 2:
        return a
    if a.ndim == 3 and a.shape[2] in (3, 4):
        codes = {
            (3, False): cv2.COLOR_RGB2GRAY,
            (3, True): cv2.COLOR_BGR2GRAY,
            (4, False): cv2.COLOR_RGBA2GRAY,
            (4, True): cv2.COLOR_BGRA2GRAY,
        }
        return cv2.cvtColor(np.ascontiguousarray(a), codes[(a.shape[2], bgr)])
    raise ValueError(f"image of shape {a.shape}: expected (H, W) or (H, W, 1 | 3 | 4)")


def read_gray(path: str | Path) -> np.ndarray:
    """(H, W) uint8 grey image of a file; ``ValueError`` naming the file when unreadable."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f"cannot read image {path} (missing, empty or not an image)")
    try:
        return to_gray(img, bgr=True)
    except ValueError as e:
        raise ValueError(f"image {path}: {e}") from None


@dataclass
class Views:
    """Named grey images of one camera, all of one size ``(width, height)`` px."""

    names: list[str]
    gray: list[np.ndarray]
    size: tuple[int, int]


def load_views(source) -> Views:
    """The images of ``source`` (see :func:`list_images`), or a list of ``(name, array)``.

    Raises ``ValueError`` naming the files whose size differs from the first's.
    """
    if isinstance(source, (list, tuple)) and source and isinstance(source[0], tuple):
        names = [str(n) for n, _ in source]
        gray = [to_gray(a) for _, a in source]
    else:
        files = list_images(source)
        names = [f.stem for f in files]
        gray = [read_gray(f) for f in files]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"image names {dup} occur more than once in {source}")
    if not gray:
        raise ValueError("no images")
    size = (gray[0].shape[1], gray[0].shape[0])
    other = [
        f"{n} ({g.shape[1]}x{g.shape[0]})"
        for n, g in zip(names, gray, strict=True)
        if (g.shape[1], g.shape[0]) != size
    ]
    if other:
        raise ValueError(
            f"images differ in size: {names[0]} is {size[0]}x{size[1]}, but "
            f"{', '.join(other[:10])}{' ...' if len(other) > 10 else ''}"
        )
    return Views(names, gray, size)


# ====================================================================== detection
def detect_board(
    board: Board, gray: np.ndarray, detector: str = "classic", subpix_win: int | str = "auto"
) -> tuple[np.ndarray, np.ndarray] | None:
    """Corners ``(uv (N, 2) px, ids (N,))`` of ``board`` in one grey image, or None.

    Checkerboards: ``detector="classic"`` is ``findChessboardCorners`` (adaptive threshold,
    normalised image) and ``cornerSubPix`` on a ``subpix_win`` half-window (``"auto"``:
    :func:`subpix_window`, 11 where the squares are large enough); ``"sb"`` is
    :meth:`Checkerboard.detect`. ChArUco boards use their own detector either way.
    """
    gray = to_gray(gray)
    if isinstance(board, CharucoBoard):
        return board.detect(gray)
    if detector == "sb":
        return board.detect(gray)
    if detector != "classic":
        raise ValueError(f"detector {detector!r}: one of {DETECTORS}")
    pattern = (board.cols, board.rows)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(gray, pattern, flags=flags)
    if not ok:
        return None
    win = (
        subpix_window(corners.reshape(board.rows, board.cols, 2))
        if subpix_win == "auto"
        else int(subpix_win)
    )
    corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), SUBPIX_CRITERIA)
    return corners.reshape(-1, 2).astype(np.float64), np.arange(board.cols * board.rows)


def subpix_window(grid_uv: np.ndarray, largest: int = 11) -> int:
    """``cornerSubPix`` half-window for corners (rows, cols, 2) px: OpenCV's classic 11,
    shrunk so that the window (2 w + 1 px) spans no more than the closest two neighbouring
    corners are apart; a window that reaches the next corners' edges pulls the estimate (on
    renders at 17 px spacing, 11 gave 7 times the fx error of 4-9)."""
    g = np.asarray(grid_uv, dtype=float)
    d = min(
        np.linalg.norm(np.diff(g, axis=0), axis=-1).min(),
        np.linalg.norm(np.diff(g, axis=1), axis=-1).min(),
    )
    return int(np.clip((d - 1) // 2, 2, largest))


def detect(
    board: Board, views: Views, detector: str = "classic", subpix_win: int | str = "auto"
) -> Detections:
    """:func:`detect_board` on every view; views without the board go to ``skipped``."""
    det = Detections()
    for name, g in zip(views.names, views.gray, strict=True):
        found = detect_board(board, g, detector, subpix_win)
        if found is None:
            det.skipped.append(name)
        else:
            det.names.append(name)
            det.uv.append(found[0])
            det.ids.append(found[1])
    return det


# ====================================================================== mono
@dataclass
class PhotoCalibration:
    """A calibrated camera and what it was made from.

    ``T_cam_boards`` (4, 4) per used view map board coordinates into the camera frame.
    """

    camera: Camera
    rms_px: float
    per_view_rms_px: dict[str, float]
    used: list[str]
    skipped: list[str]
    detections: Detections
    T_cam_boards: dict[str, np.ndarray] = field(default_factory=dict)


def calib_flags(model: str = "plumb_bob", fix_k3: bool = False) -> int:
    """``cv2.calibrateCamera`` flags of a distortion model (k3 free unless ``fix_k3``)."""
    if model not in MODELS:
        raise ValueError(f"distortion model {model!r}: one of {MODELS}")
    return (cv2.CALIB_RATIONAL_MODEL if model == "rational" else 0) | (
        cv2.CALIB_FIX_K3 if fix_k3 else 0
    )


def calibrate_detections(
    board: Board,
    det: Detections,
    image_size: tuple[int, int],
    model: str = "plumb_bob",
    fix_k3: bool = False,
    min_views: int = 3,
    name: str = "camera",
) -> PhotoCalibration:
    """``cv2.calibrateCamera`` on detected corners; ``image_size`` is (width, height) px.

    Raises :class:`CalibrationError` naming the views without a board when fewer than
    ``min_views`` views hold one.
    """
    if len(det) < min_views:
        raise CalibrationError(
            f"the board was found in {len(det)} view(s) (no board in: "
            f"{det.skipped}); calibration needs at least {min_views}"
        )
    obj_all = board.object_points()
    obj = [obj_all[ids].astype(np.float32) for ids in det.ids]
    img = [uv.astype(np.float32).reshape(-1, 1, 2) for uv in det.uv]
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        obj,
        img,
        tuple(int(s) for s in image_size),
        None,
        None,
        flags=calib_flags(model, fix_k3),
        criteria=CALIB_CRITERIA,
    )
    n = 8 if model == "rational" else 5
    cam = Camera(
        K=K, dist=np.asarray(dist).ravel()[:n], width=image_size[0], height=image_size[1], name=name
    )
    Ts = {
        v: geo.rvec_tvec_to_transform(r, t) for v, r, t in zip(det.names, rvecs, tvecs, strict=True)
    }
    per_view = {v: _rms(cam, Ts[v], o, u) for v, o, u in zip(det.names, obj, img, strict=True)}
    return PhotoCalibration(cam, float(rms), per_view, list(det.names), list(det.skipped), det, Ts)


def _rms(cam: Camera, T: np.ndarray, obj: np.ndarray, uv: np.ndarray) -> float:
    r = cam.project_cam(geo.transform_points(T, obj)) - uv.reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum(r**2, axis=1))))


def calibrate_photos(
    source,
    board: Board | str,
    detector: str = "classic",
    model: str = "plumb_bob",
    fix_k3: bool = False,
    min_views: int = 3,
    subpix_win: int | str = "auto",
    name: str = "camera",
) -> PhotoCalibration:
    """Calibrate one camera from photos of ``board`` (a :class:`Board` or a
    :func:`parse_board` string); ``source`` as :func:`load_views` takes it."""
    board = parse_board(board) if isinstance(board, str) else board
    views = load_views(source)
    det = detect(board, views, detector, subpix_win)
    return calibrate_detections(board, det, views.size, model, fix_k3, min_views, name)


# ====================================================================== stereo
def pair_key(name: str, pair_regex: str = DEFAULT_PAIR_REGEX) -> str | None:
    """The part of an image name that pairs it: the regex's first group (else the whole
    match) of its last match in ``name``; None when it does not match."""
    ms = list(re.finditer(pair_regex, name))
    if not ms:
        return None
    m = ms[-1]
    return m.group(1) if m.groups() else m.group(0)


def pair_views(
    left: list[str], right: list[str], pair_regex: str = DEFAULT_PAIR_REGEX
) -> list[tuple[str, str]]:
    """``(left name, right name)`` pairs whose :func:`pair_key` agree, in left order.

    Numbers compare as numbers (``left1`` pairs with ``right01``). Raises ``ValueError``
    naming the images the regex does not match or that share a key within one camera.
    """

    def keys(names, side):
        out = {}
        for n in names:
            k = pair_key(n, pair_regex)
            if k is None:
                raise ValueError(f"{side} image {n!r} does not match the pair regex {pair_regex!r}")
            k = str(int(k)) if k.isdigit() else k
            if k in out:
                raise ValueError(
                    f"{side} images {out[k]!r} and {n!r} have the same pair key "
                    f"{k!r} (regex {pair_regex!r})"
                )
            out[k] = n
        return out

    kl, kr = keys(left, "left"), keys(right, "right")
    return [(kl[k], kr[k]) for k in kl if k in kr]


def _board_pose(board: Board, uv: np.ndarray, ids: np.ndarray, cam: Camera) -> np.ndarray:
    obj = board.object_points()[ids]
    ok, rvec, tvec = cv2.solvePnP(obj, uv, cam.K, cam.dist, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise CalibrationError("solvePnP failed on a board view")
    return geo.rvec_tvec_to_transform(rvec, tvec)


def consistent_orientation(
    board: Board,
    uv_l: np.ndarray,
    ids_l: np.ndarray,
    uv_r: np.ndarray,
    cam_l: Camera,
    cam_r: Camera,
) -> bool:
    """Whether the right view's corner order must be reversed to match the left's.

    A checkerboard's corners may come back in either of two orders, the board turned 180 deg
    about its normal. Each order gives a board pose in the right camera; the rig's relative
    rotation ``R_r R_l^T`` through the two orders differs by 180 deg, and a stereo rig's
    cameras look the same way (within 90 deg of each other), so the order whose relative
    rotation is nearer the identity is the consistent one.
    """
    if isinstance(board, CharucoBoard):
        return False  # ids fix the order
    T_l = _board_pose(board, uv_l, ids_l, cam_l)
    angles = []
    for uv in (uv_r, uv_r[::-1]):
        T_r = _board_pose(board, np.ascontiguousarray(uv), ids_l, cam_r)
        angles.append(geo.rotation_angle_deg(T_r[:3, :3] @ T_l[:3, :3].T, np.eye(3)))
    return bool(angles[1] < angles[0])


@dataclass
class StereoCalibration:
    """Two calibrated cameras, ``right.camera.T_cam_world = T_right_left`` (left at origin)."""

    left: PhotoCalibration
    right: PhotoCalibration
    T_right_left: np.ndarray
    rms_px: float
    pairs: list[tuple[str, str]]
    flipped: list[str]
    unpaired: list[str]


def calibrate_stereo_photos(
    left_source,
    right_source,
    board: Board | str,
    pair_regex: str = DEFAULT_PAIR_REGEX,
    detector: str = "classic",
    model: str = "plumb_bob",
    fix_k3: bool = False,
    min_views: int = 3,
    subpix_win: int | str = "auto",
) -> StereoCalibration:
    """Calibrate each camera alone, then ``cv2.stereoCalibrate`` with both held fixed.

    Views pair by :func:`pair_views`; a pair counts when the board is found in both (and,
    for ChArUco, 6 or more common corners). Checkerboard pairs are put in one corner order
    (:func:`consistent_orientation`; the right views reversed are listed in ``flipped``).
    """
    board = parse_board(board) if isinstance(board, str) else board
    vl, vr = load_views(left_source), load_views(right_source)
    pairs = pair_views(vl.names, vr.names, pair_regex)
    if not pairs:
        raise CalibrationError(
            f"no left image pairs with a right one by the regex "
            f"{pair_regex!r} (left: {vl.names[:5]}, right: {vr.names[:5]})"
        )
    paired = {n for p in pairs for n in p}
    unpaired = [n for n in vl.names + vr.names if n not in paired]
    dl, dr = detect(board, vl, detector, subpix_win), detect(board, vr, detector, subpix_win)
    left = calibrate_detections(board, dl, vl.size, model, fix_k3, min_views, "left")
    right = calibrate_detections(board, dr, vr.size, model, fix_k3, min_views, "right")
    obj_all = board.object_points()
    obj, img_l, img_r, used, flipped = [], [], [], [], []
    for nl, nr in pairs:
        if nl not in dl.names or nr not in dr.names:
            continue
        i, j = dl.names.index(nl), dr.names.index(nr)
        uv_r, ids_r = dr.uv[j], dr.ids[j]
        if isinstance(board, Checkerboard) and consistent_orientation(
            board, dl.uv[i], dl.ids[i], uv_r, left.camera, right.camera
        ):
            uv_r = uv_r[::-1].copy()
            flipped.append(nr)
        common, a, b = np.intersect1d(dl.ids[i], ids_r, return_indices=True)
        if len(common) < 6:
            continue
        obj.append(obj_all[common].astype(np.float32))
        img_l.append(dl.uv[i][a].astype(np.float32).reshape(-1, 1, 2))
        img_r.append(uv_r[b].astype(np.float32).reshape(-1, 1, 2))
        used.append((nl, nr))
    if len(obj) < min_views:
        raise CalibrationError(
            f"the board was found in both images of {len(obj)} pair(s) of "
            f"{len(pairs)} (no board in: {dl.skipped + dr.skipped}); "
            f"stereo calibration needs at least {min_views}"
        )
    cl, cr = left.camera, right.camera
    rms, *_, R, T, _, _ = cv2.stereoCalibrate(
        obj,
        img_l,
        img_r,
        cl.K,
        cl.dist,
        cr.K,
        cr.dist,
        vl.size,
        flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=CALIB_CRITERIA,
    )
    T_rl = geo.make_transform(R, T.ravel())
    right.camera = cr.copy(T_cam_world=T_rl)
    return StereoCalibration(left, right, T_rl, float(rms), used, flipped, unpaired)
