import numpy as np
import pytest
import torch

from kpwork import posenet as pn


def test_crop_transform_round_trip_and_centre(rng):
    box = np.array([100.0, 40.0, 160.0, 200.0])
    A = pn.crop_transform(box, 64, 1.25, scale=1.1, shift=(0.05, -0.02), rot_rad=0.3)
    uv = rng.uniform(0, 300, (20, 2))
    np.testing.assert_allclose(
        pn.apply_affine(pn.invert_affine(A), pn.apply_affine(A, uv)), uv, atol=1e-9
    )
    A0 = pn.crop_transform(box, 64, 1.25)
    np.testing.assert_allclose(pn.apply_affine(A0, np.array([[130.0, 120.0]])), [[31.5, 31.5]])
    # the longer side (160 px) times pad spans the crop
    assert np.linalg.norm(A0[:, 0]) == pytest.approx(64 / (160 * 1.25))


def test_crop_follows_the_pixel_centre_convention():
    img = np.zeros((100, 100, 3), np.uint8)
    img[37, 52] = 255  # pixel (x=52, y=37)
    box = np.array([20.0, 20.0, 83.0, 83.0])  # side 63 px -> crop 64 at pad 64/63: scale 1
    A = pn.crop_transform(box, 64, 64 / 63)
    c = pn.crop(img, A, 64, border=(0, 0, 0))
    y, x = np.unravel_index(c[..., 0].argmax(), c.shape[:2])
    np.testing.assert_allclose(pn.apply_affine(A, np.array([[52.0, 37.0]]))[0], [x, y], atol=1e-6)


def test_heatmap_decode_recovers_sub_cell_peaks(rng):
    n = 32
    uv = rng.uniform(2, n - 3, (4, 17, 2))
    hm = pn.heatmap_targets(uv, np.ones((4, 17)), n, sigma=1.0)
    out = pn.decode(hm)
    np.testing.assert_allclose(out[..., :2], uv, atol=0.02)
    assert (out[..., 2] > 0.6).all()
    w = np.ones((4, 17))
    w[0, 3] = 0
    assert pn.heatmap_targets(uv, w, n, 1.0)[0, 3].max() == 0
    uvc = rng.uniform(0, 64, (5, 2))
    np.testing.assert_allclose(pn.cells_to_crop(pn.crop_to_cells(uvc)), uvc)


def test_local_peaks_rank_two_blobs_and_the_first_is_the_decoded_keypoint(rng):
    n = 32
    strong = rng.uniform(4, 12, (3, 17, 2))
    weak = strong + rng.uniform(12, 16, (3, 17, 2))  # far enough apart for exact fits
    hm = pn.heatmap_targets(strong, np.ones((3, 17)), n, 1.0)
    hm += 0.4 * pn.heatmap_targets(weak, np.ones((3, 17)), n, 1.0)
    logits = np.log(hm + 1e-9)
    pk = pn.local_peaks(logits, 3)
    assert pk.shape == (3, 17, 3, 3)
    np.testing.assert_allclose(pk[..., 0, :2], strong, atol=0.02)
    np.testing.assert_allclose(pk[..., 1, :2], weak, atol=0.02)
    # the scores follow the blobs' mass, the first is decode_logits' keypoint
    # (within the spread the sub-cell position gives a 3 x 3 window of a sampled Gaussian)
    np.testing.assert_allclose(pk[..., 1, 2] / pk[..., 0, 2], 0.4, rtol=0.15)
    dl = pn.decode_logits(logits)
    np.testing.assert_allclose(pk[..., 0, :], dl, atol=1e-6)  # float32 maps
    assert (pk[..., 2, 2] < 0.01).all()  # nothing else there
    # a map with a single maximum fills the missing peaks with score 0
    one = pn.local_peaks(
        -((np.arange(n)[None, :] - 9.0) ** 2 + (np.arange(n)[:, None] - 7.0) ** 2)[None, None], 2
    )
    assert one[0, 0, 1, 2] == 0 and np.allclose(one[0, 0, 0, :2], [9, 7])


def test_local_peaks_break_ties_as_argmax(rng):
    # equal maxima (two blobs on whole cells): the first peak is decode_logits' keypoint
    n = 24
    for _ in range(5):
        a, b = rng.choice(np.arange(3, n - 3), (2, 2), replace=False)
        uv = np.array([a, b], float)[None]  # (1, 2, 2): two whole-cell centres
        hm = pn.heatmap_targets(uv, np.ones((1, 2)), n, 1.0).sum(1, keepdims=True)  # one map
        logits = np.log(hm + 1e-9)
        pk = pn.local_peaks(logits, 3)
        np.testing.assert_allclose(pk[:, :, 0], pn.decode_logits(logits), atol=1e-9)


def test_mask_box():
    m = np.zeros((10, 10), bool)
    assert pn.mask_box(m) is None
    m[2:5, 3:8] = True
    np.testing.assert_array_equal(pn.mask_box(m), [3, 2, 7, 4])


def _patches(rng, n=12, S=32):
    P = 2 * S
    imgs = rng.integers(0, 255, (n, P, P, 3), dtype=np.uint8)
    uv = rng.uniform(P * 0.3, P * 0.7, (n, 17, 2))
    return pn.Patches(imgs, uv, np.full((n, 17), 2))


def test_training_is_reproducible_and_runs_its_steps(rng):
    cfg = pn.NetConfig(size=32, width=4)
    tc = pn.TrainConfig(steps=3, batch=4, threads=1)
    pt = _patches(rng)
    a, log = pn.train(pt, cfg, tc, log_every=1)
    b, _ = pn.train(pt, cfg, tc, log_every=1)
    assert log["steps_done"] == log["steps_planned"] == 3 and len(log["loss"]) == 3
    for (k, x), y in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(x, y), k
    assert a(torch.zeros(2, 3, 32, 32)).shape == (2, 17, 16, 16)
    with pytest.raises(ValueError, match="no training"):
        pn.train(pn.Patches(pt.images[:0], pt.uv[:0], pt.v[:0]), cfg, tc)


def test_training_learns_a_bright_dot(rng):
    """One keypoint at a white dot on a dark patch: a short training finds it within a crop
    pixel or two; the untrained net does not."""
    S, n = 32, 48
    P = 2 * S
    imgs = np.zeros((n, P, P, 3), np.uint8)
    uv = rng.uniform(P * 0.35, P * 0.65, (n, 1, 2))
    for i in range(n):
        x, y = np.round(uv[i, 0]).astype(int)
        imgs[i, y - 1 : y + 2, x - 1 : x + 2] = 255
        uv[i, 0] = [x, y]
    cfg = pn.NetConfig(keypoints=1, size=S, width=8)
    pt = pn.Patches(imgs, uv, np.full((n, 1), 2))
    tc = pn.TrainConfig(steps=80, batch=16, threads=1, jitter_rot_deg=0.0, lr=5e-3)
    net, _ = pn.train(pt, cfg, tc)
    det = pn.PoseDetector(net, cfg)
    # the test crops: the stored patches' central crop (pad 1 of a box of side P / 1.3)
    h = P / (2 * pt.store_scale)
    A = pn.crop_transform(np.array([-h, -h, h, h]) + (P - 1) / 2, S, 1.0)
    crops = np.stack([pn.crop(im, A, S) for im in imgs])
    err = np.linalg.norm(det.predict_crops(crops)[:, 0, :2] - pn.apply_affine(A, uv[:, 0]), axis=1)
    assert np.median(err) < 1.5


def test_predict_maps_crops_back_to_the_image():
    cfg = pn.NetConfig(size=32, width=4)

    class Centre(pn.PoseDetector):
        def predict_crops(self, crops):
            out = np.zeros((len(crops), 17, 3))
            out[..., :2] = (cfg.size - 1) / 2
            return out

    det = Centre(pn.PoseNet(cfg), cfg)
    boxes = [np.array([10.0, 20.0, 50.0, 100.0]), np.array([0.0, 0.0, 9.0, 9.0])]
    out = det.predict(np.zeros((120, 120, 3), np.uint8), boxes)
    np.testing.assert_allclose(out[0, :, :2], np.broadcast_to([30.0, 60.0], (17, 2)))
    np.testing.assert_allclose(out[1, :, :2], np.broadcast_to([4.5, 4.5], (17, 2)))
    assert det.predict(np.zeros((8, 8, 3), np.uint8), []).shape == (0, 17, 3)
