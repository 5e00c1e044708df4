from dataclasses import replace

import cv2
import numpy as np
import pytest
import torch

from kpwork import inpaint as ip
from kpwork import markers as mk


@pytest.fixture
def scene(rng):
    """A synthetic image (two flat regions and an edge), a marker-like mask, the truth."""
    img = np.zeros((120, 160, 3), np.uint8)
    img[:, :80] = (200, 60, 40)
    img[:, 80:] = (40, 90, 210)
    truth = img.copy()
    mask = np.zeros((120, 160), np.uint8)
    mask[40:70, 65:95] = 255
    img[mask > 0] = 0  # the "marker"
    return img, mask, truth


@pytest.mark.parametrize("method", ["telea", "ns"])
def test_classical_methods_fill_only_the_mask(scene, method):
    img, mask, truth = scene
    out = ip.inpaint(img, mask, method)
    np.testing.assert_array_equal(out[mask == 0], img[mask == 0])
    m = ip.region_metrics(out, truth, mask)
    assert m["psnr_mask_db"] > 15  # flat regions are easy for a smooth fill
    assert m["l1_ring"] == 0.0  # outside the mask nothing changed


def test_bad_inputs(scene):
    img, mask, _ = scene
    with pytest.raises(ip.InpaintError, match="differ in size"):
        ip.inpaint(img, mask[:-1])
    with pytest.raises(ip.InpaintError, match="covers"):
        ip.inpaint(img, np.ones(mask.shape, np.uint8))
    with pytest.raises(ip.InpaintError, match="uint8"):
        ip.inpaint(img.astype(float), mask)
    with pytest.raises(ip.InpaintError, match="unknown inpainting method"):
        ip.inpaint(img, mask, "lama")
    with pytest.raises(ip.InpaintError, match="needs a trained model"):
        ip.inpaint(img, mask, "learned")
    empty = np.zeros_like(mask)
    out = ip.inpaint(img, empty, "telea")
    assert out is not img and np.array_equal(out, img)


def test_region_metrics_against_hand_computed_values():
    gt = np.full((40, 40, 3), 100, np.uint8)
    pred = gt.copy()
    mask = np.zeros((40, 40), np.uint8)
    mask[10:20, 10:20] = 1
    pred[mask > 0] = 110  # error 10 everywhere in the mask
    m = ip.region_metrics(pred, gt, mask, ring_px=2)
    assert m["l1_mask"] == pytest.approx(10.0)
    assert m["psnr_mask_db"] == pytest.approx(10 * np.log10(255**2 / 100.0))
    assert m["l1_ring"] == 0.0
    same = ip.region_metrics(gt, gt, mask)
    assert same["ssim_mask"] == pytest.approx(1.0)


def test_region_metrics_at_quarter_size_see_the_low_band_only():
    gt = np.full((40, 48, 3), 100, np.uint8)
    mask = np.zeros((40, 48), np.uint8)
    mask[8:24, 12:32] = 1  # whole 4 x 4 cells
    checker = gt.copy()  # +-10 in alternate pixels: zero mean in every cell
    yy, xx = np.mgrid[:40, :48]
    checker[(mask > 0) & ((yy + xx) % 2 == 0)] = 110
    checker[(mask > 0) & ((yy + xx) % 2 == 1)] = 90
    m = ip.region_metrics(checker, gt, mask)
    assert m["psnr_mask_db"] == pytest.approx(10 * np.log10(255**2 / 100.0))
    assert m["psnr_mask_small_db"] > 100  # the area downscale averages it away
    offset = gt.copy()
    offset[mask > 0] = 110  # a uniform error is the same at both sizes
    m = ip.region_metrics(offset, gt, mask)
    assert m["psnr_mask_small_db"] == pytest.approx(m["psnr_mask_db"], abs=1e-6)
    tiny = np.zeros_like(mask)
    tiny[5, 5] = 1  # no cell mostly masked
    assert np.isnan(ip.region_metrics(offset, gt, tiny)["psnr_mask_small_db"])


def test_crop_windows_cover_masks_at_the_border():
    mask = np.zeros((100, 150), bool)
    mask[0:12, 140:150] = True  # touches two borders
    mask[60:70, 10:20] = True
    wins = ip.crop_windows(mask, 32, context_px=8)
    assert len(wins) == 2
    covered = np.zeros_like(mask)
    for x, y, w, h in wins:
        assert 0 <= x and 0 <= y and x + w <= 150 and y + h <= 100
        assert w % 4 == 0 and h % 4 == 0 and w >= 32 and h >= 32
        covered[y : y + h, x : x + w] = True
    assert covered[mask].all()
    # an elongated region gets a rectangle of its own extent plus context, not a square
    long = np.zeros((100, 150), bool)
    long[40:50, 20:120] = True
    ((x, y, w, h),) = ip.crop_windows(long, 32, context_px=8)
    assert (w, h) == (116, 32) and x <= 12 and y <= 37 and y + h >= 53


def test_network_shapes_and_fourier_unit():
    net = ip.InpaintNet(ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0)).eval()
    with torch.no_grad():
        y = net(torch.zeros(2, 4, 32, 48))
    assert y.shape == (2, 3, 32, 48) and float(y.min()) >= 0 and float(y.max()) <= 1
    fu = ip.FourierUnit(3)
    assert fu(torch.randn(1, 3, 10, 14)).shape == (1, 3, 10, 14)


def test_the_same_inpainter_training_gives_the_same_checkpoint_bytes(tmp_path, rng):
    import hashlib

    P = rng.integers(0, 255, (12, 40, 40, 3)).astype(np.uint8)
    cfg = ip.TrainConfig(steps=4, batch=4, seed=2, val_every=2, threads=2)
    sums = []
    for name in ("a.pt", "b.pt"):
        model, _ = ip.train(
            P[:8],
            P[8:],
            ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0),
            cfg,
            device="cpu",
            progress=False,
            checkpoint=tmp_path / name,
        )
        sums.append(hashlib.sha256((tmp_path / name).read_bytes()).hexdigest())
        assert model.meta["steps_done"] == model.meta["steps_planned"] == 4
    assert sums[0] == sums[1]
    assert ip.LearnedInpainter.load(tmp_path / "a.pt", "cpu").timing["train_s"] > 0


def test_training_learns_and_the_checkpoint_round_trips(tmp_path, rng):
    # patches of two flat colours split by a vertical edge at random columns
    P = np.zeros((64, 40, 40, 3), np.uint8)
    for p in P:
        c = rng.integers(8, 32)
        p[:, :c] = rng.integers(0, 255, 3)
        p[:, c:] = rng.integers(0, 255, 3)
    cfg = ip.TrainConfig(steps=200, batch=8, lr=3e-3, seed=1, val_every=199)
    model, hist = ip.train(
        P[:48],
        P[48:],
        ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0),
        cfg,
        device="cpu",
        progress=False,
        checkpoint=tmp_path / "m.pt",
    )
    first = np.mean([h["l1_mask"] for h in hist[:5]])
    last = np.mean([h["l1_mask"] for h in hist[-5:]])
    assert last < 0.6 * first
    loaded = ip.LearnedInpainter.load(tmp_path / "m.pt", "cpu")
    img = np.zeros((60, 80, 3), np.uint8)
    img[:, 40:] = 200
    mask = np.zeros((60, 80), np.uint8)
    mask[20:35, 30:50] = 1
    np.testing.assert_array_equal(
        ip.inpaint(img, mask, "learned", model), ip.inpaint(img, mask, "learned", loaded)
    )
    # windows in parallel give exactly what they give one after another
    many = np.zeros((60, 80), np.uint8)
    many[5:12, 5:12] = many[40:50, 60:70] = many[45:55, 5:15] = 1
    loaded.workers = 1
    one = ip.inpaint(img, many, "learned", loaded)
    loaded.workers = 2
    np.testing.assert_array_equal(ip.inpaint(img, many, "learned", loaded), one)
    with pytest.raises(ip.InpaintError, match="no inpainting model"):
        ip.LearnedInpainter.load(tmp_path / "missing.pt")
    # a rerun that only re-measures gets the same model back, and only with the same params
    net_cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0)
    again = ip.load_trained(tmp_path / "m.pt", net_cfg, cfg, 48, "cpu")
    np.testing.assert_array_equal(
        ip.inpaint(img, mask, "learned", again), ip.inpaint(img, mask, "learned", model)
    )
    assert len(again.meta["history"]) == len(hist)
    with pytest.raises(ip.InpaintError, match=r"train\.lr"):
        ip.load_trained(tmp_path / "m.pt", net_cfg, replace(cfg, lr=1e-3), 48, "cpu")
    with pytest.raises(ip.InpaintError, match="n_patches"):
        ip.load_trained(tmp_path / "m.pt", net_cfg, cfg, 47, "cpu")


def test_random_masks_are_varied_and_inside(rng):
    ms = [ip.random_mask(rng, 64) for _ in range(50)]
    fr = np.array([m.mean() for m in ms])
    assert (fr > 0).all() and fr.max() < 0.9 and fr.std() > 0.02


def test_patches_and_their_mask_crops_stay_aligned(rng):
    H, W = 120, 160
    yy, xx = np.mgrid[0:H, 0:W]
    img = np.stack([xx, yy, np.zeros_like(xx)], -1).astype(np.uint8)  # pixel = its position
    mask = ((xx - 150) ** 2 + (yy - 10) ** 2 < 64).astype(np.uint8) * 255  # near a corner
    p, m = ip.extract_patches(
        [img], [np.array([[150.0, 10.0], [40.0, 60.0]])], 32, rng, masks=[mask]
    )
    assert p.shape == (2, 32, 32, 3) and m.shape == (2, 32, 32) and m.dtype == bool
    for pi, mi in zip(p, m, strict=True):
        x0, y0 = int(pi[0, 0, 0]), int(pi[0, 0, 1])
        np.testing.assert_array_equal(mi, mask[y0 : y0 + 32, x0 : x0 + 32] > 0)
    assert m[0].any() and not m[1].any()
    # training takes them
    cfg = ip.TrainConfig(steps=2, batch=2, seed=0, val_every=10, real_mask_frac=1.0)
    net_cfg = ip.NetConfig(width=4, blocks=1, crop_px=32, scale=1.0)
    model, hist = ip.train(p, p, net_cfg, cfg, progress=False, patch_masks=m)
    assert len(hist) == 2 and np.isfinite(hist[-1]["loss"])


def test_a_checkpoint_saved_before_down_kernel_existed_loads_with_kernel_three(tmp_path):
    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=1.0, down_kernel=3)
    model = ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu")
    model.save(tmp_path / "old.pt")
    ck = torch.load(tmp_path / "old.pt", weights_only=False)
    del ck["config"]["down_kernel"]
    torch.save(ck, tmp_path / "old.pt")
    loaded = ip.LearnedInpainter.load(tmp_path / "old.pt", "cpu")
    assert loaded.cfg.down_kernel == 3
    assert ip.NetConfig().down_kernel == 4
    assert loaded.net.e1[0].kernel_size == (3, 3)


def _texture(rng, sigma):
    tex = cv2.GaussianBlur(rng.uniform(0, 255, (80, 96, 3)).astype(np.float32), (0, 0), sigma)
    return cv2.normalize(tex, None, 0, 255, cv2.NORM_MINMAX)


def _filled(tex, fill):
    """``tex`` rounded to uint8, ``fill`` inside a box mask; (pred, gt, mask)."""
    gt = tex.round().astype(np.uint8)
    mask = np.zeros((80, 96), np.uint8)
    mask[20:60, 25:70] = 1
    pred = gt.copy()
    pred[mask > 0] = np.clip(fill.round(), 0, 255).astype(np.uint8)[mask > 0]
    return pred, gt, mask


@pytest.mark.parametrize("dx, dy", [(0.5, 0.5), (-0.75, 0.25), (0.3, -1.2)])
def test_fill_offset_recovers_a_known_displacement(rng, dx, dy):
    """A fill that is the truth moved by (dx, dy), sharp or blurred as well."""
    tex = _texture(rng, 1.2)
    M = np.float32([[1, 0, dx], [0, 1, dy]])
    for blur in (0.0, 1.5):
        src = cv2.GaussianBlur(tex, (0, 0), blur) if blur else tex
        moved = cv2.warpAffine(
            src, M, (96, 80), flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE
        )
        ox, oy = ip.fill_offset([ip.fill_window(*_filled(tex, moved))])
        assert abs(ox - dx) < 0.05 and abs(oy - dy) < 0.05, (blur, ox, oy)


def test_fill_offset_reads_no_displacement_for_a_symmetric_blur(rng):
    """The L1 surface over bilinear shifts that this replaced read such a fill as about half
    a pixel off (a fractional bilinear shift blurs the truth towards the fill)."""
    tex = _texture(rng, 1.0)
    for sigma in (1.0, 2.0, 3.0):
        pred, gt, mask = _filled(tex, cv2.GaussianBlur(tex, (0, 0), sigma))
        ox, oy = ip.fill_offset([ip.fill_window(pred, gt, mask)])
        assert abs(ox) < 0.1 and abs(oy) < 0.1, (sigma, ox, oy)  # sampling noise of one box


def test_fill_offset_is_nan_without_a_mask_or_a_gradient(rng):
    pred, gt, mask = _filled(_texture(rng, 1.0), _texture(rng, 1.0))
    assert ip.fill_window(pred, gt, np.zeros_like(mask)) is None
    assert np.isnan(ip.fill_offset([None])).all()
    flat = np.full_like(gt, 90)
    assert np.isnan(ip.fill_offset([ip.fill_window(flat, flat, mask)])).all()


def test_downscale_masked_keeps_every_masked_pixel_out_of_the_context():
    img = np.full((8, 12, 3), 100, np.uint8)
    img[3, 5] = 255  # a marker pixel
    mask = np.zeros((8, 12), bool)
    mask[3, 5] = True
    small, m = ip.downscale_masked(img, mask, 0.5)
    assert small.shape == (4, 6, 3) and m.shape == (4, 6)
    assert m.sum() == 1 and m[1, 2]  # the cell that pixel falls in, and only it
    assert (small[~m] == 100).all()  # no unmasked cell saw the marker pixel
    same_img, same_m = ip.downscale_masked(img, mask, 1.0)
    assert same_img is img and same_m is mask


def test_a_half_resolution_net_fills_inside_the_mask_only_and_trains(rng):
    with pytest.raises(ip.InpaintError, match="scale"):
        ip.NetConfig(scale=0.3)
    with pytest.raises(ip.InpaintError, match="multiple of 4"):
        ip.NetConfig(crop_px=36, scale=0.5)
    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=0.5)
    assert cfg.multiple == 8
    mask = np.zeros((100, 150), bool)
    mask[40:47, 60:75] = True
    for _x, _y, w, h in ip.crop_windows(mask, 32, multiple=cfg.multiple):
        assert w % 8 == 0 and h % 8 == 0
    P = rng.integers(0, 255, (24, 48, 48, 3)).astype(np.uint8)
    tcfg = ip.TrainConfig(steps=3, batch=2, seed=0, val_every=2)
    model, hist = ip.train(P[:16], P[16:], cfg, tcfg, device="cpu", progress=False)
    assert len(hist) == 3 and np.isfinite(hist[-1]["val_l1_mask"])
    img = rng.integers(0, 255, (100, 150, 3)).astype(np.uint8)
    out = ip.inpaint(img, mask, "learned", model)
    assert out.shape == img.shape
    np.testing.assert_array_equal(out[~mask], img[~mask])
    assert (out[mask] != img[mask]).any()


def test_gaussian_blur_agrees_with_opencv(rng):
    img = rng.uniform(0, 1, (23, 31, 3)).astype(np.float32)
    for sigma in (0.7, 2.0):
        r = max(1, int(np.ceil(3 * sigma)))
        want = cv2.GaussianBlur(img, (2 * r + 1, 2 * r + 1), sigma, borderType=cv2.BORDER_CONSTANT)
        got = ip.gaussian_blur(torch.from_numpy(img).permute(2, 0, 1)[None], sigma)[0]
        np.testing.assert_allclose(got.permute(1, 2, 0).numpy(), want, atol=1e-5)


def test_low_pass_l1_sees_offsets_not_fine_noise(rng):
    gt = torch.from_numpy(rng.uniform(0.2, 0.8, (1, 3, 64, 64)).astype(np.float32))
    w = torch.zeros(1, 1, 64, 64)
    w[..., 12:52, 12:52] = 1
    assert float(ip.low_pass_l1(gt, gt, w, 2.0)) == 0.0
    # a constant offset under a wide mask keeps most of its size through the low-pass ...
    offset = float(ip.low_pass_l1(gt + 0.1, gt, w, 2.0))
    assert 0.08 < offset <= 0.1 + 1e-6
    # ... a checkerboard of the same amplitude almost none of it
    check = torch.from_numpy(np.indices((64, 64)).sum(0) % 2 * 0.2 - 0.1).float()
    assert float(ip.low_pass_l1(gt + check, gt, w, 2.0)) < 0.01
    # nothing outside the mask counts
    assert float(ip.low_pass_l1(gt + 0.1 * (1 - w), gt, w, 2.0)) == 0.0


def test_coverage_is_each_cells_masked_share_on_the_grown_mask(rng):
    mask = rng.random((16, 24)) < 0.2
    small, m, cov = ip.downscale_masked(np.zeros((16, 24, 3), np.uint8), mask, 0.25, coverage=True)
    assert cov.shape == m.shape == (4, 6) and cov.dtype == np.float32
    np.testing.assert_array_equal(cov > 0, m)  # nonzero exactly on the grown mask
    assert cov.sum() * 16 == pytest.approx(mask.sum())  # the mask's area is kept
    np.testing.assert_allclose(cov[1, 2], mask[4:8, 8:12].mean())


def test_a_soft_mask_net_reads_where_inside_its_cells_the_mask_lies(rng):
    """Two masks that grow to the same cells at quarter size differ only in their shares: a
    soft-mask net fills them differently, a binary one the same."""
    img = rng.integers(0, 255, (64, 64, 3)).astype(np.uint8)
    a = np.zeros((64, 64), bool)
    a[21:43, 21:43] = True  # cells 5..10 at quarter size
    b = np.zeros((64, 64), bool)
    b[23:41, 23:41] = True  # the same cells, less of the edge ones
    fills = {}
    for soft in (False, True):
        torch.manual_seed(0)
        cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=0.25, soft_mask=soft)
        model = ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu")
        fills[soft] = [
            ip.inpaint(img, a, "learned", model)[b],
            ip.inpaint(img, b, "learned", model)[b],
        ]
    np.testing.assert_array_equal(*fills[False])
    assert (fills[True][0] != fills[True][1]).any()


def test_soft_mask_training_reads_the_real_masks_it_is_given(rng):
    """With real_mask_frac 1 the patches' own masks decide what is trained (two placements
    give two trainings); with 0 they are not read (the same training whatever they are)."""
    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=0.25, soft_mask=True)
    P = rng.integers(0, 255, (12, 48, 48, 3)).astype(np.uint8)
    pm = np.zeros((2, 12, 48, 48), bool)
    pm[0, :, 17:31, 18:29] = True
    pm[1, :, 8:20, 26:40] = True
    losses = {}
    for frac in (1.0, 0.0):
        for k in (0, 1):
            model, hist = ip.train(
                P[:8],
                P[8:],
                cfg,
                ip.TrainConfig(steps=3, batch=4, seed=0, val_every=2, real_mask_frac=frac),
                device="cpu",
                progress=False,
                patch_masks=pm[k, :8],
            )
            assert model.cfg.soft_mask and len(hist) == 3
            losses[frac, k] = [h["loss"] for h in hist]
    assert losses[1.0, 0] != losses[1.0, 1]
    assert losses[0.0, 0] == losses[0.0, 1]


def test_a_net_that_reads_markers_needs_their_map_and_its_fill_depends_on_it(rng):
    img = rng.integers(0, 255, (64, 64, 3)).astype(np.uint8)
    mask = np.zeros((64, 64), bool)
    mask[22:42, 20:40] = True
    torch.manual_seed(0)
    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=0.25, marker_ids=[0, 5])
    assert cfg.marker_ids == (0, 5) and cfg.map_channels == 4  # a list from JSON is kept as a tuple
    model = ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu")
    with pytest.raises(ip.InpaintError, match="a map of shape"):
        ip.inpaint(img, mask, "learned", model)
    with pytest.raises(ip.InpaintError, match="a map of shape"):
        ip.inpaint(img, mask, "learned", model, marker_map=np.zeros((64, 64, 3), np.float32))
    c = np.array([[24, 26], [36, 25], [37, 38], [23, 37]], float)
    maps = [mk.marker_map((64, 64), [(i, c)], cfg.marker_ids) for i in (0, 5)]
    a, b = (ip.inpaint(img, mask, "learned", model, marker_map=m) for m in maps)
    np.testing.assert_array_equal(a[~mask], img[~mask])
    assert (a[mask] != b[mask]).any()  # the id changes the fill
    # the map outside the grown mask is never read
    far = maps[0].copy()
    far[:4] = 9.0
    np.testing.assert_array_equal(ip.inpaint(img, mask, "learned", model, marker_map=far), a)


def test_training_a_net_that_reads_markers_needs_and_takes_their_maps(rng):
    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=0.25, marker_ids=[2])
    P = rng.integers(0, 255, (12, 48, 48, 3)).astype(np.uint8)
    pm = np.zeros((12, 48, 48), bool)
    pm[:, 17:31, 18:29] = True
    full = mk.marker_map((48, 48), [(2, [[20, 19], [28, 19], [28, 28], [20, 28]])], [2])
    maps = np.repeat(ip.downscale_map(full, 0.25)[None], 8, 0).astype(np.float16)
    tcfg = ip.TrainConfig(steps=3, batch=4, seed=0, val_every=2, real_mask_frac=1.0)
    with pytest.raises(ip.InpaintError, match="patch_maps of shape"):
        ip.train(P[:8], P[8:], cfg, tcfg, device="cpu", progress=False, patch_masks=pm[:8])
    model, hist = ip.train(
        P[:8], P[8:], cfg, tcfg, device="cpu", progress=False, patch_masks=pm[:8], patch_maps=maps
    )
    assert len(hist) == 3 and np.isfinite(hist[-1]["val_l1_mask"])
    # the maps are read: the same training with blank maps takes other steps
    _, blank = ip.train(
        P[:8],
        P[8:],
        cfg,
        tcfg,
        device="cpu",
        progress=False,
        patch_masks=pm[:8],
        patch_maps=np.zeros_like(maps),
    )
    assert [h["loss"] for h in blank] != [h["loss"] for h in hist]


def test_an_exemplar_reading_net_needs_its_map_and_its_fill_depends_on_it(rng):
    cfg = ip.NetConfig(width=8, blocks=1, crop_px=32, scale=0.25, exemplar=True)
    assert cfg.map_channels == ip.EXEMPLAR_CHANNELS == 4
    with pytest.raises(ip.InpaintError, match="two kinds of map"):
        ip.NetConfig(exemplar=True, marker_ids=[1])
    img = rng.integers(0, 255, (64, 64, 3)).astype(np.uint8)
    mask = np.zeros((64, 64), bool)
    mask[22:42, 20:40] = True
    m = ip.exemplar_map(img)
    assert m.shape == (64, 64, 4) and m.dtype == np.float32
    np.testing.assert_allclose(m[..., :3], img / 255.0 - 0.5, atol=1e-6)
    np.testing.assert_array_equal(m[..., 3], 1.0)
    with pytest.raises(ip.InpaintError, match=r"\(H, W, 3\)"):
        ip.exemplar_map(img[..., 0])
    torch.manual_seed(0)
    model = ip.LearnedInpainter(ip.InpaintNet(cfg), cfg, "cpu")
    with pytest.raises(ip.InpaintError, match="a map of shape"):
        ip.inpaint(img, mask, "learned", model)
    other = img.copy()
    other[mask] = 255 - other[mask]  # another exemplar under the mask
    a = ip.inpaint(img, mask, "learned", model, marker_map=ip.exemplar_map(img))
    b = ip.inpaint(img, mask, "learned", model, marker_map=ip.exemplar_map(other))
    np.testing.assert_array_equal(a[~mask], img[~mask])
    # its correction starts at zero: an untrained net returns the exemplar, at full size
    assert np.abs(a.astype(int) - img)[mask].max() <= 1
    assert np.abs(b.astype(int) - other)[mask].max() <= 1
    # where no exemplar lies (presence 0) it fills on its own
    c = ip.inpaint(img, mask, "learned", model, marker_map=ip.exemplar_map(img, ~mask))
    assert np.abs(c.astype(int) - img)[mask].mean() > 10
    P = rng.integers(0, 255, (12, 48, 48, 3)).astype(np.uint8)
    pm = np.zeros((12, 48, 48), bool)
    pm[:, 17:31, 18:29] = True
    maps = np.stack([ip.downscale_map(ip.exemplar_map(p), 0.25) for p in P[:8]]).astype(np.float16)
    tcfg = ip.TrainConfig(steps=3, batch=4, seed=0, val_every=2, real_mask_frac=1.0)
    _, hist = ip.train(
        P[:8], P[8:], cfg, tcfg, device="cpu", progress=False, patch_masks=pm[:8], patch_maps=maps
    )
    assert len(hist) == 3 and np.isfinite(hist[-1]["val_l1_mask"])
