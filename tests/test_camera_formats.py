"""kpwork.camera_formats: every format round-trips a camera exactly; COLMAP's pixel convention;
ROS's CameraInfo layout; bad files name the file and the problem."""

import numpy as np
import pytest

from conftest import random_transform
from kpwork import camera_formats as cf

# a rational (8-term) distortion, as in tests/test_camera.py
RATIONAL = [-0.2, 0.05, 0.0008, -0.0005, 0.01, 0.1, 0.02, 0.003]


@pytest.mark.parametrize("fmt", ["json", "opencv", "ros", "colmap"])
@pytest.mark.parametrize("dist", ["plumb_bob", "plumb_bob_k3_0", "rational"])
def test_every_format_round_trips_exactly(camera, rng, tmp_path, fmt, dist):
    d = {"plumb_bob": camera.dist, "plumb_bob_k3_0": [*camera.dist[:4], 0.0], "rational": RATIONAL}[
        dist
    ]
    K = camera.K.copy()
    K[:2] += rng.normal(0, 1e-3, (2, 3)) * [[1, 0, 1], [0, 1, 1]]  # digits to the last bit
    pose = random_transform(rng)
    cam = camera.copy(K=K, dist=d, T_cam_world=pose, name="cam_x")
    path = cf.save(cam, tmp_path / f"c.{ {'colmap': 'txt', 'json': 'json'}.get(fmt, 'yaml') }", fmt)
    back = cf.load(path, fmt if fmt != "opencv" else None)  # opencv YAML is recognised
    np.testing.assert_allclose(back.K, cam.K, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.dist, cam.dist, rtol=0, atol=1e-9)
    assert back.dist.size == cam.dist.size
    assert (back.width, back.height) == (cam.width, cam.height)
    if cf.holds_pose(fmt):
        np.testing.assert_allclose(back.T_cam_world, cam.T_cam_world, rtol=0, atol=1e-9)
        assert back.name == "cam_x"
    else:
        np.testing.assert_array_equal(back.T_cam_world, np.eye(4))
    if fmt == "colmap":
        text = path.read_text()
        assert ("FULL_OPENCV" in text) == (dist != "plumb_bob_k3_0")


def test_colmap_principal_point_follows_pycolmap_pixel_convention(camera):
    pc = cf.colmap_camera(camera)
    # the same ray lands half a pixel further in COLMAP's pixels than in OpenCV's
    P_cam = np.array([[0.1, -0.05, 1.0], [-0.2, 0.1, 2.0]])
    uv_cv = camera.project_cam(P_cam)
    uv_colmap = np.asarray(pc.img_from_cam(P_cam))
    np.testing.assert_allclose(uv_colmap[:, :2], uv_cv + 0.5, atol=1e-9)


def test_ros_yaml_has_the_camera_info_layout(camera, tmp_path):
    import yaml

    path = cf.save(camera, tmp_path / "c.yaml", "ros")
    d = yaml.safe_load(path.read_text())
    assert d["distortion_model"] == "plumb_bob"
    assert d["camera_matrix"]["rows"] == 3 and len(d["projection_matrix"]["data"]) == 12
    assert cf.guess_format(path) == "ros"


def test_bad_camera_files_name_the_file_and_the_problem(camera, tmp_path):
    from kpwork.camera import CameraError

    p = tmp_path / "c.yaml"
    p.write_text("image_width: 640\nimage_height: 480\n")
    with pytest.raises(CameraError, match=r"c\.yaml.*camera_matrix"):
        cf.load(p, "ros")
    p2 = tmp_path / "cameras.txt"
    p2.write_text("1 RADIAL_FISHEYE 640 480 1 2 3 4 5\n")
    with pytest.raises(CameraError, match=r"cameras\.txt.*RADIAL_FISHEYE"):
        cf.load(p2)
    p2.write_text("1 OPENCV 640 480 1 2 3\n")
    with pytest.raises(CameraError, match="takes 8 parameters, got 3"):
        cf.load(p2)
    with pytest.raises(CameraError, match="does not exist"):
        cf.load(tmp_path / "none.json")
    with pytest.raises(CameraError, match="suffix"):
        cf.guess_format("x.cam")
