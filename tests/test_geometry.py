import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import random_transform
from kpwork import geometry as geo


def test_hat_vee_round_trip_and_cross(rng):
    for _ in range(20):
        w, x = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(geo.vee(geo.hat(w)), w)
        assert np.allclose(geo.hat(w) @ x, np.cross(w, x))
        xi = rng.normal(size=6)
        assert np.allclose(geo.vee_twist(geo.hat_twist(xi)), xi)


def test_so3_exp_log_agree_with_scipy(rng):
    for _ in range(50):
        w = rng.normal(size=3)
        w *= rng.uniform(0, np.pi - 1e-3) / np.linalg.norm(w)
        R = geo.exp_so3(w)
        assert np.allclose(R, Rotation.from_rotvec(w).as_matrix(), atol=1e-12)
        assert np.allclose(geo.log_so3(R), w, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-10, 1e-5, np.pi - 1e-6, np.pi])
def test_so3_log_edge_angles(angle, rng):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R = geo.exp_so3(axis * angle)
    assert np.allclose(geo.exp_so3(geo.log_so3(R)), R, atol=1e-8)


def test_se3_exp_log_round_trip_and_matrix_exponential(rng):
    from scipy.linalg import expm

    for _ in range(30):
        T = random_transform(rng)
        xi = geo.log_se3(T)
        assert np.allclose(geo.exp_se3(xi), T, atol=1e-9)
        assert np.allclose(geo.exp_se3(xi), expm(geo.hat_twist(xi)), atol=1e-9)


def test_inverse_compose_adjoint(rng):
    for _ in range(20):
        A, B = random_transform(rng), random_transform(rng)
        assert np.allclose(geo.compose(A, geo.inverse(A)), np.eye(4), atol=1e-12)
        assert np.allclose(geo.inverse(geo.compose(A, B)), geo.inverse(B) @ geo.inverse(A))
        xi = rng.normal(size=6)
        lhs = geo.hat_twist(geo.adjoint(A) @ xi)
        assert np.allclose(lhs, A @ geo.hat_twist(xi) @ geo.inverse(A), atol=1e-12)
        P = rng.normal(size=(5, 3))
        assert np.allclose(
            geo.transform_points(geo.compose(A, B), P),
            geo.transform_points(A, geo.transform_points(B, P)),
        )


def test_rvec_tvec_round_trip(rng):
    T = random_transform(rng)
    r, t = geo.transform_to_rvec_tvec(T)
    assert np.allclose(geo.rvec_tvec_to_transform(r, t), T)


def test_look_at_points_camera_at_target():
    T_world_cam = geo.look_at([0, -1, 0.5], [0, 0, 0.5])
    z = T_world_cam[:3, 2]
    assert np.allclose(z, [0, 1, 0])
    # up in the world (+z) is image up, i.e. camera -y; image right is world +x
    assert np.allclose(T_world_cam[:3, 1], [0, 0, -1])
    assert np.allclose(T_world_cam[:3, 0], [1, 0, 0])
    assert np.isclose(np.linalg.det(T_world_cam[:3, :3]), 1.0)


def test_bad_inputs():
    with pytest.raises(ValueError):
        geo.hat(np.zeros(4))
    with pytest.raises(ValueError):
        geo.log_so3(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError):
        geo.look_at([0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError):
        geo.look_at([0, 0, 0], [0, 0, 1], up=[0, 0, 1])
