"""Bad input never becomes a finished artifact: one case per kind of fault, each asserting the
error's type and that its message names the culprit (file, field, key, point set)."""

import json

import numpy as np
import pytest

from conftest import random_transform
from kpwork.camera import Camera, CameraError


# ---------------------------------------------------------------------- cameras
def _camera_file(tmp_path, camera, rng, **edits):
    d = camera.copy(T_cam_world=random_transform(rng)).to_dict()
    for k, v in edits.items():
        if v is None:
            del d[k]
        else:
            d[k] = v
    path = tmp_path / "camera_true.json"
    path.write_text(json.dumps(d))
    return path


_ENTRY = {"fx": (0, 0), "fy": (1, 1), "k10": (1, 0), "k20": (2, 0), "k21": (2, 1), "k22": (2, 2)}


def _K(**entries):
    K = np.array([[459.3, 0.0, 319.4], [0.0, 459.2, 240.3], [0.0, 0.0, 1.0]])
    for name, v in entries.items():
        K[_ENTRY[name]] = v
    return K.tolist()


@pytest.mark.parametrize("edits, field", [
    ({"dist": None}, "dist"),
    ({"T_cam_world": None}, "T_cam_world"),
    ({"K": None}, "K"),
    ({"width": None}, "width"),
    ({"K": _K(fx=float("nan"))}, "K"),
    ({"K": _K(fx=-459.3)}, "K"),
    ({"K": _K(fy=0.0)}, "K"),
    ({"K": np.array(_K()).T.tolist()}, "K"),  # transposed: cx = cy = 0 and a bad last row
    ({"K": _K(k21=0.5)}, "K"),
    ({"K": _K(k22=2.0)}, "K"),
    ({"K": _K(k10=1.0)}, "K"),
    ({"K": [[459.3, 0.0], [0.0, 459.2]]}, "K"),
    ({"dist": [0.1, float("inf"), 0, 0, 0]}, "dist"),
    ({"dist": [0.0] * 6}, "dist"),
    ({"width": 640.9}, "width"),
    ({"height": -480}, "height"),
    ({"height": "480px"}, "height"),
    ({"T_cam_world": (2.0 * np.eye(4)).tolist()}, "T_cam_world"),  # scaled, not rigid
    ({"T_cam_world": np.diag([1.0, 1.0, -1.0, 1.0]).tolist()}, "T_cam_world"),  # reflection
    ({"T_cam_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0.1, 0, 1]]},
     "T_cam_world"),
    ({"T_cam_world": [[1, 0, 0, float("nan")], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
     "T_cam_world"),
])
def test_bad_camera_file_names_file_and_field(tmp_path, camera, rng, edits, field):
    path = _camera_file(tmp_path, camera, rng, **edits)
    with pytest.raises(CameraError) as e:
        Camera.load(path)
    assert str(path) in str(e.value) and repr(field) in str(e.value)


def test_camera_file_round_trip_still_loads(tmp_path, camera, rng):
    path = _camera_file(tmp_path, camera, rng)
    back = Camera.load(path)
    assert np.array_equal(back.K, camera.K) and np.array_equal(back.dist, camera.dist)
    assert back.width == 640 and isinstance(back.width, int)


def test_camera_construction_validates_too(camera):
    with pytest.raises(CameraError, match="'K'"):
        camera.copy(K=np.full((3, 3), np.nan))
    with pytest.raises(CameraError, match="'T_cam_world'"):
        camera.copy(T_cam_world=np.eye(4) * [1.0, 1.0, 1.0 + 1e-5, 1.0])
    # Within the tolerance (a JSON round trip or float32 rounding) is rigid.
    camera.copy(T_cam_world=np.eye(4) * [1.0, 1.0, 1.0 + 1e-8, 1.0])
    assert camera.copy(width=640.0).width == 640


def test_truncated_camera_file_names_it(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text('{"K": [[459.3, 0')
    with pytest.raises(CameraError, match="camera.json"):
        Camera.load(path)
    with pytest.raises(CameraError, match="nope.json"):
        Camera.load(tmp_path / "nope.json")
