import numpy as np
import pytest

from kpwork import geometry as geo
from kpwork import humanoid as hu
from kpwork import operator_cell as oc
from kpwork.posenet import NetConfig, apply_affine

K = np.array([[250.0, 0, 159.5], [0, 250.0, 119.5], [0, 0, 1]])


def test_panda_motion_stays_in_its_range(rng):
    qs = np.stack(
        [oc.panda_q(t, rng.uniform(0, 1, 7)) for t in np.linspace(0, 20, 50)]
        + [oc.random_q(rng) for _ in range(50)]
    )
    assert (np.abs(qs - oc.PANDA_MID) <= oc.PANDA_AMP + 1e-12).all()


def test_random_states_respect_the_area_and_the_gap(rng):
    area = (0.6, 1.9, -1.2, 1.2)
    st = oc.random_states(rng, 60, ["walk", "kick"], area, p_second=0.5, min_gap_m=0.5)
    xy = np.array([p[2:4] for s in st for p in s["people"]])
    assert (xy[:, 0] >= 0.6).all() and (xy[:, 0] <= 1.9).all() and (np.abs(xy[:, 1]) <= 1.2).all()
    two = [s for s in st if len(s["people"]) == 2]
    assert 15 < len(two) < 45
    assert all(
        np.hypot(s["people"][0][2] - s["people"][1][2], s["people"][0][3] - s["people"][1][3])
        >= 0.5
        for s in two
    )
    assert {p[0] for s in st for p in s["people"]} <= {"walk", "kick"}


@pytest.fixture(scope="module")
def cell():
    c = oc.Cell()
    yield c
    c.close()


def test_views_carry_consistent_truth(cell):
    state = {
        "q": oc.PANDA_MID,
        "people": [("walk", 0.3, 1.2, 0.3, 2.0), ("punch", 0.5, 1.4, -0.6, -2.5)],
    }
    cell.set_state(state)
    cam = oc.look_camera([3.5, 0.5, 2.0], [1.0, 0.0, 0.8], K, [-0.1, 0.02, 0, 0, 0], 320, 240, "c")
    cfg = NetConfig(size=32)
    v = cell.view(cam, 2, "test", cfg, keep_rgb=True)
    assert v.rgb.shape == (240, 320, 3) and [p.pid for p in v.people] == [0, 1]
    P_all = cell.keypoints(2)
    for p in v.people:
        np.testing.assert_allclose(p.P, P_all[p.pid])
        np.testing.assert_allclose(p.uv, cam.project(p.P), atol=1e-9)
        np.testing.assert_allclose(p.uv_img, apply_affine(p.A, p.uv), atol=1e-9)
        seen = p.uv[p.v == 2]
        assert len(seen) > 8
        # seen keypoints lie inside the box of the person's pixels (a pixel of slack)
        assert (seen >= p.box[:2] - 1.5).all() and (seen <= p.box[2:] + 1.5).all()
        assert p.image.shape == (32, 32, 3) and p.area > 150
    tr = cell.view(cam, 2, "train", cfg)
    assert tr.rgb is None and tr.people[0].image.shape == (64, 64, 3)
    # one person only: the second is hidden and never cut
    cell.set_state({"q": oc.PANDA_MID, "people": state["people"][:1]})
    assert [p.pid for p in cell.view(cam, 2, "test", cfg).people] == [0]


def test_render_states_in_order(cell):
    cams = [
        oc.look_camera(
            oc.ring_eye(a, 3.0, 2.0, [1.0, 0, 0.8]),
            [1.0, 0, 0.8],
            K,
            [0, 0, 0, 0, 0],
            320,
            240,
            f"c{i}",
        )
        for i, a in enumerate((0.3, 2.0))
    ]
    st = [{"q": oc.PANDA_MID, "people": [("walk", t, 1.0 + 0.2 * t, 0.0, 0.0)]} for t in (0.0, 1.0)]
    views = oc.render_states(st, cams, "test", NetConfig(size=32), workers=1)
    assert [[v.camera for v in vs] for vs in views] == [["c0", "c1"], ["c0", "c1"]]
    assert views[1][0].people[0].P[0, 0] > views[0][0].people[0].P[0, 0] + 0.1
    eye = oc.ring_eye(np.pi / 2, 2.0, 1.5, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(eye, [1.0, 2.0, 1.5], atol=1e-12)
    T = geo.inverse(cams[0].T_cam_world)
    assert np.linalg.norm(T[:3, 3][:2] - [1.0, 0]) == pytest.approx(3.0)
    assert hu.K == 17


def test_random_states_mix_and_jitter_only_when_asked():
    area = (0.6, 1.9, -1.2, 1.2)
    a = oc.random_states(np.random.default_rng(3), 20, ["walk", "kick"], area, 0.5)
    b = oc.random_states(np.random.default_rng(3), 20, ["walk", "kick"], area, 0.5, p_mix=0.0)
    assert all(len(p) == 5 for s in a for p in s["people"])
    assert [s["people"] for s in a] == [s["people"] for s in b]
    assert all(np.array_equal(x["q"], y["q"]) for x, y in zip(a, b, strict=True))
    m = oc.random_states(
        np.random.default_rng(3), 20, ["walk", "kick"], area, 0.5, p_mix=1.0, jitter_deg=5.0
    )
    for s in m:
        for name, t, *_, pose in s["people"]:
            base = hu.MotionClip.load(name).pose(t)
            assert pose.shape == (43,) and np.array_equal(pose[:7], base[:7])
            assert not np.allclose(pose, base)


def test_a_state_with_its_own_pose_is_drawn_in_it(cell):
    pose = hu.mix_pose(
        hu.MotionClip.load("walk").pose(0.2), {"right_arm": hu.MotionClip.load("kick").pose(0.7)}
    )
    cell.set_state({"q": oc.PANDA_MID, "people": [("walk", 0.2, 1.2, 0.3, 1.0, pose)]})
    got = cell.keypoints(1)[0]
    p = cell.people[0]
    p.set_pose(pose, hu.placement(1.2, 0.3, 1.0))
    np.testing.assert_allclose(got, p.keypoints())
    cell.set_state({"q": oc.PANDA_MID, "people": [("walk", 0.2, 1.2, 0.3, 1.0)]})
    assert np.linalg.norm(cell.keypoints(1)[0][[8, 10]] - got[[8, 10]]) > 0.05
