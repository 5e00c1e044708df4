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
