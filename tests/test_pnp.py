import numpy as np
import pytest

from kpwork import docking as dk
from kpwork import geometry as geo
from kpwork import pnp


@pytest.fixture
def c920():
    return dk.c920(935.0, 933.0, 482.0, 357.5, (0.08, -0.2, 0.001, -0.0005, 0.0))


def _view(camera, target, kind, lateral=0.2, rng_m=0.8):
    T_wb = dk.T_world_base(lateral, rng_m, dk.facing_yaw(lateral, rng_m))
    return dk.projected_views(target, camera, dk.T_base_cam(0.45), [("v", T_wb)], kind)[0]


@pytest.mark.parametrize("which", ["raised", "coplanar"])
@pytest.mark.parametrize(
    "method",
    [
        "iterative",
        "iterative_guess",
        "epnp",
        "p3p",
        "ap3p",
        "sqpnp",
        "ippe",
        "colmap",
        "recommended",
    ],
)
def test_every_method_recovers_noiseless_truth(c920, method, which):
    target = dk.Target() if which == "raised" else dk.Target().coplanar()
    if method == "ippe" and which == "raised":
        pytest.skip("IPPE is for coplanar points (its refusal is tested below)")
    v = _view(c920, target, "corners")
    # P3P / AP3P: seed 004's four (upper-left and lower-right of the two upper logos)
    sel = [0, 2, 4, 6] if method in ("p3p", "ap3p") else slice(None)
    P, uv = v.P_obj[sel], v.uv[sel]
    r = pnp.solve_pnp(P, uv, c920, method, T_init=v.T_cam_board)
    assert r.in_front and r.n_points == len(P)
    assert np.abs(r.T_cam_obj - v.T_cam_board).max() < 1e-6
    assert r.reproj_rms_px < 1e-5


def test_opencv_and_colmap_agree_with_noise(c920, rng):
    v = _view(c920, dk.Target(), "corners")
    for _ in range(5):
        uv = v.uv + rng.normal(scale=1.0, size=v.uv.shape)
        a = pnp.solve_pnp(v.P_obj, uv, c920, "recommended")
        b = pnp.solve_colmap(v.P_obj, uv, c920)
        # both minimise the same reprojection error: same optimum to well below the noise
        assert np.abs(a.T_cam_obj[:3, 3] - b.T_cam_obj[:3, 3]).max() < 2e-4
        assert abs(a.reproj_rms_px - b.reproj_rms_px) < 1e-3


def test_colmap_pixel_centre_convention(c920):
    cam = c920.copy(dist=np.zeros(5))
    v = _view(cam, dk.Target(), "corners")
    r = pnp.solve_colmap(v.P_obj, v.uv, cam)
    assert np.abs(r.T_cam_obj - v.T_cam_board).max() < 1e-8
    # without the half-pixel shift COLMAP would see every point half a pixel off
    import pycolmap

    ans = pycolmap.estimate_and_refine_absolute_pose(v.uv, v.P_obj, pnp.colmap_camera(cam))
    T = np.eye(4)
    T[:3] = np.asarray(ans["cam_from_world"].matrix())
    assert np.abs(T[:3, 3] - v.T_cam_board[:3, 3]).max() > 1e-4


def test_point_reflected_twin_reprojects_exactly_for_coplanar_points(c920):
    v = _view(c920, dk.Target().coplanar(), "corners")
    twin = pnp.point_reflected_twin(v.T_cam_board)
    assert pnp.is_point_reflected(twin, v.P_obj) and not pnp.is_point_reflected(
        v.T_cam_board, v.P_obj
    )
    assert pnp.reprojection_rms_px(c920, twin, v.P_obj, v.uv) < 1e-9
    vr = _view(c920, dk.Target(), "corners")  # raised logo: the twin no longer fits
    assert (
        pnp.reprojection_rms_px(c920, pnp.point_reflected_twin(vr.T_cam_board), vr.P_obj, vr.uv)
        > 0.3
    )


def test_nan_poses_from_opencv_become_an_error(c920):
    # OpenCV's P3P returns a NaN pose for the four corners of one logo seen here
    v = _view(c920, dk.Target(), "corners")
    with pytest.raises(pnp.PnPError, match=r"p3p: OpenCV found no finite pose from 4 points"):
        pnp.solve_pnp(v.P_obj[:4], v.uv[:4], c920, "p3p")


def test_opencv_init_criterion():
    assert pnp.opencv_iterative_init(dk.Target().coplanar().object_points("box"))[0] == "homography"
    assert pnp.opencv_iterative_init(dk.Target().object_points("box"))[0] == "dlt"


def test_recommended_never_returns_a_pose_behind_the_camera(c920, rng):
    # the raised target with ITERATIVE flips often at 2 px; the recommended estimator must not
    v = _view(c920, dk.Target(), "box", lateral=0.4, rng_m=1.3)
    flips_it = 0
    for _ in range(60):
        uv = v.uv + rng.normal(scale=2.0, size=v.uv.shape)
        r = pnp.solve_pnp(v.P_obj, uv, c920, "recommended")
        assert r.in_front and not pnp.is_point_reflected(r.T_cam_obj, v.P_obj)
        flips_it += pnp.is_point_reflected(
            pnp.solve_pnp(v.P_obj, uv, c920, "iterative").T_cam_obj, v.P_obj
        )
    assert flips_it > 0  # the failure the recommended estimator exists to avoid is real here


def test_projection_jacobian_matches_finite_differences(c920):
    v = _view(c920, dk.Target(), "corners")
    J = pnp.projection_jacobian(c920, v.T_cam_board, v.P_obj)
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        up = c920.project_cam(geo.transform_points(geo.exp_se3(e) @ v.T_cam_board, v.P_obj))
        um = c920.project_cam(geo.transform_points(geo.exp_se3(-e) @ v.T_cam_board, v.P_obj))
        np.testing.assert_allclose(J[:, j], ((up - um) / (2 * h)).ravel(), rtol=1e-5, atol=1e-4)


def test_crlb_matches_monte_carlo_of_an_efficient_estimator(c920):
    rng = np.random.default_rng(7)
    target = dk.Target()
    Tbc = dk.T_base_cam(0.45)
    v = _view(c920, target, "corners", lateral=0.1, rng_m=0.7)
    sigma = 0.5
    bound = dk.docking_crlb(c920, v, target, Tbc, sigma)
    est = []
    for _ in range(1500):
        uv = v.uv + rng.normal(scale=sigma, size=v.uv.shape)
        r = pnp.solve_pnp(v.P_obj, uv, c920, "recommended")
        est.append(dk.docking_from_estimate(r.T_cam_obj, target, Tbc) - v.docking_true)
    rmse = np.sqrt(np.mean(np.square(est), axis=0))
    # maximum likelihood at small noise is efficient: RMSE within 10 % of the bound
    np.testing.assert_allclose(rmse / bound, 1.0, atol=0.1)


@pytest.mark.parametrize(
    "method, n, pattern",
    [
        ("epnp", 3, r"epnp needs at least 4 points, got 3"),
        ("p3p", 6, r"p3p needs exactly 4 points, got 6"),
        ("ap3p", 5, r"ap3p needs exactly 4 points, got 5"),
        ("sqpnp", 2, r"sqpnp needs at least 3 points, got 2"),
        ("recommended", 3, r"recommended needs at least 4 points, got 3"),
        ("colmap", 3, r"colmap needs at least 4 points, got 3"),
    ],
)
def test_too_few_points_name_method_and_count(c920, method, n, pattern):
    v = _view(c920, dk.Target(), "corners")
    with pytest.raises(pnp.PnPError, match=pattern):
        pnp.solve_pnp(v.P_obj[:n], v.uv[:n], c920, method)


def test_bad_inputs_raise_clear_errors(c920):
    v = _view(c920, dk.Target(), "corners")
    with pytest.raises(pnp.PnPError, match=r"epnp: 12 object points but 11 image points"):
        pnp.solve_pnp(v.P_obj, v.uv[:11], c920, "epnp")
    uv = v.uv.copy()
    uv[3, 0] = np.nan
    with pytest.raises(pnp.PnPError, match=r"sqpnp: 1 of 12 correspondences hold NaN"):
        pnp.solve_pnp(v.P_obj, uv, c920, "sqpnp")
    line = np.stack([np.linspace(0, 0.2, 6), np.zeros(6), np.zeros(6)], axis=1)
    with pytest.raises(pnp.PnPError, match=r"iterative: the 6 object points are collinear"):
        pnp.solve_pnp(line, v.uv[:6], c920, "iterative")
    with pytest.raises(pnp.PnPError, match=r"ippe needs coplanar object points; the 12 given"):
        pnp.solve_pnp(v.P_obj, v.uv, c920, "ippe")
    with pytest.raises(pnp.PnPError, match=r"iterative: 5 non-coplanar points; .* at least 6"):
        pnp.solve_pnp(v.P_obj[[0, 1, 2, 4, 5]], v.uv[[0, 1, 2, 4, 5]], c920, "iterative")
    with pytest.raises(pnp.PnPError, match=r"unknown PnP method 'dls'"):
        pnp.solve_pnp(v.P_obj, v.uv, c920, "dls")
    with pytest.raises(pnp.PnPError, match=r"iterative_guess needs T_init"):
        pnp.solve_pnp(v.P_obj, v.uv, c920, "iterative_guess")


def test_recommended_covariance_matches_monte_carlo(c920):
    """The covariance a solve returns (sigma^2 (J^T J)^-1 at the solution) against the
    scatter of 600 noisy solves of the same view, and its residual-based pixel std."""
    rng = np.random.default_rng(11)
    v = _view(c920, dk.Target(), "corners", lateral=0.15, rng_m=0.9)
    sigma = 1.0
    xis, sig_hat, covs = [], [], []
    for _ in range(600):
        uv = v.uv + rng.normal(scale=sigma, size=v.uv.shape)
        r = pnp.solve_pnp_recommended(v.P_obj, uv, c920)
        xis.append(geo.log_se3(v.T_cam_board @ geo.inverse(r.T_cam_obj)))  # T = exp(xi) T_hat
        sig_hat.append(r.sigma_px)
        covs.append(pnp.solve_pnp_recommended(v.P_obj, uv, c920, sigma_px=sigma).cov_xi)
    emp = np.cov(np.array(xis).T)
    pred = np.mean(covs, axis=0)
    # diagonal within 12 % (600 draws: a variance's sampling error is about 6 %), correlations
    # within 0.1
    np.testing.assert_allclose(np.diag(emp) / np.diag(pred), 1.0, atol=0.12)
    d_e, d_p = np.sqrt(np.diag(emp)), np.sqrt(np.diag(pred))
    np.testing.assert_allclose(emp / np.outer(d_e, d_e), pred / np.outer(d_p, d_p), atol=0.1)
    # E[sigma_hat^2] = sigma^2 with 2N - 6 degrees of freedom
    assert abs(np.mean(np.square(sig_hat)) - sigma**2) < 0.05
    assert 1 < r.condition < 1e4


def test_recommended_std_of_is_the_bound_at_the_truth_and_poses_are_unchanged(c920):
    target, Tbc = dk.Target(), dk.T_base_cam(0.45)
    v = _view(c920, target, "corners")
    r = pnp.solve_pnp_recommended(v.P_obj, v.uv, c920, sigma_px=0.5)

    def q(T):
        return dk.docking_from_estimate(T, target, Tbc)

    np.testing.assert_allclose(r.std_of(q), dk.docking_crlb(c920, v, target, Tbc, 0.5), rtol=1e-5)
    # the covariance is scaled by the caller's sigma, or else by the residual's (here ~0)
    assert r.sigma_px == 0.5
    assert pnp.solve_pnp_recommended(v.P_obj, v.uv, c920).sigma_px < 1e-6
    # through solve_pnp the same pose and the same covariance
    s = pnp.solve_pnp(v.P_obj, v.uv, c920, "recommended")
    np.testing.assert_array_equal(s.T_cam_obj, r.T_cam_obj)
    assert s.cov_xi.shape == (6, 6)
