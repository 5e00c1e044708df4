"""Controllers of notebook 07: properties that could fail."""

import control as ct
import numpy as np
import pytest

from kpwork import control as ctl


def test_broyden_update_satisfies_the_secant_condition():
    rng = np.random.default_rng(0)
    for _ in range(20):
        J = rng.normal(size=(8, 3))
        dq, ds = rng.normal(size=3), rng.normal(size=8)
        J1 = ctl.broyden_update(J, dq, ds)
        np.testing.assert_allclose(J1 @ dq, ds, atol=1e-10)
        # rank-one: directions orthogonal to dq are untouched
        v = np.cross(dq, rng.normal(size=3))
        np.testing.assert_allclose(J1 @ v, J @ v, atol=1e-10)
    with pytest.raises(ValueError, match="dq is zero"):
        ctl.broyden_update(J, np.zeros(3), ds)


@pytest.mark.parametrize("kind", ["broyden", "rls"])
def test_a_missed_feature_leaves_only_its_own_rows_unchanged(kind):
    rng = np.random.default_rng(3)
    J0 = rng.normal(size=(8, 3))
    J0[6:] = np.nan  # a keypoint missed during exploration
    full, part = ctl.make_estimator(kind, J0), ctl.make_estimator(kind, J0)
    dq, ds = rng.normal(size=3), rng.normal(size=8)
    miss = ds.copy()
    miss[2:4] = np.nan  # a keypoint missed in this frame
    assert full.update(dq, ds) and part.update(dq, miss)
    np.testing.assert_array_equal(part.J[2:4], J0[2:4])
    np.testing.assert_allclose(part.J[[0, 1, 4, 5]], full.J[[0, 1, 4, 5]], atol=1e-12)
    assert np.isnan(part.J[6:]).all() and np.isnan(full.J[6:]).all()
    assert not (part.J[[0, 1, 4, 5]] == J0[[0, 1, 4, 5]]).all()
    all_missed = np.full(8, np.nan)
    assert not part.update(dq, all_missed)


def test_servoing_goes_on_without_a_keypoint_missed_from_the_start():
    # the perception never finds keypoint 2: its Jacobian rows are NaN from the exploration
    # on, which must not read as a blown-up estimate; the other three keypoints servo
    from kpwork import control_sim as cs
    from kpwork import geometry as geo
    from kpwork import kinematics as kin
    from kpwork import robots
    from kpwork.camera import Camera

    spec = robots.load_spec("panda")
    cam = Camera(
        K=[[459.3, 0, 319.4], [0, 459.2, 240.3], [0, 0, 1]],
        dist=[0.0] * 5,
        T_cam_world=geo.inverse(geo.look_at([0.0, -1.3, 0.5], [0.0, 0.0, 0.45])),
    )
    model = kin.ProjectionModel(cam, cs.T_cam_base(cam, spec), kin.chain_from_spec(spec))

    class Blind(cs.Perception):
        def __call__(self, rgb, uv_true):
            uv, vis = super().__call__(rgb, uv_true)
            vis[2] = False
            return uv, vis

    q_ref = np.array([0.3, -0.4, 0.5])
    q0 = q_ref + np.array([0.25, -0.2, 0.2])
    cfg = cs.VSConfig(gain=1.2, horizon_s=10.0)
    run = cs.vs_run(model, q0, q_ref, cfg, Blind(None, 0.0, 0.0, np.random.default_rng(0)))
    assert not run.metrics["safety_stop"]
    assert np.isnan(run.s_meas[:, 2]).all()
    np.testing.assert_allclose(run.q[-1], q_ref, atol=2e-3)


def test_rls_converges_to_a_known_linear_map():
    rng = np.random.default_rng(1)
    J_true = rng.normal(scale=100, size=(8, 3))
    est = ctl.RLSJacobian(np.zeros((8, 3)), forgetting=0.98)
    for _ in range(300):
        dq = rng.normal(scale=0.05, size=3)
        est.update(dq, J_true @ dq + rng.normal(scale=0.1, size=8))
    assert np.abs(est.J - J_true).max() < 0.05 * np.abs(J_true).max()
    with pytest.raises(ValueError, match="forgetting"):
        ctl.RLSJacobian(np.zeros((2, 2)), forgetting=1.5)


def test_exploratory_jacobian_recovers_a_linear_map():
    J = np.arange(12.0).reshape(4, 3)
    s0 = np.ones(4)
    moved = [s0 + J[:, j] * 0.1 for j in range(3)]
    np.testing.assert_allclose(ctl.exploratory_jacobian(s0, moved, 0.1), J)


def test_deadband_saturation_backlash():
    x = np.array([-300.0, -60.0, -49.9, 0.0, 49.9, 50.0, 60.0, 300.0])
    np.testing.assert_allclose(ctl.deadband(x, 50.0), [-250, -10, 0, 0, 0, 0, 10, 250])
    np.testing.assert_allclose(ctl.saturate(x, 200.0), [-200, -60, -49.9, 0, 49.9, 50, 60, 200])
    b = ctl.Backlash(0.2, 0.0)
    assert b(0.05)[()] == 0.0  # inside the play: the joint does not move
    assert b(0.3)[()] == pytest.approx(0.2)  # pushed: lags by half the gap
    assert b(0.2)[()] == pytest.approx(0.2)  # reversing: play first
    assert b(0.0)[()] == pytest.approx(0.1)
    m = ctl.MotorModel(0.01, 45.0, 255.0)
    np.testing.assert_allclose(m.rate([40.0, 100.0, 400.0]), [0.0, 0.55, 2.1])


def test_algorithm2_as_written_in_the_thesis():
    pwm = np.array([10.0, 35.0, -40.0, 120.0, 35.0, -60.0])
    err = np.array([0.1, 0.2, -0.2, 0.5, 0.01, -0.04])
    np.testing.assert_allclose(ctl.algorithm2(pwm, err), [0, 50, -50, 120, 0, 0])
    # line 22 taken literally also stops any joint with a negative error
    np.testing.assert_allclose(
        ctl.algorithm2(pwm, err, literal_tolerance=True), [0, 50, 0, 120, 0, 0]
    )


def test_pid_integral_is_clamped():
    pid = ctl.JointPID([1.0], [10.0], [0.0], limit=5.0)
    for _ in range(100):
        out = pid(np.array([10.0]), np.array([0.0]), 0.1)
    assert out[0] == pytest.approx(5.0)
    # anti-windup: once the error reverses the output leaves the limit at once
    out = pid(np.array([0.0]), np.array([1.0]), 0.1)
    assert out[0] < 5.0


def _delayed_loop(smith: bool, delay_s=1.33, T=40.0):
    """Integrating joint with a dead time and P control; returns the true angle."""
    dt, kp = 0.2, 1.2  # rad/s per rad: unstable with this delay without compensation
    n = int(round(delay_s / dt))
    model = ctl.MotorModel(1.0, 0.0, 1e9)  # rate = u
    sp = ctl.SmithPredictor(model, [0.0], n, [1.0], [1.0]) if smith else None
    y, ref, hist, out = 0.0, 1.0, [0.0] * (n + 1), []
    for _ in range(int(T / dt)):
        meas = hist[-(n + 1)]
        est = sp.predict(np.array([meas]))[0] if smith else meas
        u = kp * (ref - est)
        if smith:
            sp.advance(np.array([u]), dt)
        y += u * dt
        hist.append(y)
        out.append(y)
    return np.array(out)


def test_smith_predictor_removes_the_oscillation_of_a_delayed_loop():
    plain, smith = _delayed_loop(False), _delayed_loop(True)
    tail = slice(-50, None)
    assert np.ptp(plain[tail]) > 0.5  # the delayed P loop oscillates (growing)
    assert np.ptp(smith[tail]) < 1e-3 and abs(smith[-1] - 1.0) < 1e-3


def test_polar_gains_condition_is_enforced():
    for k in [(0.0, 2.0, -0.5), (1.0, 2.0, 0.1), (1.0, 0.8, -0.5)]:
        with pytest.raises(ValueError, match="stability condition"):
            ctl.PolarController(*k)
    with pytest.raises(ValueError, match="k_alpha - k_rho"):
        ctl.PolarController(1.0, 0.8, -0.5)


@pytest.mark.parametrize(
    "start", [(-0.8, 0.2, 0.1), (-0.6, -0.3, -0.2), (0.5, 0.2, 0.0), (-1.0, 0.0, 0.0)]
)
def test_polar_docking_converges_from_noise_free_poses(start):
    c = ctl.PolarController(0.5, 1.5, -0.4, v_max=0.3, omega_max=1.0)
    p = np.array(start, float)
    for _ in range(1500):
        p = ctl.unicycle_step(p, *c(p), 0.05)
    assert np.hypot(p[0], p[1]) < 1e-3 and abs(p[2]) < np.radians(0.5)


def test_unicycle_step_matches_fine_euler():
    p0 = np.array([0.1, -0.2, 0.3])
    p = p0.copy()
    for _ in range(10000):
        p = p + 1e-4 * np.array([0.4 * np.cos(p[2]), 0.4 * np.sin(p[2]), 0.7])
    np.testing.assert_allclose(ctl.unicycle_step(p0, 0.4, 0.7, 1.0), p, atol=1e-4)


def test_step_info_agrees_with_a_first_order_response():
    tau = 0.8
    t = np.linspace(0, 10, 20001)
    m = ctl.step_metrics(t, 1 - np.exp(-t / tau), yfinal=1.0)
    assert m["rise_s"] == pytest.approx(tau * np.log(9), abs=1e-3)
    assert m["settling_s"] == pytest.approx(-tau * np.log(0.02), abs=1e-3)
    assert m["settling_5pct_s"] == pytest.approx(-tau * np.log(0.05), abs=1e-3)
    assert m["overshoot_pct"] == pytest.approx(0.0, abs=1e-9)
    # a response that never gets there has no figures
    assert np.isnan(ctl.step_metrics(t, 0.5 * (1 - np.exp(-t)), yfinal=1.0)["rise_s"])


def test_step_metrics_reads_the_response_against_its_own_final_value():
    # a second-order system of DC gain 2.5: step_info on the system itself is the reference
    sys = ct.tf([2.5 * 0.7], [1.0, 1.0, 0.7])
    t = np.linspace(0, 40, 40001)
    _, y = ct.step_response(sys, t)
    ref = ct.step_info(sys, T=t, SettlingTimeThreshold=0.02)
    for yfinal in (2.5, "final"):
        m = ctl.step_metrics(t, y, yfinal=yfinal)
        assert m["rise_s"] == pytest.approx(ref["RiseTime"], abs=2e-3)
        assert m["overshoot_pct"] == pytest.approx(ref["Overshoot"], rel=1e-3)
        assert m["settling_s"] == pytest.approx(ref["SettlingTime"], abs=2e-3)
    assert 5 < ref["Overshoot"] < 20
    # read against 1.0 the same response looks like a huge overshoot: why yfinal has no default
    assert ctl.step_metrics(t, y, yfinal=1.0)["overshoot_pct"] > 100
    with pytest.raises(TypeError, match="yfinal"):
        ctl.step_metrics(t, y)
    with pytest.raises(ValueError, match="yfinal"):
        ctl.step_metrics(t, y, yfinal="last")


def test_quad_corners_of_a_rendered_logo_match_the_projected_corners():
    from kpwork import control_sim as cs
    from kpwork import docking as dk
    from kpwork import geometry as geo

    cam = dk.c920(935.0, 933.0, 482.0, 357.5)
    tgt, Tbc = dk.Target(), dk.T_base_cam(0.45)
    T_wb = dk.T_world_base(0.1, 0.8, dk.facing_yaw(0.1, 0.8))
    with dk.DockScene(tgt, husky=False) as sc:
        fr = sc.render(cam, T_wb @ Tbc)
        est = np.concatenate([cs.quad_corners(fr.seg, b) for b in sc.logo_ids])
    true = cam.project_cam(
        geo.transform_points(dk.T_cam_board_at(T_wb, tgt, Tbc), tgt.object_points("corners"))
    )
    assert np.abs(est - true).mean() < 0.5 and np.abs(est - true).max() < 1.5


def test_fallback_perception_says_what_it_is(tmp_path):
    from kpwork import control_sim as cs

    rng = np.random.default_rng(0)
    p = cs.Perception(str(tmp_path / "missing.pt"), 2.0, 0.5, rng)
    assert p.kind == "projected_noise" and "no detector checkpoint" in p.why
    uv, vis = p(None, np.zeros((4, 2)))
    assert vis.all() and 0.5 < uv.std() < 4.0
    assert cs.Perception(None, 0.0, 0.5, rng).kind == "ground_truth"


def test_camera_noise_reaches_the_detector_and_repeats_with_the_seed():
    from kpwork import control_sim as cs

    class Echo:  # a stand-in detector: keypoint 0 at the frame's mean level, so noise shows
        def __init__(self):
            self.frames = []

        def predict(self, rgb):
            self.frames.append(rgb)
            return np.array([[rgb.mean(), 0.0, 1.0]])

    frame = np.full((48, 64, 3), 128, np.uint8)
    frame[:, :8] = 254  # near the top: clipping must keep uint8
    runs = []
    for seed in (1, 1, 2):
        p = cs.Perception(None, 0.0, 0.5, np.random.default_rng(seed), image_noise_dn=2.0)
        p.detector, p.kind = Echo(), "detector"
        p(frame, np.zeros((1, 2)))
        got = p.detector.frames[0]
        assert got.dtype == np.uint8 and got.shape == frame.shape
        assert got[:, :8].min() > 240  # clipped at 255, not wrapped round to small values
        d = got[:, 8:].astype(float) - 128
        assert abs(d.mean()) < 0.1 and 1.8 < d.std() < 2.2
        runs.append(got)
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    quiet = cs.Perception(None, 0.0, 0.5, np.random.default_rng(0))
    quiet.detector, quiet.kind = Echo(), "detector"
    quiet(frame, np.zeros((1, 2)))
    assert np.array_equal(quiet.detector.frames[0], frame)
    with pytest.raises(ValueError, match="image_noise_dn"):
        cs.Perception(None, 0.0, 0.5, np.random.default_rng(0), image_noise_dn=-1.0)


def test_pid_run_rejects_an_unknown_gain_unit():
    from kpwork import control_sim as cs

    cfg = cs.PIDConfig(gain_unit="grad")
    with pytest.raises(ValueError, match="gain unit"):
        cs.pid_run(None, None, np.zeros(4), np.zeros(4), cfg, "paper", None)


def test_per_degree_gains_are_the_per_radian_gains_times_180_over_pi():
    # the same PID output for an error of 1 deg read per degree as for kp * 180/pi per rad
    a = ctl.JointPID([180.0], [0.0], [0.0], 1e6)
    b = ctl.JointPID([180.0 * np.degrees(1.0)], [0.0], [0.0], 1e6)
    e = np.radians(1.0)
    assert a(np.array([1.0]), np.array([0.0]), 0.2)[0] == pytest.approx(180.0)
    assert b(np.array([e]), np.array([0.0]), 0.2)[0] == pytest.approx(180.0)


def test_latency_aware_pid_corrects_a_stop_its_model_misjudged():
    # a motor model 40 % too fast stops the joints short; the averaged, post-stop estimates
    # then move each one by its remaining error, and every joint ends still near the target
    from dataclasses import replace

    from kpwork import control_sim as cs

    _, model = _excavator_setup()
    q0 = np.zeros(4)
    q_ref = np.array([0.25, -0.2, 0.3, -0.25])
    cfg = _misjudging_model_config()
    truth = cs.Perception(None, 0.0, 0.0, np.random.default_rng(0))
    fixed = cs.pid_run(model, model, q0, q_ref, cfg, "smith", truth)
    once = cs.pid_run(model, model, q0, q_ref, replace(cfg, la_resume_rad=0.5), "smith", truth)
    err_fixed = np.abs(fixed.theta[-1] - q_ref)
    err_once = np.abs(once.theta[-1] - q_ref)
    assert err_once.max() > 0.03  # stopped short by the model's error
    assert err_fixed.max() <= cfg.la_resume_rad
    assert fixed.metrics["tail_swing_deg"] < 0.05
    # the same correction is gated by the estimate's own uncertainty (la_resume_z): an error
    # model that trusts the keypoints to 0.05 px lets it through, one of 50 px holds it
    from kpwork import pose

    z = replace(cfg, la_resume_z=2.0)
    K = model.chain.n_keypoints
    sharp = cs.pid_run(
        model,
        model,
        q0,
        q_ref,
        z,
        "smith",
        truth,
        error_model=pose.LinkErrorModel(np.full((K, 2), 0.05)),
    )
    blunt = cs.pid_run(
        model,
        model,
        q0,
        q_ref,
        z,
        "smith",
        truth,
        error_model=pose.LinkErrorModel(np.full((K, 2), 50.0)),
    )
    np.testing.assert_allclose(sharp.theta[-1], fixed.theta[-1], atol=1e-3)
    np.testing.assert_allclose(blunt.theta[-1], once.theta[-1], atol=1e-3)


def test_latency_aware_pid_abandons_a_correction_that_went_past():
    # every joint starts at its reference, but for its first 5 s of frames the bucket looks
    # 0.3 rad off (a link moving beside it can do that): the window judges it so and starts
    # an open-loop correction. Fresh estimates then show it passing the reference; with
    # la_abandon_past the correction stops there, without it runs its full 0.3 rad
    from dataclasses import replace

    from kpwork import control_sim as cs
    from kpwork import pose

    _, model = _excavator_setup()
    q_ref = np.array([0.1, 0.0, 0.3, 0.5])

    class BiasedAtFirst:
        needs_image = False

        def __init__(self):
            self.calls = 0

        def __call__(self, rgb, uv_true):
            self.calls += 1
            vis = np.ones(len(uv_true), bool)
            if self.calls > 25:  # 5 s at 5 Hz
                return np.array(uv_true, float), vis
            q = pose.track_joint_angles(uv_true, vis, model, q_ref).theta  # exact keypoints
            return model(q + np.array([0.0, 0.0, 0.0, 0.3]))[0], vis

    cfg = cs.PIDConfig(
        motor_rate_per_pwm=2e-4,
        la_tol_rad=0.01,
        la_resume_rad=0.02,
        la_resume_window_s=2.0,
        la_filter_cutoff_hz=0.3,
        horizon_s=30.0,
        backlash_rad=0.0,
        la_abandon_past=True,
    )
    stops = cs.pid_run(model, model, q_ref, q_ref, cfg, "smith", BiasedAtFirst())
    runs = cs.pid_run(
        model, model, q_ref, q_ref, replace(cfg, la_abandon_past=False), "smith", BiasedAtFirst()
    )
    far = [np.abs(r.theta[:, 3] - q_ref[3]).max() for r in (stops, runs)]
    assert far[1] > 0.25  # the full correction, the wrong way
    assert far[0] < 0.6 * far[1]
    assert np.abs(stops.theta[:, :3] - q_ref[:3]).max() < 1e-9  # the others never moved
    assert np.abs(stops.theta[-1, 3] - q_ref[3]) < np.abs(runs.theta[-1, 3] - q_ref[3])


def _misjudging_model_config():
    """A slow motor and a latency-aware variant whose model is 40 % too fast (so it stops the
    joints short), with a short judging window and no backlash."""
    from kpwork import control_sim as cs

    return cs.PIDConfig(
        motor_rate_per_pwm=2e-4,
        la_tol_rad=0.01,
        la_resume_rad=0.02,
        la_resume_window_s=2.0,
        la_filter_cutoff_hz=0.3,
        horizon_s=45.0,
        model_rate_rel_err=0.4,
        backlash_rad=0.0,
    )


def _excavator_setup():
    from kpwork import control_sim as cs
    from kpwork import geometry as geo
    from kpwork import kinematics as kin
    from kpwork import robots
    from kpwork.camera import Camera

    spec = robots.load_spec("excavator")
    cam = Camera(
        K=[[459.3, 0, 319.4], [0, 459.2, 240.3], [0, 0, 1]],
        dist=[0.0] * 5,
        T_cam_world=geo.inverse(geo.look_at([0.0, -2.0, 0.4], [0.0, 0.0, 0.4])),
    )
    return spec, kin.ProjectionModel(cam, cs.T_cam_base(cam, spec), kin.chain_from_spec(spec))


@pytest.mark.parametrize("variant", ["paper", "smith"])
def test_pid_stops_the_arm_when_its_estimate_goes_stale(variant):
    # the detector goes blind 2 s into a move: every later solve fails. With the stale stop
    # the arm halts about stale_stop_s + latency later; without it the PID drives on, on the
    # frozen estimate, for the rest of the horizon
    from dataclasses import replace

    from kpwork import control_sim as cs

    _, model = _excavator_setup()

    class GoesBlind:
        needs_image = False

        def __init__(self):
            self.calls = 0

        def __call__(self, rgb, uv_true):
            self.calls += 1
            vis = np.full(len(uv_true), self.calls <= 10)  # 10 frames at 5 Hz: 2 s
            return np.array(uv_true, float), vis

    q0, q_ref = np.zeros(4), np.array([0.3, 0.3, -0.3, 0.3])
    cfg = cs.PIDConfig(motor_rate_per_pwm=4e-4, horizon_s=20.0, stale_stop_s=1.0)
    stop = cs.pid_run(model, model, q0, q_ref, cfg, variant, GoesBlind())
    drive = cs.pid_run(
        model, model, q0, q_ref, replace(cfg, stale_stop_s=0.0), variant, GoesBlind()
    )
    # blind from the 11th frame (t = 2 s); seen by the controller a latency later; stopped
    # after 5 stale deliveries: by t = 2 + 1.33 + 1 s, within a tick
    t_stop = 2.0 + cfg.latency_s + cfg.stale_stop_s + 1.0 / cfg.fs_hz
    after = stop.t_meas_s >= t_stop
    assert np.all(stop.pwm[after] == 0.0)
    assert stop.metrics["blind_stop_s"] >= cfg.horizon_s - t_stop - 0.01
    assert np.ptp(stop.theta[stop.t_s >= t_stop], axis=0).max() < 1e-3
    assert drive.metrics["blind_stop_s"] == 0.0
    assert np.abs(drive.pwm[drive.t_meas_s >= t_stop]).max() > 0.0
    moved_on = np.abs(drive.theta[-1] - drive.theta[int(t_stop * cfg.plant_hz)]).max()
    assert moved_on > 0.1  # rad: the frozen estimate kept a joint driving


def test_servo_targets_stay_inside_the_sample_range():
    # a start offset by up to offset_rad from a reference near the range's edge must not leave
    # the range (the robot's limits, and where its detector was trained)
    from kpwork import control_sim as cs

    spec, _ = _excavator_setup()

    class AllOk:
        def ok(self, q):
            return True

    pairs = cs.vs_targets(AllOk(), spec, 200, 0.6, np.random.default_rng(0))
    lo, hi = spec.sample_range[:, 0], spec.sample_range[:, 1]
    q0 = np.array([p[0] for p in pairs])
    qr = np.array([p[1] for p in pairs])
    assert np.all((q0 >= lo) & (q0 <= hi)) and np.all((qr >= lo) & (qr <= hi))
    assert np.all(np.abs(q0 - qr) <= 0.6)
    assert np.all(np.linalg.norm(q0 - qr, axis=1) >= 0.3)
    # the offsets still reach the range's ends, not only its middle
    assert np.all(q0.min(axis=0) < lo + 0.1 * (hi - lo))
    assert np.all(q0.max(axis=0) > hi - 0.1 * (hi - lo))


def test_ambiguous_joints_marks_the_suffix_a_hidden_keypoint_leaves_without_redundancy():
    from kpwork import control_sim as cs

    _, model = _excavator_setup()
    chain = model.chain
    K = chain.n_keypoints
    every = np.ones(K, bool)
    assert not cs.ambiguous_joints(chain, every).any()
    stick_hidden = every.copy()
    stick_hidden[2] = False  # the stick's keypoint: stick and bucket from the bucket's alone
    np.testing.assert_array_equal(cs.ambiguous_joints(chain, stick_hidden), [0, 0, 1, 1])
    bucket_hidden = every.copy()
    bucket_hidden[3] = False  # nothing at all on the bucket joint
    np.testing.assert_array_equal(cs.ambiguous_joints(chain, bucket_hidden), [0, 0, 0, 1])


def test_a_hidden_stick_keypoint_leaves_two_exact_branches():
    # the premise of ambiguous_joints: with the stick's keypoint hidden, the stick and bucket
    # angles are an exact two-link solve of the bucket's keypoint, and a second, mirror
    # solution fits the same pixels as well (found from warm starts away from the truth)
    from kpwork import pose

    _, model = _excavator_setup()
    q = np.array([0.1, 0.3, 0.5, 0.9])
    uv = model(q)[0]
    vis = np.array([True, True, False, True])
    sols = []
    for d3 in np.linspace(-1.5, 1.5, 7):
        for d4 in np.linspace(-2.0, 2.0, 9):
            try:
                s = pose.track_joint_angles(uv, vis, model, q + [0, 0, d3, d4])
            except pose.PoseError:
                continue
            if s is not None and np.nanmax(np.abs(s.residuals_px)) < 1e-4:
                sols.append(s.theta)
    sols = np.array(sols)
    assert np.abs(sols - q).max(axis=1).min() < 1e-5  # the truth is among them
    far = np.abs(sols[:, 2:] - q[2:]).max(axis=1) > 0.05
    assert far.any()  # and another exact fit of the same pixels
    np.testing.assert_allclose(sols[far][:, :2], np.tile(q[:2], (far.sum(), 1)), atol=1e-5)


def test_dead_reckoning_takes_no_correction_from_an_ambiguous_joint():
    # the stick's keypoint hidden in every frame and a motor model 40 % too fast: the swing
    # and boom stop short and are corrected on their (unambiguous) estimates; the stick and
    # bucket follow the motor model only, so they keep the model's error, where without the
    # rule the frame's exact solve corrects them too
    from dataclasses import replace

    from kpwork import control_sim as cs

    _, model = _excavator_setup()

    class StickHidden:
        needs_image = False

        def __call__(self, rgb, uv_true):
            vis = np.ones(len(uv_true), bool)
            vis[2] = False
            return np.array(uv_true, float), vis

    q0 = np.zeros(4)
    q_ref = np.array([0.25, -0.2, 0.3, -0.25])
    cfg = _misjudging_model_config()
    dr = cs.pid_run(
        model, model, q0, q_ref, replace(cfg, la_dead_reckon=True), "smith", StickHidden()
    )
    off = cs.pid_run(model, model, q0, q_ref, cfg, "smith", StickHidden())
    err_dr, err_off = np.abs(dr.theta[-1] - q_ref), np.abs(off.theta[-1] - q_ref)
    assert err_off.max() <= cfg.la_resume_rad  # the exact solve corrects all four
    assert err_dr[:2].max() <= cfg.la_resume_rad  # swing and boom still corrected
    assert err_dr[2:].min() > 0.03  # stick and bucket: the model's error, uncorrected
