# first: kpwork sets OMP_WAIT_POLICY and the AVX2 cap (kpwork.isa) before numpy and torch load
import kpwork  # noqa: F401, I001

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def camera():
    from kpwork.camera import Camera

    K = np.array([[459.3, 0.0, 319.4], [0.0, 459.2, 240.3], [0.0, 0.0, 1.0]])
    return Camera(K=K, dist=[-0.06, 0.08, 0.0008, -0.0005, 0.01], width=640, height=480)


@pytest.fixture(scope="module")
def cams():
    """A half-size camera (320x240) with lens distortion, looking at the Panda's plane, and
    its calibration (focal lengths 0.05 % off): the (true, calibrated) pair of a dataset."""
    from kpwork import geometry as geo
    from kpwork.camera import Camera

    K = np.array([[230.0, 0, 159.6], [0, 230.0, 119.8], [0, 0, 1]])
    T_world_cam = geo.look_at(
        np.array([0.0, -1.3, 0.5]), np.array([0.0, 0.0, 0.45]), np.array([0.0, 0.0, 1.0])
    )
    true = Camera(
        K=K,
        dist=[-0.06, 0.08, 0.0008, -0.0005, 0.0],
        width=320,
        height=240,
        T_cam_world=geo.inverse(T_world_cam),
    )
    return true, true.copy(K=K * [[1.0005], [0.9995], [1]])


def random_transform(rng, t_scale=1.0):
    from kpwork import geometry as geo

    w = rng.normal(size=3)
    w *= rng.uniform(0, np.pi) / np.linalg.norm(w)
    return geo.make_transform(geo.exp_so3(w), rng.normal(size=3) * t_scale)


def pytest_collection_modifyitems(session, config, items):
    """The smoke notebooks first: with ``make test``'s two xdist workers (``--dist loadfile``:
    a file's tests stay on one worker, so the notebooks' session fixture runs once), the
    longest file starts at once and the unit tests fill the other worker beside it."""
    items.sort(key=lambda it: it.path.name != "test_notebooks.py")  # stable: order kept


def small_hole_config(**changes):
    """A small hole-mode detector config for 128x96 images with two keypoints (the tests'
    tiny trainings); ``changes`` replace or add fields, e.g. the wide context stage."""
    from kpwork import detector as dt

    base = dict(
        n_keypoints=2,
        image_hw=(96, 128),
        coarse_width=8,
        refine_width=8,
        crop_px=64,
        hole=True,
        hole_radius_px=(6.0, 7.0),
        hole_rho_px=(4.0,),
        refine_scale=0.5,
        refine_head="regress",
    )
    return dt.DetectorConfig(**{**base, **changes})
