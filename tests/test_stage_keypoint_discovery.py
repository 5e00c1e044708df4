"""kpwork.stages.keypoint_discovery: setup checks, pairs, ablation configs, occluded pairs."""

import numpy as np
import pytest
import torch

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


def test_the_oracle_recovers_the_rotation_of_rendered_pairs_and_identity_does_not(S):
    pairs = kd.render_pairs(S, 3, np.random.default_rng(2))
    ps = kd.pair_set(S, pairs)
    # true surface points through the crops and the net's read-out: the geometry is exact
    assert kd.oracle_study(S, pairs, ps, 0).max() < 0.1
    # answering no rotation scores each pair's true rotation angle, a large one here
    ident = kd.identity_error_deg(ps)
    angles = [
        np.degrees(np.arccos(np.clip((np.trace(T[:3, :3]) - 1) / 2, -1, 1))) for T in ps.T_R_L
    ]
    np.testing.assert_allclose(ident, angles, atol=1e-6)
    assert np.median(ident) > 5.0
    sub = kd.every(ps, 2)
    assert len(sub) == 2 and np.array_equal(sub.T_R_L, ps.T_R_L[::2])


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


def test_unknown_segmenter_score_is_refused():
    P = params.load(STEM, profile="smoke")
    values = {**P.as_dict(), "seg_scores": ["votes", "area"]}
    with pytest.raises(ValueError, match="area"):
        kd.setup(params.validate(STEM, values))


def test_ablations_are_set_beside_the_spread_of_the_seeds():
    import pandas as pd

    rows = {
        "table8": [30.0, 0.5, 0.01, 9.0],
        "table8_seed1": [32.0, 0.52, 0.011, 9.0],
        "table8_seed2": [31.0, 0.51, 0.012, 10.0],
        "no_depth": [31.5, 0.9, 0.0105, 9.0],
    }
    tab = pd.DataFrame.from_dict(rows, orient="index", columns=list(kd.SPREAD_COLUMNS))
    out = kd.against_seeds(tab, ["table8", "table8_seed1", "table8_seed2"])
    # rotation 31.5 against 31 +- 1 (sd): within; pose 0.9 against 0.51 +- 0.01: beyond
    assert out.loc["no_depth", "rot_err_deg_median vs spread"] == "within"
    assert out.loc["no_depth", "val_pose vs spread"] == "beyond"
    assert out.loc["no_depth", "rot_err_deg_median - seeds"] == pytest.approx(0.5)
    assert (out.loc["table8_seed1"].filter(like="vs spread") == "seed").all()
    one = kd.against_seeds(tab, ["table8"])
    assert one.loc["no_depth", "val_pose vs spread"] == "no spread"


def test_kp_runs_hold_the_seeds_and_every_ablation(S):
    runs = kd.kp_runs(S.P)
    seeds = [n for n in runs if n.startswith("table8")]
    assert len(seeds) == S.P.kp_seeds
    assert sorted(seed for _, seed in (runs[n] for n in seeds)) == list(
        range(S.P.seed, S.P.seed + S.P.kp_seeds)
    )
    assert set(kd.ABLATIONS) <= set(runs)
    assert all(runs[n][1] == S.P.seed for n in kd.ABLATIONS)


def test_trainings_do_not_depend_on_the_worker_count(S):
    from dataclasses import replace

    rng = np.random.default_rng(3)
    comps = kd.copy_paste(S, kd.render_views(S, 2, rng), 4, rng)
    ps = kd.pair_set(S, kd.render_pairs(S, 2, rng))
    P1 = params.validate(STEM, {**S.P.as_dict(), "kp_seeds": 2, "train_workers": 1})
    P2 = params.validate(STEM, {**S.P.as_dict(), "kp_seeds": 2, "train_workers": 2})
    a_seg, a_kp = kd.train_all(replace(S, P=P1), comps, ps)
    b_seg, b_kp = kd.train_all(replace(S, P=P2), comps, ps)
    assert list(a_kp) == list(b_kp)
    for a, b in [(a_seg, b_seg), *((a_kp[n], b_kp[n]) for n in a_kp)]:
        sa, sb = a.net.state_dict(), b.net.state_dict()
        assert all(torch.equal(sa[k], sb[k]) for k in sa)
    # the seeds differ: Table 8's two seeds are two different nets
    s0, s1 = a_kp["table8"].net.state_dict(), a_kp["table8_seed1"].net.state_dict()
    assert not all(torch.equal(s0[k], s1[k]) for k in s0)
