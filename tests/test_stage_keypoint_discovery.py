"""kpwork.stages.keypoint_discovery: setup checks, pairs, ablation configs, occluded pairs."""

import numpy as np
import pytest

from kpwork import params
from kpwork.stages import keypoint_discovery as kd

STEM = "09_keypoint_discovery"


@pytest.fixture(scope="module")
def S():
    P = params.load(STEM, profile="smoke")
    s = kd.setup(P)
    yield s
    s.renderer.close()


def test_keypoint_classes_must_be_segmentation_classes():
    P = params.load(STEM, profile="smoke")
    values = {**P.as_dict(), "kp_classes": "teddy"}
    with pytest.raises(ValueError, match="teddy"):
        kd.setup(params.validate(STEM, values))


def test_pairs_know_their_relative_pose_and_class(S):
    rng = np.random.default_rng(0)
    pairs = kd.render_pairs(S, 2, rng)
    ps = kd.pair_set(S, pairs)
    assert ps.images.shape == (2, 2, S.P.kp_input_px, S.P.kp_input_px, 3)
    assert (ps.cls == 0).all()  # the first keypoint class, whatever its segmentation index
    for (vl, vr), T in zip(pairs, ps.T_R_L, strict=True):
        # a world point seen from L, moved by T_R_L, is the same point seen from R
        P_w = np.array([0.03, -0.02, 0.05, 1.0])
        np.testing.assert_allclose(
            T @ np.linalg.inv(vl.T_world_cam) @ P_w, np.linalg.inv(vr.T_world_cam) @ P_w, atol=1e-12
        )
    np.testing.assert_allclose(ps.centre_m, S.P.camera_radius_m, rtol=1e-6)
    # the masked input has no background left
    assert (ps.images[0, 0][ps.masks[0, 0].repeat(4, 0).repeat(4, 1) == 0] == 0).all()


def test_segmenter_masks_replace_the_renders(S):
    pairs = kd.render_pairs(S, 1, np.random.default_rng(1))
    empty = [(np.zeros_like(p[0].mask), np.zeros_like(p[1].mask)) for p in pairs]
    ps = kd.pair_set(S, pairs, empty)
    assert ps.images.max() == 0 and ps.masks.max() == 0


def test_ablations_change_one_thing_each(S):
    P = S.P
    base = kd.loss_config(P, {})
    assert (base.pose, base.con, base.sep, base.sill, base.variance, base.depth) == (
        P.loss_pose,
        P.loss_con,
        P.loss_sep,
        P.loss_sill,
        P.loss_variance,
        P.loss_depth,
    )
    assert kd.loss_config(P, kd.ABLATIONS["no_depth"]).depth == 0.0
    assert kd.loss_config(P, kd.ABLATIONS["no_sep"]).sep == 0.0
    assert kd.loss_config(P, kd.ABLATIONS["noise_small"]).noise == P.pose_noise_small
    assert kd.loss_config(P, kd.ABLATIONS["occlusion_aug"]) == base


def test_occluded_pairs_lose_a_quarter_of_each_object(S):
    ps = kd.pair_set(S, kd.render_pairs(S, 2, np.random.default_rng(2)))
    occ = kd.occluded(ps, 0)
    before = (ps.images.max(-1) > 0).sum((2, 3))
    after = (occ.images.max(-1) > 0).sum((2, 3))
    frac = 1 - after / before
    assert (frac > 0.05).all() and (frac < 0.5).all()
    np.testing.assert_array_equal(occ.masks, ps.masks)  # the silhouette target is kept
