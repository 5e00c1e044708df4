"""kpwork.kp_baseline: the ORB + depth + LO-RANSAC relative rotation on rendered pairs."""

import numpy as np
import pytest

from kpwork import copypaste as cp
from kpwork import geometry as geo
from kpwork.kp_baseline import BaselineConfig, lift, relative_pose


def test_lift_inverts_the_projection():
    K = cp.intrinsics(96, 30.0)
    P = np.array([[0.01, -0.02, 0.55], [-0.05, 0.03, 0.62]])
    uv = (P @ K.T)[:, :2] / P[:, 2:]
    depth = np.zeros((96, 96), np.float32)
    ui, vi = np.rint(uv).astype(int).T
    depth[vi, ui] = P[:, 2]
    # read at the nearest pixel: exact depth, the point within that pixel's rounding
    got = lift(uv, depth, K)
    np.testing.assert_allclose(got, P, atol=1e-6)


@pytest.fixture(scope="module")
def duck_pair():
    with cp.ObjectRenderer(["duck"], 0.25, 128, 30.0) as r:
        rng = np.random.default_rng(0)
        T_l = cp.sphere_pose(0.6, 30.0, 30.0)
        T_r = cp.sphere_pose(0.6, 45.0, 35.0)
        yield r.K, r.render(0, T_l, rng), r.render(0, T_r, rng)


def test_baseline_recovers_a_small_rotation(duck_pair):
    K, vl, vr = duck_pair
    R, n_in = relative_pose(
        vl.rgb, vl.depth, vl.mask, vr.rgb, vr.depth, vr.mask, K, BaselineConfig()
    )
    T_r_l = geo.inverse(vr.T_world_cam) @ vl.T_world_cam
    assert R is not None and n_in >= 3
    assert geo.rotation_angle_deg(R, T_r_l[:3, :3]) < 5.0


def test_baseline_without_texture_finds_nothing(duck_pair):
    K, vl, vr = duck_pair
    flat = np.full_like(vl.rgb, 128)
    R, n = relative_pose(flat, vl.depth, vl.mask, flat, vr.depth, vr.mask, K, BaselineConfig())
    assert R is None
