"""kpwork.keypointnet: Procrustes, the seed's losses on synthetic truth, keypoint read-out."""

import numpy as np
import pycolmap
import pytest
import torch
from scipy.spatial.transform import Rotation

from kpwork import geometry as geo
from kpwork import keypointnet as kn
from kpwork.copypaste import intrinsics


def _rigid(rng):
    R = Rotation.random(random_state=int(rng.integers(1 << 30))).as_matrix()
    return geo.make_transform(R, rng.normal(0, 0.1, 3))


def test_procrustes_recovers_a_known_rotation_and_agrees_with_pycolmap():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(5, 10, 3))
    T = np.stack([_rigid(rng) for _ in range(5)])
    B = np.einsum("nij,nkj->nki", T[:, :3, :3], A) + T[:, None, :3, 3]
    R, t = kn.procrustes(torch.from_numpy(A), torch.from_numpy(B))
    np.testing.assert_allclose(R.numpy(), T[:, :3, :3], atol=1e-10)
    np.testing.assert_allclose(t.numpy(), T[:, :3, 3], atol=1e-10)
    noisy = B + rng.normal(0, 0.05, B.shape)
    R, _ = kn.procrustes(torch.from_numpy(A), torch.from_numpy(noisy))
    for n in range(5):
        ref = pycolmap.estimate_rigid3d(A[n], noisy[n]).rotation.matrix()
        np.testing.assert_allclose(R[n].numpy(), ref, atol=1e-8)
        assert np.linalg.det(R[n].numpy()) == pytest.approx(1.0)


def test_procrustes_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    A = torch.from_numpy(rng.normal(size=(1, 6, 3))).requires_grad_()
    B = torch.from_numpy(rng.normal(size=(1, 6, 3))).requires_grad_()
    assert torch.autograd.gradcheck(
        lambda a, b: kn.procrustes(a, b)[0], (A, B), eps=1e-6, atol=1e-5
    )


def test_angular_distance_is_the_geodesic_angle():
    rng = np.random.default_rng(2)
    Ra = np.stack([_rigid(rng)[:3, :3] for _ in range(20)])
    Rb = np.stack([_rigid(rng)[:3, :3] for _ in range(20)])
    got = np.degrees(kn.angular_distance(torch.from_numpy(Ra), torch.from_numpy(Rb)).numpy())
    want = [geo.rotation_angle_deg(a, b) for a, b in zip(Ra, Rb, strict=True)]
    np.testing.assert_allclose(got, want, atol=1e-4)


def _consistent_pair(rng, K, n=10):
    """Keypoints of two views of the same 3D points, and the pair's T_R_L."""
    X_l = np.c_[rng.uniform(-0.08, 0.08, (n, 2)), rng.uniform(0.5, 0.7, n)]
    T = geo.make_transform(Rotation.from_rotvec([0.1, 0.5, -0.05]).as_matrix(), [-0.3, 0.02, 0.1])
    X_r = geo.transform_points(T, X_l)

    def kp(X):
        X = torch.from_numpy(X).float()[None]
        uv = kn.project(X, torch.from_numpy(K).float())
        return kn.Keypoints(uv, X[..., 2], X, torch.full((1, n, 4, 4), 1 / 16), torch.zeros(1, n))

    return kp(X_l), kp(X_r), torch.from_numpy(T).float()[None]


def test_multiview_and_pose_losses_vanish_for_consistent_keypoints():
    K = intrinsics(96, 30.0)
    kl, kr, T = _consistent_pair(np.random.default_rng(3), K)
    cfg = kn.LossConfig(noise=0.0)
    m = torch.ones(1, 4, 4)
    terms = kn.losses(
        kl,
        kr,
        T,
        torch.from_numpy(K).float(),
        96,
        m,
        m,
        torch.tensor([0.6]),
        torch.tensor([0.2]),
        cfg,
    )
    assert float(terms["con"]) < 1e-10
    assert float(terms["pose"]) < 1e-3
    assert float(terms["depth"]) == 0.0  # every depth within 0.6 +- 0.2
    assert float(terms["sill"]) < 1e-6  # all mass inside a full mask
    # a keypoint moved by 5 px in R: L -> R sees it (R -> L reads R's 3D points), in
    # half-image units squared, averaged over the 10 keypoints and the two directions
    kr.uv[0, 0, 0] += 5.0
    terms = kn.losses(
        kl,
        kr,
        T,
        torch.from_numpy(K).float(),
        96,
        m,
        m,
        torch.tensor([0.6]),
        torch.tensor([0.2]),
        cfg,
    )
    assert float(terms["con"]) == pytest.approx((5 / 48) ** 2 / 10 / 2, rel=1e-4)


def test_separation_and_depth_loss_values():
    X = torch.tensor([[[0.0, 0, 0.6], [0.02, 0, 0.6]]])
    # one pair 2 cm apart: delta 0.001 m^2 - 0.0004 m^2, the same for both orders
    assert float(kn.separation(X, 0.001)) == pytest.approx(0.0006, rel=1e-5)
    assert float(kn.separation(X, 0.0001)) == 0.0
    z = torch.tensor([[0.6, 0.95, 0.2]])
    got = kn.depth_loss(z, torch.tensor([0.6]), torch.tensor([0.25]))
    assert float(got) == pytest.approx((0.35**2 - 0.0625) + (0.4**2 - 0.0625), rel=1e-5)


def test_keypoints_read_the_peak_cell_and_its_depth():
    K = torch.from_numpy(intrinsics(96, 30.0)).float()
    logits = torch.full((1, 2, 16, 16), -50.0)
    logits[0, 0, 3, 7] = 50.0
    logits[0, 1, 12, 0] = 50.0
    depth = torch.full((1, 2, 16, 16), 0.55)
    kp = kn.keypoints(logits, depth, K, 96)
    centres = kn.cell_centres_px(16, 96)
    np.testing.assert_allclose(kp.uv[0, 0].numpy(), [centres[7], centres[3]], atol=1e-4)
    np.testing.assert_allclose(kp.uv[0, 1].numpy(), [centres[0], centres[12]], atol=1e-4)
    assert centres[0] == pytest.approx(2.5) and centres[-1] == pytest.approx(92.5)
    np.testing.assert_allclose(kp.z.numpy(), 0.55, atol=1e-6)
    np.testing.assert_allclose(kn.project(kp.X, K).numpy(), kp.uv.numpy(), atol=1e-3)
    assert float(kp.spread.max()) < 1e-6


def test_net_output_shapes_and_class_heads():
    net = kn.KeypointNet(2, 3, width=16).eval()
    x = torch.rand(2, 3, 64, 64)
    logits, depth = net(x, torch.tensor([0, 2]))
    assert logits.shape == (2, 2, 16, 16) and depth.shape == (2, 2, 16, 16)
    # each class has its own head: the same image read as class 2 gives what class 2's did
    l2, _ = net(x[1:], torch.tensor([2]))
    l0, _ = net(x[1:], torch.tensor([0]))
    torch.testing.assert_close(l2[0], logits[1])
    assert not torch.allclose(l0[0], logits[1])


def test_occlusion_blanks_a_quarter_of_the_object_box():
    rng = np.random.default_rng(0)
    x = torch.zeros(4, 3, 32, 32)
    x[:, :, 8:24, 4:28] = 1.0
    mask = x[:, 0] > 0
    assert torch.equal(kn.occlude(x, mask, rng, 0.0), x)
    y = kn.occlude(x, mask, rng, 1.0)
    blank = (x[:, 0] - y[:, 0]).sum((1, 2))
    np.testing.assert_allclose(blank.numpy(), 8 * 12)  # half by half of the 16 x 24 box
    assert torch.equal(y[:, :, :8], x[:, :, :8])  # nothing outside the box changed


def test_distinct_count_merges_coincident_points():
    rng = np.random.default_rng(4)
    X = rng.uniform(-0.1, 0.1, (10, 3))
    X[1] = X[0] + 0.001
    X[2] = X[0] - 0.002
    assert kn.distinct_count(X, 0.005) == 8
    assert kn.distinct_count(X, 1e-5) == 10


def test_crop_maps_input_pixels_back_to_the_capture():
    mask = np.zeros((96, 96), bool)
    mask[30:50, 40:70] = True
    rgb = np.zeros((96, 96, 3), np.uint8)
    rgb[35, 50] = 255  # a dot on the object
    rgb[10, 10] = 255  # and one off it, which the mask removes
    img, box = kn.masked_input(rgb, mask, 64, margin=0.1)
    x0, y0, s = box
    assert s == pytest.approx(30 * 1.2 / 64)
    assert x0 <= 40 and x0 + 64 * s >= 70 and y0 <= 30 and y0 + 64 * s >= 50
    i, j = np.unravel_index(img[..., 0].argmax(), img.shape[:2])
    # input pixel (i, j)'s centre is captured pixel x0 + s (j + 0.5) - 0.5
    assert abs(x0 + s * (j + 0.5) - 0.5 - 50) <= s and abs(y0 + s * (i + 0.5) - 0.5 - 35) <= s
    # a keypoint map peaked at one cell reads that cell's centre through the same box
    logits = torch.full((1, 1, 16, 16), -50.0)
    logits[0, 0, 5, 9] = 50.0
    K = torch.from_numpy(intrinsics(96, 30.0)).float()
    kp = kn.keypoints(logits, torch.full((1, 1, 16, 16), 0.6), K, 96, torch.from_numpy(box)[None])
    want = [x0 + s * (9.5 * kn.STRIDE) - 0.5, y0 + s * (5.5 * kn.STRIDE) - 0.5]
    np.testing.assert_allclose(kp.uv[0, 0].numpy(), want, atol=1e-4)
    # the cell shares cover the crop: the object fills the middle cells
    share = kn.cell_share(mask, 16, box)
    assert share[8, 8] == pytest.approx(1.0) and share[0, 0] == 0.0
    # an empty mask reads the whole image, as the uncropped input does
    np.testing.assert_allclose(kn.crop_box(np.zeros_like(mask), 64, 0.1), kn.full_box(96, 64))
    whole, wbox = kn.masked_input(rgb, mask, 64)
    np.testing.assert_allclose(wbox, kn.full_box(96, 64))
    assert whole.shape == (64, 64, 3)


def test_keypoints_of_true_points_through_the_crops_recover_the_rotation():
    # the oracle of the read-out: 3D points seen by two cameras, written as maps in each
    # view's crop (maps_at) and read back by keypoints(), give Procrustes the true rotation
    rng = np.random.default_rng(5)
    K = intrinsics(96, 30.0)
    X_l = np.concatenate(
        [rng.uniform(-0.05, 0.05, (3, 10, 2)), rng.uniform(0.55, 0.65, (3, 10, 1))], -1
    )
    T = np.stack(
        [
            geo.make_transform(
                Rotation.from_rotvec(rng.normal(0, 0.4, 3)).as_matrix(), rng.normal(0, 0.02, 3)
            )
            for _ in range(3)
        ]
    )
    X_r = np.einsum("nij,nkj->nki", T[:, :3, :3], X_l) + T[:, None, :3, 3]
    kps = []
    for X in (X_l, X_r):
        uv = X[..., :2] / X[..., 2:] * K[0, 0] + K[0, 2]
        lo, hi = uv.min(1), uv.max(1)
        side = 1.4 * (hi - lo).max(1)
        box = np.c_[(lo + hi) / 2 - side[:, None] / 2, side / 64].astype(np.float32)
        logits, depth = kn.maps_at(uv, X[..., 2], box, 16)
        kp = kn.keypoints(logits, depth, torch.from_numpy(K).float(), 96, torch.from_numpy(box))
        np.testing.assert_allclose(kp.uv.numpy(), uv, atol=0.01)
        kps.append(kp.X.double())
    R, _ = kn.procrustes(*kps)
    err = np.degrees(kn.angular_distance(R, torch.from_numpy(T[:, :3, :3])).numpy())
    assert err.max() < 0.05
