"""kpwork.stages.inpainting: notebook 03's training data, inpainted datasets, scores, metrics."""

import shutil
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from kpwork import datasets as ds
from kpwork import exemplar as ex
from kpwork import inpaint as ip
from kpwork import params
from kpwork.robots import load_spec
from kpwork.stages import inpainting as st

STEM = "03_inpainting"


def _params(**changes) -> params.Params:
    values = dict(params.load(STEM, profile="smoke")._values)
    values.update(changes)
    return params.Params(STEM, values, "test")


@pytest.fixture(scope="module")
def small(tmp_path_factory, cams):
    out = tmp_path_factory.mktemp("ds") / "panda"
    cfg = ds.GenConfig(robot="panda", splits={"train": 3, "eval": 2, "trajectory": 3}, seed=3)
    return ds.generate(load_spec("panda"), cfg, *cams, out, workers=1, progress=False)


@pytest.fixture(scope="module")
def val_small(tmp_path_factory, cams):
    out = tmp_path_factory.mktemp("dsv") / "panda"
    cfg = ds.GenConfig(robot="panda", splits={"train": 2, "val": 1, "test": 2}, seed=6)
    return ds.generate(load_spec("panda"), cfg, *cams, out, workers=1, progress=False).path


LABELLED = ("train", "val", "test", "eval", "trajectory", "test_plain")


@pytest.fixture(scope="module")
def fair_ds(tmp_path_factory, cams):
    """A small paired dataset with an ``unpaired`` split: marker-free renders at other
    configurations, as ``<dataset>/unpaired/images/*.png`` (made from another dataset's clean
    renders where the generator writes no such split)."""
    root = tmp_path_factory.mktemp("fair")
    cfg = ds.GenConfig(robot="panda", splits={"train": 3, "val": 2, "test": 1}, seed=8)
    src = ds.generate(load_spec("panda"), cfg, *cams, root / "panda", workers=1, progress=False)
    other = ds.GenConfig(robot="panda", splits={"eval": 6}, seed=9)
    o = ds.generate(load_spec("panda"), other, *cams, root / "other", workers=1, progress=False)
    images = src.path / "unpaired" / "images"
    images.mkdir(parents=True)
    for f in sorted((o.path / "eval" / "clean").glob("*.png")):
        shutil.copy2(f, images / f.name)
    return src.path


def _labelled_clean(paths) -> list[str]:
    """The paths among ``paths`` that are clean renders of a labelled split."""
    return [
        p
        for p in paths
        if Path(p).parent.name == "clean" and Path(p).parent.parent.name in LABELLED
    ]


def test_the_net_and_its_training_come_from_the_params():
    P = _params()
    cfg, tcfg = st.net_config(P), st.train_config(P)
    assert (cfg.width, cfg.blocks, cfg.crop_px, cfg.scale, cfg.exemplar) == (
        P.net_width,
        P.net_blocks,
        P.crop_px,
        P.net_scale,
        P.exemplar,
    )
    assert (tcfg.steps, tcfg.batch, tcfg.seed, tcfg.threads) == (
        P.train_steps,
        P.batch,
        P.seed,
        P.train_threads,
    )
    assert tcfg.val_every == max(1, P.train_steps // 12)
    assert st.train_config(_params(train_steps=1200)).val_every == 100
    assert st.patch_size(P) == P.crop_px + 16


@pytest.mark.parametrize("exemplar", [False, True])
def test_training_data_draws_as_the_patches_and_masks_in_order(val_small, exemplar):
    P = _params(exemplar=exemplar, max_train_images=2)
    size = st.patch_size(P)
    data = st.training_data(P, {"panda": val_small}, np.random.default_rng(5), progress=False)
    rng = np.random.default_rng(5)
    bank = st.exemplar_bank(val_small) if exemplar else None
    ref = st.training_patches(
        val_small,
        "train",
        size,
        rng,
        P.random_patches_per_image,
        2,
        with_masks=True,
        map_scale=P.net_scale,
        bank=bank,
    )
    ref_val = st.training_patches(val_small, "val", size, rng, 0, 64)
    np.testing.assert_array_equal(data.patches, ref[0])
    np.testing.assert_array_equal(data.masks, ref[1])
    np.testing.assert_array_equal(data.val_patches, ref_val)
    if exemplar:
        np.testing.assert_array_equal(data.maps, ref[2])
        assert data.exemplar_s > 0 and data.n_markers == {"panda": len(bank)}
    else:
        assert data.maps is None and data.exemplar_s == 0.0 and data.n_markers == {}
    # the examples draw their masks first, then which patches they cover
    again = np.random.default_rng(7)
    ex = st.mask_examples(data, size, again, n=2)
    again = np.random.default_rng(7)
    m = [ip.random_mask(again, size) for _ in range(2)]
    pick = again.integers(0, len(data.patches), 2)
    for k in range(2):
        assert (ex[k][m[k]] == 255).all()
        np.testing.assert_array_equal(ex[k][~m[k]], data.patches[pick[k]][~m[k]])


def test_the_training_figure_shows_validation_only_where_a_history_has_it():
    hist = [{"step": s, "l1_mask": 10.0 - s} for s in range(5)]
    hist[4]["val_l1_mask"] = 3.0
    fig, val = st.training_figure(hist)
    assert list(val.step) == [4] and list(val.val_l1_mask) == [3.0]
    assert len(fig.axes) == 1
    fig, val = st.training_figure([])  # a reused checkpoint saved without its history
    assert len(val) == 0


def test_stage_metrics_pool_the_scores_and_add_speed_offsets_and_training():
    scores = pd.DataFrame(
        [
            {
                "robot": r,
                "method": m,
                "psnr_mask_db": p,
                "ssim_mask": 0.9,
                "l1_mask": 1.0,
                "psnr_ring_db": 40.0,
                "ssim_ring": 0.99,
                "l1_ring": 0.5,
                "psnr_mask_small_db": p + 1,
            }
            for r, ps in (
                ("panda", {"telea": 20.0, "learned": 30.0}),
                ("excavator", {"telea": 22.0, "learned": 36.0}),
            )
            for m, p in ps.items()
        ]
    )

    class Model:
        timing = {"train_s": 12.5}
        meta = {"steps_planned": 8, "steps_done": 8}

    m = st.stage_metrics(
        scores,
        {"telea": 100.0, "learned": 20.0},
        {"panda": {"learned": (0.1, -0.2)}},
        Model,
        3.0,
        40,
        2,
    )
    assert m["psnr_mask_db_learned"] == pytest.approx(33.0)
    assert m["psnr_mask_db_learned_excavator"] == 36.0
    assert m["psnr_gain_learned_over_telea_db"] == pytest.approx(12.0)
    assert m["inpaint_images_per_s_telea"] == 100.0
    assert (m["fill_offset_x_px_learned_panda"], m["fill_offset_y_px_learned_panda"]) == (0.1, -0.2)
    assert (m["train_s"], m["steps_done"], m["exemplar_s"]) == (12.5, 8, 3.0)
    assert m["n_train_patches"] == 40
    assert m["n_scored_images"] == 2
    tab = st.offsets_table({"panda": {"learned": (0.1, -0.2)}, "excavator": {"learned": (0, 1)}})
    assert list(tab.robot) == ["panda", "excavator"] and list(tab.dy_px) == [-0.2, 1]


def test_telea_fills_score_and_the_comparison_shows_every_method(small, tmp_path):
    src = small.path
    out = {"telea": tmp_path / "telea"}
    st.inpaint_dataset(src, out["telea"], "telea", workers=1, progress=False, splits=["eval"])
    scores = st.score_split(src, out, "eval", 4)
    assert len(scores) >= 1 and (scores.method == "telea").all()
    assert (scores.psnr_mask_db > 10).all() and (scores.ssim_ring > 0.5).all()
    imgs, titles = st.comparison_panels(src, out, "eval", 1)
    assert len(imgs) == len(titles) > 1


def test_inpainted_copy_is_reused_only_for_the_same_model_and_tiling(small, tmp_path, monkeypatch):
    src = small.path
    model = ip.LearnedInpainter(
        ip.InpaintNet(ip.NetConfig(width=4, blocks=1, crop_px=32, scale=1.0)),
        ip.NetConfig(width=4, blocks=1, crop_px=32, scale=1.0),
        "cpu",
    )
    model.save(tmp_path / "m.pt")
    out = tmp_path / "learned"
    first = st.inpaint_dataset(
        src, out, "learned", tmp_path / "m.pt", workers=1, progress=False, splits=["eval"]
    )
    assert (
        st.inpaint_dataset(
            src, out, "learned", tmp_path / "m.pt", workers=1, progress=False, splits=["eval"]
        )
        == first
    )  # reused
    monkeypatch.setattr(ip, "WINDOWS_VERSION", ip.WINDOWS_VERSION + 1)
    with pytest.raises(ds.DatasetError, match="windows_version"):
        st.inpaint_dataset(
            src, out, "learned", tmp_path / "m.pt", workers=1, progress=False, splits=["eval"]
        )
    again = st.inpaint_dataset(
        src,
        out,
        "learned",
        tmp_path / "m.pt",
        workers=1,
        overwrite=True,
        progress=False,
        splits=["eval"],
    )
    assert again["identity"]["windows_version"] == ip.WINDOWS_VERSION


def test_a_marker_reading_inpainter_gets_each_records_map(small, tmp_path):
    src = small.path
    ids = (0, 1, 2, 3)
    # the training patches' maps sit on their masks' grown cells, and only there
    p, pm, maps = st.training_patches(
        src, "train", 48, np.random.default_rng(0), 1, with_masks=True, map_ids=ids, map_scale=0.25
    )
    assert maps.shape == (len(p), 12, 12, 6) and maps.dtype == np.float16
    grown = np.stack([ip.downscale_masked(a, b, 0.25)[1] for a, b in zip(p, pm, strict=True)])
    assert grown.any()
    onehot = maps[..., 2:].astype(np.float32).sum(-1)
    np.testing.assert_allclose(onehot[grown], 1, atol=1e-3)
    cfg = ip.NetConfig(width=4, blocks=1, crop_px=32, scale=0.25, marker_ids=ids)
    ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu").save(tmp_path / "m.pt")
    man = st.inpaint_dataset(
        src,
        tmp_path / "learned",
        "learned",
        tmp_path / "m.pt",
        workers=1,
        progress=False,
        splits=["eval"],
    )
    assert any(k.startswith("eval/images/") for k in man["files"])
    assert st.speed(src, "eval", "learned", ip.LearnedInpainter.load(tmp_path / "m.pt"), n=2) > 0


def test_an_exemplar_reading_inpainter_gets_each_records_leave_one_out_fill(small, tmp_path):
    src = small.path
    bank = st.exemplar_bank(src)
    man = ds.load_manifest(src)
    assert len(bank) == sum(len(st.record_markers(r)) for r in man["images"]["train"])
    cfg = ip.NetConfig(width=4, blocks=1, crop_px=32, scale=0.25, exemplar=True)
    # a training image is filled from the other configurations, never its own clean render
    r = man["images"]["train"][0]
    n = f"{r['id']:06d}.png"
    marked = ds.read_rgb(src / "train" / "markers" / n)
    clean = ds.read_rgb(src / "train" / "clean" / n)
    mask = ds.read_mask(src / "train" / "mask" / n) > 0
    full = st.record_map(cfg, r, "train", marked, mask, bank)
    fill = np.rint((full[..., :3] + 0.5) * 255)
    assert np.abs(fill[mask] - clean[mask]).mean() > 0.5
    own = bank.fill(marked, mask, st.record_markers(r))  # its own render is in the bank
    assert (
        np.abs(own[mask].astype(float) - clean[mask]).mean()
        < np.abs(fill[mask] - clean[mask]).mean()
    )
    with pytest.raises(ds.DatasetError, match="exemplar bank"):
        st.record_map(cfg, r, "train", marked, mask)
    p, pm, maps = st.training_patches(
        src, "train", 48, np.random.default_rng(0), 1, with_masks=True, map_scale=0.25, bank=bank
    )
    assert maps.shape == (len(p), 12, 12, 4) and maps.dtype == np.float16
    # 1 where an exemplar filled, 0 where the tiny training split holds no other
    # configuration with that marker
    pres = maps[..., 3].astype(np.float32)
    assert (pres >= 0).all() and (pres <= 1).all() and (pres == 1).any()
    ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu").save(tmp_path / "m.pt")
    out = st.inpaint_dataset(
        src,
        tmp_path / "learned",
        "learned",
        tmp_path / "m.pt",
        workers=1,
        progress=False,
        splits=["eval"],
    )
    assert any(k.startswith("eval/images/") for k in out["files"])
    assert st.speed(src, "eval", "learned", ip.LearnedInpainter.load(tmp_path / "m.pt"), n=2) > 0


def test_fair_training_data_holds_unpaired_patches_with_real_mask_shapes(fair_ds):
    P = _params(max_train_images=10, placed_masks_per_image=2)
    data = st.fair_training_data(P, {"panda": fair_ds}, np.random.default_rng(1), False)
    n_train = len(ds.unpaired_paths(fair_ds)) - 1  # a fifth held out, at least one
    assert data.n_unpaired == {"panda": n_train}
    capped = st.fair_training_data(
        _params(max_train_images=2), {"panda": fair_ds}, np.random.default_rng(1), False
    )
    assert capped.n_unpaired == {"panda": 2}
    assert data.patches.shape == (2 * n_train, st.patch_size(P), st.patch_size(P), 3)
    assert data.masks.reshape(len(data.masks), -1).any(1).all() and data.maps is None
    blobs, centres = st.real_mask_shapes(fair_ds, "train")
    man = ds.load_manifest(fair_ds)
    n_det = sum(m["detected"] for r in man["images"]["train"] for m in r["markers"])
    assert len(centres) == n_det and 1 <= len(blobs) <= n_det
    # every placed mask is one real region, rotated and scaled: its area within the jitter
    areas = np.array([b.sum() for b in blobs])
    placed = data.masks.reshape(len(data.masks), -1).sum(1)
    assert placed.max() <= areas.max() * 1.25**2 * 1.2 + 10
    # each patch is a crop of an unpaired image
    imgs = [ds.read_rgb(f) for f in ds.unpaired_paths(fair_ds)]
    assert any(cv2.matchTemplate(i, data.patches[0], cv2.TM_SQDIFF).min() == 0 for i in imgs)
    with pytest.raises(ds.DatasetError, match="unpaired"):
        st.fair_training_data(P, {"panda": val_small_missing(fair_ds)}, np.random.default_rng(1))


def val_small_missing(path: Path) -> Path:
    """A copy of dataset ``path`` without its unpaired split."""
    dst = path.parent.parent / (path.parent.name + "_nounpaired") / "panda"
    if not dst.exists():
        shutil.copytree(path, dst, ignore=shutil.ignore_patterns("unpaired"))
    return dst


@pytest.mark.parametrize("method", ["learned", "paired_exemplar"])
def test_what_each_net_pipeline_reads(fair_ds, tmp_path, method):
    """The audit: assembling the fair ``learned`` inpainter's training data, training it and
    filling a dataset read no clean render of any labelled split (the unpaired split's
    images, the labelled marker images and masks only); the paired upper bound does read
    them, so the audit can see a paired path."""
    P = _params(max_train_images=3, placed_masks_per_image=2, train_steps=2, batch=2, exemplar=True)
    src = {"panda": fair_ds}
    rng = np.random.default_rng(0)
    ckpt = tmp_path / "m.pt"
    with ds.recording() as seen:
        if method == "learned":
            data, cfg = st.fair_training_data(P, src, rng, False), st.net_config(P, paired=False)
        else:
            data, cfg = st.training_data(P, src, rng, False), st.net_config(P)
        ip.train(
            data.patches,
            data.val_patches,
            cfg,
            st.train_config(P),
            progress=False,
            checkpoint=ckpt,
            patch_masks=data.masks,
            patch_maps=data.maps,
        )
        st.inpaint_dataset(fair_ds, tmp_path / method, method, ckpt, workers=1, progress=False)
    clean = _labelled_clean(seen)
    splits = {Path(p).parent.parent.name for p in seen}
    if method == "learned":
        assert not clean, f"the fair inpainter read clean renders: {clean[:3]}"
        assert any("/unpaired/images/" in p for p in seen)
        assert {"train", "val", "test"} <= splits  # every labelled split was filled
        assert not cfg.exemplar
    else:
        assert {Path(p).parent.parent.name for p in clean} >= {"train", "val"}
    man = ds.load_manifest(tmp_path / method, verify=False)
    assert not any(k.startswith("unpaired/") for k in man["files"])  # nothing to fill there
    assert man["identity"]["exemplar_bank"] == (None if method == "learned" else ex.SETTINGS)


def test_validation_scores_read_the_validation_split_only(fair_ds):
    """The placement study's scores: an untrained net's fill of the validation split
    against its clean renders (evaluation), nothing of another split."""
    cfg = ip.NetConfig(width=4, blocks=1, crop_px=32, scale=1.0)
    net = ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu")
    with ds.recording() as seen:
        sc = st.validation_scores(fair_ds, net, "val", 2)
    assert {Path(p).parent.parent.name for p in seen} == {"val"}
    assert np.isfinite(sc["psnr_mask_db"]) and 0 < sc["psnr_mask_db"] < 40


def test_labels_mark_the_upper_bound_in_tables():
    assert "upper bound" in st.label("paired_exemplar") and st.label("learned") == "learned"
    assert st.fill_splits({"images": {"train": [1], "unpaired": [1], "eval": []}}) == ["train"]


def test_the_placement_study_scores_each_mode_and_the_upper_bound_on_validation(fair_ds):
    P = _params(max_train_images=3, placed_masks_per_image=1, batch=2, exemplar=True)
    with ds.recording() as seen:
        res = st.placement_study(P, {"panda": fair_ds}, ["centres", "uniform"], 2, 2, "train")
    assert list(res.placement) == ["centres", "uniform", "paired_exemplar"]
    assert (res.robot == "panda").all() and np.isfinite(res.psnr_mask_db).all()
    assert not any(Path(p).parent.parent.name == "test" for p in seen)
