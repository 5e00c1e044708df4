import numpy as np
import pybullet as pb
import pytest

from kpwork.robots import PybulletRobot, RobotError, load_spec


@pytest.fixture(scope="module")
def client():
    c = pb.connect(pb.DIRECT)
    yield c
    pb.disconnect(c)


@pytest.mark.parametrize("name", ["panda", "excavator"])
def test_spec_loads_with_its_markers(name, client):
    spec = load_spec(name)
    assert len(spec.markers) == 4 and spec.dof == len(spec.active_joints)
    robot = PybulletRobot(spec, client)  # every joint and marker link must exist
    q = spec.sample_range.mean(1)
    robot.set_q(q)
    T = robot.T_world_markers()
    assert T.shape == (4, 4, 4)
    for Tm, m in zip(T, spec.markers, strict=True):
        np.testing.assert_allclose(Tm, robot.T_world_link(m.link) @ m.T_link_marker, atol=1e-12)
        np.testing.assert_allclose(Tm[:3, :3] @ Tm[:3, :3].T, np.eye(3), atol=1e-9)
    pb.removeBody(robot.body, physicsClientId=client)


def test_panda_moves_in_a_vertical_plane(client, rng):
    """Joints 2, 4, 6 with 1, 3, 5 held: every marker keeps its world y and its normal."""
    spec = load_spec("panda")
    robot = PybulletRobot(spec, client)
    ys, normals = [], []
    for q in spec.sample_q(rng, 10):
        robot.set_q(q)
        T = robot.T_world_markers()
        ys.append(T[:, 1, 3])
        normals.append(T[:, :3, 2])
    np.testing.assert_allclose(np.ptp(np.array(ys), axis=0), 0, atol=1e-9)
    # pybullet reports link orientations in single precision
    np.testing.assert_allclose(np.array(normals) - normals[0], 0, atol=1e-6)
    pb.removeBody(robot.body, physicsClientId=client)


def test_excavator_joint_structure(client):
    """Swing about the base z; boom, stick and bucket about one common horizontal axis."""
    spec = load_spec("excavator", base_xyz=[0, 0, 0], base_rpy=[0, 0, 0])
    robot = PybulletRobot(spec, client)
    axes = []
    for j in spec.active_joints:
        info = pb.getJointInfo(robot.body, robot.joint_index[j], physicsClientId=client)
        # pybullet gives the axis in the child link's frame (the URDF joint frame)
        T_wc = robot.T_world_link(info[12].decode())
        axes.append(T_wc[:3, :3] @ np.asarray(info[13]))
    np.testing.assert_allclose(np.abs(axes[0]), [0, 0, 1], atol=1e-9)
    for a in axes[1:]:  # the appendix's 3.1416 for pi, -1.5708 for -pi/2: 1.5e-5 rad of tilt
        np.testing.assert_allclose(np.abs(a), [0, 1, 0], atol=3e-5)
    # appendix A limits of boom, stick and bucket
    lims = [
        pb.getJointInfo(robot.body, robot.joint_index[j], physicsClientId=client)[8:10]
        for j in spec.active_joints[1:]
    ]
    np.testing.assert_allclose(lims, [(-0.17, 0.40), (0.24, 1.24), (0.30, 2.47)])
    pb.removeBody(robot.body, physicsClientId=client)


def test_bad_robot_inputs(client):
    with pytest.raises(RobotError, match="unknown robot 'kuka'"):
        load_spec("kuka")
    spec = load_spec("excavator")
    robot = PybulletRobot(spec, client)
    with pytest.raises(RobotError, match="4 active joints"):
        robot.set_q(np.zeros(3))
    pb.removeBody(robot.body, physicsClientId=client)
