"""kpwork.segmenter: targets, votes and grouping back to instances, the net's shapes, a short
training."""

import numpy as np
import pytest
import torch

from kpwork import copypaste as cp
from kpwork import segmenter as sg


def _scene(rng, H=32, W=32):
    masks = np.zeros((3, H, W), bool)
    masks[0, 2:12, 3:15] = True
    masks[1, 14:28, 16:30] = True
    masks[2, 18:30, 2:12] = True
    return masks, np.array([0, 2, 1])


def _perfect_output(masks, classes, n_classes):
    """The net output that :func:`sg.targets` describes: one-hot class logits, the heat map and
    the offsets."""
    H, W = masks.shape[1:]
    sem, heat, off = sg.targets(masks, classes, (H, W), 2.0)
    logits = np.full((n_classes + 1, H, W), -10.0, np.float32)
    logits[sem, np.arange(H)[:, None], np.arange(W)] = 10.0
    return np.concatenate([logits, heat[None], off])


def test_targets_point_every_pixel_at_its_centroid():
    masks, classes = _scene(None)
    sem, heat, off = sg.targets(masks, classes, (32, 32), 2.0)
    for m, c in zip(masks, classes, strict=True):
        ys, xs = np.nonzero(m)
        assert (sem[m] == c + 1).all()
        ty = ys + off[0][m] * sg.OFFSET_SCALE_PX
        tx = xs + off[1][m] * sg.OFFSET_SCALE_PX
        np.testing.assert_allclose(ty, ys.mean(), atol=1e-4)
        np.testing.assert_allclose(tx, xs.mean(), atol=1e-4)
    assert (sem[~masks.any(0)] == 0).all() and heat.max() <= 1.0


@pytest.mark.parametrize("score", sg.SCORES)
def test_group_recovers_the_instances_from_a_perfect_output(score):
    masks, classes = _scene(None)
    out = _perfect_output(masks, classes, 3)
    inst = sg.group(out, 3, vote_thresh=5.0, nms_px=5, min_area_px=5, score=score)
    assert len(inst.masks) == 3
    order = [int(np.argmax([(m & g).sum() for g in masks])) for m in inst.masks]
    for m, c, k in zip(inst.masks, inst.classes, order, strict=True):
        np.testing.assert_array_equal(m, masks[k])
        assert c == classes[k]
    # the grouping scores 1.0 under COCOeval, through the RLE round trip
    gt = cp.coco_ground_truth([masks], [classes], ["a", "b", "c"], (32, 32))
    res = cp.coco_results(0, inst.masks, inst.classes, inst.scores)
    assert cp.coco_evaluate(gt, res, "segm")["ap"] == pytest.approx(1.0)
    if score == "votes":  # every pixel votes at its centre: the share near it is 1
        np.testing.assert_allclose(inst.scores, 1.0, atol=1e-6)


def test_group_with_too_few_votes_or_no_foreground_is_empty():
    masks, classes = _scene(None)
    out = _perfect_output(masks, classes, 3)
    sizes = sorted(int(m.sum()) for m in masks)  # 120, 120, 196 pixels
    # a centre needs more votes than the threshold: instances drop out smallest first
    assert len(sg.group(out, 3, sizes[0] - 1.0, 5, 5).masks) == 3
    assert len(sg.group(out, 3, sizes[0] + 1.0, 5, 5).masks) == 1
    assert len(sg.group(out, 3, sizes[-1] + 1.0, 5, 5).masks) == 0
    out[0] = 30.0  # background everywhere
    assert len(sg.group(out, 3, 1.0, 5, 5).masks) == 0
    with pytest.raises(ValueError, match="score"):
        sg.group(out, 3, 1.0, 5, 5, score="area")


def test_vote_map_counts_votes_and_keeps_their_sum():
    rng = np.random.default_rng(0)
    ty, tx = np.full(40, 10.2), np.full(40, 20.7)  # 40 votes at pixel (10, 21)
    acc = sg.vote_map(ty, tx, (32, 32), 1.0)
    assert np.unravel_index(acc.argmax(), acc.shape) == (10, 21)
    assert acc.max() == pytest.approx(40.0, rel=0.05)  # n coincident votes peak at about n
    raw = sg.vote_map(rng.uniform(0, 31, 100), rng.uniform(0, 31, 100), (32, 32), 0.0)
    assert raw.sum() == pytest.approx(100.0) and (raw == np.rint(raw)).all()
    # votes off the image count at the border
    assert sg.vote_map(np.array([-5.0]), np.array([40.0]), (32, 32), 0.0)[0, 31] == 1.0


def test_net_shapes_and_flip_equivariance_of_targets():
    net = sg.SegNet(3, (8, 16, 32))
    y = net(torch.zeros(2, 3, 32, 48))
    assert y.shape == (2, 3 + 4, 32, 48)
    masks, classes = _scene(None)
    _, _, off = sg.targets(masks, classes, (32, 32), 2.0)
    _, _, off_f = sg.targets(masks[:, :, ::-1], classes, (32, 32), 2.0)
    # mirroring the image mirrors the offset field and flips its x sign (what train() does)
    np.testing.assert_allclose(off_f[1], -off[1][:, ::-1], atol=1e-6)
    np.testing.assert_allclose(off_f[0], off[0][:, ::-1], atol=1e-6)


def test_mirrored_pass_is_flip_equivariant_and_keeps_a_perfect_decoding():
    torch.manual_seed(0)
    net = sg.SegNet(2, (8, 16)).eval()
    img = np.random.default_rng(1).integers(0, 255, (2, 16, 24, 3), dtype=np.uint8)
    both = sg.outputs(net, img, flip=True)
    mirrored = sg.outputs(net, img[:, :, ::-1], flip=True)
    # the averaged output of the mirrored image is the mirrored output, its x offset negated
    want = both[..., ::-1].copy()
    want[:, -1] *= -1
    np.testing.assert_allclose(mirrored, want, atol=1e-5)
    plain = sg.outputs(net, img)
    assert not np.allclose(plain, both, atol=1e-4)
    # a net whose every output is a function of the mirror-symmetric truth: the mirrored pass
    # gives the same output, so the same instances
    masks, classes = _scene(None)
    out = _perfect_output(masks, classes, 3)
    flipped = _perfect_output(masks[:, :, ::-1], classes, 3)[..., ::-1].copy()
    flipped[-1] *= -1
    np.testing.assert_allclose((out + flipped) / 2, out, atol=1e-6)


def test_training_lowers_the_loss_and_is_reproducible():
    rng = np.random.default_rng(0)
    imgs, sems, heats, offs = [], [], [], []
    for _ in range(8):
        masks, classes = _scene(rng)
        masks = np.roll(masks, rng.integers(-2, 3), axis=2)
        img = np.full((32, 32, 3), 30, np.uint8)
        for m, c in zip(masks, classes, strict=True):
            img[m] = (80 + 80 * c, 200 - 60 * c, 120)
        s, h, o = sg.targets(masks, classes, (32, 32), 2.0)
        imgs.append(img), sems.append(s), heats.append(h), offs.append(o)
    arrays = [np.stack(a) for a in (imgs, sems, heats, offs)]
    kw = dict(
        n_classes=3,
        steps=40,
        batch=4,
        lr=3e-3,
        seed=1,
        threads=1,
        w_heat=10.0,
        w_offset=1.0,
        widths=(8, 16),
        log_every=10,
    )
    a = sg.train(*arrays, **kw)
    b = sg.train(*arrays, **kw)
    assert a.history[-1]["total"] < 0.5 * a.history[0]["total"]
    assert a.history[-1]["total"] == b.history[-1]["total"]
    with pytest.raises(ValueError, match="at least one"):
        sg.train(*(x[:0] for x in arrays), **kw)
