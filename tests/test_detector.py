from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch

from conftest import small_hole_config
from kpwork import detector as dt
from kpwork.stages import train_keypoints as tk


def test_coarse_cell_and_pixel_coordinates_round_trip(rng):
    cfg = dt.DetectorConfig()
    uv = rng.uniform(0, 600, (10, 2))
    np.testing.assert_allclose(dt.coarse_cell_to_px(cfg, dt.px_to_coarse_cell(cfg, uv)), uv)
    # the centre of coarse cell 0 is the centre of the first 8x8 block of original pixels
    np.testing.assert_allclose(dt.coarse_cell_to_px(cfg, np.zeros(2)), [3.5, 3.5])


def test_soft_argmax_and_local_peak_find_a_subpixel_gaussian():
    H, W = 30, 40
    yy, xx = np.mgrid[0:H, 0:W]
    c = np.array([17.3, 11.6])
    g = np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / (2 * 1.5**2))
    logits = np.log(g + 1e-12)  # softmax(log g) = g / sum(g)
    xy = dt.soft_argmax(torch.tensor(logits)[None, None]).numpy()[0, 0]
    np.testing.assert_allclose(xy, c, atol=1e-3)
    # the windowed version: a far-away background plateau must not pull the estimate
    bg = np.where(np.hypot(xx - 35, yy - 25) < 4, np.log(0.2), logits)
    xy = dt.local_soft_argmax(torch.tensor(bg)[None], r=4).numpy()[0]
    np.testing.assert_allclose(xy, c, atol=2e-2)
    peak, score = dt.local_peak(np.stack([10 * g - 5]), r=3)
    np.testing.assert_allclose(peak[0], c, atol=0.15)
    assert 0 < score[0] < 1


def test_peak_centroid_is_local_peaks_estimate_and_differentiable(rng):
    logits = rng.normal(0, 1, (2, 3, 12, 16))
    cells = np.array([[[5, 4], [9, 7], [1, 6]], [[14, 9], [7, 2], [8, 5]]], float)
    for b in range(2):  # a peak at each cell, so that local_peak's argmax is that cell
        for k in range(3):
            x, y = cells[b, k].astype(int)
            logits[b, k, y, x] = 6.0
    cen, inside = dt.peak_centroid(torch.tensor(logits), torch.tensor(cells + 0.3))
    np.testing.assert_array_equal(inside.numpy(), [[True, True, False], [False, True, True]])
    for b in range(2):
        want, _ = dt.local_peak(logits[b], r=2)
        got = cen[b].numpy()
        np.testing.assert_allclose(got[inside[b].numpy()], want[inside[b].numpy()], atol=1e-9)
    # gradient against finite differences (double precision)
    lg = torch.tensor(logits[:1, :2], requires_grad=True)
    c = torch.tensor(cells[:1, :2])
    assert torch.autograd.gradcheck(lambda z: dt.peak_centroid(z, c)[0], (lg,))


def test_the_coarse_coordinate_loss_trains_and_is_recorded(rng):
    imgs, uv, vis, cfg = _tiny_hole_training_set(rng, 4)
    tcfg = dt.TrainConfig(
        coarse_steps=3,
        refine_steps=1,
        batch_coarse=2,
        batch_refine=2,
        val_every=1,
        coarse_coord_weight=0.5,
    )
    det, hist = dt.train(
        imgs, uv, vis, imgs[:1], uv[:1], vis[:1], cfg, tcfg, progress=False, device="cpu"
    )
    assert det.meta["train"]["coarse_coord_weight"] == 0.5
    assert all(np.isfinite(h["loss"]) for h in hist if h["stage"] == "coarse")


def test_the_same_training_gives_the_same_checkpoint_bytes_and_a_limit_saves_nothing(tmp_path):
    import hashlib

    from kpwork import torchkit as knn

    imgs, uv, vis, cfg = _tiny_hole_training_set(np.random.default_rng(5), 4)
    tcfg = dt.TrainConfig(
        coarse_steps=3, refine_steps=2, batch_coarse=2, batch_refine=2, val_every=2, threads=2
    )
    sums = []
    for name in ("a.pt", "b.pt"):
        det, _ = dt.train(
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
            checkpoint=tmp_path / name,
        )
        sums.append(hashlib.sha256((tmp_path / name).read_bytes()).hexdigest())
        assert det.meta["steps_done"] == det.meta["steps_planned"] == 5
        assert knn.load_timing(tmp_path / name)["train_s"] > 0  # beside it, not inside
    assert sums[0] == sums[1]
    with pytest.raises(knn.TrainingTimeLimit, match=r"coarse stage.*1 of 5 steps"):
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
            checkpoint=tmp_path / "c.pt",
            time_limit_s=1e-9,
        )
    assert not (tmp_path / "c.pt").exists()


def test_augmentation_moves_keypoints_with_the_image(rng):
    img = np.zeros((120, 160, 3), np.uint8)
    uv = np.array([[50.0, 40.0], [110.0, 90.0]])
    for u, v in uv:
        cv2.circle(img, (int(u), int(v)), 3, (255, 255, 255), -1)
    out, uv2 = dt.augment(img, uv, rng, max_rot_deg=8, max_scale=0.1, max_shift_px=6, noise_std=0.0)
    g = out.astype(float).sum(-1)
    for u, v in uv2:
        y0, x0 = int(round(v)) - 6, int(round(u)) - 6
        w = g[y0 : y0 + 13, x0 : x0 + 13]
        yy, xx = np.mgrid[y0 : y0 + 13, x0 : x0 + 13]
        np.testing.assert_allclose(
            [(w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()], [u, v], atol=0.5
        )


def test_predict_shapes_checkpoint_round_trip_and_bad_images(tmp_path, rng):
    cfg = dt.DetectorConfig(
        n_keypoints=3, image_hw=(96, 128), coarse_width=8, refine_width=8, crop_px=32
    )
    det = dt.Detector.new(cfg)
    img = rng.integers(0, 255, (96, 128, 3)).astype(np.uint8)
    p = det.predict(img)
    assert p.shape == (3, 3) and (p[:, 2] >= 0).all() and (p[:, 2] <= 1).all()
    assert (p[:, 0] >= 0).all() and (p[:, 0] <= 127).all()
    det.save(tmp_path / "d.pt")
    np.testing.assert_allclose(dt.Detector.load(tmp_path / "d.pt").predict(img), p)
    assert det.predict_batch([img, img]).shape == (2, 3, 3)
    with pytest.raises(dt.DetectorError, match="trained on 128x96"):
        det.predict(np.zeros((480, 640, 3), np.uint8))
    with pytest.raises(dt.DetectorError, match="uint8"):
        det.predict(img.astype(float))
    with pytest.raises(dt.DetectorError, match="no detector checkpoint"):
        dt.Detector.load(tmp_path / "none.pt")


def test_a_checkpoint_saved_before_down_kernel_existed_loads_with_kernel_three(tmp_path, rng):
    cfg = dt.DetectorConfig(
        n_keypoints=2, image_hw=(96, 128), coarse_width=8, refine_width=8, crop_px=32, down_kernel=3
    )
    det = dt.Detector.new(cfg)
    img = rng.integers(0, 255, (96, 128, 3)).astype(np.uint8)
    det.save(tmp_path / "old.pt")
    ck = torch.load(tmp_path / "old.pt", weights_only=False)
    del ck["config"]["down_kernel"]
    torch.save(ck, tmp_path / "old.pt")
    old = dt.Detector.load(tmp_path / "old.pt")
    assert old.cfg.down_kernel == 3 and dt.DetectorConfig().down_kernel == 4
    assert old.coarse.s1[0][0].kernel_size == (3, 3)
    np.testing.assert_allclose(old.predict(img), det.predict(img))


def test_heatmap_targets_have_one_positive_per_visible_keypoint():
    t = dt._gaussians(
        (20, 30),
        np.array([[4.4, 7.6], [10.5, 3.5], [1.0, 1.0]]),
        np.array([True, True, False]),
        1.5,
    )
    assert [(t[k] == 1.0).sum() for k in range(3)] == [1, 1, 0]
    assert t[0, 8, 4] == 1.0 and t[2].max() == 0.0
    logits = torch.full((1, 3, 20, 30), -5.0)
    assert float(dt.focal_loss(logits, torch.from_numpy(t)[None])) > 1.0  # positives count


def test_distractor_blobs_stay_away_from_the_keypoints(rng):
    yy, xx = np.mgrid[0:200, 0:240]
    img = (((xx // 8) + (yy // 8)) % 2 * 200).astype(np.uint8)[..., None].repeat(3, 2)
    uv = np.array([[120.0, 100.0], [60.0, 50.0]])
    out = dt.add_distractors(img, uv, np.array([True, True]), rng, 3, 10.0, 40.0)
    changed = np.abs(out.astype(int) - img.astype(int)).sum(-1) > 0
    assert changed.any()
    d = np.min(np.hypot(xx[..., None] - uv[:, 0], yy[..., None] - uv[:, 1]), axis=-1)
    assert not changed[d < 20].any()  # 40 px minus the largest blob half-diagonal
    assert dt.add_distractors(img, uv, np.array([True, True]), rng, 0, 10.0, 40.0) is img


def test_hole_crop_hides_a_footprint_wherever_the_point_lies_within_rho(rng):
    """The property hole mode rests on: two images that differ only inside a marker's
    footprint give the refinement identical inputs, for any estimate within rho."""
    cfg = dt.DetectorConfig(
        n_keypoints=1,
        image_hw=(160, 200),
        hole=True,
        hole_radius_px=(14.0,),
        crop_px=96,
        refine_scale=0.5,
        refine_head="regress",
    )
    det = dt.Detector.new(cfg)
    clean = rng.integers(0, 255, (160, 200, 3)).astype(np.uint8)
    marked = clean.copy()
    uv = np.array([101.3, 77.8])
    yy, xx = np.mgrid[0:160, 0:200]
    marked[np.hypot(xx - uv[0], yy - uv[1]) <= 14.0] = 0  # the footprint, radius 14
    rho = 6.0
    for _ in range(20):
        est = uv + rng.uniform(-rho, rho, 2) / np.sqrt(2)
        a, oa = dt.hole_crop(clean, est, est[None], det.hole_radii(rho)[:1], 96, 0.5)
        b, ob = dt.hole_crop(marked, est, est[None], det.hole_radii(rho)[:1], 96, 0.5)
        assert a.shape == (4, 48, 48) and (oa == ob).all()
        np.testing.assert_array_equal(a, b)
        assert 0 < a[3].mean() < 0.5 and (a[:3][:, a[3] > 0] == 0).all()
    # a hole smaller than the footprint lets the marker through
    a, _ = dt.hole_crop(clean, uv, uv[None], np.array([8.0]), 96, 0.5)
    b, _ = dt.hole_crop(marked, uv, uv[None], np.array([8.0]), 96, 0.5)
    assert not np.array_equal(a, b)


def test_hole_crop_cell_coordinates():
    img = np.zeros((100, 120, 3), np.uint8)
    img[40:42, 60:62] = 255  # a 2x2 block centred on pixel (60.5, 40.5)
    x, o = dt.hole_crop(img, np.array([59.0, 45.0]), np.zeros((0, 2)), np.zeros(0), 32, 0.5)
    i, j = np.unravel_index(np.argmax(x[0]), x[0].shape)
    # cell (j, i) has its centre at o + (cell + 0.5) / scale - 0.5
    np.testing.assert_allclose(o + (np.array([j, i]) + 0.5) / 0.5 - 0.5, [60.5, 40.5])
    assert x[3].sum() == 0


def _wide_hole_config() -> dt.DetectorConfig:
    """A small hole-mode detector with both context stages (wide, then refine)."""
    return small_hole_config(wide_crop_px=128, wide_scale=0.25, wide_rho_px=(16.0, 8.0))


def test_hole_mode_detectors_predict_and_round_trip(tmp_path, rng):
    img = rng.integers(0, 255, (96, 128, 3)).astype(np.uint8)
    for head in ("regress", "heatmap"):
        cfg = small_hole_config(hole_rho_px=(8.0, 2.0), refine_head=head)
        det = dt.Detector.new(cfg)
        p = det.predict(img)
        assert p.shape == (2, 3) and np.isfinite(p).all()
        det.save(tmp_path / f"{head}.pt")
        np.testing.assert_allclose(dt.Detector.load(tmp_path / f"{head}.pt").predict(img), p)
    cfg = _wide_hole_config()
    det = dt.Detector.new(cfg)
    assert [s[0] for s in det.hole_stages()] == ["wide", "refine"]
    p = det.predict(img)
    det.save(tmp_path / "wide.pt")
    np.testing.assert_allclose(dt.Detector.load(tmp_path / "wide.pt").predict(img), p)
    with pytest.raises(dt.DetectorError, match="wide stage"):
        dt.Detector.new(dt.DetectorConfig(wide_crop_px=128, wide_rho_px=(8.0,)))
    with pytest.raises(dt.DetectorError, match="hole_radius_px"):
        dt.Detector.new(dt.DetectorConfig(n_keypoints=2, hole=True, hole_radius_px=(6.0,)))
    with pytest.raises(dt.DetectorError, match="refine_head"):
        dt.Detector.new(dt.DetectorConfig(refine_head="regress"))


def test_pass_schedules_share_the_trained_nets(tmp_path, rng):
    img = rng.integers(0, 255, (96, 128, 3)).astype(np.uint8)
    cfg = _wide_hole_config()
    det = dt.Detector.new(cfg)
    torch.manual_seed(0)
    for net in (det.wide, det.refine):  # regression heads start at "no offset": make them move
        torch.nn.init.normal_(net.fc[-1].weight, 0, 0.5)
    full = det.predict(img)
    np.testing.assert_allclose(det.with_passes().predict(img), full)
    coarse_only = det.with_passes((), ()).predict(img)
    wide_only = det.with_passes(None, ()).predict(img)
    assert np.abs(coarse_only[:, :2] - full[:, :2]).max() > 1e-3
    assert np.abs(wide_only[:, :2] - full[:, :2]).max() > 1e-3
    np.testing.assert_allclose(coarse_only[:, 2], full[:, 2])  # scores come from the coarse net
    # the refinement alone, run on the wide-only estimates, gives the full schedule's answer
    one = det.with_passes(None, ())
    xy = det._refine_holes(
        [img],
        one.predict_batch([img]),
        det.refine,
        cfg.crop_px,
        cfg.refine_scale,
        cfg.hole_rho_px,
        "regress",
    )
    np.testing.assert_allclose(xy[0], full)
    with pytest.raises(dt.DetectorError, match="plain"):
        dt.Detector.new(dt.DetectorConfig()).with_passes((), ())
    imgs = np.stack([img, img[::-1].copy(), img[:, ::-1].copy()])
    np.testing.assert_allclose(
        det.predict_all(imgs, batch=2), np.stack([det.predict(i) for i in imgs]), atol=1e-9
    )
    assert det.frame_ms(imgs, 4).shape == (4,)
    det.save(tmp_path / "d.pt")
    np.testing.assert_allclose(dt.load_with_passes(tmp_path / "d.pt").predict(img), full)
    np.testing.assert_allclose(
        dt.load_with_passes(tmp_path / "d.pt", "no_wide").predict(img),
        det.with_passes((), None).predict(img),
    )
    with pytest.raises(dt.DetectorError, match="passes 'fast'"):
        dt.load_with_passes(tmp_path / "d.pt", "fast")
    np.testing.assert_allclose(
        dt.load_with_passes(tmp_path / "d.pt", "coarse_only").predict(img), coarse_only
    )
    assert dt.apply_passes(det, "checkpoint") is det
    with pytest.raises(dt.DetectorError, match="passes 'fast'"):
        dt.apply_passes(det, "fast")
    with pytest.raises(dt.DetectorError, match="coarse_only.*hole-mode"):
        dt.apply_passes(dt.Detector.new(dt.DetectorConfig()), "coarse_only")
    sch = tk.pass_schedules(det)
    assert sch["configured"] == (None, None) and sch["coarse only"] == ((), ())
    assert "halving passes" not in sch  # (16, 8) and (4,) already halve
    assert tk._halving((32.0, 8.0)) == (32.0, 16.0, 8.0)
    assert tk._halving((24.0, 3.0)) == (24.0, 12.0, 6.0, 3.0)


def test_fill_jitter_blurs_or_sharpens_only_under_its_weight(rng):
    img = np.zeros((40, 60, 3), np.uint8)
    img[:, 30:] = 200  # a vertical edge
    img[:, :30] = 40
    w = np.zeros((40, 60), np.float32)
    w[10:30, 20:40] = 1.0
    w[10:30, 18:20] = 0.5  # a soft rim
    assert np.array_equal(dt.jitter_fill(img, np.zeros_like(w), rng), img)

    def contrast(a):  # range across the edge, inside the fully weighted box
        row = a[20, 22:38, 0].astype(float)
        return row.max() - row.min()

    seen = set()
    for _ in range(40):
        out = dt.jitter_fill(img, w, rng, max_blur_px=1.5, max_sharpen=1.5)
        assert np.array_equal(out[w == 0], img[w == 0])
        slope = np.abs(np.diff(out[20, 26:35, 0].astype(float))).max()
        seen.add("sharper" if contrast(out) > 160 else "blurrier" if slope < 159 else "same")
    assert {"sharper", "blurrier"} <= seen


def _tiny_hole_training_set(rng, n):
    """n random 128x96 images with two keypoints each, and a small hole-mode config."""
    imgs = rng.integers(0, 255, (n, 96, 128, 3)).astype(np.uint8)
    uv = rng.uniform(20, 80, (n, 2, 2))
    cfg = small_hole_config()
    return imgs, uv, np.ones((n, 2), bool), cfg


def test_fill_jitter_needs_the_masks_of_the_training_images(rng):
    imgs, uv, vis, cfg = _tiny_hole_training_set(rng, 4)
    tcfg = dt.TrainConfig(
        coarse_steps=2, refine_steps=1, batch_coarse=2, batch_refine=2, val_every=1, fill_jitter=1.0
    )
    with pytest.raises(dt.DetectorError, match="fill_jitter 1.0 needs one mask per training"):
        dt.train(imgs, uv, vis, imgs[:1], uv[:1], vis[:1], cfg, tcfg, progress=False)
    with pytest.raises(dt.DetectorError, match=r"masks are \(48, 64\)"):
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
            masks=np.zeros((4, 48, 64), bool),
        )
    masks = np.zeros((4, 96, 128), bool)
    masks[:, 30:60, 40:80] = True
    det, _ = dt.train(
        imgs,
        uv,
        vis,
        imgs[:1],
        uv[:1],
        vis[:1],
        cfg,
        tcfg,
        progress=False,
        masks=masks,
        device="cpu",
    )
    assert det.meta["train"]["fill_jitter"] == 1.0


def test_a_trained_detector_is_reused_only_for_the_same_params_and_images(tmp_path, rng):
    imgs, uv, vis, cfg = _tiny_hole_training_set(rng, 6)
    tcfg = dt.TrainConfig(
        coarse_steps=2, refine_steps=2, batch_coarse=2, batch_refine=2, val_every=1
    )
    det, hist = dt.train(
        imgs,
        uv,
        vis,
        imgs[:2],
        uv[:2],
        vis[:2],
        cfg,
        tcfg,
        device="cpu",
        progress=False,
        checkpoint=tmp_path / "d.pt",
    )
    again = dt.load_trained(tmp_path / "d.pt", cfg, tcfg, imgs, uv, vis, "cpu")
    np.testing.assert_allclose(again.predict(imgs[0]), det.predict(imgs[0]))
    assert len(again.meta["history"]) == len(hist)
    with pytest.raises(dt.DetectorError, match=r"train\.refine_steps"):
        dt.load_trained(tmp_path / "d.pt", cfg, replace(tcfg, refine_steps=3), imgs, uv, vis)
    with pytest.raises(dt.DetectorError, match="net.hole_rho_px"):
        dt.load_trained(
            tmp_path / "d.pt", replace(cfg, hole_rho_px=(8.0, 2.0)), tcfg, imgs, uv, vis
        )
    other = imgs.copy()
    other[0, 0, 0] ^= 1  # one pixel of one image
    with pytest.raises(dt.DetectorError, match="train_data"):
        dt.load_trained(tmp_path / "d.pt", cfg, tcfg, other, uv, vis)
    # the notebook's loss figure takes a reused model's history, or none (older checkpoints)
    assert len(tk.loss_figure({"new": hist, "old": []}).axes) == 3


def test_a_coarse_only_training_trains_the_coarse_net_alone_and_refuses_context_passes(
    tmp_path, rng
):
    imgs, uv, vis, cfg = _tiny_hole_training_set(rng, 4)
    cfg = replace(cfg, wide_crop_px=64, wide_scale=0.5, wide_rho_px=(16.0,))
    full = dt.TrainConfig(
        coarse_steps=3, refine_steps=2, wide_steps=2, batch_coarse=2, batch_refine=2, val_every=1
    )
    det_full, _ = dt.train(imgs, uv, vis, imgs[:1], uv[:1], vis[:1], cfg, full, progress=False)
    det, hist = dt.train(
        imgs,
        uv,
        vis,
        imgs[:1],
        uv[:1],
        vis[:1],
        cfg,
        replace(full, refine_steps=0, wide_steps=0),
        progress=False,
        checkpoint=tmp_path / "c.pt",
    )
    assert [h["stage"] for h in hist] == ["coarse"] * 3
    assert det.meta["steps_planned"] == det.meta["steps_done"] == 3
    assert det.meta["refine_steps_planned"] == det.meta["wide_steps_planned"] == 0
    assert dt.coarse_only_trained(det) and not dt.coarse_only_trained(det_full)
    assert {"train_s", "coarse_s", "context_s"} <= set(det.timing)
    # the coarse stage drew the same batches: the same coarse net as the full training's
    pairs = zip(
        det.coarse.state_dict().values(), det_full.coarse.state_dict().values(), strict=True
    )
    for a, b in pairs:
        assert torch.equal(a, b)
    img = imgs[0]
    np.testing.assert_allclose(
        dt.apply_passes(det, "coarse_only").predict(img),
        dt.apply_passes(det_full, "coarse_only").predict(img),
    )
    loaded = dt.Detector.load(tmp_path / "c.pt")
    for passes in ("checkpoint", "no_wide"):
        with pytest.raises(dt.DetectorError, match="never trained"):
            dt.apply_passes(loaded, passes)
        with pytest.raises(dt.DetectorError, match="never trained"):
            dt.load_with_passes(tmp_path / "c.pt", passes)
        dt.apply_passes(det_full, passes)  # a full training runs any schedule
    plain = replace(cfg, hole=False, wide_crop_px=0, wide_rho_px=(), refine_head="heatmap")
    with pytest.raises(dt.DetectorError, match="plain-mode detector always refines"):
        dt.train(
            imgs,
            uv,
            vis,
            imgs[:1],
            uv[:1],
            vis[:1],
            plain,
            replace(full, refine_steps=0),
            progress=False,
        )
