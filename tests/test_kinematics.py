import numpy as np
import pybullet as pb
import pytest

from kpwork import geometry as geo
from kpwork import kinematics as kin
from kpwork import robots
from kpwork.camera import Camera

ROBOTS = ["panda", "excavator"]


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    spec = robots.load_spec(request.param)
    return spec, kin.chain_from_spec(spec)


def _camera(spec):
    T_base_cam = geo.look_at([0.0, -1.3, 0.5], [0.0, 0.0, 0.45])
    return Camera(
        K=[[459.3, 0, 319.4], [0, 459.2, 240.3], [0, 0, 1]],
        dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0],
        T_cam_world=geo.inverse(T_base_cam),
    )


def test_fk_matches_pybullet_over_random_configurations(robot):
    spec, chain = robot
    client = pb.connect(pb.DIRECT)
    try:
        r = robots.PybulletRobot(spec, client)
        rng = np.random.default_rng(0)
        for th in np.vstack(
            [
                spec.sample_q(rng, 30),
                chain.lower + (chain.upper - chain.lower) * rng.random((10, chain.dof)),
            ]
        ):
            r.set_q(th)
            T_ref = geo.inverse(spec.T_world_base) @ r.T_world_markers()
            T = kin.fk(chain, th)
            assert np.abs(T[:, :3, 3] - T_ref[:, :3, 3]).max() <= 1e-6
            assert np.abs(T[:, :3, :3] - T_ref[:, :3, :3]).max() <= 1e-5
            np.testing.assert_allclose(kin.keypoints(chain, th), T[:, :3, 3], atol=1e-12)
    finally:
        pb.disconnect(client)


def test_home_pose_and_screw_axes_are_modern_robotics_poe(robot):
    _, chain = robot
    np.testing.assert_allclose(kin.fk(chain, np.zeros(chain.dof)), chain.M, atol=1e-12)
    w, v = chain.Slist[:3], chain.Slist[3:]
    np.testing.assert_allclose(np.linalg.norm(w, axis=0), 1.0)
    np.testing.assert_allclose((w * v).sum(axis=0), 0.0, atol=1e-12)  # revolute: zero pitch
    # POE by geometry.exp_se3 (independent of the Rodrigues code in kinematics)
    th = np.linspace(0.2, 0.6, chain.dof)
    T = np.eye(4)
    for j in range(chain.dof):
        T = T @ geo.exp_se3(chain.Slist[:, j] * th[j])
    k = int(np.argmax(chain.last_joint))  # the keypoint moved by every joint
    np.testing.assert_allclose(kin.fk(chain, th)[k], T @ chain.M[k], atol=1e-12)


def test_excavator_chain_structure():
    chain = kin.chain_from_spec(robots.load_spec("excavator"))
    np.testing.assert_array_equal(chain.last_joint, [0, 1, 2, 3])  # body, boom, stick, bucket
    np.testing.assert_allclose(chain.Slist[:3, 0], [0, 0, 1], atol=1e-12)  # swing about z
    # seed 002 Appendix A: boom about the listing body's +y (the base's -y: our body frame is
    # the listing's turned by pi), the stick about -y of the boom frame (+y of the base), the
    # bucket about -y of the stick frame (-y of the base); the listing's 3.1416 for pi and
    # -1.5708 for -pi/2 tilt the stick's and bucket's axes by up to 1.5e-5 rad
    for j, ax in ((1, [0, -1, 0]), (2, [0, 1, 0]), (3, [0, -1, 0])):
        np.testing.assert_allclose(chain.Slist[:3, j], ax, atol=3e-5)


def test_analytic_jacobians_match_finite_differences(robot):
    spec, chain = robot
    model = kin.ProjectionModel(_camera(spec), _camera(spec).T_cam_world @ spec.T_world_base, chain)
    rng = np.random.default_rng(1)
    h = 1e-6
    for th in spec.sample_q(rng, 10):
        P, JP = kin.keypoint_jacobian(chain, th)
        uv, Z, Ju = model(th)
        JP_fd = np.stack(
            [
                (kin.keypoints(chain, th + h * e) - kin.keypoints(chain, th - h * e)) / (2 * h)
                for e in np.eye(chain.dof)
            ],
            axis=-1,
        )
        Ju_fd = np.stack(
            [(model(th + h * e)[0] - model(th - h * e)[0]) / (2 * h) for e in np.eye(chain.dof)],
            axis=-1,
        )
        assert np.linalg.norm(JP - JP_fd) <= 1e-7 * np.linalg.norm(JP_fd)
        assert np.linalg.norm(Ju - Ju_fd) <= 1e-6 * np.linalg.norm(Ju_fd)
        # a joint that does not move a keypoint has an exactly zero column
        assert np.all(JP.transpose(0, 2, 1)[~chain.moves] == 0.0)


def test_projection_matches_camera_project(robot):
    spec, chain = robot
    cam = _camera(spec)
    T_cam_base = cam.T_cam_world @ spec.T_world_base
    th = spec.sample_q(np.random.default_rng(2), 1)[0]
    uv, Z, _ = kin.ProjectionModel(cam, T_cam_base, chain)(th)
    P_world = geo.transform_points(spec.T_world_base, kin.keypoints(chain, th))
    np.testing.assert_allclose(uv, cam.project(P_world), atol=1e-9)
    np.testing.assert_allclose(Z, geo.transform_points(cam.T_cam_world, P_world)[:, 2])


def test_bad_thetalist_names_the_joints(robot):
    _, chain = robot
    with pytest.raises(ValueError, match=chain.joint_names[0]):
        kin.fk(chain, np.zeros(chain.dof + 1))
    with pytest.raises(ValueError, match="non-finite"):
        kin.fk(chain, np.full(chain.dof, np.nan))


def test_trajectory_moves_the_requested_number_of_joints():
    lo, hi = np.zeros(4), np.ones(4)
    rng = np.random.default_rng(3)
    q = kin.joint_trajectory(lo, hi, 2, 200, 5.0, 2.0, 1.0, rng)
    assert q.shape == (200, 4) and np.all(q >= lo) and np.all(q <= hi)
    moving = (np.abs(np.diff(q, axis=0)) > 0).sum(axis=1)
    assert moving.max() == 2 and set(np.unique(moving)) <= {0, 1, 2}
    q1 = kin.joint_trajectory(lo, hi, 1, 200, 5.0, 2.0, 1.0, np.random.default_rng(3))
    assert (np.abs(np.diff(q1, axis=0)) > 0).sum(axis=1).max() == 1
    assert all(np.ptp(q1[:, j]) > 0 for j in range(4))  # every joint takes its turn
    with pytest.raises(ValueError, match="n_moving"):
        kin.joint_trajectory(lo, hi, 5, 10, 5.0, 2.0, 1.0, rng)
