import json

import numpy as np
import pytest

from kpwork import datasets as ds
from kpwork.render import Scene
from kpwork.robots import load_spec


def _cfg(**kw):
    base = dict(robot="panda", splits={"train": 3, "eval": 2, "trajectory": 3}, seed=3)
    base.update(kw)
    return ds.GenConfig(**base)


@pytest.fixture(scope="module")
def small(tmp_path_factory, cams):
    out = tmp_path_factory.mktemp("ds") / "panda"
    g = ds.generate(load_spec("panda"), _cfg(), *cams, out, workers=1, progress=False)
    return g


def test_dataset_is_complete_and_intact(small):
    man = ds.load_manifest(small.path)
    assert [len(man["images"][s]) for s in ("train", "eval", "trajectory")] == [3, 2, 3]
    assert ds.verify(small.path) == []
    assert not (small.path.parent / ".panda.partial").exists()
    rec = man["images"]["train"][0]
    label = json.loads((small.path / "train" / "labels" / "000000.json").read_text())
    assert set(label) == {"id", "image_rgb", "bboxes", "keypoints"}
    assert len(label["keypoints"]) == 4
    assert all(len(k) == 1 and len(k[0]) == 3 for k in label["keypoints"])
    for (kp,), box, m in zip(label["keypoints"], label["bboxes"], rec["markers"], strict=True):
        if kp[2]:
            assert box == pytest.approx([kp[0] - 20, kp[1] - 20, kp[0] + 20, kp[1] + 20])
            assert m["err_px"] < 0.6
        else:
            assert kp[:2] == [0.0, 0.0] and m["uv"] is None  # no fabricated position


def test_pairs_differ_only_where_the_markers_are(small):
    man = ds.load_manifest(small.path)
    import cv2

    for rec in man["images"]["train"]:
        n = f"{rec['id']:06d}.png"
        a = ds.read_rgb(small.path / "train" / "markers" / n).astype(int)
        b = ds.read_rgb(small.path / "train" / "clean" / n).astype(int)
        seg = cv2.imread(str(small.path / "train" / "seg_markers" / n), cv2.IMREAD_GRAYSCALE)
        diff = np.abs(a - b).sum(-1) > 0
        assert diff.any()
        # every changed pixel shows a marker quad, or borders one (the lens remap interpolates
        # colour between neighbouring samples)
        near_quad = cv2.dilate((seg >= 2).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert not (diff & ~near_quad).any()
        mask = cv2.imread(str(small.path / "train" / "mask" / n), cv2.IMREAD_GRAYSCALE)
        for m in rec["markers"]:
            if m["detected"]:
                u, v = np.round(m["uv"]).astype(int)
                assert mask[v, u] == 255


def test_coco_file_loads_in_pycocotools(small):
    from pycocotools.coco import COCO

    coco = COCO(str(small.path / "train" / "coco.json"))
    ann = coco.loadAnns(coco.getAnnIds(imgIds=[0]))[0]
    assert len(ann["keypoints"]) == 12 and ann["area"] > 0
    assert coco.loadCats(1)[0]["keypoints"] == load_spec("panda").keypoint_names


def test_same_params_same_files_whatever_the_workers(small, tmp_path, cams):
    g2 = ds.generate(
        load_spec("panda"), _cfg(), *cams, tmp_path / "panda", workers=2, progress=False, chunk=2
    )
    a, b = ds.load_manifest(small.path), ds.load_manifest(g2.path)
    assert a == b  # the manifest holds every file's checksum
    assert (small.path / "manifest.json").read_bytes() == (g2.path / "manifest.json").read_bytes()


def test_reuse_resume_and_param_mismatch(small, tmp_path, cams):
    again = ds.generate(load_spec("panda"), _cfg(), *cams, small.path, progress=False)
    assert again.reused
    with pytest.raises(ds.DatasetError, match="exists with other params.*mask_scale"):
        ds.generate(load_spec("panda"), _cfg(mask_scale=2.0), *cams, small.path, progress=False)
    # an interrupted run: a partial folder with some records is resumed, not redone
    out = tmp_path / "panda"
    cfg = _cfg(splits={"train": 2})
    ds.generate(load_spec("panda"), cfg, *cams, out, progress=False)
    ref = ds.load_manifest(out)
    part = tmp_path / ".panda.partial"
    out.rename(part)
    (part / "manifest.json").unlink()
    rec = ref["images"]["train"][0]
    (part / "records" / "train").mkdir(parents=True)
    (part / "records" / "train" / "000000.json").write_text(json.dumps(rec))
    (part / "identity.json").write_text(json.dumps({"hash": ref["params_hash"]}))
    g = ds.generate(load_spec("panda"), cfg, *cams, out, progress=False)
    assert g.timing["pairs"] == 1  # only the missing image was rendered
    assert ds.load_manifest(out)["images"] == ref["images"]


def test_bad_configs():
    with pytest.raises(ds.DatasetError, match="unknown split 'tets'"):
        _cfg(splits={"tets": 3})
    with pytest.raises(ds.DatasetError, match="odd"):
        _cfg(label_supersample=2)
    with pytest.raises(ds.DatasetError, match="no manifest"):
        ds.load_manifest("/nonexistent")
    with pytest.raises(ds.DatasetError, match="cannot read image"):
        ds.read_rgb("/nonexistent.png")


def test_merge_windows_merges_only_when_cheaper():
    boxes = {0: (0, 0, 10, 10), 1: (12, 0, 10, 10), 2: (300, 300, 10, 10)}
    groups = ds.merge_windows(boxes, overhead_px=1000)
    assert sorted(sorted(ids) for _, ids in groups) == [[0, 1], [2]]
    assert len(ds.merge_windows(boxes, overhead_px=0)) == 3


def test_render_window_matches_the_full_render(cams):
    from kpwork.markers import texture

    cam = cams[0]
    from kpwork import geometry as geo

    with Scene() as scene:
        R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # facing the camera (-y)
        T = geo.make_transform(R, [-0.1, 0.0, 0.6])
        scene.add_textured_quad(texture(3, cell_px=8), (0.2, 0.2), T, grid=(8, 8))
        full = scene.render(cam, supersample=3).rgb
        win = (140, 80, 50, 40)
        part = scene.render_window(cam, win, supersample=3)
    x0, y0, w, h = win
    d = np.abs(part.astype(int) - full[y0 : y0 + h, x0 : x0 + w].astype(int))
    assert d.max() <= 2 and d.mean() < 0.05


def test_a_sealed_split_cannot_be_read_and_the_seal_lifts(tmp_path):
    import cv2

    from kpwork import datasets as ds

    for split in ("val", "test"):
        (tmp_path / split / "clean").mkdir(parents=True)
        cv2.imwrite(str(tmp_path / split / "clean" / "000000.png"), np.zeros((4, 4, 3), np.uint8))
    test_img, val_img = (tmp_path / s / "clean" / "000000.png" for s in ("test", "val"))
    with ds.sealed("test"):
        assert ds.read_rgb(val_img).shape == (4, 4, 3)
        with pytest.raises(ds.DatasetError, match="test split is sealed"):
            ds.read_rgb(test_img)
        with pytest.raises(ds.DatasetError, match="test split is sealed"):
            ds.read_gray(test_img, "mask")
    assert ds.read_rgb(test_img).shape == (4, 4, 3)
    ds.seal("test")
    try:
        with ds.sealed("test"):  # nested: the outer seal stays
            pass
        with pytest.raises(ds.DatasetError):
            ds.read_rgb(test_img)
    finally:
        ds.unseal("test")
    with pytest.raises(ds.DatasetError, match="unknown splits"):
        ds.seal("tset")


def test_recording_lists_every_image_read_and_unpaired_paths_refuses_an_empty_split(tmp_path):
    import cv2

    from kpwork import datasets as ds

    (tmp_path / "unpaired" / "images").mkdir(parents=True)
    with pytest.raises(ds.DatasetError, match="no unpaired split"):
        ds.unpaired_paths(tmp_path)
    for i in (1, 0):
        cv2.imwrite(
            str(tmp_path / "unpaired" / "images" / f"{i:06d}.png"), np.full((4, 5), i, np.uint8)
        )
    paths = ds.unpaired_paths(tmp_path)
    assert [p.name for p in paths] == ["000000.png", "000001.png"]
    with ds.recording() as seen:
        ds.read_gray(paths[1])
        with ds.recording() as inner:
            ds.read_rgb(paths[0])
    ds.read_gray(paths[0])  # outside: not recorded
    assert seen == [str(paths[1]), str(paths[0])] and inner == [str(paths[0])]


# ---------------------------------------------------------------------- unpaired, clutter
def _busy(**kw):
    base = dict(
        robot="panda",
        splits={"train": 2, "test": 2, "unpaired": 3},
        seed=5,
        clutter=True,
        blur_sigma_px=0.6,
        image_noise_std=2.0,
        mask_grow_px=3,
        unpaired_min_dist_rad=0.3,
    )
    base.update(kw)
    return ds.GenConfig(**base)


@pytest.fixture(scope="module")
def busy(tmp_path_factory, cams):
    out = tmp_path_factory.mktemp("busy") / "panda"
    return ds.generate(load_spec("panda"), _busy(), *cams, out, workers=1, progress=False)


def test_the_unpaired_split_holds_images_and_nothing_else(busy):
    man = ds.load_manifest(busy.path)
    recs = man["images"]["unpaired"]
    assert [set(r) for r in recs] == [{"id", "split", "files"}] * 3
    assert [list(r["files"]) for r in recs] == [[f"unpaired/images/{i:06d}.png"] for i in range(3)]
    files = sorted(p.relative_to(busy.path).as_posix() for p in (busy.path / "unpaired").rglob("*"))
    assert files == ["unpaired/images"] + [f"unpaired/images/{i:06d}.png" for i in range(3)]
    assert [p.name for p in ds.unpaired_paths(busy.path)] == [f"{i:06d}.png" for i in range(3)]
    assert "unpaired" not in json.dumps(
        {k: v for k, v in man.items() if k not in ("images", "identity")}
    ).replace("unpaired_min_config_dist_rad", "")
    img = ds.read_rgb(ds.unpaired_paths(busy.path)[0])
    assert img.shape == (240, 320, 3) and img.std() > 10


def test_no_unpaired_configuration_lies_near_a_labelled_one(busy, cams):
    cfg = _busy()
    qs = ds.sample_configurations(load_spec("panda"), cams[0], cfg)
    lab = np.concatenate([qs[s] for s in ("train", "test")])
    d = ds.config_distance(qs["unpaired"], lab)
    assert d.min() > cfg.unpaired_min_dist_rad
    man = ds.load_manifest(busy.path)
    assert man["unpaired_min_config_dist_rad"] == pytest.approx(d.min())
    # the distance is the largest joint difference to the nearest
    A, B = np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([[0.1, -0.3], [1.0, 1.05]])
    np.testing.assert_allclose(ds.config_distance(A, B), [0.3, 0.05])
    # the rejection is what keeps them apart: a threshold no draw can pass fails loudly
    with pytest.raises(ds.DatasetError, match="only 0 of 1"):
        ds.sample_configurations(
            load_spec("panda"),
            cams[0],
            _busy(splits={"train": 1, "unpaired": 1}, unpaired_min_dist_rad=3.0),
        )


def test_cluttered_pairs_are_exact_outside_the_masks_and_test_plain_is_plain(busy):
    man = ds.load_manifest(busy.path)
    assert len(man["images"]["test_plain"]) == len(man["images"]["test"]) == 2
    for s in ("train", "test", "test_plain"):
        for rec in man["images"][s]:
            n = f"{rec['id']:06d}.png"
            a = ds.read_rgb(busy.path / s / "markers" / n).astype(int)
            b = ds.read_rgb(busy.path / s / "clean" / n).astype(int)
            mask = ds.read_mask(busy.path / s / "mask" / n) > 0
            seg = ds.read_gray(busy.path / s / "seg_markers" / n)
            if all(rec["markers"][int(v) - 2]["detected"] for v in np.unique(seg) if v >= 2):
                assert np.abs(a - b)[~mask].max(initial=0) == 0
    bg = np.array([96, 104, 112])
    for t, p in zip(man["images"]["test"], man["images"]["test_plain"], strict=True):
        assert t["q"] == p["q"] and t["light"] == p["light"]
        n = f"{p['id']:06d}.png"
        plain = ds.read_rgb(busy.path / "test_plain" / "clean" / n).astype(int)
        seg = ds.read_gray(busy.path / "test_plain" / "seg" / n)
        far = seg == 0
        import cv2

        far &= cv2.erode(far.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        assert (np.abs(plain[far] - bg).max(-1) == 0).mean() > 0.99  # no clutter, no noise
        busy_img = ds.read_rgb(busy.path / "test" / "clean" / n).astype(int)
        assert (np.abs(busy_img[far] - bg).max(-1) == 0).mean() < 0.2  # clutter there
        # the same robot in both: the same labels (no noise or defocus on the plain one moves
        # the detected corners only a little)
        for mt, mp in zip(t["markers"], p["markers"], strict=True):
            assert mt["uv_true"] == mp["uv_true"] and mt["visible_frac"] == mp["visible_frac"]


def test_busy_datasets_repeat_and_check_and_refuse_other_params(busy, tmp_path, cams):
    import shutil

    again = ds.generate(
        load_spec("panda"), _busy(), *cams, tmp_path / "panda", workers=2, progress=False, chunk=2
    )
    assert (again.path / "manifest.json").read_bytes() == (busy.path / "manifest.json").read_bytes()
    with pytest.raises(ds.DatasetError, match="unpaired_min_dist_rad"):
        ds.generate(
            load_spec("panda"),
            _busy(unpaired_min_dist_rad=0.2),
            *cams,
            again.path,
            progress=False,
        )
    with pytest.raises(ds.DatasetError, match="clutter"):
        ds.generate(load_spec("panda"), _busy(clutter=False), *cams, again.path, progress=False)
    f = again.path / "unpaired" / "images" / "000001.png"
    shutil.copy(again.path / "unpaired" / "images" / "000000.png", f)
    with pytest.raises(ds.DatasetError, match="unpaired/images/000001.png"):
        ds.check_intact(again.path)
    assert ds.verify(again.path) == ["unpaired/images/000001.png"]


def test_features_off_leave_the_identity_as_before(cams):
    ident = ds.dataset_identity(load_spec("panda"), _cfg(), *cams)["config"]
    for k in ("clutter", "blur_sigma_px", "mask_grow_px", "unpaired_min_dist_rad"):
        assert k not in ident
    on = ds.dataset_identity(load_spec("panda"), _busy(), *cams)["config"]
    assert on["clutter"] is True and on["unpaired_min_dist_rad"] == 0.3
    with pytest.raises(ds.DatasetError, match="test_plain"):
        _cfg(splits={"test_plain": 1})
