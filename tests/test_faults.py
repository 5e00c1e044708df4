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


@pytest.mark.parametrize(
    "edits, field",
    [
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
        ({"dist": [0.0] * 9}, "dist"),  # more than the rational model's 8 terms
        ({"width": 640.9}, "width"),
        ({"height": -480}, "height"),
        ({"height": "480px"}, "height"),
        ({"T_cam_world": (2.0 * np.eye(4)).tolist()}, "T_cam_world"),  # scaled, not rigid
        ({"T_cam_world": np.diag([1.0, 1.0, -1.0, 1.0]).tolist()}, "T_cam_world"),  # reflection
        (
            {"T_cam_world": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0.1, 0, 1]]},
            "T_cam_world",
        ),
        (
            {"T_cam_world": [[1, 0, 0, float("nan")], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
            "T_cam_world",
        ),
    ],
)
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


# ---------------------------------------------------------------------- params
def _params_file(tmp_path, stem, text_edits=(), **changes):
    import yaml

    from kpwork import params

    values = yaml.safe_load(params.params_path(stem, "smoke").read_text())
    values.update(changes)
    text = yaml.safe_dump(values, sort_keys=False)
    for old, new in text_edits:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / f"{stem}.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "stem, text_edits, changes, pattern",
    [
        (
            "01_camera_calibration",
            [("fx_px: 230.0", "fx_px: .nan")],
            {"fx_px": 230.0},
            r"'fx_px' has value nan: expected a finite number",
        ),
        (
            "01_camera_calibration",
            [("fx_px: 230.0", "fx_px: .inf")],
            {"fx_px": 230.0},
            r"'fx_px' has value inf: expected a finite number",
        ),
        (
            "01_camera_calibration",
            [],
            {"noise_ladder_px": [0, float("nan")]},
            r"'noise_ladder_px' has value \[0, nan\]: expected a finite number in every item",
        ),
        (
            "01_camera_calibration",
            [("seed: 0\n", "seed: 0\nseed: 1\n")],
            {"seed": 0},
            r"key 'seed' is written twice \(lines 1 and 2\)",
        ),
        (
            "04_train_keypoints",
            [],
            {"crop_px": 100},
            r"'crop_px' has value 100: must be a multiple "
            r"of 8",
        ),
        (
            "04_train_keypoints",
            [],
            {"crop_px": 120},
            r"'crop_px' has value 120: times refine_scale = "
            r"0.25 gives 30, which must be a whole "
            r"multiple of 32 \(with refine_mode = 'hole'\)",
        ),
        (
            "04_train_keypoints",
            [],
            {"wide_scale": 0.2},
            r"'wide_crop_px' has value 256: times "
            r"wide_scale = 0.2 gives 51.2",
        ),
        (
            "06_solvepnp_failure",
            [],
            {"mc_noise_min_px": 5.0},
            r"'mc_noise_min_px' has value 5.0: "
            r"must be at most mc_noise_max_px",
        ),
        (
            "06_solvepnp_failure",
            [],
            {"loc_range_m": [0.5, 1.5]},
            r"'loc_range_m' has value \[0.5, 1.5\]: expected 6 values, got 2",
        ),
        ("05_pose_recovery", [], {"noise_ladder_px": [0, 3]}, r"must contain 1.0"),
        (
            "07_control_simulation",
            [],
            {"k_alpha": 0.4},
            r"'k_alpha' has value 0.4: must be above "
            r"k_rho = 0.5",
        ),
        ("07_control_simulation", [], {"k_beta": 0.4}, r"'k_beta' has value 0.4: must be below 0"),
        ("03_inpainting", [], {"net_scale": 0.3}, r"'net_scale' has value 0.3: expected one of"),
    ],
)
def test_bad_params_name_key_and_file(tmp_path, stem, text_edits, changes, pattern):
    from kpwork import params

    path = _params_file(tmp_path, stem, text_edits, **changes)
    with pytest.raises(params.ParamsError, match=pattern) as e:
        params.load(stem, path)
    assert str(path) in str(e.value)


def test_yaml_12_numbers_are_numbers(tmp_path):
    from kpwork import params

    path = _params_file(
        tmp_path,
        "01_camera_calibration",
        [("fx_px: 230.0", "fx_px: 4.6e2"), ("k1: -0.06", "k1: -1e-2")],
        fx_px=230.0,
        k1=-0.06,
    )
    P = params.load("01_camera_calibration", path)
    assert P.fx_px == 460.0 and isinstance(P.fx_px, float) and P.k1 == -0.01
    assert isinstance(P.seed, int)


def test_notebook_cell_values_get_the_same_rules():
    import yaml

    from kpwork import params

    stem = "04_train_keypoints"
    values = yaml.safe_load(params.params_path(stem, "smoke").read_text())
    values["lr"] = float("nan")
    with pytest.raises(params.ParamsError, match=r"parameters cell: key 'lr' has value nan"):
        params.validate(stem, values)


# ---------------------------------------------------------------------- checkpoints
def _tiny_detector(tmp_path, robot=None):
    from kpwork import detector as dt
    from test_detector import _tiny_hole_training_set

    imgs, uv, vis, cfg = _tiny_hole_training_set(np.random.default_rng(5), 4)
    tcfg = dt.TrainConfig(
        coarse_steps=2, refine_steps=1, batch_coarse=2, batch_refine=2, val_every=1
    )
    path = tmp_path / f"detector_{robot}.pt"
    dt.train(
        imgs,
        uv,
        vis,
        imgs[:1],
        uv[:1],
        vis[:1],
        cfg,
        tcfg,
        progress=False,
        device="cpu",
        checkpoint=path,
        robot=robot,
    )
    return path


def _tiny_inpainter(tmp_path):
    from kpwork import inpaint as ip

    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0)
    path = tmp_path / "inpainter.pt"
    ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu").save(path)
    return path


@pytest.mark.parametrize(
    "content, pattern",
    [
        (b"", r"0 bytes: empty, truncated or not a torch checkpoint"),
        ("truncate", r"empty, truncated or not a torch checkpoint"),
        ("foreign", r"is not a kpwork checkpoint"),
        ("pickle", r"empty, truncated or not a torch checkpoint"),
    ],
)
def test_unreadable_checkpoints_name_the_file(tmp_path, content, pattern):
    import pickle

    import torch

    from kpwork import detector as dt
    from kpwork import inpaint as ip

    good = _tiny_inpainter(tmp_path).read_bytes()
    path = tmp_path / "bad.pt"
    if content == "truncate":
        content = good[: len(good) // 2]
    elif content == "foreign":  # a torch file, but not one of ours
        torch.save({"model": torch.nn.Linear(2, 2).state_dict()}, path)
    elif content == "pickle":
        content = pickle.dumps([1, 2, 3])
    if isinstance(content, bytes):
        path.write_bytes(content)
    for loader, err, stage in (
        (dt.Detector.load, dt.DetectorError, "04_train_keypoints"),
        (ip.LearnedInpainter.load, ip.InpaintError, "03_inpainting"),
    ):
        with pytest.raises(err, match=pattern) as e:
            loader(path)
        assert str(path) in str(e.value) and stage in str(e.value)


def test_a_checkpoint_of_the_other_kind_is_refused_by_name(tmp_path):
    from kpwork import detector as dt
    from kpwork import inpaint as ip

    inp, det = _tiny_inpainter(tmp_path), _tiny_detector(tmp_path)
    with pytest.raises(dt.DetectorError, match=r"is an inpainter checkpoint, not a detector") as e:
        dt.load_with_passes(inp)
    assert str(inp) in str(e.value) and "make keypoints" in str(e.value)
    with pytest.raises(ip.InpaintError, match=r"is a detector checkpoint, not an inpainter") as e:
        ip.LearnedInpainter.load(det)
    assert str(det) in str(e.value)


def test_a_detector_of_another_robot_is_refused(tmp_path):
    from kpwork import detector as dt

    panda = _tiny_detector(tmp_path, robot="panda")
    assert dt.Detector.load(panda, robot="panda").meta["robot"] == "panda"
    with pytest.raises(
        dt.DetectorError,
        match=r"of the 'panda' robot, asked for one of "
        r"'excavator'",
    ) as e:
        dt.load_with_passes(panda, robot="excavator")
    assert str(panda) in str(e.value)
    # a checkpoint trained before robots were recorded still loads (nothing to compare)
    old = _tiny_detector(tmp_path)
    assert "robot" not in dt.Detector.load(old, robot="excavator").meta


def test_notebook_07_refuses_a_detector_of_another_robot(tmp_path):
    """A Panda detector given as the excavator's: refused on load when the perception names
    its robot, and by every study of the other robot when it does not."""
    import pickle

    from kpwork import control_sim as cs
    from kpwork import detector as dt
    from kpwork.stages import control_simulation as study

    panda = _tiny_detector(tmp_path, robot="panda")
    rng = np.random.default_rng(0)
    with pytest.raises(
        dt.DetectorError,
        match=r"of the 'panda' robot, asked for one of "
        r"'excavator'",
    ) as e:
        cs.Perception(str(panda), 0.0, 0.3, rng, robot="excavator")
    assert str(panda) in str(e.value)
    per = cs.Perception(str(panda), 0.0, 0.3, rng, robot="panda")
    assert per.kind == "detector"
    assert pickle.loads(pickle.dumps(per)).detector.meta["robot"] == "panda"  # as a worker
    per.require_robot("panda")
    unnamed = cs.Perception(str(panda), 0.0, 0.3, rng)  # as notebook 07 makes it
    for call in (
        lambda: study.fit_error_model(None, unnamed, 2, 0.1, 10.0, rng),
        lambda: study.estimate_calibration(None, unnamed, object(), 2, 0.1, 10.0, rng),
        lambda: study.pid_study(None, [], unnamed, ["paper"], False),
    ):
        with pytest.raises(
            dt.DetectorError,
            match=r"of the 'panda' robot, asked for one of "
            r"'excavator' \(notebook 07's excavator "
            r"PID reads detector_excavator_path\)",
        ) as e:
            call()
        assert str(panda) in str(e.value)
    excavator = _tiny_detector(tmp_path, robot="excavator")
    job = study.VSJob("servo", [], cs.Perception(str(excavator), 0.0, 0.3, rng), None, False)
    with pytest.raises(
        dt.DetectorError,
        match=r"of the 'excavator' robot, asked for one of "
        r"'panda' \(notebook 07's visual servoing",
    ):
        study.vs_studies(None, [job])
    # without a detector there is nothing to check
    cs.Perception(None, 1.0, 0.3, rng).require_robot("excavator")


def test_notebook_05_refuses_a_detector_of_another_robot_than_the_datasets(pairs, tmp_path):
    import types

    from kpwork import detector as dt
    from kpwork.stages import pose_recovery as rc

    model = types.SimpleNamespace(chain=None)  # no image is solved: max_images 0
    rng = np.random.default_rng(0)
    excavator = _tiny_detector(tmp_path, robot="excavator")
    with pytest.raises(
        dt.DetectorError,
        match=r"of the 'excavator' robot, asked for one of "
        r"'panda'",
    ) as e:  # the dataset's robot
        rc.image_keypoints_study(
            pairs, "val", model, "detector", 0.0, rng, excavator, max_images=0, passes="checkpoint"
        )
    assert str(excavator) in str(e.value)
    panda = _tiny_detector(tmp_path, robot="panda")
    assert rc.image_keypoints_study(
        pairs, "val", model, "detector", 0.0, rng, panda, max_images=0
    ).empty
    with pytest.raises(dt.DetectorError, match=r"asked for one of 'excavator'"):
        rc.image_keypoints_study(
            pairs, "val", model, "detector", 0.0, rng, panda, max_images=0, robot="excavator"
        )


def test_checkpoint_bytes_do_not_depend_on_the_clock(tmp_path, monkeypatch):
    """Train twice with clocks that run differently: the checkpoints are the same bytes (meta
    and history hold no wall-clock value), only the timing beside them differs."""
    import hashlib
    import time

    from kpwork import detector as dt
    from kpwork import inpaint as ip
    from kpwork import torchkit as knn

    sums, timings = [], []
    real = time.perf_counter
    for run, rate in enumerate((1.0, 7.0)):
        start = real()
        monkeypatch.setattr(
            time, "perf_counter", lambda r=rate, s=start: 1e5 * r + r * (real() - s)
        )
        d = tmp_path / str(run)
        det = _tiny_detector(d, robot="panda")
        P = np.random.default_rng(2).integers(0, 255, (12, 40, 40, 3)).astype(np.uint8)
        ip.train(
            P[:8],
            P[8:],
            ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0),
            ip.TrainConfig(steps=2, batch=4, seed=2, val_every=1),
            device="cpu",
            progress=False,
            checkpoint=d / "inpainter.pt",
        )
        monkeypatch.setattr(time, "perf_counter", real)
        sums.append([hashlib.sha256(p.read_bytes()).hexdigest() for p in (det, d / "inpainter.pt")])
        timings.append(knn.load_timing(det)["train_s"])
        meta = dt.Detector.load(det).meta
        keys = set(meta) | {k for h in meta["history"] for k in h}
        assert not [k for k in keys if "time" in k or k.endswith("_s")], keys
    assert sums[0] == sums[1]
    assert timings[0] != timings[1]


def test_make_targets_agree_with_the_makefile():
    from pathlib import Path

    from kpwork.fileio import MAKE_TARGETS

    text = (Path(__file__).resolve().parents[1] / "Makefile").read_text()
    for stem, target in MAKE_TARGETS.items():
        assert f"\n{target}: $(call METRICS,{stem})" in text, (stem, target)


# ---------------------------------------------------------------------- PnP
def _docking_view():
    from kpwork import docking as dk

    cam = dk.c920(935.0, 933.0, 482.0, 357.5, (0.08, -0.2, 0.001, -0.0005, 0.0))
    T_wb = dk.T_world_base(0.2, 0.8, dk.facing_yaw(0.2, 0.8))
    v = dk.projected_views(dk.Target(), cam, dk.T_base_cam(0.45), [("v", T_wb)], "corners")[0]
    return cam, v


def _degenerate(kind, cam, v, rng):
    from kpwork import geometry as geo

    P, uv = v.P_obj.copy(), v.uv.copy()
    if kind == "three_twice":  # three distinct points, each listed twice
        return np.concatenate([P[:3], P[:3]]), np.concatenate([uv[:3], uv[:3]])
    if kind == "one_pixel":  # every image point the same pixel
        return P, np.repeat(uv[:1], len(uv), axis=0)
    if kind == "near_line":  # object points within 0.1 mm of a line, 0.5 px noise
        t = np.linspace(-0.1, 0.1, 8)
        L = np.stack([t, 1e-4 * rng.standard_normal(8), 1e-4 * rng.standard_normal(8)], axis=1)
        L = L + [0.1, 0.05, 0.0]
        uv = cam.project_cam(geo.transform_points(v.T_cam_board, L))
        return L, uv + rng.normal(scale=0.5, size=uv.shape)
    if kind == "pixel_line":  # pixels nearly on a line
        s = np.linspace(0, 1, len(uv))[:, None]
        return P, uv[:1] + s * [300.0, 200.0] + rng.normal(scale=0.3, size=uv.shape)
    if kind == "scaled":  # pixels in another scale
        return P, uv * 1e15
    raise ValueError(kind)


@pytest.mark.parametrize(
    "kind, pattern",
    [
        ("three_twice", r"only 3 distinct object points among 6 correspondences"),
        ("one_pixel", r"only 1 distinct image points among 12"),
        ("near_line", r"the 8 object points lie nearly on a line"),
        ("pixel_line", r"the 12 image points lie nearly on a line"),
        ("scaled", r"12 of 12 image points lie more than 10 image sizes"),
    ],
)
def test_pnp_refuses_inputs_that_cannot_fix_a_pose(kind, pattern):
    from kpwork import pnp

    cam, v = _docking_view()
    P, uv = _degenerate(kind, cam, v, np.random.default_rng(3))
    with pytest.raises(pnp.PnPError, match="recommended: " + pattern):
        pnp.solve_pnp_recommended(P, uv, cam)
    with pytest.raises(pnp.PnPError, match=pattern):
        pnp.solve_pnp(P, uv, cam, "recommended")


def test_pnp_valid_input_still_gives_its_pose_with_a_covariance():
    from kpwork import geometry as geo
    from kpwork import pnp

    cam, v = _docking_view()
    r = pnp.solve_pnp_recommended(v.P_obj, v.uv, cam)
    assert geo.rotation_angle_deg(r.T_cam_obj[:3, :3], v.T_cam_board[:3, :3]) < 1e-6
    assert r.cov_xi.shape == (6, 6) and np.all(np.linalg.eigvalsh(r.cov_xi) >= 0)
    assert np.isfinite(r.condition)


# ---------------------------------------------------------------------- stage inputs
@pytest.fixture(scope="module")
def pairs(tmp_path_factory, cams):
    from kpwork import datasets as ds
    from kpwork.robots import load_spec

    out = tmp_path_factory.mktemp("pairs") / "panda"
    cfg = ds.GenConfig(robot="panda", splits={"train": 2, "val": 1}, seed=4)
    return ds.generate(load_spec("panda"), cfg, *cams, out, workers=1, progress=False).path


def _copy(src, tmp_path):
    import shutil

    dst = tmp_path / "data" / "panda"
    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize(
    "fault, pattern",
    [
        ("moved_label", r"1 changed since it was made \(train/labels/000000.json\)"),
        ("swapped_image", r"1 changed since it was made \(train/clean/000000.png\)"),
        ("deleted_mask", r"1 missing \(val/mask/000000.png\)"),
    ],
)
def test_a_changed_dataset_is_refused_naming_file_stage_and_target(
    pairs, tmp_path, fault, pattern, monkeypatch
):
    from kpwork import datasets as ds

    d = _copy(pairs, tmp_path)
    ds.load_manifest(d)  # intact: a clean check, which writes the stamp
    if fault == "moved_label":
        f = d / "train" / "labels" / "000000.json"
        lab = json.loads(f.read_text())
        lab["keypoints"] = [[[u + 40 if v else u, w, v]] for [[u, w, v]] in lab["keypoints"]]
        f.write_text(json.dumps(lab, indent=1))
    elif fault == "swapped_image":
        (d / "train" / "clean" / "000000.png").write_bytes(
            (d / "train" / "clean" / "000001.png").read_bytes()
        )
    else:
        (d / "val" / "mask" / "000000.png").unlink()
    monkeypatch.setenv("KPWORK_PROFILE", "smoke")
    for call in (
        lambda: ds.load_manifest(d),
        lambda: ds.load_labelled(d, d / "train" / "markers", "train"),
    ):
        with pytest.raises(ds.DatasetError, match=pattern) as e:
            call()
        msg = str(e.value)
        assert str(d) in msg and "02_synthetic_pairs" in msg and "`make pairs PROFILE=smoke`" in msg


def test_a_second_check_hashes_only_what_changed(pairs, tmp_path, monkeypatch):
    import os

    from kpwork import datasets as ds

    d = _copy(pairs, tmp_path)
    ds.load_manifest(d)
    assert ds.stamp_path(d).exists() and not (d / ds.stamp_path(d).name).exists()
    hashed = []
    real = ds._file_sha
    # where the check reads it: kpwork.datasets is a package, its name there is a re-export
    monkeypatch.setattr(ds.reading, "_file_sha", lambda p: hashed.append(p) or real(p))
    ds.load_manifest(d)
    assert hashed == []  # size, mtime and inode as stamped: nothing hashed
    f = d / "train" / "seg" / "000001.png"
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 10**9))  # touched, same bytes
    ds.load_manifest(d)
    assert hashed == [f]


def test_a_truncated_manifest_names_its_path(pairs, tmp_path):
    from kpwork import datasets as ds

    d = _copy(pairs, tmp_path)
    m = d / "manifest.json"
    m.write_text(m.read_text()[:200])
    with pytest.raises(ds.DatasetError, match=r"cannot read the manifest .*manifest.json") as e:
        ds.load_manifest(d)
    assert str(m) in str(e.value) and "02_synthetic_pairs" in str(e.value)
    with pytest.raises(ds.DatasetError, match=r"no manifest.json.*02_synthetic_pairs"):
        ds.load_manifest(tmp_path / "nothing" / "panda")


def test_missing_or_changed_inpainted_images_name_stage_03(pairs, tmp_path):
    from kpwork import datasets as ds
    from kpwork.stages import inpainting as st

    d = _copy(pairs, tmp_path)
    root = tmp_path / "inpainted"
    images = ds.image_dir(d, root, "panda", "telea", "train")
    with pytest.raises(
        ds.DatasetError,
        match=r"no images at .*telea/train/images: stage "
        r"03_inpainting \(`make inpaint",
    ):
        ds.load_labelled(d, images, "train")
    st.inpaint_dataset(d, root / "panda" / "telea", "telea", workers=1, progress=False)
    assert len(ds.load_labelled(d, images, "train")[0]) == 2
    (images / "000001.png").write_bytes((images / "000000.png").read_bytes())
    with pytest.raises(
        ds.DatasetError,
        match=r"telea: 1 changed since it was made "
        r"\(train/images/000001.png\).*03_inpainting",
    ):
        ds.load_labelled(d, images, "train")


def test_a_label_that_is_not_a_finite_pixel_is_never_written(tmp_path, cams, monkeypatch):
    from kpwork import datasets as ds
    from kpwork import markers as mk
    from kpwork import parallel as par
    from kpwork.robots import load_spec

    monkeypatch.setattr(mk, "centre", lambda c, cam: np.array([np.nan, np.nan]))
    out = tmp_path / "panda"
    # the worker's DatasetError, carried out of the worker by kpwork.parallel
    with pytest.raises(
        par.TaskError,
        match=r"DatasetError: train pair 0: marker '.*' has a "
        r"non-finite label \[nan, nan, 1\]",
    ):
        ds.generate(
            load_spec("panda"),
            ds.GenConfig(robot="panda", splits={"train": 1}),
            *cams,
            out,
            workers=1,
            progress=False,
        )
    assert not out.exists()  # only the hidden partial folder, which no stage reads
    with pytest.raises(ds.DatasetError, match="not a finished dataset"):
        ds.load_manifest(out)


# ---------------------------------------------------------------------- killed runs
_PARENT = """
import sys
sys.path.insert(0, {here!r})
import kpwork.parallel as par
import slow_task
if __name__ == "__main__":  # spawned workers import this file again
    for _ in par.imap_ordered(slow_task.run, [{out!r}] * 2, workers=2, chunksize=1):
        pass
"""

_SLOW = """
import os, time
from pathlib import Path

def run(out):
    Path(out, str(os.getpid())).write_text("")
    time.sleep(120)
"""


def _alive(pid: int) -> bool:
    from pathlib import Path

    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="reads /proc")
def test_pool_workers_exit_when_their_parent_is_killed(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "slow_task.py").write_text(_SLOW)
    out = tmp_path / "pids"
    out.mkdir()
    script = tmp_path / "parent.py"
    script.write_text(_PARENT.format(here=str(tmp_path), out=str(out)))
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    parent = subprocess.Popen([sys.executable, str(script)], env=env)
    try:
        t0 = time.monotonic()
        while len(list(out.iterdir())) < 2:
            assert parent.poll() is None, "the parent script failed"
            assert time.monotonic() - t0 < 120, "the workers never started"
            time.sleep(0.2)
        pids = [int(p.name) for p in out.iterdir()]
        assert all(_alive(p) for p in pids)
        parent.send_signal(signal.SIGKILL)  # as a killed kernel: no cleanup runs
        parent.wait()
        t0 = time.monotonic()
        while any(_alive(p) for p in pids) and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        assert not [p for p in pids if _alive(p)], "workers outlived their parent"
    finally:
        parent.kill()
        for p in out.iterdir():
            if _alive(int(p.name)):
                os.kill(int(p.name), signal.SIGKILL)
