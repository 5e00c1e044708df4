"""Every verb of the ``kpwork`` command line on small rendered fixtures."""

import json
import subprocess
import sys

import cv2
import numpy as np
import pytest

from conftest import small_hole_config
from kpwork import calibration as cal
from kpwork import camera_formats as cf
from kpwork import cli
from kpwork import photo_fidelity as pf
from kpwork.camera import Camera

BOARD = cal.Checkerboard(7, 5, 0.03)


@pytest.fixture(scope="module")
def rig():
    K = np.array([[459.3, 0.0, 319.4], [0.0, 459.2, 240.3], [0.0, 0.0, 1.0]])
    left = Camera(K=K, dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0], width=640, height=480)
    return left, cal.stereo_rig(left, 0.1, 3.0, 1.0)


@pytest.fixture(scope="module")
def photos(tmp_path_factory, rig):
    """8 rendered photo-like stereo pairs, left1.png ... right8.png, in one folder."""
    rng = np.random.default_rng(7)
    poses = cal.sample_board_poses(BOARD, list(rig), 8, rng, (0.35, 0.55), 40.0)
    views = cal.render_board_views(BOARD, list(rig), poses, supersample=3, rng=rng)
    d = tmp_path_factory.mktemp("photos")
    for side, vs in zip(("left", "right"), views, strict=True):
        for k, v in enumerate(vs):
            cv2.imwrite(str(d / f"{side}{k + 1}.png"), pf.degrade(v.rgb, pf.Degradation(), rng))
    return d


def _run(capsys, *argv):
    rc = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_calibrate_writes_a_camera_near_the_truth_in_the_asked_format(
    photos, rig, tmp_path, capsys
):
    rc, out, _ = _run(
        capsys,
        "calibrate",
        "--board",
        "checkerboard:7x5:0.03",
        photos / "left*.png",
        "-o",
        tmp_path / "cam.yaml",
        "--format",
        "ros",
        "--fix-k3",
    )
    assert rc == 0 and "8 view(s) used" in out and "no board found in none" in out
    cam = cf.load(tmp_path / "cam.yaml")
    assert cf.guess_format(tmp_path / "cam.yaml") == "ros"
    assert abs(cam.fx - rig[0].fx) / rig[0].fx < 5e-3
    assert cal.max_distortion_displacement_px(cam, rig[0]) < 2.0


def test_calibrate_stereo_pairs_left_and_right_by_number(photos, rig, tmp_path, capsys):
    rc, out, _ = _run(
        capsys,
        "calibrate",
        "--board",
        "checkerboard:7x5:0.03",
        photos,
        "--stereo",
        "-o",
        tmp_path / "stereo.json",
        "--fix-k3",
    )
    assert rc == 0 and "stereo: 8 pair(s)" in out
    c0, c1 = cal.load_stereo(tmp_path / "stereo.json")
    T_true = rig[1].T_cam_world @ rig[0].T_world_cam
    t_err, r_err = cal.pose_errors(c1.T_cam_world, T_true)
    assert t_err < 2e-3 and r_err < 0.2
    # other formats: one file per camera
    rc, _, _ = _run(
        capsys,
        "calibrate",
        "--board",
        "checkerboard:7x5:0.03",
        photos / "left*.png",
        "--right",
        photos / "right*.png",
        "--pair-regex",
        r"(\d+)$",
        "-o",
        tmp_path / "st.txt",
        "--fix-k3",
    )
    assert rc == 0
    assert (tmp_path / "st_left.txt").exists() and (tmp_path / "st_right.txt").exists()


def test_calibrate_errors_name_the_problem_without_a_traceback(photos, tmp_path, capsys):
    rc, _, err = _run(
        capsys, "calibrate", "--board", "checkerboard:7x5", photos, "-o", tmp_path / "c.json"
    )
    assert rc == 2 and "positive size" in err and "Traceback" not in err
    rc, _, err = _run(
        capsys,
        "calibrate",
        "--board",
        "checkerboard:7x5:0.03",
        tmp_path / "none*.png",
        "-o",
        tmp_path / "c.json",
    )
    assert rc == 2 and "none*.png" in err
    rc, _, err = _run(
        capsys,
        "calibrate",
        "--board",
        "checkerboard:9x8:0.03",
        photos / "left*.png",
        "-o",
        tmp_path / "c.json",
    )  # wrong board
    assert rc == 2 and "found in 0 view(s)" in err and "left1" in err
    assert not (tmp_path / "c.json").exists()


def test_convert_round_trips_through_every_format(tmp_path, capsys, rig):
    cam = rig[0].copy(dist=[-0.2, 0.05, 0.0008, -0.0005, 0.01, 0.1, 0.02, 0.003], name="c")
    cam.save(tmp_path / "c.json")
    chain = [
        ("c.json", "c.yaml", "ros"),
        ("c.yaml", "c.txt", "colmap"),
        ("c.txt", "c2.yaml", "opencv"),
        ("c2.yaml", "c2.json", "json"),
    ]
    for src, dst, fmt in chain:
        rc, out, _ = _run(capsys, "convert", tmp_path / src, tmp_path / dst, "--format", fmt)
        assert rc == 0 and "rational_polynomial" in out
    back = Camera.load(tmp_path / "c2.json")
    np.testing.assert_allclose(back.K, cam.K, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.dist, cam.dist, rtol=0, atol=1e-9)
    rc, _, err = _run(capsys, "convert", tmp_path / "missing.json", tmp_path / "x.yaml")
    assert rc == 2 and "missing.json" in err and "does not exist" in err


def test_convert_says_when_the_pose_is_left_behind(tmp_path, capsys, rig):
    rig[1].save(tmp_path / "posed.json")
    rc, _, err = _run(
        capsys, "convert", tmp_path / "posed.json", tmp_path / "p.yaml", "--format", "ros"
    )
    assert rc == 0 and "hold no pose" in err


@pytest.fixture(scope="module")
def tiny_detector(tmp_path_factory):
    """A hole-mode detector trained 3 steps on random 128x96 images, and three PNGs."""
    from kpwork import detector as dt

    rng = np.random.default_rng(0)
    imgs = rng.integers(0, 255, (4, 96, 128, 3)).astype(np.uint8)
    uv = rng.uniform(20, 80, (4, 2, 2))
    cfg = small_hole_config()
    tcfg = dt.TrainConfig(
        coarse_steps=2, refine_steps=1, batch_coarse=2, batch_refine=2, val_every=1
    )
    d = tmp_path_factory.mktemp("det")
    det, _ = dt.train(
        imgs,
        uv,
        np.ones((4, 2), bool),
        imgs[:1],
        uv[:1],
        np.ones((1, 2), bool),
        cfg,
        tcfg,
        progress=False,
        device="cpu",
        checkpoint=d / "det.pt",
    )
    for k in range(3):
        cv2.imwrite(str(d / f"{k + 10:06d}.png"), imgs[k][..., ::-1])
    return d


def test_detect_writes_coco_results_with_the_detectors_predictions(tiny_detector, capsys):
    from kpwork.detector import Detector

    d = tiny_detector
    rc, out, _ = _run(
        capsys, "detect", "--checkpoint", d / "det.pt", d / "*.png", "-o", d / "kp.json", "--quiet"
    )
    assert rc == 0 and "3 image(s), 2 keypoints" in out
    res = json.loads((d / "kp.json").read_text())
    assert [r["image_id"] for r in res] == [10, 11, 12]  # the files' numbers
    det = Detector.load(d / "det.pt", device="cpu")
    for r in res:
        img = cv2.imread(str(d / r["file_name"]))[..., ::-1]
        want = det.predict(np.ascontiguousarray(img))
        got = np.array(r["keypoints"]).reshape(2, 3)
        np.testing.assert_allclose(got, want, atol=1e-4)
        assert r["category_id"] == 1 and r["score"] == pytest.approx(want[:, 2].mean())
        assert np.all((got[:, 2] >= 0) & (got[:, 2] <= 1))
    # an image of another size is named
    cv2.imwrite(str(d / "big.png"), np.zeros((50, 60, 3), np.uint8))
    rc, _, err = _run(
        capsys,
        "detect",
        "--checkpoint",
        d / "det.pt",
        d / "big.png",
        "-o",
        d / "kp2.json",
        "--quiet",
    )
    assert rc == 2 and "big.png" in err and "128x96" in err
    rc, _, err = _run(
        capsys,
        "detect",
        "--checkpoint",
        d / "nope.pt",
        d / "big.png",
        "-o",
        d / "kp2.json",
        "--quiet",
    )
    assert rc == 2 and "nope.pt" in err


def test_joints_recovers_the_angles_that_made_the_keypoints(tmp_path, capsys):
    from kpwork import geometry as geo
    from kpwork import kinematics as kin
    from kpwork.robots import load_spec
    from kpwork.stages.pose_recovery import sample_in_view

    spec = load_spec("excavator")
    T_world_cam = geo.look_at(
        np.array([0.0, -1.3, 0.5]), np.array([0.0, 0.0, 0.45]), np.array([0.0, 0.0, 1.0])
    )
    K = np.array([[459.3, 0.0, 319.4], [0.0, 459.2, 240.3], [0.0, 0.0, 1.0]])
    cam = Camera(
        K=K,
        dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0],
        width=640,
        height=480,
        T_cam_world=geo.inverse(T_world_cam),
    )
    cf.save(cam, tmp_path / "camera.yaml", "opencv")  # any format that holds the pose
    model = kin.ProjectionModel(cam, cam.T_cam_world @ spec.T_world_base, kin.chain_from_spec(spec))
    thetas = sample_in_view(spec, model, 3, np.random.default_rng(2))
    res = []
    for i, th in enumerate(thetas):
        uv = model(th)[0]
        kp = np.concatenate([uv, np.full((len(uv), 1), 0.9)], axis=1)
        res.append(
            {"image_id": i, "category_id": 1, "keypoints": kp.ravel().tolist(), "score": 0.9}
        )
    (tmp_path / "kp.json").write_text(json.dumps(res))
    rc, out, _ = _run(
        capsys,
        "joints",
        "--robot",
        "excavator",
        "--camera",
        tmp_path / "camera.yaml",
        tmp_path / "kp.json",
        "-o",
        tmp_path / "j.json",
    )
    assert rc == 0 and "image 2:" in out
    got = json.loads((tmp_path / "j.json").read_text())
    for th, row in zip(thetas, got, strict=True):
        assert row["joint_names"] == list(spec.active_joints)
        np.testing.assert_allclose(row["theta_rad"], th, atol=1e-6)
        assert row["rms_px"] < 1e-6
    # a keypoints file of another robot's keypoint count is named
    (tmp_path / "bad.json").write_text(json.dumps([{"image_id": 0, "keypoints": [1, 2, 1]}]))
    rc, _, err = _run(
        capsys,
        "joints",
        "--robot",
        "excavator",
        "--camera",
        tmp_path / "camera.yaml",
        tmp_path / "bad.json",
    )
    assert rc == 2 and "bad.json" in err and "1 keypoints" in err


def test_run_delegates_to_kpwork_run(monkeypatch, capsys):
    from kpwork import run

    calls = []
    monkeypatch.setattr(run, "run_stage", lambda *a: calls.append(a) or "reports/x.ipynb")
    rc, out, _ = _run(capsys, "run", "01_camera_calibration", "--profile", "smoke")
    assert rc == 0 and calls == [("01_camera_calibration", "smoke", None)]
    rc, _, err = _run(
        capsys,
        "run",
        "01_camera_calibration",
        "--profile",
        "smoke",
        "--params",
        "/nonexistent/p.yaml",
    )
    assert calls[-1][2] == "/nonexistent/p.yaml"


@pytest.mark.parametrize(
    "verb,words",
    [
        ("calibrate", ["Reads photos", "Writes the camera"]),
        ("convert", ["Reads a camera"]),
        ("detect", ["Reads a detector checkpoint", "COCO keypoint results"]),
        ("joints", ["Reads COCO keypoint results", "writes JSON"]),
        ("run", ["Validates params", "reports/metrics"]),
    ],
)
def test_help_of_each_verb_says_what_it_reads_and_writes(verb, words, capsys):
    with pytest.raises(SystemExit) as e:
        cli.main([verb, "--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    for w in words:
        assert w in text


def test_the_module_runs_as_a_script():
    r = subprocess.run(
        [sys.executable, "-m", "kpwork.cli", "--help"], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0 and "calibrate" in r.stdout and "joints" in r.stdout
