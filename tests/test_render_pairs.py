"""The pair renderer's shortcuts give the images a plain full render gives: culled window
renders, the marker image rendered over the clean one, the shared distortion tables."""

import numpy as np
import pybullet as pb
import pytest

from kpwork import datasets as ds
from kpwork import geometry as geo
from kpwork import render
from kpwork.camera import Camera
from kpwork.render import Light, PairRenderer, Scene
from kpwork.robots import load_spec


@pytest.fixture(scope="module")
def cam():
    """A half-size camera (320x240) with lens distortion that sees both robots whole."""
    K = np.array([[230.0, 0, 159.6], [0, 230.0, 119.8], [0, 0, 1]])
    T_world_cam = geo.look_at(
        np.array([0.0, -1.5, 0.5]), np.array([0.0, 0.0, 0.4]), np.array([0.0, 0.0, 1.0])
    )
    return Camera(
        K=K,
        dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0],
        width=320,
        height=240,
        T_cam_world=geo.inverse(T_world_cam),
    )


def _configs(robot: str, cam: Camera, n: int, seed: int = 5) -> np.ndarray:
    spec = load_spec(robot)
    cfg = ds.GenConfig(robot=robot, splits={"train": n}, seed=seed, margin_px=4.0)
    return ds.sample_configurations(spec, cam, cfg)["train"]


@pytest.fixture(scope="module", params=["panda", "excavator"])
def renderer(request, cam):
    pr = PairRenderer(load_spec(request.param), background_rgb=(96, 104, 112))
    yield pr, _configs(request.param, cam, 3)
    pr.close()


def test_every_link_is_drawn_inside_its_visual_box(renderer, cam):
    """The culling boxes (URDF visuals, link frames as pybullet places them) hold every pixel
    the TinyRenderer draws of their link."""
    pr, qs = renderer
    c, body = pr.scene.client, pr.robot.body
    pin = cam.copy(dist=np.zeros(5))
    boxes = {link: box for b, link, box, _ in pr.scene._cullable if b == body}
    assert boxes, "no link can be culled"
    for q in qs:
        pr.pose(q, markers=False)
        _, _, _, _, seg = pb.getCameraImage(
            pin.width,
            pin.height,
            pin.pybullet_view_matrix(),
            pin.pybullet_projection_matrix(),
            flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=c,
        )
        seg = np.asarray(seg).reshape(pin.height, pin.width)
        T = pr.scene._link_poses(body, list(boxes))
        for (link, box), T_wl in zip(boxes.items(), T, strict=True):
            ys, xs = np.nonzero((seg >= 0) & ((seg & 0xFFFFFF) == body) & ((seg >> 24) - 1 == link))
            if not len(xs):
                continue
            uv = pin.project(geo.transform_points(T_wl, box))
            assert xs.min() >= uv[:, 0].min() - 1 and xs.max() <= uv[:, 0].max() + 1, link
            assert ys.min() >= uv[:, 1].min() - 1 and ys.max() <= uv[:, 1].max() + 1, link


def test_culled_window_renders_are_the_unculled_ones_and_leave_the_scene_as_it_was(renderer, cam):
    pr, qs = renderer
    rng = np.random.default_rng(0)
    for q in qs:
        pr.pose(q, markers=True)
        full = pr.render(cam)
        for _ in range(3):
            w, h = rng.integers(12, 70, 2)
            win = (
                int(rng.integers(0, cam.width - w)),
                int(rng.integers(0, cam.height - h)),
                int(w),
                int(h),
            )
            culled = pr.render_window(cam, win, 3)
            cullable, pr.scene._cullable = pr.scene._cullable, []
            try:
                plain = pr.render_window(cam, win, 3)
            finally:
                pr.scene._cullable = cullable
            np.testing.assert_array_equal(culled, plain)
        again = pr.render(cam)  # every hidden shape got its colour back
        np.testing.assert_array_equal(again.rgb, full.rgb)
        np.testing.assert_array_equal(again.seg, full.seg)


def test_a_render_cull_hides_what_is_off_canvas(cam):
    """A window far from the Panda's base sees the base hidden during its render."""
    pr = PairRenderer(load_spec("panda"))
    try:
        pr.pose(_configs("panda", cam, 1)[0], markers=False)
        corner = pr.scene._window_canvas(cam, (0, 0, 8, 8), 3)[0]
        hidden = pr.scene._hide_outside(corner, 0.02)
        pr.scene._restore(hidden)
        assert len(hidden) >= len(pr.scene._cullable) - 2
        whole = pr.scene._window_canvas(cam, (0, 0, cam.width, cam.height), 1)[0]
        assert pr.scene._hide_outside(whole, 0.02) == []
    finally:
        pr.close()


def test_the_marker_image_rendered_over_the_clean_one_is_the_full_render(renderer, cam):
    pr, qs = renderer
    for q in qs:
        T = pr.pose(q, markers=False)
        clean = pr.render(cam)
        pr.show_markers(T)
        full = pr.render(cam)
        wins = pr.marker_windows(cam)
        assert len(wins) == len(pr.marker_bodies)
        over, _ = pr.render_over(cam, clean, list(wins.values()))
        inside = np.zeros((cam.height, cam.width), bool)
        for x0, y0, w, h in wins.values():
            inside[y0 : y0 + h, x0 : x0 + w] = True
        # outside the windows nothing was rendered again
        np.testing.assert_array_equal(over.rgb[~inside], clean.rgb[~inside])
        np.testing.assert_array_equal(over.seg[~inside], full.seg[~inside])
        # inside, the window renders rasterise the same samples (a crop's projection can round
        # an edge sample the other way)
        assert (over.seg != full.seg).sum() <= 3
        assert (over.rgb != full.rgb).any(-1).sum() <= 8
        assert np.isin(over.seg, pr.marker_bodies).sum() > 100
        d = np.abs(over.depth - full.depth)[over.seg == full.seg]
        assert d.max() < 1e-4  # m
        # a pixel differs from the clean image only where a marker's sample enters it
        changed = (over.rgb != clean.rgb).any(-1)
        assert changed.any() and inside[changed].all()


def test_a_window_too_small_for_its_marker_grows(cam):
    pr = PairRenderer(load_spec("excavator"), background_rgb=(96, 104, 112))
    try:
        T = pr.pose(_configs("excavator", cam, 1)[0], markers=False)
        clean = pr.render(cam)
        pr.show_markers(T)
        wins = pr.marker_windows(cam)
        good, _ = pr.render_over(cam, clean, list(wins.values()))
        small = [(x0 + w // 2 - 2, y0 + h // 2 - 2, 4, 4) for x0, y0, w, h in wins.values()]
        grown, _ = pr.render_over(cam, clean, small)
        assert (grown.seg != good.seg).sum() <= 3
        assert (grown.rgb != good.rgb).any(-1).sum() <= 8
    finally:
        pr.close()


def test_with_shadows_the_marker_image_is_rendered_whole(cam):
    pr = PairRenderer(load_spec("excavator"))
    try:
        T = pr.pose(_configs("excavator", cam, 1)[0], markers=False)
        light = Light(shadow=True)
        clean = pr.render(cam, light)
        pr.show_markers(T)
        over, canv = pr.render_over(cam, clean, list(pr.marker_windows(cam).values()), light)
        assert canv == []
        full = pr.render(cam, light)
        np.testing.assert_array_equal(over.rgb, full.rgb)
        with pytest.raises(ValueError, match="base frame"):
            pr.render_over(cam, render.Frame(clean.rgb[:10], clean.depth, clean.seg), [])
    finally:
        pr.close()


def test_a_window_frame_is_the_full_frame_inside_the_window(cam):
    with Scene() as scene:
        from kpwork.markers import texture

        R = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # facing the camera (-y)
        scene.add_textured_quad(
            texture(3, cell_px=8), (0.2, 0.2), geo.make_transform(R, [-0.1, 0.0, 0.5]), grid=(8, 8)
        )
        for c in (cam, cam.copy(dist=np.zeros(5))):
            full = scene.render(c)
            ys, xs = np.nonzero(full.seg >= 0)
            x0, y0, w, h = win = (int(xs.max()) - 30, int(ys.min()) - 25, 60, 50)  # a corner
            part = scene.render_window_frame(c, win)
            sl = (slice(y0, y0 + h), slice(x0, x0 + w))
            assert (part.seg != full.seg[sl]).sum() <= 2
            assert (part.rgb != full.rgb[sl]).any(-1).sum() <= 4
            same = part.seg == full.seg[sl]
            assert np.abs(part.depth - full.depth[sl])[same].max() < 1e-4
            assert 400 < (part.seg >= 0).sum() < 1000


def test_culling_needs_one_visual_per_link_and_a_box():
    pr = PairRenderer(load_spec("excavator"))
    try:
        with pytest.raises(ValueError, match="visual shapes"):
            pr.scene.add_cullable(pr.robot.body, -1, np.zeros((8, 3)))  # three boxes
        with pytest.raises(ValueError, match="box_local"):
            pr.scene.add_cullable(pr.robot.body, 1, np.zeros((4, 3)))
    finally:
        pr.close()


def test_urdf_visual_boxes(tmp_path):
    boxes = render.urdf_visual_boxes(load_spec("excavator").urdf)
    # the base link's three boxes: x from -0.17 to 0.17 (tracks), z from 0 to 0.055
    lo, hi = boxes["base_link"].min(0), boxes["base_link"].max(0)
    np.testing.assert_allclose([lo[0], hi[0], lo[2], hi[2]], [-0.17, 0.17, 0.0, 0.055], atol=1e-9)
    panda = render.urdf_visual_boxes(load_spec("panda").urdf)
    assert all(b is not None and b.shape == (8, 3) for b in panda.values())
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        "<robot><link name='a'><visual><geometry><mesh filename='x.stl'/>"
        "</geometry></visual></link></robot>"
    )
    assert render.urdf_visual_boxes(bad) == {"a": None}
    bad.write_text("<robot><link")
    with pytest.raises(ValueError, match="bad.urdf"):
        render.urdf_visual_boxes(bad)


def test_the_1x_tables_are_the_exact_undistortion_of_every_pixel(cam):
    from kpwork.render import maps

    pin, hi, lo = maps._distortion_maps(maps._camera_key(cam), 1)
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    ex = cam.undistort(np.stack([u, v], -1).astype(float))
    d = np.stack(hi, -1) - ex
    # the tables are (undistorted - canvas origin) in the canvas' pixels: one offset per axis
    assert np.ptp(d[..., 0]) < 1e-3 and np.ptp(d[..., 1]) < 1e-3
    np.testing.assert_array_equal(np.stack(lo, -1), np.round(np.stack(hi, -1)))
    assert pin.width >= cam.width and pin.height >= cam.height


def test_a_3x_canvas_gives_the_1x_frame_and_the_3x_windows_it_holds(renderer, cam):
    """The marker image from the 1x samples of 3x window renders (every third row and
    column) is the full 1x render; a label window cut from such a canvas is the one rendered
    for itself."""
    pr, qs = renderer
    for q in qs[:2]:
        T = pr.pose(q, markers=False)
        clean = pr.render(cam)
        pr.show_markers(T)
        full = pr.render(cam)
        wins = pr.marker_windows(cam, 6, 0.5)
        over, canvases = pr.render_over(cam, clean, list(wins.values()), supersample=3)
        assert len(canvases) == len(wins) and all(c.s == 3 for c in canvases)
        assert (over.seg != full.seg).sum() <= 3
        assert (over.rgb != full.rgb).any(-1).sum() <= 8
        for (x0, y0, w, h), cv in zip(wins.values(), canvases, strict=True):
            inner = (x0 + 2, y0 + 2, w - 4, h - 4)
            cut = cv.rgb(inner)
            own = pr.render_window(cam, inner, 3)
            assert cut is not None and cut.shape == own.shape
            assert np.abs(cut.astype(int) - own).max() <= 2
            assert (cut != own).any(-1).mean() < 0.01
            assert cv.rgb((0, 0, cam.width, cam.height)) is None  # not held
            with pytest.raises(ValueError, match="not inside this canvas"):
                cv.frame((0, 0, cam.width, cam.height))


def test_a_canvas_of_the_whole_image_is_the_full_render(cam):
    """Windows reaching the image's edges: the canvases hold every sample they interpolate."""
    pr = PairRenderer(load_spec("panda"), background_rgb=(96, 104, 112))
    try:
        pr.pose(_configs("panda", cam, 1)[0], markers=True)
        full = pr.render(cam)
        whole = (0, 0, cam.width, cam.height)
        fr, _ = pr.scene.render_canvas(cam, whole, 1).frame(whole)
        np.testing.assert_array_equal(fr.rgb, full.rgb)
        np.testing.assert_array_equal(fr.seg, full.seg)
        # at 3x the same rays are rasterised at another scale: a few edge samples round the
        # other way (here 7 of 76800 segmentation pixels)
        fr, _ = pr.scene.render_canvas(cam, whole, 3).frame(whole)
        assert (fr.seg != full.seg).mean() < 5e-4
        assert (fr.rgb != full.rgb).any(-1).mean() < 1e-3
        np.testing.assert_array_equal(
            pr.scene.render_canvas(cam, whole, 3).rgb(whole), pr.render(cam, supersample=3).rgb
        )
    finally:
        pr.close()
