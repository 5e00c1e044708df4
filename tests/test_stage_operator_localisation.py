import numpy as np
import pandas as pd
import pytest
import yaml

from kpwork import geometry as geo
from kpwork import humanoid as hu
from kpwork import operator_cell as oc
from kpwork import params
from kpwork.stages import operator_localisation as ol

STEM = "08_operator_localisation"


@pytest.fixture(scope="module")
def P():
    v = yaml.safe_load(params.params_path(STEM, "smoke").read_text())
    return params.validate(STEM, v)


def _with(P, **kw):
    return params.validate(STEM, {**P.as_dict(), **kw})


def test_setup_checks_clip_splits_and_azimuths(P):
    S = ol.setup(P)
    assert len(S.rig) == P.n_cams and S.iso["S_p"] > 0
    with pytest.raises(ValueError, match="must not share"):
        ol.setup(_with(P, val_clips=("walk",)))
    with pytest.raises(Exception, match="no motion clip 'moonwalk'"):
        ol.setup(_with(P, test_clips=("moonwalk",)))
    with pytest.raises(ValueError, match="azimuths"):
        ol.setup(_with(P, cam_azimuths_deg=(0.0, 90.0)))


def test_rig_faces_the_cell_and_training_views_are_held_out(P, rng):
    S = ol.setup(P)
    for cam in S.rig:
        uv = cam.project(S.centre[None])[0]
        assert np.linalg.norm(uv - [cam.cx, cam.cy]) < 0.1 * cam.width
    cams = ol.train_cameras(P, S, 40, rng)
    for c in cams:
        d = geo.inverse(c.T_cam_world)[:3, 3][:2] - S.centre[:2]
        a = np.degrees(np.arctan2(d[1], d[0]))
        gap = min(abs((a - b + 180) % 360 - 180) for b in S.az_deg)
        assert gap >= P.train_azimuth_gap_deg - 4  # the look-at target wobbles by 5 cm


def _records(rng, cams, n=6):
    rows = []
    for f in range(n):
        P3 = np.array([1.0, 0.0, 0.0]) + rng.uniform([-0.3, -0.3, 0.1], [0.3, 0.3, 1.6], (hu.K, 3))
        for c, cam in enumerate(cams):
            uv = cam.project(P3)
            box = np.r_[uv.min(0), uv.max(0)]
            pv = oc.PersonView(
                0,
                box,
                float(np.prod(box[2:] - box[:2])),
                P3,
                uv,
                np.full(hu.K, 2),
                np.zeros(hu.K, bool),
                None,
                np.zeros((2, 3)),
                uv,
                uv[[5, 0]],
            )
            rows.append(dict(frame=f, cam=c, pid=0, pv=pv))
    return pd.DataFrame(rows)


def test_scores_of_perfect_and_shifted_predictions(P, rng):
    S = ol.setup(P)
    rec = _records(rng, S.rig)
    true = np.stack([np.column_stack([p.uv, np.ones(hu.K)]) for p in rec.pv])
    s = ol.scores_2d(rec, true)
    assert s["oks_ap"] == pytest.approx(1.0) and s["pdj_005"] == 1.0 and s["pckh_05"] == 1.0
    bad = true.copy()
    bad[..., 0] += 25.0
    s2 = ol.scores_2d(rec, bad)
    assert s2["oks_ap"] < 0.5 and s2["pdj_005"] < 1.0 and s2["err_median_px"] == pytest.approx(25)
    tab = ol.per_camera(rec, true, [c.name for c in S.rig])
    assert list(tab.index) == [c.name for c in S.rig] and (tab.oks_ap > 0.99).all()


def test_triangulation_study_recovers_exact_points(P, rng):
    S = ol.setup(P)
    rec = _records(rng, S.rig)
    true = np.stack([np.column_stack([p.uv, np.ones(hu.K)]) for p in rec.pv])
    people = ol.people_3d(rec, true, len(S.rig))
    assert len(people) == 6 and people[0].uv.shape == (len(S.rig), hu.K, 2)
    for m in ol.METHODS:
        t = ol.mpjpe_table(S.rig, people, m, 5.0, 0.1)
        assert (t.mpjpe_mm < 1e-6).all() and set(t.cams) == set(range(2, len(S.rig) + 1))
    # with peaks: a stronger wrong peak in one camera is outvoted by the others' agreement
    wrong = true.copy()
    wrong[rec.cam.to_numpy() == 0, :, :2] += 40.0
    peaks = np.stack([wrong[..., :3], true[..., :3]], 2)  # (N, 17, 2, 3)
    peaks[..., 0, 2], peaks[..., 1, 2] = 0.9, 0.6
    pp = ol.people_3d(rec, wrong, len(S.rig), peaks)
    assert pp[0].peak_uv.shape == (len(S.rig), hu.K, 2, 2)
    # two cameras: top1 cannot tell which view is wrong, the peaks' epipolar agreement can
    t1 = ol.mpjpe_table(S.rig, pp, "top1", 1.0, 0.1, sizes=[2])
    rb = ol.mpjpe_table(S.rig, pp, "robust", 1.0, 0.1, sizes=[2])
    with0 = t1.subset.str.contains("0")
    assert rb.mpjpe_mm.max() < 1e-6 < t1.mpjpe_mm[with0].min()
    # the robust 3D points brought back into each view undo the wrong camera's error
    mv = ol.reprojected_2d(S.rig, rec, wrong, pp, 1.0, 0.1)
    np.testing.assert_allclose(mv[..., :2], true[..., :2], atol=1e-6)
    np.testing.assert_array_equal(mv[..., 2:], wrong[..., 2:])
    X = ol.triangulate_all(S.rig, pp, range(len(S.rig)), "robust", 5.0, 0.1)
    Xs = np.stack([ol.triangulate(S.rig, p, range(len(S.rig)), "robust", 5.0, 0.1) for p in pp])
    np.testing.assert_allclose(X, Xs, atol=1e-9)
    noise = ol.noise_table(
        _with(P, noise_ladder_px=(0.0, 2.0)), S.rig, people, np.random.default_rng(0)
    )
    assert noise.mpjpe_mm.iloc[0] < 1e-6 < noise.mpjpe_mm.iloc[1]
    assert np.isnan(ol.occluded_mpjpe(S.rig, people, 5.0, 0.1)["mpjpe_mm_occluded"])


def test_approaches_are_balanced_and_outside_the_band(P):
    S = ol.setup(P)
    cell = oc.Cell()
    try:
        apps = ol.plan_approaches(_with(P, n_approaches=4), S, cell, np.random.default_rng(1))
    finally:
        cell.close()
    assert sum(a.hazardous for a in apps) == 2 and len(apps) == 4
    for a in apps:
        assert abs(a.d_true.min() - S.iso["S_p"]) >= P.approach_band_m
        assert (a.d_true.min() < S.iso["S_p"]) == a.hazardous
        assert len(a.states) == len(a.d_true) >= P.approach_hold_frames + 1


def test_background_renders_are_the_frames_a_direct_render_gives(P):
    S = ol.setup(P)
    Q = _with(P, n_val_frames=1, n_test_frames=2)
    val, test, app = ol.start_renders(Q, S).result()
    assert len(val.views) == 1 and len(test.views) == 2 and app == []
    direct = oc.render_states(test.states, S.rig, "test", S.cfg, workers=1, keep_rgb=True)
    for a, b in zip(test.views, direct, strict=True):
        for va, vb in zip(a, b, strict=True):
            np.testing.assert_array_equal(va.rgb, vb.rgb)
            assert [p.pid for p in va.people] == [p.pid for p in vb.people]
