import numpy as np
import pybullet as pb
import pytest

from kpwork import geometry as geo
from kpwork import humanoid as hu
from kpwork.camera import Camera
from kpwork.render import Scene


def test_clips_load_and_interpolate():
    names = hu.clip_names()
    assert {"walk", "run", "dance_a", "kick", "punch"} <= set(names)
    clip = hu.MotionClip.load("walk")
    assert clip.frames.shape[1] == 43 and clip.duration_s > 1.0
    np.testing.assert_allclose(clip.pose(clip.times[3]), clip.frames[3], atol=1e-5)
    mid = clip.pose((clip.times[3] + clip.times[4]) / 2)
    np.testing.assert_allclose(mid[:3], (clip.frames[3, :3] + clip.frames[4, :3]) / 2)
    assert np.linalg.norm(mid[3:7]) == pytest.approx(1.0)
    np.testing.assert_allclose(
        clip.pose(clip.times[2] + clip.duration_s), clip.frames[2], atol=1e-5
    )  # wraps (quaternions renormalised: 1e-5)
    with pytest.raises(hu.MotionError, match="no motion clip 'moonwalk'"):
        hu.MotionClip.load("moonwalk")


@pytest.fixture(scope="module")
def scene():
    with Scene(background_rgb=(120, 120, 120)) as s:
        yield s


def test_keypoints_are_anatomical_and_follow_the_placement(scene):
    p = hu.Person(scene.client)
    clip = hu.MotionClip.load("walk")
    pose = clip.pose(0.2)
    p.set_pose(pose, hu.placement(0.0, 0.0, 0.0))
    P0 = p.keypoints()
    # upright: head above shoulders above hips above knees above ankles
    z = P0[:, 2]
    assert z[0] > z[5] > z[11] > z[13] > z[15] > -0.05
    assert 1.35 < z[0] < 1.75  # a person about 1.6 m tall
    # heading 0 faces +x: the nose ahead of the ears, the left side on +y
    assert P0[0, 0] > P0[3:5, 0].max()
    assert P0[5, 1] > P0[6, 1] and P0[11, 1] > P0[12, 1]
    # limb lengths fixed by the URDF (m)
    assert np.linalg.norm(P0[13] - P0[11]) == pytest.approx(1.686184 * hu.SCALE, abs=1e-6)
    # the placement is a rigid motion of every keypoint
    T = hu.placement(1.0, -0.5, 0.7)
    p.set_pose(pose, T)
    np.testing.assert_allclose(p.keypoints(), geo.transform_points(T, P0), atol=1e-6)


def test_visibility_from_depth_and_segmentation(scene):
    p = hu.Person(scene.client)
    p.set_pose(hu.MotionClip.load("walk").pose(0.0), hu.placement(0.0, 0.0, 0.0))
    K = np.array([[250.0, 0, 159.5], [0, 250.0, 119.5], [0, 0, 1]])

    def cam(eye):
        return Camera(
            K=K, width=320, height=240, T_cam_world=geo.inverse(geo.look_at(eye, [0, 0, 0.9]))
        )

    front, back = cam([3.0, 0.0, 1.0]), cam([-3.0, 0.0, 1.0])
    for c, face_seen in ((front, True), (back, False)):
        f = scene.render(c)
        uv, v, hid = hu.visibility(p.keypoints(), c, f.depth, f.seg, p.bodies)
        np.testing.assert_allclose(uv, c.project(p.keypoints()))
        assert (v[hu.FACE[:3]] == 2).all() == face_seen  # nose and eyes
        assert not face_seen or (v[hu.FACE[:3]] > 0).all()
        assert face_seen or (v[hu.FACE[:3]] == 0).all()  # far side of the head: unlabelled
        assert not hid.any()
    # a wall between camera and person: everything in the image is hidden by another body
    wall = scene.add_box([0.05, 1.0, 1.0], geo.make_transform(np.eye(3), [1.5, 0.0, 0.9]))
    f = scene.render(front)
    _, v, hid = hu.visibility(p.keypoints(), front, f.depth, f.seg, p.bodies)
    assert hid[v > 0].all() and (v[5:] == 1).all()
    scene.remove(wall)
    # outside the image: flag 0
    side = Camera(
        K=K,
        width=320,
        height=240,
        T_cam_world=geo.inverse(geo.look_at([3.0, 0.0, 1.0], [3.0, 3.0, 1.0])),
    )
    f = scene.render(side)
    _, v, _ = hu.visibility(p.keypoints(), side, f.depth, f.seg, p.bodies)
    assert (v == 0).all()
    p.hide()
    assert pb.getBasePositionAndOrientation(p.body, physicsClientId=scene.client)[0][2] < -5


def test_mix_pose_takes_only_the_donors_limbs(scene):
    a, b = hu.MotionClip.load("walk").pose(0.3), hu.MotionClip.load("punch").pose(0.8)
    m = hu.mix_pose(a, {"left_arm": b})
    p = hu.Person(scene.client)
    T = hu.placement(0.0, 0.0, 0.0)
    kp = {}
    for name, pose in (("a", a), ("b", b), ("m", m)):
        p.set_pose(pose, T)
        kp[name] = p.keypoints()
    left_arm, rest = [5, 7, 9], [k for k in range(hu.K) if k not in (7, 9)]

    # the shoulder stays on the trunk; the elbow bends as in the donor
    def bend(P):
        u, w = P[5] - P[7], P[9] - P[7]
        return np.arccos(np.dot(u, w) / np.linalg.norm(u) / np.linalg.norm(w))

    np.testing.assert_allclose(kp["m"][rest], kp["a"][rest], atol=1e-9)
    assert bend(kp["m"]) == pytest.approx(bend(kp["b"]), abs=1e-6)
    assert abs(bend(kp["a"]) - bend(kp["b"])) > 0.05
    assert np.linalg.norm(kp["m"][left_arm] - kp["a"][left_arm]) > 0.05
    np.testing.assert_array_equal(hu.mix_pose(a, {}), a)
    with pytest.raises(ValueError, match="unknown limb 'tail'"):
        hu.mix_pose(a, {"tail": b})


def test_jitter_pose_turns_ball_joints_only(rng):
    pose = hu.MotionClip.load("walk").pose(0.5)
    assert np.allclose(hu.jitter_pose(pose, rng, 0.0), pose)
    j = hu.jitter_pose(pose, rng, 10.0)
    np.testing.assert_array_equal(j[:7], pose[:7])  # the root
    off = hu._joint_offsets()
    angles = []
    for name, (o, n) in off.items():
        if n == 1:
            assert j[o] == pose[o], name  # knees and elbows kept
            continue
        assert np.linalg.norm(j[o : o + 4]) == pytest.approx(1.0)
        q0, q1 = pose[o : o + 4], j[o : o + 4]
        angles.append(2 * np.degrees(np.arccos(min(1.0, abs(np.dot(q0, q1) / np.linalg.norm(q0))))))
    # a rotation vector N(0, 10 deg) per axis: its angle is Maxwell, mean 10 * sqrt(8 / pi)
    big = np.concatenate(
        [angles]
        + [
            [
                2
                * np.degrees(
                    np.arccos(
                        min(
                            1.0,
                            abs(
                                np.dot(pose[o : o + 4], q[o : o + 4])
                                / np.linalg.norm(pose[o : o + 4])
                            ),
                        )
                    )
                )
                for _, (o, n) in off.items()
                if n == 4
            ]
            for q in (hu.jitter_pose(pose, rng, 10.0) for _ in range(40))
        ]
    )
    assert np.mean(big) == pytest.approx(10 * np.sqrt(8 / np.pi), rel=0.1)
