"""A :class:`~kpwork.camera.Camera` to and from the files other tools read.

Formats (``FORMATS``):

* ``json``: kpwork's own camera JSON (:meth:`Camera.save` / :meth:`Camera.load`), the only one
  that holds the pose ``T_cam_world``.
* ``opencv``: OpenCV ``FileStorage`` YAML with the keys OpenCV's calibration sample writes
  (``image_width``, ``image_height``, ``camera_matrix``, ``distortion_coefficients``), plus
  ``T_cam_world`` and ``camera_name``; written and read by ``cv2.FileStorage``.
* ``ros``: ROS ``camera_info`` YAML as ``camera_calibration_parsers`` writes it
  (``distortion_model`` ``plumb_bob`` or ``rational_polynomial``). ``camera_info`` holds no
  pose: a camera read from it has the identity pose unless one is given.
* ``colmap``: COLMAP's ``cameras.txt``, model ``OPENCV`` (k1, k2, p1, p2: a 5-term camera
  whose k3 is 0) or ``FULL_OPENCV`` (8 terms, k3 or the rational terms), written and parsed
  through pycolmap. COLMAP puts the centre of the first pixel at (0.5, 0.5), kpwork (OpenCV)
  at (0, 0): the principal point moves by half a pixel across the boundary. Poses live in
  COLMAP's ``images.txt``, not here.

Every reader validates through :class:`Camera` and raises :class:`CameraError` naming the
file and what is wrong with it.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import yaml

from .camera import DISTORTION_MODELS, Camera, CameraError
from .fileio import atomic_write_text

FORMATS = ("json", "opencv", "ros", "colmap")

# COLMAP's parameter order for the models this module writes and reads.
_COLMAP_MODELS = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    "FULL_OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
}


def guess_format(path: str | Path) -> str:
    """The format a file name suggests: ``.json`` json, ``.txt`` colmap; a ``.yaml`` / ``.yml``
    file is sniffed when it exists (OpenCV's start with ``%YAML:1.0``), else taken for opencv.
    """
    path = Path(path)
    suf = path.suffix.lower()
    if suf == ".json":
        return "json"
    if suf == ".txt":
        return "colmap"
    if suf in (".yaml", ".yml"):
        if path.exists():
            head = path.read_text(errors="replace")[:4000]
            if head.lstrip().startswith("%YAML") or "!!opencv-matrix" in head:
                return "opencv"
            if "camera_matrix" in head and "distortion_model" in head:
                return "ros"
        return "opencv"
    raise CameraError(
        f"{path}: cannot tell the camera format from the suffix {suf!r}; name one of {FORMATS}"
    )


def save(camera: Camera, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``camera`` to ``path`` in ``fmt`` (guessed from the suffix when None), atomically."""
    path = Path(path)
    fmt = fmt or guess_format(path)
    writers = {
        "json": _json_text,
        "opencv": to_opencv_yaml,
        "ros": to_ros_yaml,
        "colmap": to_colmap_txt,
    }
    if fmt not in writers:
        raise CameraError(f"unknown camera format {fmt!r}; choose one of {FORMATS}")
    atomic_write_text(path, writers[fmt](camera))
    return path


def load(path: str | Path, fmt: str | None = None, camera_id: int | None = None) -> Camera:
    """Read a camera from ``path`` in ``fmt`` (guessed when None); ``camera_id`` picks one of
    several COLMAP cameras."""
    path = Path(path)
    if not path.is_file():
        raise CameraError(f"camera file {path} does not exist")
    fmt = fmt or guess_format(path)
    if fmt == "json":
        return Camera.load(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise CameraError(f"cannot read camera file {path}: {e}") from e
    readers = {"opencv": from_opencv_yaml, "ros": from_ros_yaml}
    try:
        if fmt == "colmap":
            return from_colmap_txt(text, camera_id=camera_id)
        if fmt not in readers:
            raise CameraError(f"unknown camera format {fmt!r}; choose one of {FORMATS}")
        return readers[fmt](text)
    except (CameraError, ValueError, TypeError, KeyError, cv2.error, yaml.YAMLError) as e:
        raise CameraError(f"bad {fmt} camera file {path}: {e}") from e


def holds_pose(fmt: str) -> bool:
    """Whether files of ``fmt`` keep a camera's ``T_cam_world``."""
    return fmt in ("json", "opencv")


def _json_text(camera: Camera) -> str:
    import json

    return json.dumps(camera.to_dict(), indent=2)


# ---------------------------------------------------------------------- OpenCV FileStorage
def to_opencv_yaml(camera: Camera) -> str:
    """OpenCV ``FileStorage`` YAML text of ``camera`` (pose and name included)."""
    fs = cv2.FileStorage(
        "", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML
    )
    fs.write("camera_name", camera.name)
    fs.write("image_width", camera.width)
    fs.write("image_height", camera.height)
    fs.write("camera_matrix", camera.K)
    fs.write("distortion_coefficients", camera.dist.reshape(1, -1))
    fs.write("T_cam_world", camera.T_cam_world)
    return fs.releaseAndGetString()


def from_opencv_yaml(text: str) -> Camera:
    """The camera of :func:`to_opencv_yaml` text (or of OpenCV's calibration sample, whose
    files lack ``T_cam_world``: identity then)."""
    fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    try:

        def need(key):
            node = fs.getNode(key)
            if node.empty():
                raise CameraError(f"no {key!r} entry")
            return node

        K = need("camera_matrix").mat()
        dist = need("distortion_coefficients").mat()
        w, h = need("image_width").real(), need("image_height").real()
        T = fs.getNode("T_cam_world")
        name = fs.getNode("camera_name")
        if K is None or dist is None:
            raise CameraError("camera_matrix or distortion_coefficients is not a matrix")
        return Camera(
            K=K,
            dist=dist.ravel(),
            width=w,
            height=h,
            T_cam_world=np.eye(4) if T.empty() else T.mat(),
            name="camera" if name.empty() else name.string(),
        )
    finally:
        fs.release()


# ---------------------------------------------------------------------- ROS camera_info
def to_ros_yaml(camera: Camera) -> str:
    """ROS ``camera_info`` YAML text (``camera_calibration_parsers`` layout).

    Rectification is the identity and the projection matrix ``[K | 0]``: a single camera,
    not a rectified stereo pair. The pose is not part of ``camera_info``.
    """
    if abs(camera.K[0, 1]) > 0:
        raise CameraError(
            f"Camera {camera.name!r}: ROS camera_info has no skew, K[0, 1] = {camera.K[0, 1]}"
        )
    # PyYAML writes floats by repr(), which reads back to the same double.
    doc = {
        "image_width": camera.width,
        "image_height": camera.height,
        "camera_name": camera.name,
        "camera_matrix": {"rows": 3, "cols": 3, "data": _floats(camera.K)},
        "distortion_model": camera.distortion_model,
        "distortion_coefficients": {
            "rows": 1,
            "cols": camera.dist.size,
            "data": _floats(camera.dist),
        },
        "rectification_matrix": {"rows": 3, "cols": 3, "data": _floats(np.eye(3))},
        "projection_matrix": {
            "rows": 3,
            "cols": 4,
            "data": _floats(np.hstack([camera.K, np.zeros((3, 1))])),
        },
    }
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None)


def from_ros_yaml(text: str, T_cam_world: np.ndarray | None = None) -> Camera:
    """The camera of ROS ``camera_info`` YAML text; its pose is ``T_cam_world`` (identity
    when None)."""
    d = yaml.safe_load(text)
    if not isinstance(d, dict):
        raise CameraError("not a YAML mapping")
    for key in ("image_width", "image_height", "camera_matrix", "distortion_coefficients"):
        if key not in d:
            raise CameraError(f"no {key!r} entry")
    model = d.get("distortion_model", "plumb_bob")
    dist = np.asarray(d["distortion_coefficients"]["data"], dtype=float)
    want = {v: k for k, v in DISTORTION_MODELS.items()}
    if model not in want:
        raise CameraError(f"distortion_model {model!r}: kpwork reads {sorted(want)}")
    if dist.size != want[model]:
        raise CameraError(f"distortion_model {model!r} with {dist.size} coefficients")
    return Camera(
        K=np.asarray(d["camera_matrix"]["data"], dtype=float),
        dist=dist,
        width=d["image_width"],
        height=d["image_height"],
        T_cam_world=np.eye(4) if T_cam_world is None else T_cam_world,
        name=str(d.get("camera_name", "camera")),
    )


def _floats(a: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(a, dtype=float).ravel()]


# ---------------------------------------------------------------------- COLMAP cameras.txt
def colmap_camera(camera: Camera, camera_id: int = 1):
    """The ``pycolmap.Camera`` of ``camera``: OPENCV when its k3 and rational terms are 0,
    FULL_OPENCV otherwise; principal point moved to COLMAP's pixel convention."""
    import pycolmap

    if abs(camera.K[0, 1]) > 0:
        raise CameraError(
            f"Camera {camera.name!r}: COLMAP's OpenCV models have no skew, "
            f"K[0, 1] = {camera.K[0, 1]}"
        )
    d = np.zeros(8)
    d[: camera.dist.size] = camera.dist
    pin = [camera.fx, camera.fy, camera.cx + 0.5, camera.cy + 0.5]
    model, params = (
        ("OPENCV", pin + list(d[:4])) if not np.any(d[4:]) else ("FULL_OPENCV", pin + list(d))
    )
    cam = pycolmap.Camera.create_from_model_name(camera_id, model, 0.0, camera.width, camera.height)
    cam.params = np.asarray(params, dtype=float)
    return cam


def to_colmap_txt(camera: Camera, camera_id: int = 1) -> str:
    """COLMAP ``cameras.txt`` text with the one camera, as pycolmap writes it."""
    import pycolmap

    rec = pycolmap.Reconstruction()
    rec.add_camera(colmap_camera(camera, camera_id))
    with tempfile.TemporaryDirectory() as tmp:
        rec.write_text(tmp)
        return (Path(tmp) / "cameras.txt").read_text()


def from_colmap_txt(
    text: str, camera_id: int | None = None, T_cam_world: np.ndarray | None = None
) -> Camera:
    """A camera from COLMAP ``cameras.txt`` text (models ``SIMPLE_PINHOLE``, ``PINHOLE``,
    ``OPENCV``, ``FULL_OPENCV``); ``camera_id`` picks one when the file holds several.

    The line is parsed into a ``pycolmap.Camera`` (which checks the parameter count); a
    FULL_OPENCV camera with a non-zero k4, k5 or k6 gives the 8-term rational model, any
    other camera the 5-term one.
    """
    import pycolmap

    rows = [
        ln.split() for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not rows:
        raise CameraError("no camera line")
    ids = [int(r[0]) for r in rows]
    if camera_id is None:
        if len(rows) > 1:
            raise CameraError(f"{len(rows)} cameras (ids {ids}); pick one by camera_id")
        row = rows[0]
    elif camera_id in ids:
        row = rows[ids.index(camera_id)]
    else:
        raise CameraError(f"no camera id {camera_id}; ids {ids}")
    model = row[1]
    if model not in _COLMAP_MODELS:
        raise CameraError(f"COLMAP model {model!r}: kpwork reads {sorted(_COLMAP_MODELS)}")
    cam = pycolmap.Camera.create_from_model_name(int(row[0]), model, 0.0, int(row[2]), int(row[3]))
    cam.set_params_from_string(",".join(row[4:]))
    if len(row) - 4 != len(_COLMAP_MODELS[model]) or not cam.verify_params():
        raise CameraError(
            f"camera {row[0]}: model {model} takes "
            f"{len(_COLMAP_MODELS[model])} parameters, got {len(row) - 4}"
        )
    p = dict(zip(_COLMAP_MODELS[model], np.asarray(cam.params, dtype=float), strict=True))
    fx, fy = (p["f"], p["f"]) if "f" in p else (p["fx"], p["fy"])
    K = np.array([[fx, 0.0, p["cx"] - 0.5], [0.0, fy, p["cy"] - 0.5], [0.0, 0.0, 1.0]])
    rational = any(p.get(k, 0.0) != 0.0 for k in ("k4", "k5", "k6"))
    names = ("k1", "k2", "p1", "p2", "k3") + (("k4", "k5", "k6") if rational else ())
    return Camera(
        K=K,
        dist=[p.get(k, 0.0) for k in names],
        width=cam.width,
        height=cam.height,
        T_cam_world=np.eye(4) if T_cam_world is None else T_cam_world,
        name=f"colmap_{row[0]}",
    )
