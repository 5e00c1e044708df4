import numpy as np
import pytest
import torch

from kpwork import posenet as pn
from kpwork import posenet_hr as hr


def test_blur_sigma_follows_the_shrink():
    assert hr.blur_sigma(pn.crop_transform([0, 0, 63, 63], 64, 64 / 63)) == 0.0  # scale 1
    A = pn.crop_transform([0, 0, 192, 192], 64, 1.0, rot_rad=0.7)  # shrink by 3
    assert hr.blur_sigma(A) == pytest.approx(1.0)
    assert hr.blur_sigma(pn.crop_transform([0, 0, 31, 31], 64, 1.0)) == 0.0  # enlarges


def test_antialiased_crop_does_not_alias_a_fine_pattern():
    """Stripes of period 2 px shrunk by 3.5: the plain bilinear crop samples them into a
    strong pattern of its own, the low-passed crop into a near-uniform grey."""
    img = np.zeros((240, 240, 3), np.uint8)
    img[:, ::2] = 255
    A = pn.crop_transform([8, 8, 231, 231], 64, 1.0)
    plain = pn.crop(img, A, 64).astype(float)
    aa = hr.crop(img, A, 64).astype(float)
    assert plain[8:-8, 8:-8].std() > 40
    assert aa[8:-8, 8:-8].std() < 10
    assert aa[8:-8, 8:-8].mean() == pytest.approx(127.5, abs=5)
    np.testing.assert_array_equal(hr.crop(img, A, 64, antialias=False), plain.astype(np.uint8))


def test_antialiased_crop_keeps_a_blob_where_the_affine_puts_it(rng):
    """A small blob at a sub-pixel place: its intensity centroid in the shrunk, low-passed
    crop is the affine image of its true centre."""
    yy, xx = np.mgrid[:200, :200]
    for _ in range(5):
        c = rng.uniform(70, 130, 2)
        blob = np.exp(-((xx - c[0]) ** 2 + (yy - c[1]) ** 2) / (2 * 2.0**2))
        img = np.repeat((250 * blob).astype(np.float32)[..., None], 3, -1)
        A = pn.crop_transform([20, 20, 179, 179], 48, 1.0, rot_rad=rng.uniform(-0.5, 0.5))
        cr = hr.crop(img, A, 48, border=(0, 0, 0))[..., 0].astype(float)
        gy, gx = np.mgrid[:48, :48]
        m = np.array([(gx * cr).sum(), (gy * cr).sum()]) / cr.sum()
        np.testing.assert_allclose(m, pn.apply_affine(A, c[None])[0], atol=0.03)


def test_make_patch_without_antialias_is_posenets(rng):
    img = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    box, uv = np.array([30.0, 10.0, 90.0, 110.0]), rng.uniform(20, 100, (17, 2))
    a = hr.make_patch(img, box, uv, hr.NetConfig(size=32, antialias=False, pad=pn.NetConfig.pad))
    b = pn.make_patch(img, box, uv, pn.NetConfig(size=32))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_allclose(a[1], b[1])


def test_expected_oks_of_a_gaussian_heatmap_is_analytic(rng):
    """For a heatmap N(peak, t^2 I) the expected OKS of the peak under a kernel of variance v
    is v / (v + t^2); a one-cell spike gives 1."""
    n = 64
    g = np.arange(n)
    peak = rng.uniform(25, 39, (2, 3, 2))
    t = np.array([1.0, 2.0, 3.0])
    p = np.exp(
        -((g[None, None, None, :] - peak[..., 0, None, None]) ** 2)
        / (2 * t[None, :, None, None] ** 2)
        - (g[None, None, :, None] - peak[..., 1, None, None]) ** 2
        / (2 * t[None, :, None, None] ** 2)
    )
    p /= p.sum(axis=(-2, -1), keepdims=True)
    s_cells, sig = 10.0, np.array([0.05, 0.1, 0.2])
    v = (2 * sig * s_cells) ** 2
    want = np.broadcast_to(v / (v + t**2), (2, 3))
    np.testing.assert_allclose(hr.expected_oks(p, peak, s_cells, sig), want, rtol=1e-3)
    spike = np.zeros((1, 3, n, n))
    spike[0, :, 30, 20] = 1
    np.testing.assert_allclose(hr.expected_oks(spike, np.array([[[20, 30]] * 3]), 5.0, sig), 1)


def test_detector_returns_positions_confidence_and_expected_oks(rng):
    cfg = hr.NetConfig(size=32, width=4)
    tc = pn.TrainConfig(steps=3, batch=4, threads=1)
    P = 64
    pt = pn.Patches(
        rng.integers(0, 255, (10, P, P, 3), dtype=np.uint8),
        rng.uniform(P * 0.3, P * 0.7, (10, 17, 2)),
        np.full((10, 17), 2),
    )
    a, log = hr.train(pt, cfg, tc, log_every=1)
    b, _ = hr.train(pt, cfg, tc, log_every=1)
    assert log["steps_done"] == 3 and log["ms_per_step"] > 0
    for (k, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(x, y), k
    det = hr.PoseDetector(a, cfg)
    img = rng.integers(0, 255, (120, 120, 3), dtype=np.uint8)
    boxes = [np.array([10.0, 20.0, 50.0, 100.0]), np.array([60.0, 5.0, 110.0, 60.0])]
    out = det.predict(img, boxes)
    assert out.shape == (2, 17, 4)
    assert ((out[..., 2:] >= 0) & (out[..., 2:] <= 1)).all()
    # the image positions are the crop positions mapped back
    crops = [det.crop(img, b) for b in boxes]
    oc = det.predict_crops(np.stack([c for c, _ in crops]))
    for i, (_, A) in enumerate(crops):
        np.testing.assert_allclose(pn.apply_affine(A, out[i, :, :2]), oc[i, :, :2], atol=1e-9)
    same, pk = det.predict_crops(np.stack([c for c, _ in crops]), 3)
    np.testing.assert_array_equal(same, oc)
    assert pk.shape == (2, 17, 3, 3) and ((pk[..., 2] >= 0) & (pk[..., 2] <= 1)).all()
    np.testing.assert_allclose(pk[..., 0, :2], oc[..., :2], atol=1e-9)
    assert det.predict(img, []).shape == (0, 17, 4)
    with pytest.raises(ValueError, match="no training"):
        hr.train(pn.Patches(pt.images[:0], pt.uv[:0], pt.v[:0]), cfg, tc)
