"""kpwork.render's scene: depth, segmentation, poses, textures and light (the pair renderer,
windows and canvases: test_render_pairs.py; the lens tables: test_render_maps.py; projection
against Camera.project: test_camera.py)."""

import numpy as np
import pytest

from kpwork import geometry as geo
from kpwork import render
from kpwork.camera import Camera


@pytest.fixture
def pinhole():
    """A 160x120 pinhole camera at the world origin looking along world +z."""
    K = np.array([[150.0, 0.0, 79.5], [0.0, 150.0, 59.5], [0.0, 0.0, 1.0]])
    return Camera(K=K, width=160, height=120)


def test_depth_is_camera_z_of_a_plane_facing_the_camera_and_far_elsewhere(pinhole):
    with render.Scene() as scene:
        box = scene.add_box([0.05, 0.05, 0.01], geo.make_transform(np.eye(3), [0.0, 0.0, 0.81]))
        fr = scene.render(pinhole, far=5.0)
    inside = fr.seg == box
    assert inside.sum() > 100 and set(np.unique(fr.seg)) == {-1, box}
    np.testing.assert_allclose(fr.depth[inside], 0.80, atol=2e-3)  # the face at z = 0.81 - 0.01
    np.testing.assert_allclose(fr.depth[~inside], 5.0, rtol=1e-3)
    # the box's 0.1 m face at 0.8 m spans 150 * 0.1 / 0.8 = 18.75 px
    cols = np.nonzero(inside.any(0))[0]
    assert abs(len(cols) - 18.75) <= 1.5
    assert fr.rgb.shape == (120, 160, 3) and fr.depth.dtype == np.float32


def test_a_moved_body_follows_its_pose_and_a_removed_one_is_gone(pinhole):
    with render.Scene() as scene:
        ball = scene.add_sphere(0.02, geo.make_transform(np.eye(3), [0.0, 0.0, 1.0]))
        for P in ([0.1, 0.05, 1.0], [-0.15, -0.1, 1.4]):
            scene.set_pose(ball, geo.make_transform(np.eye(3), P))
            seg = scene.render(pinhole, supersample=3).seg
            ys, xs = np.nonzero(seg == ball)
            uv = pinhole.project(np.array([P]))[0]
            assert np.hypot(xs.mean() - uv[0], ys.mean() - uv[1]) < 0.5
        scene.remove(ball)
        assert (scene.render(pinhole).seg == -1).all()


def test_a_textured_quad_shows_its_texture_unmirrored_from_its_minus_z_side(pinhole):
    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:, :32] = (220, 30, 30)  # left half (small x) red
    tex[:, 32:] = (30, 30, 220)  # right half blue
    # object frame = camera frame shifted 1 m ahead and to the top-left: the camera looks at
    # the quad's -z side, x to the right in the image, y down
    T = geo.make_transform(np.eye(3), [-0.1, -0.1, 1.0])
    with render.Scene() as scene:
        scene.add_textured_quad(tex, (0.2, 0.2), T)
        rgb = scene.render(pinhole, light=render.Light(ambient=1.0, diffuse=0.0)).rgb
    left = pinhole.project(np.array([[-0.05, 0.0, 1.0]]))[0].round().astype(int)
    right = pinhole.project(np.array([[0.05, 0.0, 1.0]]))[0].round().astype(int)
    r, b = rgb[left[1], left[0]].astype(int), rgb[right[1], right[0]].astype(int)
    assert r[0] > r[2] + 100 and b[2] > b[0] + 100
    with pytest.raises(ValueError, match="uint8"):
        render.Scene().add_textured_quad(tex.astype(float), (0.1, 0.1), T)


def test_ambient_light_alone_shades_a_sphere_flat_and_diffuse_light_does_not(pinhole):
    T = geo.make_transform(np.eye(3), [0.0, 0.0, 0.6])
    spread = {}
    with render.Scene() as scene:
        ball = scene.add_sphere(0.08, T, rgba=(0.8, 0.8, 0.8, 1))
        for name, light in (
            ("flat", render.Light(ambient=1.0, diffuse=0.0)),
            ("lit", render.Light(direction=(1.0, 0.0, -1.0), ambient=0.2, diffuse=0.8)),
        ):
            fr = scene.render(pinhole, light=light)
            spread[name] = fr.rgb[fr.seg == ball].astype(float).std()
    assert spread["flat"] < 2.0 and spread["lit"] > 10.0


def test_the_package_keeps_the_names_the_rest_of_the_workbook_imports():
    from kpwork.render import maps, pairs, scene

    assert render.Scene is scene.Scene and render.PairRenderer is pairs.PairRenderer
    assert render.nearest_remap is maps.nearest_remap
    assert {"Frame", "Light", "Scene", "PairRenderer", "urdf_visual_boxes"} <= set(render.__all__)
