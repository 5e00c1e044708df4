"""kpwork.render.clutter: procedural textures, clutter that never hides the robot, defocus."""

import numpy as np
import pytest

from kpwork.render import (
    Clutter,
    PairRenderer,
    blur_radius,
    defocus,
    procedural_texture,
    robot_extent,
    urdf_visual_boxes,
)
from kpwork.robots import load_spec


def test_textures_are_seeded_and_differ():
    a = procedural_texture(np.random.default_rng(1), 64)
    b = procedural_texture(np.random.default_rng(1), 64)
    c = procedural_texture(np.random.default_rng(2), 64)
    assert a.shape == (64, 64, 3) and a.dtype == np.uint8
    np.testing.assert_array_equal(a, b)
    assert np.abs(a.astype(int) - c).mean() > 5
    assert a.std() > 3  # a pattern, not a flat colour


def test_defocus_reaches_exactly_its_radius():
    img = np.zeros((21, 21, 3), np.uint8)
    img[10, 10] = 255
    for sigma in (0.4, 0.6, 1.0):
        r = blur_radius(sigma)
        out = defocus(img, sigma)
        ys, xs = np.nonzero(out.max(-1) > 0)
        assert max(np.abs(ys - 10).max(), np.abs(xs - 10).max()) <= r
        assert out.sum() > 0 and out[10, 10, 0] < 255
    np.testing.assert_array_equal(defocus(img, 0.0), img)


@pytest.mark.parametrize("robot", ["panda", "excavator"])
def test_clutter_never_hides_the_robot_or_its_markers(robot, cams):
    """The robot's and markers' segmentation with clutter equals that without, over random
    configurations and arrangements, and the clutter does show."""
    cam = cams[0]
    spec = load_spec(robot)
    rng = np.random.default_rng(3)
    with PairRenderer(spec) as pr:
        clutter = Clutter(pr.scene, seed=0)
        boxes = [
            (pr.robot.body, pr.robot.link_index[n], b)
            for n, b in urdf_visual_boxes(spec.urdf).items()
        ]
        own = set(pr.marker_bodies) | {pr.robot.body}
        shown_px = 0
        for _ in range(4):
            q = spec.sample_q(rng, 1)[0]
            pr.pose(q, markers=True)
            clutter.clear()
            plain = pr.render(cam).seg
            far, low = robot_extent(pr.scene, boxes, cam)
            clutter.arrange(rng, cam, far, low)
            busy = pr.render(cam).seg
            mine = np.isin(plain, list(own))
            np.testing.assert_array_equal(busy[mine], plain[mine])
            assert not np.isin(busy[~mine], list(own)).any()
            shown_px += int((~np.isin(busy, list(own)) & (busy >= 0)).sum())
        assert shown_px > 0.3 * 4 * cam.width * cam.height  # backdrop, floor, objects


def test_clutter_objects_lie_beyond_the_robot(cams):
    from kpwork import geometry as geo

    cam = cams[0]
    spec = load_spec("panda")
    with PairRenderer(spec) as pr:
        clutter = Clutter(pr.scene, seed=0)
        pr.pose(spec.sample_q(np.random.default_rng(0), 1)[0], markers=False)
        boxes = [
            (pr.robot.body, pr.robot.link_index[n], b)
            for n, b in urdf_visual_boxes(spec.urdf).items()
        ]
        far, low = robot_extent(pr.scene, boxes, cam)
        for seed in range(5):
            clutter.arrange(np.random.default_rng(seed), cam, far, low)
            for body, bx in clutter.objects:
                if body in clutter.shown:
                    z = geo.transform_points(cam.T_cam_world, clutter._corners(body, bx))[:, 2]
                    assert z.min() >= far + 0.03 - 1e-6
        clutter.clear()
        assert clutter.shown == []
