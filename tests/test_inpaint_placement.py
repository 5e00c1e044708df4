"""kpwork.inpaint.placement: marker-shaped masks taken from real masks and placed on
marker-free images."""

import cv2
import numpy as np
import pytest

from kpwork import inpaint as ip


def _quad(shape, pts) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, [np.asarray(pts, np.int32)], 1)
    return m > 0


def test_mask_blobs_recover_each_region_and_drop_specks():
    m = np.zeros((60, 80), bool)
    m[5:15, 10:30] = True  # 10 x 20
    m[40:52, 60:66] = True  # 12 x 6
    m[30, 5] = True  # a speck
    blobs = ip.mask_blobs([m, m[:, ::-1]])
    assert [b.shape for b in blobs] == [(10, 20), (12, 6), (10, 20), (12, 6)]
    assert all(b.all() for b in blobs)
    assert len(ip.mask_blobs([m], limit=1)) == 1


def test_jitter_blob_keeps_the_shape_without_jitter_and_scales_its_area(rng):
    b = _quad((40, 40), [[5, 8], [30, 4], [34, 30], [8, 33]])
    b = b[np.ix_(b.any(1), b.any(0))]
    same = ip.jitter_blob(b, rng, max_rot_deg=0.0, scale=(1.0, 1.0))
    assert same.shape == b.shape and (same == b).mean() > 0.99
    rect = np.ones((6, 20), bool)
    turned = ip.jitter_blob(rect, np.random.default_rng(0), max_rot_deg=0.0, scale=(2.0, 2.0))
    assert abs(turned.sum() / rect.sum() - 4.0) < 0.4
    for _ in range(20):  # any angle: the area is kept, the blob stays one tight region
        j = ip.jitter_blob(b, rng)
        assert abs(j.sum() / b.sum() - 1) < 0.6
        assert j.any(0).all() and j.any(1).all()


def test_stamp_centres_the_blob_and_clips_at_the_border():
    blob = np.ones((5, 7), bool)
    m = ip.stamp(np.zeros((30, 40), bool), blob, (20.0, 10.0))
    ys, xs = np.nonzero(m)
    assert (xs.mean(), ys.mean()) == (20.0, 10.0) and m.sum() == 35
    edge = ip.stamp(np.zeros((30, 40), bool), blob, (0.0, 0.0))
    assert edge.sum() == 4 * 3  # the quarter inside
    assert not ip.stamp(np.zeros((30, 40), bool), blob, (-50.0, 5.0)).any()


def test_foreground_finds_an_object_on_a_uniform_background(rng):
    img = np.full((60, 80, 3), (96, 104, 112), np.uint8)
    img = np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)
    cv2.circle(img, (40, 30), 12, (200, 180, 40), -1)
    fg = ip.foreground(img)
    truth = np.zeros(fg.shape, np.uint8)
    cv2.circle(truth, (40, 30), 12, 1, -1)
    inter = (fg & (truth > 0)).sum()
    assert inter / fg.sum() > 0.98 and inter / truth.sum() > 0.75  # one eroded ring


def test_the_placer_puts_masks_where_its_mode_says(rng):
    blob = np.ones((8, 8), bool)
    img = np.full((120, 160, 3), 100, np.uint8)
    img[70:90, 20:50] = 220  # the only foreground
    centres = np.array([[120.0, 30.0]])
    at = ip.MaskPlacer([blob], centres, "centres", jitter_px=0.0, scale=(1.0, 1.0))
    m, c = at.place(rng, img)
    np.testing.assert_allclose(c, centres)
    ys, xs = np.nonzero(m)
    assert abs(xs.mean() - 120) <= 1 and abs(ys.mean() - 30) <= 1
    fg = ip.MaskPlacer([blob], centres, "foreground")
    cs = np.concatenate([fg.place(rng, img)[1] for _ in range(30)])
    assert (cs[:, 0] >= 20).all() and (cs[:, 0] < 50).all() and (cs[:, 1] >= 70).all()
    blank = np.full_like(img, 100)  # no foreground: about the labelled centres
    cs = np.concatenate([fg.place(rng, blank)[1] for _ in range(30)])
    assert np.abs(cs - centres).max() < 5 * 20
    anywhere = ip.MaskPlacer([blob], centres, "uniform")
    cs = np.concatenate([anywhere.place(rng, img)[1] for _ in range(200)])
    assert cs[:, 0].min() < 20 and cs[:, 0].max() > 140 and cs[:, 1].max() > 100
    with pytest.raises(ip.InpaintError, match="placement 'nowhere'"):
        ip.MaskPlacer([blob], centres, "nowhere")
    with pytest.raises(ip.InpaintError, match="blobs"):
        ip.MaskPlacer([], centres)
    with pytest.raises(ip.InpaintError, match="centres"):
        ip.MaskPlacer([blob], np.zeros((0, 2)))


def test_placed_patches_are_crops_of_the_image_with_their_masks(rng):
    img = rng.integers(0, 255, (100, 120, 3), dtype=np.uint8)
    pl = ip.MaskPlacer([np.ones((6, 9), bool)], [[60.0, 50.0], [5.0, 95.0]], jitter_px=3.0)
    p, m = ip.placed_patches([img, img[::-1].copy()], pl, 40, rng, per_image=3)
    assert p.shape == (6, 40, 40, 3) and m.shape == (6, 40, 40) and m.dtype == bool
    assert m.reshape(6, -1).any(1).all()  # every patch holds its mask
    for k in range(3):  # each patch is a window of its image
        res = cv2.matchTemplate(img, p[k], cv2.TM_SQDIFF)
        assert res.min() == 0
    with pytest.raises(ip.InpaintError, match="smaller"):
        ip.placed_patches([img[:30]], pl, 40, rng)
