"""The excavator URDF against seed 002 Appendix A (Listing A.1), written out here on its own.

The chain below is the listing's joints 2-4 (origins divided by ten: the listing's CAD model is
ten times the 1:10 scale model) composed by hand, URDF fashion (origin translation, then
roll-pitch-yaw as Rz(yaw) Ry(pitch) Rx(roll), then the rotation about the joint's axis), with no
use of pybullet, scipy or kpwork's geometry. Our forward kinematics (pybullet's link poses and
kpwork.kinematics' product of exponentials) must agree with it, the joint limits must be the
listing's, and the angles must mean what the thesis's mean.
"""

import numpy as np
import pybullet as pb
import pytest

from kpwork import kinematics as kin
from kpwork.robots import PybulletRobot, load_spec

SCALE = 0.1
# (name, child link, origin xyz (CAD units), origin rpy, axis, (lower, upper)) from Listing A.1
APPENDIX = [
    (
        "joint_2",
        "arm_link",
        (-0.1942, -0.020757, 0.5673),
        (0.0, 0.076088, 0.0),
        (0, 1, 0),
        (-0.17, 0.4),
    ),
    (
        "joint_3",
        "wrist_link",
        (-2.7107, 0.0, 1.3011),
        (0.0, -0.98702, 3.1416),
        (0, 1, 0),
        (0.24, 1.24),
    ),
    (
        "joint_4",
        "bucket_link",
        (-0.027179, 0.0, -1.7083),
        (-1.5708, -0.060798, 3.1416),
        (0, 0, 1),
        (0.30, 2.47),
    ),
]


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _about(axis, a):
    """Rodrigues' rotation by ``a`` about the unit ``axis``."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def _T(R=None, p=(0, 0, 0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, p
    return T


def appendix_chain(theta234):
    """{child link: T_body_link} of the listing's chain at angles (theta_2, theta_3, theta_4)."""
    T, out = np.eye(4), {}
    for (_, link, xyz, (r, p, y), axis, _), th in zip(APPENDIX, theta234, strict=True):
        T = T @ _T(_rz(y) @ _ry(p) @ _rx(r), SCALE * np.asarray(xyz)) @ _T(_about(axis, th))
        out[link] = T
    return out


@pytest.fixture(scope="module")
def robot():
    c = pb.connect(pb.DIRECT)
    spec = load_spec("excavator", base_xyz=[0, 0, 0], base_rpy=[0, 0, 0])
    yield spec, PybulletRobot(spec, c)
    pb.disconnect(c)


def _T_body(robot_, link):
    return np.linalg.inv(robot_.T_world_link("body_link")) @ robot_.T_world_link(link)


def test_pybullet_links_follow_the_appendix_chain(robot):
    spec, rb = robot
    rng = np.random.default_rng(0)
    for q in spec.sample_q(rng, 25):
        rb.set_q(q)
        want = appendix_chain(q[1:])
        for link, T in want.items():
            # pybullet keeps link poses in single precision (about 1e-7)
            np.testing.assert_allclose(_T_body(rb, link), T, atol=2e-6)


def test_poe_keypoints_follow_the_appendix_chain(robot):
    # kpwork.kinematics' keypoints (base frame) = our swing joint (the listing lost it: origin
    # 0.055 m up, yaw pi) then the listing's chain then each marker's placement on its link
    spec, _ = robot
    chain = kin.chain_from_spec(spec)
    links = [m.link for m in spec.markers]
    rng = np.random.default_rng(1)
    for q in spec.sample_q(rng, 25):
        T_base_body = _T(_rz(np.pi) @ _rz(q[0]), (0, 0, 0.055))
        T_bl = {"body_link": np.eye(4), **appendix_chain(q[1:])}
        want = np.array(
            [
                (T_base_body @ T_bl[lk] @ m.T_link_marker)[:3, 3]
                for lk, m in zip(links, spec.markers, strict=True)
            ]
        )
        np.testing.assert_allclose(kin.keypoints(chain, q), want, atol=2e-6)


def test_joint_limits_are_the_appendix_limits(robot):
    spec, _ = robot
    chain = kin.chain_from_spec(spec)
    np.testing.assert_allclose(chain.lower[1:], [a[5][0] for a in APPENDIX])
    np.testing.assert_allclose(chain.upper[1:], [a[5][1] for a in APPENDIX])
    # configurations are drawn inside the limits
    assert np.all(spec.sample_range[:, 0] >= chain.lower - 1e-12)
    assert np.all(spec.sample_range[:, 1] <= chain.upper + 1e-12)


def _joint_points(rb, q):
    rb.set_q(q)
    p = {lk: rb.T_world_link(lk)[:3, 3] for lk in ("arm_link", "wrist_link", "bucket_link")}
    return p["arm_link"], p["wrist_link"], p["bucket_link"]  # joints 2, 3, 4


def _elev_deg(v):
    return np.degrees(np.arctan2(v[2], v[0]))


def test_angles_mean_what_the_thesis_angles_mean(robot):
    spec, rb = robot
    # the boom rises 30.0 deg at zero (25.6 deg in its own frame plus the 0.076 rad pitch) and
    # a positive boom angle raises it; the boom is 0.3007 m and the stick 0.1709 m joint to joint
    j2, j3, j4 = _joint_points(rb, [0, 0, 0.24, 0.3])
    assert _elev_deg(j3 - j2) == pytest.approx(30.0, abs=0.05)
    assert np.linalg.norm(j3 - j2) == pytest.approx(0.30068, abs=1e-4)
    assert np.linalg.norm(j4 - j3) == pytest.approx(0.17085, abs=1e-4)
    j2b, j3b, _ = _joint_points(rb, [0, 0.3, 0.24, 0.3])
    assert _elev_deg(j3b - j2b) == pytest.approx(30.0 + np.degrees(0.3), abs=0.05)

    # theta_3 folds the stick: its line leaves the boom's by 60 deg + theta_3, 73.7 deg at the
    # lower limit 0.24 and 131 deg at the upper 1.24 (the stick's tip comes back towards the
    # body: it does not unfold)
    def off_boom(q3):
        a, b, c = _joint_points(rb, [0, 0.1, q3, 1.0])
        u, v = b - a, c - b
        return np.degrees(np.arccos(u @ v / np.linalg.norm(u) / np.linalg.norm(v)))

    assert off_boom(0.24) == pytest.approx(73.7, abs=0.1)
    assert off_boom(1.24) == pytest.approx(131.0, abs=0.1)
    reach = [_joint_points(rb, [0, 0.1, q3, 1.0])[2][0] for q3 in (0.24, 0.74, 1.24)]
    assert reach[0] > reach[1] > reach[2]

    # the swing turns the arm about the vertical, counter-clockwise seen from above
    _, j3s, _ = _joint_points(rb, [0.3, 0, 0.24, 0.3])
    np.testing.assert_allclose(j3s, _rz(0.3) @ j3, atol=1e-6)

    # the boom, stick and bucket move in one vertical plane, whatever the angles
    for q in spec.sample_q(np.random.default_rng(2), 10):
        q[0] = 0.0
        pts = np.array(_joint_points(rb, q))
        rb.set_q(q)
        tip = rb.T_world_link("bucket_tip_link")[:3, 3]
        # the listing's joint_2 is 0.0020757 m to the body frame's -y, our base's +y
        np.testing.assert_allclose(np.r_[pts[:, 1], tip[1]], 0.0020757, atol=1e-5)
