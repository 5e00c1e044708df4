"""Joint angles from keypoints: recover synthetic truth, bad input, the CRLB, the alternatives."""

import numpy as np
import pytest

from kpwork import geometry as geo
from kpwork import kinematics as kin
from kpwork import pose, robots
from kpwork.camera import Camera


def _setup(name):
    spec = robots.load_spec(name)
    chain = kin.chain_from_spec(spec)
    T_base_cam = geo.look_at([0.0, -1.3, 0.5], [0.0, 0.0, 0.45])
    cam = Camera(
        K=[[459.3, 0, 319.4], [0, 459.2, 240.3], [0, 0, 1]],
        dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0],
        T_cam_world=geo.inverse(T_base_cam),
    )
    T = cam.T_cam_world @ spec.T_world_base
    return spec, chain, cam, T, kin.ProjectionModel(cam, T, chain)


@pytest.fixture(scope="module", params=["excavator", "panda"])
def setup(request):
    return _setup(request.param)


@pytest.mark.parametrize(
    "kw", [dict(), dict(solver="numpy"), dict(bounds="limits"), dict(loss="huber", f_scale_px=2.0)]
)
def test_exact_keypoints_give_exact_angles(setup, kw):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(0)
    for th in spec.sample_q(rng, 8):
        uv = model(th)[0]
        init = th + np.radians(8.0) * rng.normal(size=chain.dof)
        s = pose.joint_angles(uv, None, cam, T, chain, init, **kw)
        np.testing.assert_allclose(s.theta, th, atol=1e-8)
        assert s.success and s.rms_px < 1e-6 and not s.underdetermined


@pytest.mark.parametrize("fn", [pose.joint_angles_3d, pose.joint_angles_oks])
def test_alternatives_recover_exact_truth_from_a_near_start(setup, fn):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(1)
    for th in spec.sample_q(rng, 5):
        s = fn(model(th)[0], None, cam, T, chain, th + np.radians(1.0) * rng.normal(size=chain.dof))
        np.testing.assert_allclose(s.theta, th, atol=1e-6)


def test_noisy_errors_are_bounded_by_the_crlb_and_cov_is_the_crlb(setup):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(2)
    errs, sds = [], []
    for th in spec.sample_q(rng, 80):
        uv = model(th)[0] + rng.normal(0, 1.0, (chain.n_keypoints, 2))
        s = pose.joint_angles(uv, None, cam, T, chain, th, sigma_px=1.0)
        crlb = pose.joint_crlb(cam, T, chain, th, 1.0)
        errs.append(np.abs(s.theta - th))
        sds.append(np.sqrt(np.diag(crlb)))
        # covariance at the solution ~ the bound at the truth (solution is close)
        np.testing.assert_allclose(np.sqrt(np.diag(s.cov)), sds[-1], rtol=0.2)
    ratio = np.mean(errs) / (np.sqrt(2 / np.pi) * np.mean(sds))
    assert 0.7 < ratio < 1.3  # near-efficient, and not suspiciously better than the bound


def test_numpy_lm_agrees_with_scipy_reference_under_noise(setup):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(3)
    for th in spec.sample_q(rng, 10):
        uv = model(th)[0] + rng.normal(0, 2.0, (chain.n_keypoints, 2))
        init = th + np.radians(5.0) * rng.normal(size=chain.dof)
        a = pose.joint_angles(uv, None, cam, T, chain, init)
        b = pose.joint_angles(uv, None, cam, T, chain, init, solver="numpy")
        np.testing.assert_allclose(b.theta, a.theta, atol=1e-7)
        np.testing.assert_allclose(b.residuals_px, a.residuals_px, atol=1e-5)


def test_bounds_keep_the_solution_inside_the_joint_limits():
    spec, chain, cam, T, model = _setup("excavator")
    th = chain.lower + 0.02  # near the lower limits
    uv = model(th)[0] + np.random.default_rng(4).normal(0, 3.0, (4, 2))
    s = pose.joint_angles(uv, None, cam, T, chain, th + 0.01, bounds="limits")
    assert np.all(s.theta >= chain.lower - 1e-12) and np.all(s.theta <= chain.upper + 1e-12)


def test_hidden_keypoint_that_leaves_a_joint_unseen_is_an_error_naming_it():
    spec, chain, cam, T, model = _setup("excavator")
    th = spec.sample_range.mean(axis=1)
    uv = model(th)[0]
    vis = np.array([True, True, True, False])
    uv[~vis] = np.nan  # invisible rows may be NaN
    with pytest.raises(pose.PoseError, match="under-determined.*joint_4"):
        pose.joint_angles(uv, vis, cam, T, chain, th)
    with pytest.raises(pose.PoseError, match="under-determined"):
        pose.joint_angles(model(th)[0], np.array([False, False, False, True]), cam, T, chain, th)
    # hiding the first keypoint keeps every joint seen: solved, and exact
    vis = np.array([False, True, True, True])
    s = pose.joint_angles(model(th)[0], vis, cam, T, chain, th + 0.05)
    np.testing.assert_allclose(s.theta, th, atol=1e-8)
    assert np.isnan(s.residuals_px[0]).all()


def test_rank_deficient_geometry_is_flagged_underdetermined():
    spec, chain, cam, T, model = _setup("panda")
    # Panda: ee_kp alone moves with all three planar joints; two visible keypoints can give
    # 4 equations for 3 joints yet leave a direction unseen when both lie on one joint axis.
    th = spec.sample_range.mean(axis=1)
    vis = np.array([True, False, False, True])  # base_kp does not move: 2 equations, 3 joints
    with pytest.raises(pose.PoseError):
        pose.joint_angles(model(th)[0], np.array([False, False, False, True]), cam, T, chain, th)
    s = pose.joint_angles(model(th)[0], vis, cam, T, chain, th)
    assert s.underdetermined and np.all(np.isinf(s.cov))


def test_keypoint_behind_the_camera_is_an_error():
    spec, chain, cam, T, model = _setup("excavator")
    th = spec.sample_range.mean(axis=1)
    uv = model(th)[0]
    T_flip = geo.make_transform(geo.exp_so3(np.array([0.0, np.pi, 0.0])), [0, 0, 0]) @ T
    with pytest.raises(pose.PoseError, match="behind the camera"):
        pose.joint_angles(uv, None, cam, T_flip, chain, th)
    with pytest.raises(pose.PoseError, match="behind the camera"):
        pose.joint_crlb(cam, T_flip, chain, th, 1.0)


@pytest.mark.parametrize(
    "uv_shape, init, pattern",
    [
        ((3, 2), None, r"uv must be \(4, 2\)"),
        ((4, 2), [0.0, 0.0], "init must be 4 finite angles"),
    ],
)
def test_bad_shapes_are_named(uv_shape, init, pattern):
    spec, chain, cam, T, model = _setup("excavator")
    init = spec.sample_range.mean(axis=1) if init is None else init
    with pytest.raises(pose.PoseError, match=pattern):
        pose.joint_angles(np.zeros(uv_shape), None, cam, T, chain, init)


def test_visible_keypoint_with_nan_pixels_is_an_error():
    spec, chain, cam, T, model = _setup("excavator")
    th = spec.sample_range.mean(axis=1)
    uv = model(th)[0]
    uv[2] = np.nan
    with pytest.raises(pose.PoseError, match="stick_kp"):
        pose.joint_angles(uv, None, cam, T, chain, th)


def test_tracking_solve_refuses_an_impossible_answer_and_drops_the_outlier():
    spec, chain, cam, T, model = _setup("excavator")
    rng = np.random.default_rng(7)
    margin = 0.2
    lo, hi = chain.lower - margin, chain.upper + margin
    recovered = refused = 0
    for th in spec.sample_q(rng, 40):
        uv = model(th)[0]
        same = pose.track_joint_angles(uv, None, model, th + 0.02, limit_margin_rad=margin)
        np.testing.assert_allclose(same.theta, th, atol=1e-8)  # clean keypoints: plain solve
        bad = uv.copy()
        # not the bucket: without it joint 4 is unobserved
        k = int(rng.integers(chain.n_keypoints - 1))
        bad[k] += rng.normal(0, 120.0, 2)
        try:
            full = pose.joint_angles(bad, None, cam, T, chain, th, solver="numpy", model=model)
        except pose.PoseError:
            continue
        if np.all((full.theta >= lo) & (full.theta <= hi)):
            continue  # this outlier stays within the limits: nothing to refuse
        s = pose.track_joint_angles(bad, None, model, th, limit_margin_rad=margin)
        if s is None:
            refused += 1
            continue
        assert np.all((s.theta >= lo) & (s.theta <= hi))
        recovered += np.allclose(s.theta, th, atol=1e-6)  # the outlier was the one left out
    assert recovered >= 10, (recovered, refused)


# ------------------------------------------------------------------ weighted solves, link errors


def _link_noise(model, th, sigma, rng):
    """Keypoints at ``th`` with Gaussian errors of ``sigma`` (K, 2) along / across each link."""
    F = pose.link_frames(model, th)  # rows along, across: orthonormal, so F^T maps back
    n = rng.normal(size=sigma.shape) * sigma
    return model(th)[0] + np.einsum("kab,ka->kb", F, n)


def test_link_frames_are_orthonormal_and_across_is_the_own_joints_motion(setup):
    spec, chain, cam, T, model = setup
    th = spec.sample_q(np.random.default_rng(4), 1)[0]
    F = pose.link_frames(model, th)
    np.testing.assert_allclose(
        np.einsum("kab,kcb->kac", F, F), np.tile(np.eye(2), (len(F), 1, 1)), atol=1e-12
    )
    for k, j in enumerate(chain.last_joint):
        if j < 0:
            continue
        dq = np.zeros(chain.dof)
        dq[j] = 1e-6
        d = (model(th + dq)[0][k] - model(th - dq)[0][k]) / 2e-6  # finite difference
        np.testing.assert_allclose(abs(F[k, 1] @ d), np.linalg.norm(d), rtol=1e-6)
        assert abs(F[k, 0] @ d) < 1e-6 * np.linalg.norm(d)


def test_whitening_by_the_identity_or_a_scale_changes_only_the_covariance(setup):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(5)
    K = chain.n_keypoints
    for th in spec.sample_q(rng, 4):
        uv = model(th)[0] + rng.normal(0, 2.0, (K, 2))
        for solver in ("scipy", "numpy"):
            a = pose.joint_angles(uv, None, cam, T, chain, th, solver=solver, sigma_px=1.0)
            b = pose.joint_angles(
                uv, None, cam, T, chain, th, solver=solver, sqrt_info=np.tile(np.eye(2), (K, 1, 1))
            )
            c = pose.joint_angles(
                uv,
                None,
                cam,
                T,
                chain,
                th,
                solver=solver,
                sqrt_info=np.tile(np.eye(2) / 3.0, (K, 1, 1)),
            )
            np.testing.assert_allclose(b.theta, a.theta, atol=1e-9)
            np.testing.assert_allclose(c.theta, a.theta, atol=1e-7)
            np.testing.assert_allclose(b.cov, a.cov, rtol=1e-9)
            # sigma 3 px everywhere; relative to the largest entry (c's solve stops 1e-7 rad
            # from a's, which moves a small off-diagonal entry by about 1e-6 of itself)
            np.testing.assert_allclose(
                c.cov, 9.0 * a.cov, rtol=1e-6, atol=1e-6 * np.abs(9.0 * a.cov).max()
            )


def test_weighted_numpy_lm_agrees_with_scipy_and_bad_weights_are_refused(setup):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(6)
    em = pose.LinkErrorModel(np.tile([6.0, 1.0], (chain.n_keypoints, 1)))
    for th in spec.sample_q(rng, 6):
        uv = _link_noise(model, th, em.sigma_px, rng)
        W = em.sqrt_info(model, th)
        a = pose.joint_angles(uv, None, cam, T, chain, th, sqrt_info=W)
        b = pose.joint_angles(uv, None, cam, T, chain, th, solver="numpy", sqrt_info=W)
        np.testing.assert_allclose(b.theta, a.theta, atol=1e-7)
    with pytest.raises(pose.PoseError, match="sqrt_info"):
        pose.joint_angles(uv, None, cam, T, chain, th, sqrt_info=W[:-1])


def test_link_error_model_fits_its_sigmas_and_its_weights_beat_equal_weights(setup):
    spec, chain, cam, T, model = setup
    rng = np.random.default_rng(7)
    K = chain.n_keypoints
    sigma = np.tile([8.0, 1.0], (K, 1))  # found well across each link, badly along it
    qs = spec.sample_q(rng, 300)
    uv = np.array([_link_noise(model, q, sigma, rng) for q in qs])
    em = pose.LinkErrorModel.fit(model, qs, uv, np.ones((len(qs), K), bool))
    moved = chain.last_joint >= 0
    np.testing.assert_allclose(em.sigma_px[moved], sigma[moved], rtol=0.15)
    e_eq, e_w = [], []
    for q, u in zip(qs[:80], uv[:80], strict=True):
        e_eq.append(np.abs(pose.joint_angles(u, None, cam, T, chain, q).theta - q))
        e_w.append(
            np.abs(
                pose.joint_angles(u, None, cam, T, chain, q, sqrt_info=em.sqrt_info(model, q)).theta
                - q
            )
        )
    assert np.mean(e_w) < 0.8 * np.mean(e_eq)
    with pytest.raises(ValueError, match="never visible"):
        pose.LinkErrorModel.fit(model, qs[:3], uv[:3], np.zeros((3, K), bool))
