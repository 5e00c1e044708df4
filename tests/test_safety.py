import numpy as np
import pybullet as pb
import pybullet_data
import pytest

from kpwork import safety as sf


def test_iso_separation_distance_terms():
    p = sf.iso_separation_distance(1.6, 0.5, 0.1, 0.3, 0.1, 0.0, 0.05, 0.01)
    assert p["S_h"] == pytest.approx(1.6 * 0.4) and p["S_r"] == pytest.approx(0.05)
    assert p["S_p"] == pytest.approx(0.64 + 0.05 + 0.1 + 0.05 + 0.01)
    with pytest.raises(ValueError, match=">= 0"):
        sf.iso_separation_distance(-1, 0, 0, 0, 0, 0, 0, 0)


@pytest.fixture(scope="module")
def box_world():
    c = pb.connect(pb.DIRECT)
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.1, 0.1, 0.1], physicsClientId=c)
    box = pb.createMultiBody(0, col, -1, [0, 0, 1.0], physicsClientId=c)
    yield c, box
    pb.disconnect(c)


def _capsule_point_distance(a, b, p):
    d = b - a
    t = np.clip(np.dot(p - a, d) / np.dot(d, d), 0, 1) if np.dot(d, d) > 0 else 0.0
    return np.linalg.norm(a + t * d - p)


def test_capsule_distance_matches_closed_form(box_world):
    c, box = box_world
    mon = sf.CapsuleMonitor(c, box, {"limb": 0.05, "torso": 0.1, "head": 0.1})
    P = np.full((17, 3), np.nan)
    P[5], P[7] = [0.6, -0.3, 1.0], [0.6, 0.3, 1.0]  # one upper arm along y, 0.5 m from the box
    d = mon.distances(P)
    assert np.isnan(d[1:]).all()  # every other capsule has a missing end
    assert d[0] == pytest.approx(0.6 - 0.1 - 0.05, abs=2e-3)
    # a tilted capsule: distance to the box corner region against a closed form on the face
    P[5], P[7] = [0.3, 0.0, 1.6], [0.3, 0.0, 1.3]
    expect = _capsule_point_distance(P[5], P[7], np.array([0.1, 0.0, 1.1])) - 0.05
    assert mon.distances(P)[0] == pytest.approx(expect, abs=3e-3)
    assert np.isnan(mon.distance(np.full((17, 3), np.nan)))  # no capsule: unknown


def test_body_distance_of_the_panda_and_a_sphere():
    c = pb.connect(pb.DIRECT)
    try:
        panda = pb.loadURDF(
            pybullet_data.getDataPath() + "/franka_panda/panda.urdf",
            useFixedBase=True,
            physicsClientId=c,
        )
        col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=0.1, physicsClientId=c)
        far = pb.createMultiBody(0, col, -1, [2.0, 0, 0.3], physicsClientId=c)
        near = pb.createMultiBody(0, col, -1, [0.4, 0, 0.3], physicsClientId=c)
        d_far = sf.body_distance(c, far, panda)
        d_near = sf.body_distance(c, near, panda)
        assert 1.5 < d_far < 2.0 and d_near < d_far - 1.0
        mon = sf.CapsuleMonitor(c, panda, {"limb": 0.1, "torso": 0.1, "head": 0.1})
        P = np.full((17, 3), np.nan)
        P[3] = P[4] = [2.0, 0, 0.3]  # the head sphere: centre at the ears' mean
        assert mon.distance(P) == pytest.approx(d_far, abs=5e-3)
    finally:
        pb.disconnect(c)


def test_alarms_and_scores():
    assert sf.alarms([1.0, 0.5, np.nan], 0.8).tolist() == [False, True, True]
    d_true = [
        np.array([2.0, 1.0, 0.5, 0.5]),
        np.array([2.0, 1.5, 1.2, 1.2]),
        np.array([2.0, 1.0, 0.6, 0.6]),
    ]
    d_est = [
        np.array([2.0, 0.7, 0.5, 0.5]),  # alarms one frame early
        np.array([2.0, 1.5, 0.7, 1.2]),  # false alarm
        np.array([2.0, 1.2, 1.1, 1.0]),
    ]  # missed
    s = sf.score_approaches(d_est, d_true, 0.8)
    assert s["missed_alarms"] == 1 and s["false_alarms"] == 1 and s["n_hazardous"] == 2
    assert s["false_alarm_rate"] == 1.0 and s["latency_frames_mean"] == -1.0
    s = sf.score_approaches(d_est, d_true, 0.8, margin_m=0.35)  # alarms below 1.15
    assert s["missed_alarms"] == 0


def test_body_points():
    P = np.arange(51, dtype=float).reshape(17, 3)
    B = sf.body_points(P)
    np.testing.assert_allclose(B[sf.MID_SHOULDER], (P[5] + P[6]) / 2)
    np.testing.assert_allclose(B[sf.HEAD], (P[3] + P[4]) / 2)
