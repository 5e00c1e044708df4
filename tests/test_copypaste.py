"""kpwork.copypaste: object renders, Algorithm 1's compositing and the COCO round trip."""

import numpy as np
import pytest

from kpwork import copypaste as cp
from kpwork import geometry as geo


@pytest.fixture(scope="module")
def renderer():
    with cp.ObjectRenderer(["duck", "lego"], 0.25, 64, 30.0) as r:
        yield r


def test_unknown_object_is_named():
    with pytest.raises(ValueError, match="'spoon'"):
        cp.object_file("spoon")
    with pytest.raises(ValueError, match="random_99999"):
        cp.object_file("random_99999")


def test_sphere_pose_faces_origin():
    T = cp.sphere_pose(0.6, 30.0, 40.0)
    assert np.linalg.norm(T[:3, 3]) == pytest.approx(0.6)
    # the optical axis (camera z) points at the origin
    assert T[:3, 2] @ (-T[:3, 3] / 0.6) == pytest.approx(1.0)
    assert T[2, 3] == pytest.approx(0.6 * np.sin(np.radians(40.0)))


def test_render_depth_and_mask_agree_with_the_object_sphere(renderer):
    rng = np.random.default_rng(0)
    T = cp.sphere_pose(0.6, 10.0, 30.0)
    v = renderer.render(0, T, rng)
    assert v.mask.sum() > 200 and not v.mask[0].any()  # object in view, border free
    d = v.depth[v.mask]
    # every surface point lies inside the object's sphere (radius = diameter / 2)
    assert d.min() > 0.6 - 0.125 - 1e-3 and d.max() < 0.6 + 0.125 + 1e-3
    # the object's box centre is at the origin: the mask centroid lies near the image centre
    ys, xs = np.nonzero(v.mask)
    assert abs(xs.mean() - 31.5) < 8 and abs(ys.mean() - 31.5) < 8


def test_render_point_projects_where_depth_says(renderer):
    """A pixel's depth unprojected to the world lands within the object's sphere, and projected
    back through the camera on the same pixel; renderer.K agrees with the camera's."""
    rng = np.random.default_rng(1)
    T = cp.sphere_pose(0.6, 200.0, 20.0)
    v = renderer.render(1, T, rng)
    cam = renderer.camera(T)
    ys, xs = np.nonzero(v.mask)
    uv = np.stack([xs, ys], 1).astype(float)[::37]
    P_w = cam.unproject(uv, v.depth[ys, xs][::37])
    assert np.linalg.norm(P_w, axis=1).max() < 0.125 + 1e-3
    np.testing.assert_allclose(cam.project(P_w), uv, atol=1e-6)
    np.testing.assert_allclose(
        geo.transform_points(geo.inverse(T), P_w) @ renderer.K.T,
        np.c_[uv, np.ones(len(uv))] * v.depth[ys, xs][::37, None],
        atol=1e-9,
    )


def _view(mask, cls, value):
    rgb = np.zeros(mask.shape + (3,), np.uint8)
    rgb[mask] = value
    return cp.View(
        rgb=rgb, depth=np.zeros(mask.shape, np.float32), mask=mask, T_world_cam=np.eye(4), cls=cls
    )


def test_paste_occludes_earlier_masks():
    H = W = 32
    m0 = np.zeros((H, W), bool)
    m0[4:20, 4:20] = True
    canvas = _view(m0, 0, 50).rgb.copy()
    masks = [m0.copy()]
    m1 = np.zeros((H, W), bool)
    m1[0:8, 0:8] = True
    new = cp.paste(canvas, masks, _view(m1, 1, 200).rgb, m1, 1.0, 10, 10)
    assert new.sum() == 64 and new[10:18, 10:18].all()
    assert not (masks[0] & new).any()
    assert masks[0].sum() == 256 - 64  # the pasted 8x8 lies wholly on instance 0
    assert (canvas[new] == 200).all() and (canvas[masks[0]] == 50).all()


def test_paste_scales_and_clips_at_the_border():
    m = np.zeros((20, 20), bool)
    m[5:15, 5:15] = True
    canvas = np.zeros((20, 20, 3), np.uint8)
    out = cp.paste(canvas, [], _view(m, 0, 9).rgb, m, 2.0, 10, 10)  # 20x20 at (10, 10)
    assert out.sum() == 100 and out[10:, 10:].all()


def test_composite_drops_hidden_instances():
    rng = np.random.default_rng(0)
    big = np.ones((16, 16), bool)
    small = np.zeros((16, 16), bool)
    small[2:6, 2:6] = True
    # the background's instance is covered wholly by a full-size paste: dropped
    c = cp.composite([_view(small, 0, 1), _view(big, 1, 2)], rng, (1.0, 1.0), 1)
    assert list(c.classes) == [1] and c.masks.shape == (1, 16, 16) and c.masks[0].all()


def test_rle_round_trip_and_coco_perfect_score():
    rng = np.random.default_rng(3)
    masks, classes = [], []
    for _ in range(4):
        ms = np.zeros((3, 40, 40), bool)
        for k in range(3):
            y, x = rng.integers(0, 30, 2)
            ms[k, y : y + 9, x : x + 7] = True
        ms[1] &= ~ms[2]
        ms[0] &= ~(ms[1] | ms[2])
        masks.append(ms)
        classes.append(rng.integers(0, 2, 3))
    for m in masks[0]:
        np.testing.assert_array_equal(cp.decode(cp.encode(m)), m)
    gt = cp.coco_ground_truth(masks, classes, ["a", "b"], (40, 40))
    ann = gt["annotations"][0]
    assert ann["area"] == masks[0][0].sum()
    ys, xs = np.nonzero(masks[0][0])
    assert ann["bbox"] == [xs.min(), ys.min(), xs.max() - xs.min() + 1, ys.max() - ys.min() + 1]
    res = [
        r
        for i, (m, c) in enumerate(zip(masks, classes, strict=True))
        for r in cp.coco_results(i, m, c, np.ones(len(c)))
    ]
    for kind in ("segm", "bbox"):
        assert cp.coco_evaluate(gt, res, kind)["ap"] == pytest.approx(1.0)
    # one instance's mask shifted by 3 px: segm AP drops below 1, the others hold
    shifted = [dict(r) for r in res]
    m = np.roll(masks[0][0], 3, axis=1)
    shifted[0] = cp.coco_results(0, m[None], classes[0][:1], np.ones(1))[0]
    assert cp.coco_evaluate(gt, shifted, "segm")["ap"] < 1.0
    assert cp.coco_evaluate(gt, [], "segm")["ap"] == 0.0
    with pytest.raises(ValueError, match="keypoints"):
        cp.coco_evaluate(gt, res, "keypoints")
