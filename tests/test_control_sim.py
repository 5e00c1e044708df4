import numpy as np
import pytest

from kpwork import control_sim as cs
from kpwork import docking as dk
from kpwork import pnp


@pytest.fixture(scope="module")
def dock_view():
    """A docking camera 1.2 m from seed 004's board, slightly off-centre, and its scene."""
    tgt, Tbc = dk.Target(), dk.T_base_cam(0.45)
    cam = dk.c920(935.0, 933.0, 482.0, 357.5, (0.08, -0.2, 0.0, 0.0, 0.0))
    x, r = 0.15, 1.2
    T_wc = dk.T_world_base(x, r, dk.facing_yaw(x, r) + 0.05) @ Tbc
    with dk.DockScene(tgt, husky=False) as sc:
        seg = cs.dock_segmentation(sc, cam, T_wc)
        yield tgt, Tbc, cam, sc, cs.Frame(rgb=None, depth=None, seg=seg)


def test_lateral_sd_matches_the_scatter_of_noisy_solves(dock_view):
    tgt, Tbc, cam, sc, frame = dock_view
    uv0 = np.concatenate([cs.quad_corners(frame.seg, b) for b in sc.logo_ids])
    rng = np.random.default_rng(4)
    lat, sds = [], []
    for _ in range(300):
        r = pnp.solve_pnp_recommended(
            tgt.object_points("corners"), uv0 + rng.normal(0, 0.5, uv0.shape), cam, sigma_px=0.5
        )
        lat.append(dk.docking_from_estimate(r.T_cam_obj, tgt, Tbc)[0])
        sds.append(cs.lateral_sd_m(r, tgt, Tbc))
    # first-order covariance against the Monte Carlo spread (300 draws: about 4 % sampling error)
    assert np.median(sds) == pytest.approx(np.std(lat), rel=0.15)


def test_a_pose_more_uncertain_than_the_gate_is_refused_and_counted(dock_view):
    tgt, Tbc, cam, sc, frame = dock_view
    stats: dict = {}
    args = ("recommended", frame, sc, cam, tgt, Tbc, 0.5)
    d = cs.estimate_docking(*args, np.random.default_rng(0), 3.0, np.inf, stats)
    assert d is not None and stats.get("refused_sd", 0) == 0 and len(stats["lateral_sd_m"]) == 1
    sd = stats["lateral_sd_m"][0]
    assert 0 < sd < 0.02
    # the same draw, a gate just below its standard deviation: refused, and counted
    assert cs.estimate_docking(*args, np.random.default_rng(0), 3.0, 0.99 * sd, stats) is None
    assert stats["refused_sd"] == 1 and stats["lateral_sd_m"][1] == pytest.approx(sd)
    again = cs.estimate_docking(*args, np.random.default_rng(0), 3.0, 1.01 * sd, stats)
    np.testing.assert_array_equal(again, d)


# every name of the single module control_sim was, before it became a package along its own
# sections (perception, servo, pid, dock): `from kpwork.control_sim import X` keeps working
_PUBLIC = [
    "Perception",
    "spawn_rng",
    "add_sensor_noise",
    "VSConfig",
    "VSRun",
    "vs_run",
    "vs_targets",
    "tune_gain",
    "PIDConfig",
    "ambiguous_joints",
    "PIDRun",
    "pid_run",
    "quad_corners",
    "DockConfig",
    "DockRun",
    "lateral_sd_m",
    "estimate_docking",
    "dock_segmentation",
    "dock_run",
    "dock_starts",
    "T_cam_base",
    "Frame",
    "_noise_table",
    "_Timer",
    "_load_detector",
    "end_effector",
]


def test_every_name_importers_use_is_in_the_package():
    import importlib

    import kpwork.control_sim as pkg

    missing = [n for n in _PUBLIC if not hasattr(pkg, n)]
    assert not missing, f"kpwork.control_sim lacks {missing}"
    assert sorted(pkg.__all__) == sorted(_PUBLIC)
    # each name is the section module's own object, not a copy
    for sub in ("perception", "servo", "pid", "dock"):
        m = importlib.import_module(f"kpwork.control_sim.{sub}")
        for n in _PUBLIC:
            if n in vars(m) and getattr(m, n).__module__ == m.__name__:
                assert getattr(pkg, n) is getattr(m, n)
