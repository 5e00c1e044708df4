import cv2
import numpy as np
import pytest

from kpwork import calibration as cal
from kpwork import geometry as geo
from kpwork import photo_calibration as pc
from kpwork import photo_fidelity as pf
from kpwork.camera import Camera

BOARD = cal.Checkerboard(7, 5, 0.03)


@pytest.fixture(scope="module")
def photo_cam():
    K = np.array([[459.3, 0.0, 319.4], [0.0, 459.2, 240.3], [0.0, 0.0, 1.0]])
    return Camera(K=K, dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0], width=640, height=480, name="left")


@pytest.fixture(scope="module")
def rig(photo_cam):
    return photo_cam, cal.stereo_rig(photo_cam, 0.1, 3.0, 1.01).copy(name="right")


@pytest.fixture(scope="module")
def photo_dir(tmp_path_factory, rig):
    """12 stereo pairs of rendered, photo-like checkerboard views as left01.png / right01.png
    (even views colour, odd views greyscale files), a blank left13 / right13 pair without a
    board, and the true rig."""
    left, right = rig
    rng = np.random.default_rng(3)
    poses = cal.sample_board_poses(BOARD, [left, right], 12, rng, (0.35, 0.55), 40.0)
    views = cal.render_board_views(BOARD, [left, right], poses, supersample=3, rng=rng)
    d = tmp_path_factory.mktemp("photos")
    deg = pf.Degradation(gray=False)
    for k in range(len(poses)):
        for side, vs in (("left", views[0]), ("right", views[1])):
            img = pf.degrade(vs[k].rgb, deg, rng)
            img = img[..., ::-1] if k % 2 == 0 else pc.to_gray(img)  # BGR for imwrite
            cv2.imwrite(str(d / f"{side}{k + 1:02d}.png"), img)
    for side in ("left", "right"):
        cv2.imwrite(str(d / f"{side}13.png"), np.full((480, 640), 128, np.uint8))
    return d


def test_parse_board_reads_both_kinds_and_names_what_is_wrong():
    b = pc.parse_board("checkerboard:9x6:0.025")
    assert (b.cols, b.rows, b.square_m) == (9, 6, 0.025)
    assert pc.parse_board("checker:9x6:0.025") == b
    c = pc.parse_board("charuco:12x9:0.025:0.015:DICT_5X5_100")
    assert (c.squares_x, c.squares_y, c.marker_m, c.dictionary) == (12, 9, 0.015, "DICT_5X5_100")
    for spec, msg in (
        ("checkerboard:9x6", "positive size"),
        ("checkerboard:9-6:0.02", "COLSxROWS"),
        ("chess:9x6:0.02", "kind"),
        ("charuco:5x5:0.02:0.03", "smaller"),
        ("charuco:5x5:0.02:0.01:DICT_NOPE", "dictionary"),
        ("checkerboard:9x6:-1", "positive"),
    ):
        with pytest.raises(ValueError, match=msg):
            pc.parse_board(spec)


def test_to_gray_takes_every_layout():
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 0] = 200  # red
    g = pc.to_gray(rgb)
    assert g.shape == (4, 5) and g[0, 0] == round(0.299 * 200)
    assert pc.to_gray(rgb[..., ::-1], bgr=True)[0, 0] == g[0, 0]
    assert pc.to_gray(g) is g or np.array_equal(pc.to_gray(g), g)
    assert pc.to_gray(g[..., None]).shape == (4, 5)
    assert pc.to_gray(np.full((4, 5), 65535, np.uint16))[0, 0] == 255
    with pytest.raises(ValueError, match="shape"):
        pc.to_gray(np.zeros((4, 5, 2), np.uint8))


def test_mono_calibration_of_photo_files_recovers_the_camera(photo_dir, photo_cam):
    res = pc.calibrate_photos(
        sorted(photo_dir.glob("left*.png")), "checkerboard:7x5:0.03", fix_k3=True
    )
    assert res.skipped == ["left13"]  # the blank view, by name
    assert len(res.used) == 12 and res.rms_px < 0.2
    c = res.camera
    assert (c.width, c.height) == (640, 480)  # read from the files
    assert abs(c.fx - photo_cam.fx) / photo_cam.fx < 2e-3
    assert abs(c.cx - photo_cam.cx) < 1.0 and abs(c.cy - photo_cam.cy) < 1.0
    assert cal.max_distortion_displacement_px(c, photo_cam) < 1.0
    # the same from a glob, and the rational model gives 8 terms
    rat = pc.calibrate_photos(str(photo_dir / "left*.png"), BOARD, model="rational")
    assert rat.camera.dist.size == 8 and rat.camera.distortion_model == "rational_polynomial"


def test_images_of_another_size_are_named(photo_dir, tmp_path):
    import shutil

    for f in sorted(photo_dir.glob("left0*.png"))[:3]:
        shutil.copy(f, tmp_path / f.name)
    cv2.imwrite(str(tmp_path / "left99.png"), np.zeros((240, 320), np.uint8))
    with pytest.raises(ValueError, match=r"left01 is 640x480, but left99 \(320x240\)"):
        pc.load_views(tmp_path)
    with pytest.raises(FileNotFoundError, match="nothing_here"):
        pc.list_images(tmp_path / "nothing_here" / "*.png")
    (tmp_path / "left98.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="left98.png"):
        pc.read_gray(tmp_path / "left98.png")


def test_pairs_follow_the_number_in_the_name_or_a_given_regex():
    assert pc.pair_views(["left01", "left2", "left03"], ["right1", "right02", "right04"]) == [
        ("left01", "right1"),
        ("left2", "right02"),
    ]
    assert pc.pair_views(["cam0_a", "cam0_b"], ["cam1_b"], r"_(\w+)$") == [("cam0_b", "cam1_b")]
    with pytest.raises(ValueError, match="'leftA' does not match"):
        pc.pair_views(["leftA"], ["right1"])
    with pytest.raises(ValueError, match="same pair key '1'"):
        pc.pair_views(["left1", "left01"], ["right1"])


def test_consistent_orientation_flips_only_a_reversed_view(rig, rng):
    left, right = rig
    T_r_l = right.T_cam_world @ left.T_world_cam
    obj = BOARD.object_points()
    ids = np.arange(len(obj))
    for T in cal.sample_board_poses(BOARD, [left, right], 5, rng, (0.35, 0.55)):
        uv_l = left.project_cam(geo.transform_points(T, obj))
        uv_r = right.project_cam(geo.transform_points(T_r_l @ T, obj))
        assert not pc.consistent_orientation(BOARD, uv_l, ids, uv_r, left, right)
        assert pc.consistent_orientation(BOARD, uv_l, ids, uv_r[::-1].copy(), left, right)
        assert pc.consistent_orientation(BOARD, uv_l[::-1].copy(), ids, uv_r, left, right)


def test_stereo_calibration_of_photo_files_recovers_the_rig(photo_dir, rig):
    left, right = rig
    files = sorted(photo_dir.glob("*.png"))
    st = pc.calibrate_stereo_photos(
        [f for f in files if "left" in f.name],
        [f for f in files if "right" in f.name],
        BOARD,
        fix_k3=True,
    )
    assert len(st.pairs) == 12 and st.left.skipped == ["left13"]
    T_true = right.T_cam_world @ left.T_world_cam
    t_err, r_err = cal.pose_errors(st.T_right_left, T_true)
    assert t_err < 1e-3 and r_err < 0.1  # 1 mm and 0.1 deg of a 100 mm baseline
    assert st.rms_px < 0.3
    np.testing.assert_array_equal(st.right.camera.T_cam_world, st.T_right_left)


def test_stereo_with_one_view_reversed_is_put_back(photo_dir, rig, monkeypatch):
    files = sorted(photo_dir.glob("*.png"))
    lf, rf = [f for f in files if "left" in f.name], [f for f in files if "right" in f.name]
    base = pc.calibrate_stereo_photos(lf, rf, BOARD, fix_k3=True)
    real = pc.detect_board

    def reversed_right05(board, gray, detector="classic", subpix_win="auto"):
        out = real(board, gray, detector, subpix_win)
        if out is not None and gray is views_r05[0]:
            return out[0][::-1].copy(), out[1]
        return out

    views_r05 = [pc.read_gray(photo_dir / "right05.png")]
    monkeypatch.setattr(
        pc,
        "read_gray",
        lambda p, _r=pc.read_gray: views_r05[0] if str(p).endswith("right05.png") else _r(p),
    )
    monkeypatch.setattr(pc, "detect_board", reversed_right05)
    st = pc.calibrate_stereo_photos(lf, rf, BOARD, fix_k3=True)
    assert "right05" in st.flipped and "right05" not in base.flipped
    # the same fit up to the solver's convergence (the mono solve saw the view turned)
    np.testing.assert_allclose(st.T_right_left, base.T_right_left, atol=1e-6)


def test_degrade_changes_what_it_says():
    rgb = np.full((40, 60, 3), 200, np.uint8)
    rng = np.random.default_rng(0)
    g = pf.degrade(rgb, pf.Degradation(blur_sigma_px=0, noise_dn=0, jpeg_quality=0), rng)
    assert g.ndim == 2 and g[20, 30] >= 199 and g[0, 0] < 0.7 * 200  # vignetted corners
    n = pf.degrade(
        rgb,
        pf.Degradation(blur_sigma_px=0, vignette=0, noise_dn=5, jpeg_quality=0, gray=False),
        rng,
    )
    assert n.shape == rgb.shape and 3 < np.std(n.astype(float) - 200) < 7


def test_photo_fidelity_reports_each_detector_against_the_truth(photo_cam):
    m = pf.photo_fidelity(
        photo_cam,
        BOARD,
        8,
        np.random.default_rng(1),
        supersample=1,
        distance_m=(0.35, 0.55),
        max_tilt_deg=40.0,
    )
    for d in pf.VARIANTS:
        assert 0.0 <= m[f"photo_detect_rate_{d}"] <= 1.0
    assert m["photo_detect_rate"] == m["photo_detect_rate_classic"] >= 0.75
    assert m["photo_fx_rel_err"] == m["photo_fx_rel_err_classic"] < 5e-3
    assert m["photo_fx_rel_err_sb"] < 1e-2
    # kpwork's calibration against plain cv2.calibrateCamera on the same corners, and
    # OpenCV's tutorial as written on the same views
    assert m["fx_rel_diff_vs_opencv"] < 1e-6
    table = pf.fidelity_table(m)
    assert list(table.index) == ["classic", "classic11", "sb", "opencv"]
    assert table.loc["sb", "fx_rel_err"] == m["photo_fx_rel_err_sb"]
    assert np.isnan(table.loc["opencv", "rms_px"])
    assert m["photo_fx_rel_err_opencv"] > m["photo_fx_rel_err"]  # 11 px window, k3 free
