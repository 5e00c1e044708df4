"""Notebook 07's loops and studies: what the speed-ups must keep (the same numbers) and what
the parallel studies promise (results that do not depend on the workers)."""

import json
import pickle

import numpy as np
import pandas as pd
import pytest
import yaml

from kpwork import control_sim as cs

# stage 01's true camera of the default profile (pose and intrinsics, rounded)
CAMERA = {
    "name": "cam0",
    "width": 640,
    "height": 480,
    "K": [[459.3343, 0.0, 319.4449], [0.0, 459.2091, 240.2575], [0.0, 0.0, 1.0]],
    "dist": [-0.06, 0.08, 0.0008, -0.0005, 0.0],
    "T_cam_world": [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, -0.0384331, -0.9992612, 0.4496675],
        [0.0, 0.9992612, -0.0384331, 1.3182561],
        [0.0, 0.0, 0.0, 1.0],
    ],
}


@pytest.fixture(scope="module")
def setup_smoke(tmp_path_factory):
    """Notebook 07's setup from the smoke params, with a camera of its own."""
    from kpwork import params
    from kpwork.stages import control_simulation as study

    d = tmp_path_factory.mktemp("calibration")
    for name in ("camera.json", "camera_true.json"):
        (d / name).write_text(json.dumps(CAMERA))
    values = yaml.safe_load(params.params_path("07_control_simulation", "smoke").read_text())
    values.update(
        calibration_dir=str(d),
        detector_panda_path=str(d / "none.pt"),
        detector_panda_prior_path=str(d / "none_prior.pt"),
        detector_excavator_path=str(d / "none.pt"),
    )
    P = params.validate("07_control_simulation", values)
    return P, study.setup(P)


def _tiny_detector():
    """A hole-mode detector with random weights, run as the coarse net alone (as notebook 07)."""
    import torch

    from kpwork import detector as det

    torch.manual_seed(0)
    cfg = det.DetectorConfig(
        n_keypoints=3,
        image_hw=(64, 96),
        coarse_width=8,
        refine_width=8,
        crop_px=32,
        hole=True,
        hole_radius_px=(4.0, 4.0, 4.0),
    )
    return det.apply_passes(det.Detector.new(cfg), "coarse_only")


def test_sensor_noise_is_a_rounded_gaussian():
    from scipy.special import ndtr

    for sigma in (0.7, 2.0, 9.0):  # the table: each offset's probability to 2^-16
        table = cs._noise_table(sigma)
        k = np.arange(table.min() - 1, table.max() + 2)
        p = ndtr((k + 0.5) / sigma) - ndtr((k - 0.5) / sigma)
        share = np.array([(table == kk).sum() for kk in k]) / 65536
        assert len(table) == 65536 and np.abs(share - p).max() <= 2.0**-16 + 1e-12
    grey = np.full((300, 400, 3), 128, np.uint8)
    d = cs.add_sensor_noise(grey, 2.0, np.random.default_rng(0)).astype(int) - 128
    k = np.arange(-8, 9)
    p = ndtr((k + 0.5) / 2.0) - ndtr((k - 0.5) / 2.0)
    f = np.array([(d == kk).mean() for kk in k])
    assert np.all(np.abs(f - p) <= 5 * np.sqrt(p * (1 - p) / d.size) + 1e-4)
    edge = np.array([[[0, 255, 1]]], np.uint8).repeat(5000, axis=1)
    out = cs.add_sensor_noise(edge, 2.0, np.random.default_rng(1))
    assert out.dtype == np.uint8 and out[..., 0].min() == 0 and out[..., 1].max() == 255
    assert (out[..., 0] > 0).any() and (out[..., 1] < 255).any()  # clipped, not wrapped
    with pytest.raises(ValueError, match="sigma_dn"):
        cs.add_sensor_noise(grey, 0.0, np.random.default_rng(0))


def test_frames_of_one_render_are_the_readings_one_at_a_time(tmp_path):
    # several readings of one frame go through the detector as one batch: the same noise
    # draws and the same keypoints as that many calls, to the last bit
    det = _tiny_detector()
    rgb = np.random.default_rng(2).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    uv = np.zeros((3, 2))

    def perception():
        p = cs.Perception(None, 0.0, 0.5, np.random.default_rng(3), image_noise_dn=2.0)
        p.detector, p.kind = det, "detector"
        return p

    batch = perception().frames(rgb, uv, 5)
    one = perception()
    single = [one(rgb, uv) for _ in range(5)]
    for (a, va), (b, vb) in zip(batch, single, strict=True):
        assert np.array_equal(a, b) and np.array_equal(va, vb)
    assert not np.array_equal(batch[0][0], batch[1][0])  # the camera's noise differs

    # a perception that reads its keypoints another way keeps its own __call__
    class Shifted(cs.Perception):
        def __call__(self, rgb, uv_true):
            return np.asarray(uv_true, float) + 1.0, np.ones(len(uv_true), bool)

    s = Shifted(None, 0.0, 0.0, np.random.default_rng(0))
    assert all(np.array_equal(u, uv + 1.0) for u, _ in s.frames(None, uv, 3))


def test_a_pickled_perception_reloads_its_detector_and_a_move_its_own_stream(tmp_path):
    det = _tiny_detector()
    path = tmp_path / "det.pt"
    det.save(path)
    p = cs.Perception(str(path), 0.0, 0.5, np.random.default_rng(4), "coarse_only", 2.0)
    assert p.kind == "detector"
    q = pickle.loads(pickle.dumps(p))
    assert q.detector is not None and q.kind == "detector"
    rgb = np.random.default_rng(5).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    a = p.for_move((0, 3))(rgb, np.zeros((3, 2)))
    b = q.for_move((0, 3))(rgb, np.zeros((3, 2)))
    assert np.array_equal(a[0], b[0])
    # a move's stream depends on the key, not on what the perception drew before
    p.rng.normal(size=100)
    c = p.for_move((0, 3))(rgb, np.zeros((3, 2)))
    d = p.for_move((1, 3))(rgb, np.zeros((3, 2)))
    assert np.array_equal(a[0], c[0]) and not np.array_equal(a[0], d[0])


class _CountingRenderer:
    """A stand-in PairRenderer: an image that encodes the pose, and a count of renders."""

    def __init__(self):
        self.renders = 0
        self.q = None

    def pose(self, q, markers=True):
        self.q = np.array(q, float)

    def render(self, camera):
        self.renders += 1

        class F:
            rgb = self.q.copy()

        return F()


def _model(robot: str, eye, target):
    from kpwork import geometry as geo
    from kpwork import kinematics as kin
    from kpwork import robots
    from kpwork.camera import Camera

    spec = robots.load_spec(robot)
    cam = Camera(
        K=[[459.3, 0, 319.4], [0, 459.2, 240.3], [0, 0, 1]],
        dist=[0.0] * 5,
        T_cam_world=geo.inverse(geo.look_at(eye, target)),
    )
    return cam, kin.ProjectionModel(cam, cs.T_cam_base(cam, spec), kin.chain_from_spec(spec))


def test_a_still_arm_is_rendered_once_and_every_frame_shows_its_own_pose():
    _, model = _model("excavator", [0.0, -2.0, 0.4], [0.0, 0.0, 0.4])
    ren = _CountingRenderer()
    seen = []

    class Reads(cs.Perception):
        def __call__(self, rgb, uv_true):
            seen.append((rgb.copy(), np.array(uv_true)))
            return np.array(uv_true, float), np.ones(len(uv_true), bool)

    per = Reads(None, 0.0, 0.0, np.random.default_rng(0))
    q0, q_ref = np.zeros(4), np.array([0.1, 0.1, -0.1, 0.1])
    cfg = cs.PIDConfig(motor_rate_per_pwm=2e-4, horizon_s=20.0)
    run = cs.pid_run(model, model, q0, q_ref, cfg, "paper", per, ren, None)
    # each frame's image is the render of the pose the frame was taken at
    for rgb, uv in seen:
        np.testing.assert_array_equal(model(rgb)[0], uv)
    poses = [s[0] for s in seen]
    changes = 1 + sum(not np.array_equal(a, b) for a, b in zip(poses[:-1], poses[1:], strict=True))
    assert ren.renders == changes < len(seen) / 2  # the arm stood still for most frames
    assert run.frames == ren.renders  # the loop rate counts the frames rendered


def test_rests_render_once_and_the_loop_times_its_own_frames():
    cam, model = _model("panda", [0.0, -1.3, 0.5], [0.0, 0.0, 0.45])
    ren = _CountingRenderer()
    per = cs.Perception(None, 1.0, 0.0, np.random.default_rng(0))
    cfg = cs.VSConfig(gain=1.2, horizon_s=2.0, rest_frames=10)
    q_ref = np.array([0.3, -0.4, 0.5])
    run = cs.vs_run(model, q_ref + 0.2, q_ref, cfg, per, ren, cam)
    steps = int(round(cfg.horizon_s * cfg.rate_hz)) + 1
    rests = 2 + len(q_ref)  # reference, start, one exploratory motion per joint
    assert ren.renders == rests + steps - 1
    assert run.frames == steps - 1


def test_dock_segmentation_is_the_full_renders():
    from kpwork import docking as dk

    tgt, Tbc = dk.Target(), dk.T_base_cam(0.45)
    rng = np.random.default_rng(0)
    with dk.DockScene(tgt, husky=False) as sc:
        for dist in ((0.08, -0.2, 0.0, 0.0, 0.0), (0.0,) * 5):
            cam = dk.c920(935.0, 933.0, 482.0, 357.5, dist)
            for _ in range(3):
                x, r = rng.uniform(-0.4, 0.4), rng.uniform(0.5, 1.5)
                T = dk.T_world_base(x, r, dk.facing_yaw(x, r) + rng.normal(0, 0.2)) @ Tbc
                full = sc.render(cam, T).seg
                seg = cs.dock_segmentation(sc, cam, T)
                assert seg.dtype == full.dtype and np.array_equal(seg, full)
                assert (seg >= 0).any()


def test_the_studies_do_not_depend_on_the_workers(setup_smoke):
    # every move seeded by its own key: one process or two, the same rows to the last bit
    from kpwork.stages import control_simulation as study

    P, S = setup_smoke
    rng = np.random.default_rng(0)
    vs_pairs = study.valid_pairs(S, "panda", 3, P.vs_offset_rad, P.margin_px, rng)
    pid_pairs = study.valid_pairs(S, "excavator", 2, P.pid_offset_rad, P.margin_px, rng)
    starts = cs.dock_starts(1, (0.9, 1.2), 0.2, 2.0, rng)
    S.vs_cfg.horizon_s, S.pid_cfg.horizon_s, S.dock_cfg.horizon_s = 1.5, 4.0, 2.0
    per = cs.Perception(None, 1.0, 0.0, np.random.default_rng(10))
    out = {}
    for w in (1, 2):
        (a, _, _), (b, _, _) = study.vs_studies(
            S,
            [
                study.VSJob("noise", vs_pairs, per, S.vs_cfg, True, stream=0),
                study.VSJob("again", vs_pairs, per, S.vs_cfg, False, stream=1),
            ],
            w,
        )
        c, _, _ = study.pid_study(S, pid_pairs, per, ["paper", "smith"], False, workers=w)
        e, _, _ = study.dock_study(S, starts, ["recommended", "paper"], np.random.default_rng(3), w)
        out[w] = (a, b, c, e)
    for x, y in zip(out[1], out[2], strict=True):
        pd.testing.assert_frame_equal(x, y, check_exact=True)
    a, b = out[1][:2]
    # two streams of one perception draw different noise (the same targets)
    assert not np.array_equal(a.final_rms_px.to_numpy(), b.final_rms_px.to_numpy())
    # the sweep's moves are pid_study's tasks; its rows name their variant
    d = study.pid_rate_sweep(S, pid_pairs, per, [2e-4, 4e-4], ("paper", "smith"))
    assert list(d.variant) == ["paper"] * 2 + ["smith"] * 2
    assert list(d.motor_rate_per_pwm) == [2e-4, 4e-4] * 2


def test_an_error_model_without_detections_names_the_threshold(setup_smoke):
    from kpwork.stages import control_simulation as study

    P, S = setup_smoke

    class Unsure(cs.Perception):  # every keypoint scored below the threshold
        def __call__(self, rgb, uv_true):
            return np.array(uv_true, float), np.zeros(len(uv_true), bool)

    per = Unsure(None, 1.0, 0.3, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"pid_min_score.*Lower pid_min_score"):
        study.fit_error_model(S, per, 4, P.pid_offset_rad, P.margin_px, np.random.default_rng(1))


def test_boxes_from_segmentation_are_the_masks_pixel_extremes():
    from kpwork import docking as dk

    rng = np.random.default_rng(0)
    for _ in range(30):
        seg = np.full((72, 96), -1, np.int32)
        for b in (3, 4):
            x0, y0 = rng.integers(0, 90), rng.integers(0, 70)
            seg[y0 : y0 + rng.integers(1, 20), x0 : x0 + rng.integers(1, 30)] = b
        seg[rng.integers(0, 72, 3), rng.integers(0, 96, 3)] = 5  # scattered pixels
        got = dk.boxes_from_segmentation(seg, [3, 4, 5, 6])
        for i, b in enumerate([3, 4, 5]):
            v, u = np.nonzero(seg == b)
            np.testing.assert_array_equal(
                got[i], [[u.min() - 0.5, v.min() - 0.5], [u.max() + 0.5, v.max() + 0.5]]
            )
        assert np.isnan(got[3]).all()  # no pixel of logo 6


# ----------------------------------------------------------------------------- issue 34


def _with(P, **kw):
    """Notebook 07's params with some values changed (as the functions read them)."""
    from types import SimpleNamespace

    return SimpleNamespace(**{**P.as_dict(), **kw})


def test_the_motor_rate_is_the_urdf_velocity_at_full_drive(setup_smoke):
    from kpwork import robots
    from kpwork.params import ParamsError
    from kpwork.stages import control_simulation as study

    P, _ = setup_smoke
    spec = robots.load_spec("excavator")
    r = study.motor_rate_from_velocity(spec, 45.0)
    assert r == pytest.approx(0.4 / (255.0 - 45.0), rel=1e-12)
    # full drive turns the motor model's joint at the URDF's 0.4 rad/s
    from kpwork import control as ctl

    assert ctl.MotorModel(r, 45.0, 255.0).rate(np.array([255.0]))[0] == pytest.approx(0.4)
    assert study.check_motor_rate(P, spec) == pytest.approx(r)
    with pytest.raises(ParamsError, match=r"motor_rate_per_pwm 0.0002 is not the rate"):
        study.check_motor_rate(_with(P, motor_rate_per_pwm=0.0002), spec)
    assert np.isnan(
        study.check_motor_rate(
            _with(P, motor_rate_per_pwm=0.0002, motor_rate_source="assumed"), spec
        )
    )


def test_the_end_effector_is_the_bucket_tip(setup_smoke):
    import pybullet as pb

    from kpwork import kinematics as kin
    from kpwork import robots
    from kpwork.robots import PybulletRobot
    from kpwork.stages import control_simulation as study

    _, S = setup_smoke
    spec = S.specs["excavator"]
    chain = S.models_true["excavator"].chain
    off = study.ee_offset_m(spec)
    assert S.pid_cfg.ee_offset_m == pytest.approx(tuple(off))
    c = pb.connect(pb.DIRECT)
    try:
        rb = PybulletRobot(spec, c)
        T_base_world = np.linalg.inv(spec.T_world_base)
        for q in spec.sample_q(np.random.default_rng(0), 5):
            rb.set_q(q)
            tip = (T_base_world @ rb.T_world_link("bucket_tip_link"))[:3, 3]
            np.testing.assert_allclose(cs.end_effector(chain, q, off), tip, atol=1e-6)
            # 9 cm from the bucket's joint, as the URDF puts it
            j4 = (T_base_world @ rb.T_world_link("bucket_link"))[:3, 3]
            assert np.linalg.norm(tip - j4) == pytest.approx(0.09, abs=1e-6)
    finally:
        pb.disconnect(c)
    # no offset: the last keypoint itself
    q = spec.sample_range.mean(axis=1)
    np.testing.assert_allclose(cs.end_effector(chain, q), kin.keypoints(chain, q)[-1], atol=1e-12)
    assert robots  # imported for the spec's module


def test_a_move_reports_table_5_1_errors_per_joint(setup_smoke):
    from dataclasses import replace

    _, S = setup_smoke
    m = S.models_true["excavator"]
    q0 = S.specs["excavator"].sample_range.mean(axis=1)
    qr = q0 + np.array([0.35, -0.2, 0.3, 0.4])  # per radian: 63, 36, 54, 72 PWM
    cfg = replace(S.pid_cfg, horizon_s=8.0, gain_unit="rad")
    r = cs.pid_run(
        m, m, q0, qr, cfg, "paper", cs.Perception(None, 0.0, 0.0, np.random.default_rng(0))
    )
    for j in range(4):
        assert r.metrics[f"err_gt_deg_j{j + 1}"] == pytest.approx(
            np.degrees(abs(r.theta[-1, j] - qr[j]))
        )
        assert r.metrics[f"err_meas_deg_j{j + 1}"] == pytest.approx(
            np.degrees(abs(r.meas[-1, j] - qr[j]))
        )
    # an estimate is delivered 1.33 s after its frame, never earlier: with exact keypoints the
    # estimate the controller uses at time t is the true angle of a frame at or before t - 1.33
    moving = np.abs(np.diff(r.theta[:, 0])) > 0
    t_first = r.t_s[1:][moving][0]  # the arm starts at its first tick
    seen = np.abs(r.meas[:, 0] - q0[0]) > 1e-9
    assert r.t_meas_s[seen][0] >= t_first + 1.33 - 1e-9


def test_pid_summary_and_the_readings_verdict():
    from kpwork.stages import control_simulation as study

    rows = []
    for lb, ee, gt in (("paper per degree", 10.0, 9.0), ("paper per radian", 2.0, 3.0)):
        for i in range(3):
            rows.append(
                {
                    "variant": lb,
                    "target": i,
                    "ee_err_cm": ee,
                    "joint_err_deg_mean": gt,
                    "tail_swing_deg": 0.0,
                    "time_to_steady_s": 6.5,
                    "success": i == 0,
                    **{f"err_gt_deg_j{j}": gt for j in range(1, 5)},
                    **{f"err_meas_deg_j{j}": gt / 2 for j in range(1, 5)},
                }
            )
    t = study.pid_summary(pd.DataFrame(rows))
    assert list(t.index) == ["paper per degree", "paper per radian", "seed 002"]
    assert t.loc["seed 002", "err_gt_deg_j4"] == 7.367 and t.loc["seed 002", "moves"] != 3
    assert t.loc["paper per radian", "success_rate"] == pytest.approx(1 / 3)
    v = study.reading_verdict(t)
    # the thesis's eleven figures (success, error, time and Table 5.1's eight); a tie on time;
    # per radian closer on the error, per degree on theta_4's 7.37 deg (nearer 9 than 3)
    assert v.loc["time_to_steady_s", "paper per degree"] == 0.0
    assert v.loc["ee_err_cm", "closer"] == "paper per radian"
    assert v.loc["err_gt_deg_j4", "closer"] == "paper per degree"
    assert v.loc["time_to_steady_s", "closer"] == "tie"  # both 6.5 s: neither is closer
    assert len(v) == 11


def test_pid_metrics_name_each_reading_and_keep_the_earlier_keys(setup_smoke):
    from kpwork.stages import control_simulation as study

    P, _ = setup_smoke
    rows = []
    for k, lb in enumerate(["paper per degree", "paper per radian", "latency-aware"]):
        for i in range(2):
            rows.append(
                {
                    "variant": lb,
                    "target": i,
                    "ee_err_cm": float(k),
                    "success": k == 2,
                    "joint_err_deg_mean": 1.0,
                    "tail_swing_deg": 0.0,
                    "time_to_steady_s": 5.0 + k,
                    **{f"err_gt_deg_j{j}": j for j in range(1, 5)},
                    **{f"err_meas_deg_j{j}": 0.5 for j in range(1, 5)},
                }
            )
    df = pd.DataFrame(rows)
    m = study.pid_metrics(P, df, study.reading_verdict(study.pid_summary(df)))
    assert m["pid_success_rate_latency_aware_heldout"] == 1.0 and m["pid_heldout_moves"] == 2
    assert m["pid_ee_err_cm_mean_heldout_per_radian"] == 1.0
    assert m["pid_time_s_mean_heldout_per_degree"] == 5.0
    assert m["pid_ss_err_gt_deg_j3_heldout_per_radian"] == 3.0
    assert m["motor_rate_source_urdf_velocity"] == 1.0
    assert m["motor_rate_source"] == "urdf_velocity"
    # the earlier names follow pid_gain_unit
    assert m["pid_ee_err_cm_mean"] == 0.0 and m["pid_success_rate_latency_aware"] == 1.0
    m_rad = study.pid_metrics(
        _with(P, pid_gain_unit="rad"), df, study.reading_verdict(study.pid_summary(df))
    )
    assert m_rad["pid_ee_err_cm_mean"] == 1.0
    assert study.pid_readings(P)["latency-aware"] == ("smith", P.la_gain_unit)


# ----------------------------------------------------------------------------- seed 000 Table I


def _servo_rows(rng, n, shift=0.0, settle_nan=()):
    rise = rng.normal(1.0, 0.2, n)
    rows = [
        {
            "rise_s": rise[i] + shift,
            "settling_s": np.nan if i in settle_nan else 2 * rise[i] + shift,
            "ee_rise_s": rise[i],
            "ee_settling_s": 2 * rise[i],
            "overshoot_pct": 3.0,
            "final_rms_px": 0.1,
            "success": i != 0,
            "settled_2pct": i not in settle_nan,
        }
        for i in range(n)
    ]
    return pd.DataFrame(rows)


def test_table_i_calls_a_difference_inside_the_spread_and_a_paired_shift_systematic():
    from kpwork.stages import control_simulation as study

    n = 20
    prior = _servo_rows(np.random.default_rng(0), n, settle_nan=(3,))
    same = study.compare_servo(prior, prior.copy())
    assert (same["diff"].fillna(0) == 0).all() and same.inside_spread.all()
    assert not same.systematic.any()
    # every target 0.05 s slower: far inside the 0.2 s spread over the targets, but the
    # same shift on every paired move
    small = study.compare_servo(prior, _servo_rows(np.random.default_rng(0), n, 0.05, (3, 5)))
    r = small.loc["system rise time (s)"]
    assert r["diff"] == pytest.approx(0.05) and r.paired_diff_mean == pytest.approx(0.05)
    assert r.inside_spread and r.systematic
    assert r.verdict == "inside the spread over targets (systematic when paired)"
    s = small.loc["system settling time (s)"]  # NaN where a run never settled
    assert s.prior_n == n - 1 and s.proposed_n == n - 2 and s.paired_n == n - 2
    # a shift of two spreads lies outside
    big = study.compare_servo(prior, _servo_rows(np.random.default_rng(0), n, 1.0))
    assert not big.loc["system rise time (s)"].inside_spread
    assert big.loc["system rise time (s)"].verdict == "outside the spread over targets"
    # unpaired noise as large as the spread: a difference of the means inside it, not
    # systematic
    other = study.compare_servo(prior, _servo_rows(np.random.default_rng(1), n))
    o = other.loc["system rise time (s)"]
    assert o.inside_spread and not o.systematic
    with pytest.raises(ValueError, match="pairs the same moves"):
        study.compare_servo(prior, prior.iloc[:-1])


def test_tables_i_and_ii_set_the_paper_beside_as_context():
    from kpwork.stages import control_simulation as study

    prior = _servo_rows(np.random.default_rng(0), 20)
    t1 = study.table_i(prior, prior)
    assert list(t1.columns[:2]) == ["prior (clean)", "proposed (learned)"]
    assert t1.loc["system settling time (s)", "seed 000 prior method (context)"] == "11.3 ± 2.4"
    assert t1.loc["overshoot (%)", "seed 000 proposed (context)"] == "3.43 ± 3.3"
    assert t1.loc["final RMS error (px)", "seed 000 proposed (context)"] == "not reported"
    t2 = study.table_ii(prior.iloc[:5], prior.iloc[:5])
    assert t2.loc["end effector settling time (s)", "seed 000 proposed (context)"] == "9 ± 0.1"
    assert "seed 000 prior method (context)" not in t2.columns  # the seed ran it for one


def test_comparison_metrics_name_both_methods_and_the_repeat_spread():
    from kpwork.stages import control_simulation as study

    prior = _servo_rows(np.random.default_rng(0), 20, settle_nan=(2,))
    proposed = _servo_rows(np.random.default_rng(0), 20, 0.5)
    rp, rq = prior.iloc[:5], proposed.iloc[:5]
    m = study.comparison_metrics(prior, proposed, rp, rq)
    assert m["vs_success_rate_prior"] == m["vs_success_rate_proposed"] == 0.95
    assert m["vs_rise_s_mean_proposed"] - m["vs_rise_s_mean_prior"] == pytest.approx(0.5)
    assert m["vs_rise_s_diff"] == pytest.approx(0.5)
    assert m["vs_settling_s_mean_prior"] == pytest.approx(prior.settling_s.mean())  # settled
    assert m["vs_rise_s_std_prior"] == pytest.approx(rp.rise_s.std())  # the repeats' spread
    assert m["vs_repeats_settled_prior"] == 4.0 and m["vs_repeats_settled_proposed"] == 5.0
    assert m["vs_rise_s_targets_std_proposed"] == pytest.approx(proposed.rise_s.std())
    assert m["vs_overshoot_pct_diff_inside_spread"] == 1.0
    assert m["vs_targets_compared"] == 20.0 and m["vs_repeats_compared"] == 5.0
    assert all(np.isfinite(v) for v in m.values())


def test_the_prior_perception_draws_the_proposed_ones_noise(setup_smoke):
    from kpwork.params import ParamsError
    from kpwork.stages import control_simulation as study

    P, _ = setup_smoke
    proposed, prior = study.servo_perceptions(P)
    assert prior.kind == proposed.kind == "projected_noise"  # no checkpoints in the fixture
    uv = np.zeros((4, 2))
    for key in ((0, 0), (0, 7), (2, 1)):
        a = proposed.for_move(key)(None, uv)[0]
        b = prior.for_move(key)(None, uv)[0]
        assert np.array_equal(a, b) and np.abs(a).max() > 0
    assert not np.array_equal(
        proposed.for_move((0, 0))(None, uv)[0], proposed.for_move((2, 0))(None, uv)[0]
    )
    with pytest.raises(ParamsError, match="detector_panda_prior_path"):
        study.servo_perceptions(_with(P, detector_panda_prior_path=P.detector_panda_path))


def test_the_prior_runs_are_the_proposed_moves_with_the_proposed_noise(setup_smoke):
    # as notebook 07 runs them: the same pairs and streams; without checkpoints both
    # perceptions are projected truth + noise, so the two studies must agree to the bit,
    # rendered or not
    from kpwork.stages import control_simulation as study

    P, S = setup_smoke
    pairs = study.valid_pairs(S, "panda", 2, P.vs_offset_rad, P.margin_px, np.random.default_rng(5))
    cfg = cs.VSConfig(**{**S.vs_cfg.__dict__, "horizon_s": 1.0})
    proposed, prior = study.servo_perceptions(P)
    (a, _, _), (b, _, _), (c, _, _) = study.vs_studies(
        S,
        [
            study.VSJob("proposed", pairs, proposed, cfg, True, stream=0),
            study.VSJob("prior", pairs, prior, cfg, False, stream=0),
            study.VSJob("prior, other stream", pairs, prior, cfg, False, stream=2),
        ],
    )
    cols = [c for c in a.columns if c != "case"]
    pd.testing.assert_frame_equal(a[cols], b[cols], check_exact=True)
    assert not np.array_equal(a.final_rms_px.to_numpy(), c.final_rms_px.to_numpy())
    m = study.perception_metrics(P, proposed, proposed, prior)
    assert m["perception_vs_prior_detector"] == 0.0
    assert m["perception_vs_prior_noise_px"] == P.vs_noise_px
