# ---
# jupyter:
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 07 · Control simulation: markerless visual servoing, vision-based PID, docking
#
# Each study ends in a closed loop; here the loops are closed in simulation with rendered frames
# in and control out:
#
# * **Seed 000**: adaptive (model-free) image-based visual servoing of the planar Panda from its
#   four keypoints, 20 reference configurations, rise / settling / overshoot (Table I: rise
#   5.85 s, settling 8.31 s, overshoot 3.43 %, gains tuned for the lowest rise time with overshoot
#   ≤ 5 %) and a 5-run repeatability test (Table II). Table I sets the proposed detector (markers
#   inpainted away) beside the prior method's (labels by calibration and kinematics); section 1
#   runs both on the same targets.
# * **Seed 002**: joint-angle PID of the excavator from vision estimates, 1.33 s latency, PWM
#   ±200, motor deadband below 50 with Algorithm 2, 0.7 Hz Butterworth (eq. 5.2): success 88.6 %,
#   1.78 cm, 6.5 s (Table 5.2; CRAVES 59.3 %, 2.66 cm); oscillation of ±4–5° from the latency
#   (Fig. 5.9).
# * **Seed 004**: the robot never docked because its pose estimates were wrong (notebook 06 found
#   why); here it docks with the recommended estimator, and the paper's pipeline is run beside it.
#
# **Perception is pluggable.** Each loop's keypoints come from the trained detector when its
# checkpoint exists (issue 5), otherwise from the true keypoints projected through the camera
# plus Gaussian pixel noise. The setup cell prints which was used; the metrics carry
# `perception_*` keys (1 = detector, 0 = projected truth + noise) and the noise level.
# `detector_passes: coarse_only` runs a hole-mode detector's coarse net alone: notebook 04's
# pass ablation measured the context passes buying little accuracy at three times the time.
# Every frame the detector reads carries the camera's sensor noise (`camera_noise_dn`, 8-bit
# levels, its own random stream): without it a rendered pose is the same frame every time, so
# frames averaged at rest would be one frame and repeated runs one run.
#
# **Each move draws from a stream of its own.** The moves of a study are independent; each is
# one task of `kpwork.parallel` (`workers` processes) and draws its perception noise (and in
# docking its wheel slip) from a generator spawned from the study's seed and the move's key
# (`control_sim.spawn_rng`), so no figure depends on `workers` or on the order the moves ran.
# One stream used to run through the studies in turn, and the camera noise was a rounded float
# draw; it is now the same rounded Gaussian drawn by table from one 16-bit uniform per pixel
# (`control_sim.add_sensor_noise`, 4x faster; it was a quarter of a servo frame's time). The
# figures moved once with the change of draws; the method is the same. A robot at rest is
# rendered once for all the frames read of it (section 1's rest frames, the PID's frames while
# the arm stands still): a render is the same at the same pose, the camera's noise, drawn per
# frame, is what differs. Docking renders only the segmentation its pipelines read.

# %% tags=["parameters"]
# Parameters (papermill overrides these from params/<profile>/07_control_simulation.yaml)
seed = 0
calibration_dir = "data/calibration/default"
detector_panda_path = "data/models/default/detector_panda_learned.pt"
detector_panda_prior_path = "data/models/default/detector_panda_clean.pt"
detector_excavator_path = "data/models/default/detector_excavator_learned.pt"
detector_min_score = 0.0
detector_passes = "coarse_only"
camera_noise_dn = 2.0
render_frames = True
workers = 2
margin_px = 20.0
vs_targets = 20
vs_offset_rad = 0.5
vs_noise_px = 2.0
vs_rate_hz = 10.0
vs_horizon_s = 15.0
vs_dq_max_rad_s = 0.5
vs_joint_tau_s = 0.15
vs_explore_rad = 0.08
vs_update_step_rad = 0.1
vs_estimator = "broyden"
vs_forgetting = 0.95
vs_gain_ladder = [0.3, 0.5, 0.8, 1.2, 1.8, 2.5]
vs_max_overshoot_pct = 5.0
vs_tune_targets = 4
vs_rest_frames = 10
vs_success_px = 3.0
vs_repeats = 5
pid_targets = 40
pid_offset_rad = 0.6
pid_noise_px = 1.0
pid_min_score = 0.3
pid_error_model_frames = 60
pid_latency_s = 1.33
pid_fs_hz = 5.0
pid_horizon_s = 30.0
pid_limit_margin_rad = 0.2
pid_stale_stop_s = 1.0
pid_kp = [180, 180, 180, 180]
pid_ki = [0.5, 0.5, 0.5, 0.8]
pid_kd = [2, 2, 2, 2]
pid_gain_unit = "deg"
pid_pwm_limit = 200.0
pid_tol_rad = 0.05
filter_order = 2
filter_cutoff_hz = 0.7
motor_rate_per_pwm = 0.0019048
motor_rate_source = "urdf_velocity"
motor_deadband_pwm = 45.0
backlash_rad = 0.01
model_rate_rel_err = 0.1
la_tol_rad = 0.01
la_deadband_pwm = 45.0
la_resume_rad = 0.02
la_resume_z = 2.0
la_abandon_past = True
la_dead_reckon = True
la_resume_window_s = 4.0
la_filter_cutoff_hz = 0.3
la_gain_unit = "rad"
pid_motor_rate_sweep = [0.0002, 0.0005, 0.001, 0.0019048, 0.0026]
pid_sweep_targets = 10
pid_success_ee_cm = 2.0
pid_stationary_deg = 0.5
pid_hold_s = 5.0
dock_starts = 10
dock_range_min_m = 0.9
dock_range_max_m = 1.5
dock_lateral_frac = 0.3
dock_yaw_jitter_deg = 3.0
dock_goal_range_m = 0.5
k_rho = 0.5
k_alpha = 1.5
k_beta = -0.4
dock_v_max_m_s = 0.25
dock_omega_max_rad_s = 0.6
dock_rho_align_m = 0.03
dock_control_hz = 10.0
dock_vision_hz = 5.0
dock_horizon_s = 40.0
dock_noise_px = 0.5
dock_max_reproj_px = 3.0
dock_max_lateral_sd_cm = 5.0
dock_odom_noise_rel = 0.05
dock_success_cm = 1.0
dock_success_deg = 1.0
c920_fx_px = 935.0
c920_fy_px = 933.0
c920_cx_px = 482.0
c920_cy_px = 357.5
c920_k1 = 0.08
c920_k2 = -0.2
c920_height_m = 0.45

# %%
import numpy as np
import pandas as pd

from kpwork import control_sim as cs
from kpwork import parallel, params, report
from kpwork.stages import control_simulation as study

STEM = "07_control_simulation"
P = params.validate(STEM, {k: globals()[k] for k in params.keys(STEM)})
S = study.setup(P)
stage = report.Stage(STEM, P)
rng = np.random.default_rng(P.seed)
# visual servoing: the proposed detector and seed 000 Table I's prior one, one noise seed
per_vs, per_prior = study.servo_perceptions(P)
per_pid = cs.Perception(
    P.detector_excavator_path,
    P.pid_noise_px,
    P.pid_min_score,
    np.random.default_rng(P.seed + 11),
    P.detector_passes,
    P.camera_noise_dn,
)
per_gt = cs.Perception(None, 0.0, 0.0, rng)
pd.set_option("display.precision", 3)
print(stage.describe())
print(f"perception, visual servoing: {per_vs.kind} ({per_vs.why})")
print(f"perception, prior method:    {per_prior.kind} ({per_prior.why})")
print(f"perception, excavator PID:   {per_pid.kind} ({per_pid.why})")
print(f"moves run: {parallel.describe(P.workers)}")

# %% [markdown]
# ## 1. Uncalibrated visual servoing of the planar Panda (seed 000)
#
# Features: the four keypoints (8 image coordinates) of the markerless Panda, three active joints.
# The controller knows neither the camera nor the robot model: the image Jacobian starts from
# one small exploratory motion per joint (`vs_explore_rad`) and is then updated online, by
# **Broyden's rank-one secant update** (the main runs, `vs_estimator`) or by **exponentially
# weighted recursive least squares** (the alternative, compared below). Each secant spans at
# least `vs_update_step_rad` of joint motion, so pixel noise does not dominate it. Law:
# `dq/dt = −λ J⁺ (s − s*)`, joints follow through a first-order velocity servo.
#
# The gain λ follows seed 000's rule: the lowest rise time with overshoot ≤ 5 %, tuned on
# separate targets with ground-truth features. Step response: the progress of the true features
# along the initial error, `y = e₀·(e₀ − e)/|e₀|²` (0 at the start, 1 at the goal, above 1 past
# it), from python-control's `step_info` (10–90 % rise, 2 % and 5 % settling), always on the
# *true* keypoints.
#
# **Noise handling (changed after the first default run, where 2 px noise gave 35 % success).**
# (i) While the robot rests (reference image, start, each exploratory motion) `vs_rest_frames`
# frames are averaged, so the reference image no longer carries a single frame's noise (2 px →
# 2/√10 px; a detector's error on a static frame would not average out). (ii) Each Broyden
# secant spans at least `vs_update_step_rad` = 0.1 rad of joint motion (was 0.05): over 0.1 rad
# the features move tens of pixels against ≈3 px of noise in a difference of two frames, so a
# secant is informative. With both, the final true RMS error dropped from ≈2.2 px to ≈0.6 px.
# (iii) **Success** = RMS true feature error over the last second ≤ `vs_success_px`. Settling in
# the 2 % band is no longer part of it and is reported apart (`vs_settled_2pct_rate`;
# `vs_settling_s_mean` averages the runs that settled): the band is 2 % of the initial error,
# 0.6 px for a 28 px step, below the ≈0.5–0.8 px jitter that 2 px frame noise induces through
# the loop, so it measured the noise floor rather than the controller.
#
# **Missed keypoints (2026-12-16).** With a detector, a keypoint the detector scores below
# `detector_min_score` counts as not seen. A keypoint missed in every frame of a rest (the start
# or an exploratory motion) leaves its two Jacobian rows unknown (NaN); the loop read that as a
# blown-up estimate and stopped the robot before it moved: 14 of 20 runs in an earlier
# default run (`vs_success_rate` 0.30). Now such rows are left out of the control law and of the
# updates, and Broyden and RLS update the rows of the features a frame did see. That alone did
# not suffice: the Panda detector scores its end-effector keypoint below 0.3 on 34 % of the
# clean test images (its error there is 6 px, not an outlier), and without that keypoint the
# wrist joint is unobservable. A low-scored detection still serves a servo loop, whose fixed
# point is the reference image's own detections: `detector_min_score` is 0 here (every
# detection is used). In an experiment outside the notebook, four runs that failed at 0.3
# ended at 2.4, 0.54 and 0.94 px with 0.1; the fourth, whose reference image scored the
# end-effector keypoint below 0.1, ended at 0.06 px with 0 (the default run gave 0.90
# success, against 0.30). The excavator's joint-angle solve has its own threshold,
# `pid_min_score` (0.3): with every detection in it, the default run's mean end-effector error
# rose from 1.56 to 2.87 cm, since the excavator detector scores its third keypoint below 0.3
# on 56 % of the clean test images, at 10 px error.

# %%
tune_pairs = study.valid_pairs(S, "panda", P.vs_tune_targets, P.vs_offset_rad, P.margin_px, rng)
gain, tune_rows = cs.tune_gain(
    S.models_true["panda"],
    tune_pairs,
    list(P.vs_gain_ladder),
    S.vs_cfg,
    P.vs_max_overshoot_pct,
)
S.vs_cfg.gain = gain
print(f"tuned gain: {gain:g} 1/s")
pd.DataFrame(tune_rows)

# %%
pairs = study.valid_pairs(S, "panda", P.vs_targets, P.vs_offset_rad, P.margin_px, rng)
cfg_rls = cs.VSConfig(**{**S.vs_cfg.__dict__, "estimator": "rls"})
# the repeatability runs (below) go with these, so that every move shares one pool of workers;
# stream: each study's key for its moves' noise (a detector's runs need different draws)
# the prior method's runs take the proposed ones' streams: the same moves, the same noise draws
(
    (df_vs, runs_vs, vs_hz),
    (df_rls, _, _),
    (df_rep, runs_rep, _),
    (df_gt, runs_gt, _),
    (df_prior, runs_prior, _),
    (df_rep_prior, _, _),
) = study.vs_studies(
    S,
    [
        study.VSJob(per_vs.kind, pairs, per_vs, S.vs_cfg, P.render_frames, stream=0),
        study.VSJob(f"{per_vs.kind}, RLS", pairs, per_vs, cfg_rls, False, stream=1),
        study.VSJob(
            "repeat", [pairs[0]] * P.vs_repeats, per_vs, S.vs_cfg, P.render_frames, stream=2
        ),
        study.VSJob("ground truth", pairs, per_gt, S.vs_cfg, False),
        # rendered only when its detector reads frames (the timing is the proposed runs')
        study.VSJob(f"prior, {per_prior.kind}", pairs, per_prior, S.vs_cfg, False, stream=0),
        study.VSJob(
            "prior, repeat", [pairs[0]] * P.vs_repeats, per_prior, S.vs_cfg, False, stream=2
        ),
    ],
    P.workers,
)
vs_table = study.vs_summary(pd.concat([df_vs, df_gt, df_rls]))
vs_table

# %%
fig = study.plot_vs(runs_vs[0], f"target 1 ({per_vs.kind})")
stage.figure(fig, "vs_target1")

# %% [markdown]
# Repeatability (seed 000 Table II): the same start and reference `vs_repeats` times, with
# fresh perception noise each run (the camera's noise with the detector, the keypoint noise
# without); run above with the other moves of this section.

# %%
df_rep[["rise_s", "settling_s", "settling_5pct_s", "overshoot_pct", "final_rms_px", "success"]].agg(
    ["mean", "std"]
)

# %% [markdown]
# ### Seed 000 Table I: the prior method beside the proposed one
#
# **Prior** (seed 000's earlier pipeline, as DREAM does): a detector trained on images of the
# robot without markers whose labels come from a calibrated camera and the robot model. Here:
# notebook 04's `clean` detector (`detector_panda_prior_path`), trained on the marker-free
# renders with the marker-centre labels. On these renders those labels lie within 0.1 px of
# the true projection (notebook 02's `label_err_mean_px`), as close as labels projected
# through the calibrated camera and the robot model would come (notebook 01's calibration
# errs by less than 1e-4 in focal length): they stand for the labels calibration and
# kinematics give, with the seed's premise (that such labels carry calibration and model
# errors) left out. **Proposed**: the `learned`
# detector (`detector_panda_path`), trained on the marker images with the markers inpainted
# away. Both run the same 20 targets from the same starts, with the same tuned gain and the
# same camera-noise draws (one random stream per move, shared by the two); the proposed runs
# are the ones above. Unlike the seed, both detectors find the same keypoints (the marker
# centres); the seed's prior method found the joint centres.
#
# Mean ± sd over the targets; *proposed − prior* is the difference of the means and, paired
# over the same targets, the mean difference ± two standard errors. A difference *inside the
# spread* is no larger than the larger sd; *systematic when paired* means the paired mean lies
# beyond its two standard errors. Settling is the 2 % band, averaged over the runs that
# settled. The seed's columns are **context**: a real Panda and RealSense D435i, real joint
# dynamics (its rise times are seconds; our simulated joint servo lags by 0.15 s) and, for the
# prior method, other features; they are set beside ours, not compared.

# %%
study.table_i(df_prior, df_vs)

# %% [markdown]
# ### Seed 000 Table II: repeatability, both methods
#
# The first target's start and reference `vs_repeats` times, each run with fresh camera noise,
# the prior method's repeats on the proposed ones' noise streams. The seed ran this test for
# its proposed method only. Rise and settling times are read at the 10 Hz control steps, so
# they move in steps of 0.1 s and a spread below that shows as 0.

# %%
study.table_ii(df_rep_prior, df_rep)

# %% [markdown]
# ## 2. Excavator joint PID under 1.33 s latency (seed 002 ch. 5)
#
# **Loop.** Every `1/pid_fs_hz` s (5 Hz: eq. 5.2's Butterworth is `butter(2, 0.7, fs=5)`) a
# frame is taken, its keypoints go to `kpwork.pose.joint_angles` (warm-started, the
# *calibrated* camera of stage 01), and the estimate reaches the controller `pid_latency_s`
# (1.33 s, "the latency (≈ 1.33 sec) in the joint computation", §5.5.1) after its frame, on the
# first plant tick at or after that time, through the causal Butterworth of eq. 5.2; the
# controller acts at its next 5 Hz tick on the newest estimate that has arrived. A solve that
# lands more than `pid_limit_margin_rad` past the joint limits followed a misdetected keypoint;
# it is solved again without its worst keypoint, and when no such solve stays within, the last
# estimate is kept (`kpwork.pose.track_joint_angles`). Once `pid_stale_stop_s` of delivered
# estimates in a row came from frames whose solve failed, both variants send zero PWM until a
# fresh estimate arrives (the thesis's loop has no such stop; without it, one move of an
# earlier run drove three joints at full PWM for 20 s on a frozen estimate).
#
# **Plant (ours where the thesis gives no number).** Each motor turns its joint at
# `motor_rate_per_pwm` rad/s per PWM above its friction deadband (`motor_deadband_pwm`; the
# thesis: "a deadband at low PWM values (< ±50)"), after saturation at 255, through
# `backlash_rad` of play.
#
# **The motor's speed is fixed before any move is run** (`motor_rate_source`). The thesis
# gives one number for it: Appendix A's URDF limits every joint to 0.4 rad/s. We read that as
# the joint's speed at full drive (PWM 255, the "maximum operation PWM limit"): 0.4 / (255 −
# 45) = 0.0019048 rad/s per PWM, 16.9 °/s at the controller's cap of 200. Why this evidence and
# not the others the thesis offers: Table 5.2's 6.5 s mean time and Fig. 5.9's ±4–5°
# oscillation are outcomes of the very loop whose two readings of the gains are compared below,
# and both depend on the reading (and on moves whose sizes the thesis does not give), so fitting
# the motor to either would decide the comparison before it is run; the success rate is the
# figure to be reproduced. The velocity limit is a property of the arm alone. It is an upper
# reading (a URDF limit is what the joint may do, and MoveIt plans its references within it);
# the sensitivity table below reruns held-out moves from 0.0002 to 0.0026 rad/s per PWM. An
# earlier version of this notebook chose 0.0002, the speed at which the paper's loop matched
# the thesis's 88.6 % success: that made the success rate a fitted figure.

# %%
rate_urdf = study.check_motor_rate(P, S.specs["excavator"])
print(
    f"motor: {P.motor_rate_per_pwm:g} rad/s per PWM from {P.motor_rate_source} "
    f"(URDF: {rate_urdf:.6g}); {np.degrees(P.motor_rate_per_pwm * (P.pid_pwm_limit - P.motor_deadband_pwm)):.1f} deg/s at PWM {P.pid_pwm_limit:g}"
)

# %% [markdown]
# **Two readings of the gains.** The thesis gives kp 180, ki 0.5 (0.8 for θ4), kd 2 without a
# unit, and Algorithm 2's tolerance as "0.05 rad". **Per degree** (PWM per degree of error):
# the PID saturates beyond about 1.1° of error, a near bang-bang loop which, acting on an
# estimate 1.33 s old, runs past the reference and can swing about it (Fig. 5.9's ±4–5°). At 5
# Hz it is also unstable without any latency once rate × kp × 180/π × 0.2 s exceeds 2 (a motor
# rate above about 0.001 rad/s per PWM). **Per radian**: Algorithm 2 zeroes |PWM| < 30, i.e.
# errors below 30/180 rad = 9.5°, and drives 30–50 at 50 PWM, just above the deadband, so a
# joint creeps and can stop several degrees short, inside 9.5° but outside the 0.05 rad
# (2.9°) tolerance, which then never acts. (An earlier version of this notebook argued for
# per degree from Table 5.1's 3.6° measured error for θ4 lying inside 0.05 rad: it does not,
# 3.63° > 2.86°.) Both readings run the same held-out moves below; which one the evidence
# favours is read from all of seed 002's figures at once (success, end-effector error, time,
# and Table 5.1's eight per-joint errors).
#
# **paper**: `simple-pid` (its integral clamped to the output limits) with Algorithm 2 (|PWM| in
# [30, 50) → ±50, below 30 → 0, |error| ≤ 0.05 rad → 0). **latency-aware** (ours): the same PID
# on a Smith-predictor estimate (a motor model with a `model_rate_rel_err` gain error, delayed
# and filtered like the measurement, its own filter cutoff `la_filter_cutoff_hz`), the deadband
# inverted continuously, a finer stop tolerance `la_tol_rad`, gains read per `la_gain_unit`
# (per radian: at the frozen motor speed the per-degree gains are unstable at 5 Hz, above; chosen
# on moves of their own, not the held-out draw); **stop, wait, look, correct**: a joint that
# reached `la_tol_rad` is held and judged again only on estimates made after the stop reached
# the camera and the filter, averaged over `la_resume_window_s`; a mean beyond `la_resume_rad`
# and `la_resume_z` standard deviations of the estimate moves it by that mean on the motor
# model, open loop, abandoned once fresh estimates put it past the reference
# (`la_abandon_past`). A frame whose visible keypoints leave joints without redundancy (the
# stick's keypoint missed: stick and bucket are then an exact two-link solve of the bucket's
# keypoint, with a mirror branch of the same residual) gives those joints no estimate; their
# last one moves as the motor model says (`la_dead_reckon`, `control_sim.ambiguous_joints`).
# It was added after an independent draw of 20 moves (not the held-out one) showed a bucket
# estimate slipping into the mirror branch and rising while the bucket fell.
#
# **Success** (the thesis: "all the joints reach a final angle in close proximity to reach the
# required end effector position and remain stationary thereafter"; it gives no threshold):
# final end-effector error ≤ `pid_success_ee_cm` and every true joint angle moves less than
# `pid_stationary_deg` over the last `pid_hold_s`. The **end effector** is the bucket's tip
# (the URDF's `bucket_tip_link`; the thesis's "end effector position" of the arm), not its
# marker. `time_to_steady_s` is the time after which every joint stays within
# `pid_stationary_deg` of its final angle ("the time taken to achieve steady state conditions
# after a new orientation is broadcasted"). Table 5.1's steady-state errors are the final true
# angle against the reference (`err_gt_deg_j*`, its |θgt − θr|) and the last estimate the
# controller saw (`err_meas_deg_j*`, its |θm − θr|).

# %% [markdown]
# **The detector's errors lie along the links.** Each excavator keypoint sits mid-link on a
# plain bar (it is a marker's centre), so the detector finds it well across the bar and poorly
# along it. The joint solve therefore weights each keypoint by its errors along and across its
# link (`pose.LinkErrorModel`), measured here on `pid_error_model_frames` rendered
# configurations of their own (drawn like the moves, from seed + 2), and the latency-aware
# variant corrects a held joint only by a mean error beyond `la_resume_z` standard deviations of
# that solve. Both variants get the same weighted estimates. Along / across, px:

# %%
err_model = study.fit_error_model(
    S,
    per_pid,
    P.pid_error_model_frames,
    P.pid_offset_rad,
    P.margin_px,
    np.random.default_rng(P.seed + 2),
)
names = S.models_true["excavator"].chain.names
pd.DataFrame(
    err_model.sigma_px, index=names, columns=["along_px", "across_px"]
) if err_model else "no error model (pid_error_model_frames = 0)"

# %% [markdown]
# **How far to trust one judgment.** On as many still configurations again, drawn from seed + 4
# (not the error model's), the solve's error per joint against its own standard deviation: the
# `beyond_*` columns are the chance that one judgment corrects a joint standing at its
# reference away from it.

# %%
calib = study.estimate_calibration(
    S,
    per_pid,
    err_model,
    P.pid_error_model_frames,
    P.pid_offset_rad,
    P.margin_px,
    np.random.default_rng(P.seed + 4),
)
calib if calib is not None else "no error model (pid_error_model_frames = 0)"

# %% [markdown]
# **Held-out moves.** Drawn now, after the motor and every rule above are fixed, from a stream
# of their own (`[seed, 20]`): `pid_targets` moves, each run by the paper's loop under both
# readings and by the latency-aware variant (the same start and reference for all three).
# Moves start and end inside the excavator's `sample_range`: the start is the reference plus a
# uniform offset of up to `pid_offset_rad` per joint, on the part of that interval inside the
# range. The last row is seed 002 (Tables 5.1, 5.2).

# %%
pid_pairs = study.valid_pairs(
    S,
    "excavator",
    P.pid_targets,
    P.pid_offset_rad,
    P.margin_px,
    np.random.default_rng([P.seed, 20]),
)
df_pid, runs_pid, pid_hz = study.pid_study(
    S, pid_pairs, per_pid, study.pid_readings(P), P.render_frames, err_model, workers=P.workers
)
pid_table = study.pid_summary(df_pid)
pid_table.T

# %% [markdown]
# Each reading's distance from seed 002 per figure, and which reading comes closer:

# %%
verdict = study.reading_verdict(pid_table)
print(
    {lb: int((verdict.closer == lb).sum()) for lb in study.READINGS},
    "of",
    len(verdict),
    "figures closer",
)
verdict

# %%
worst = int(df_pid[df_pid.variant == "paper per degree"].tail_swing_deg.idxmax() % len(pid_pairs))
fig = study.plot_pid(runs_pid, worst, 3, f"move {worst + 1}, bucket joint")
stage.figure(fig, "pid_latency")
df_pid

# %% [markdown]
# **Sensitivity to the motor's speed.** The first `pid_sweep_targets` held-out moves again at
# each rate of `pid_motor_rate_sweep`, every reading, true keypoints + `pid_noise_px` noise,
# nothing rendered (its own error model, fitted to that noise). The frozen rate is one row;
# this table was not used to choose it.

# %%
per_sweep = cs.Perception(None, P.pid_noise_px, 0.0, np.random.default_rng(P.seed + 1))
em_sweep = study.fit_error_model(
    S,
    per_sweep,
    P.pid_error_model_frames,
    P.pid_offset_rad,
    P.margin_px,
    np.random.default_rng(P.seed + 3),
)
sweep = study.pid_rate_sweep(
    S,
    pid_pairs[: P.pid_sweep_targets],
    per_sweep,
    list(P.pid_motor_rate_sweep),
    study.pid_readings(P),
    em_sweep,
    workers=P.workers,
)
sweep

# %% [markdown]
# ## 3. Docking with the polar controller (seed 004's board)
#
# A differential-drive base with the C920 of notebook 06 docks to `dock_goal_range_m` in front
# of the board, centred and facing it. Controller (Siegwart & Nourbakhsh): `v = kρ ρ`,
# `ω = kα α + kβ β` with `kρ > 0`, `kβ < 0`, `kα − kρ > 0` (checked), switching to final
# alignment within `dock_rho_align_m`. Each rendered frame gives a pose: **recommended**: the
# twelve logo corners from the rendered masks (`cs.quad_corners`, a stand-in for a corner
# detector) plus `dock_noise_px`, `kpwork.pose.solve_pnp_recommended`, refusing a pose whose
# lateral standard deviation (from the solve's covariance at the solution,
# `cs.lateral_sd_m`) exceeds `dock_max_lateral_sd_cm` (a gate against outliers: a single frame
# at the starts, 0.9-1.5 m away, has a lateral sd of about 2 cm, and a gate at the 1 cm docking
# tolerance stalled 9 of 10 runs there; the precision at the goal comes from the frames near it,
# and `dock_lateral_sd_cm_median` reports what the runs saw); **paper**: the six
# box corners plus the same noise, ITERATIVE, `tvec` read as the position. Odometry (with wheel
# slip) bridges frames and the times the board is out of view.

# %%
starts = cs.dock_starts(
    P.dock_starts,
    (P.dock_range_min_m, P.dock_range_max_m),
    P.dock_lateral_frac,
    P.dock_yaw_jitter_deg,
    rng,
)
df_dock, runs_dock, dock_hz = study.dock_study(S, starts, ["recommended", "paper"], rng, P.workers)
fig = study.plot_dock(runs_dock, P.dock_goal_range_m)
stage.figure(fig, "docking_paths")
dock_table = study.dock_summary(df_dock)
dock_table

# %%
df_dock

# %% [markdown]
# ## Metrics
#
# Targets and paper anchors: `src/kpwork/assets/anchors.yaml`. `vs_*` come from the perception
# named by `perception_vs_detector`; `vs_*_gt` from ground-truth keypoints; `loop_hz` is the
# visual-servoing loop's frames per second (render + perception + Jacobian update + control) in
# one process on this CPU, over the frames of the loop (not the rests before it, several
# readings of one render); `loop_hz_pid` likewise over the PID's frames that were rendered
# (not those of an arm standing still), `loop_hz_dock` over the docking frames (a frame's
# segmentation is all the pipelines read, so only it is rendered).

# %%
metrics = {
    **study.vs_metrics(df_vs, df_gt, df_rls, df_rep, gain),
    **study.pid_metrics(P, df_pid, verdict),
    **study.dock_metrics(df_dock),
    "loop_hz": vs_hz,
    "loop_hz_pid": pid_hz,
    "loop_hz_dock": dock_hz,
    **study.comparison_metrics(df_prior, df_vs, df_rep_prior, df_rep),
    **study.perception_metrics(P, per_vs, per_pid, per_prior),
}
doc = stage.finish(metrics)
report.comparison_table(doc)

# %% [markdown]
# ## Conclusions
#
# Seed 000 Tables I and II, default profile at a4a3d29 (2026-12-24) on notebook 04's detectors
# of 3a54597, under seed 000's protocol: `learned` (proposed) is trained on fills from an
# inpainter that saw no clean render of a labelled configuration (22.8 px mean error on
# notebook 04's cluttered test split), `clean` (prior) on the paired clean renders (0.82 px):
#
# - **The proposed detector does not servo as the prior one does.** Over the same 20 targets,
#   gain and camera noise, prior / proposed: success 1.00 / 0.30; system rise 0.81 ± 0.23 /
#   2.16 ± 2.15 s; settling 1.59 ± 0.35 / 4.94 ± 5.45 s; overshoot 2.30 ± 1.23 / 8.70 ± 18.5 %
#   (the ≤ 5 % bar fails for the proposed one); final RMS error 0.031 / 6.54 px. Success and
#   final error differ beyond the spread and systematically; the times and overshoot differ
#   inside the proposed method's wide spread over targets. Seed 000 found its proposed method
#   "as robust and reliable" as its prior one; its columns are context (a real arm, seconds
#   where ours are tenths).
# - **Repeatability (Table II), both methods.** Five runs of one target: the prior settled all
#   five (rise 0.90 s, settling 2.0 s), the proposed three (rise 2.74 s, settling 13.9 s).
# - **With the paired upper bound** as `learned` (the runs of 13d20bc,
#   docs/findings/prior-vs-proposed-servo.md) the two servoed alike on every figure: what the
#   loop needs is a detector that finds the robot, which the fair fills did not teach.
# - **What this does not show.** Both detectors find the marker centres, and the prior's labels
#   here carry no calibration or model error: the seed's argument against the prior method
#   (its labels inherit calibration errors) is not exercised by this comparison, only the
#   claim that inpainted training data serve the loop as well as clean data.
# - **The excavator's PID on the fair detector** (default, 521b289): the latency-aware variant
#   reached 37 of the 40 held-out moves (0.925, against the ≥ 0.95 aim; 1.08 cm mean
#   end-effector error); the paper's loop reached none under either reading of the gains.
#   `la_dead_reckon` (chosen on draws of their own, `experiments/pid_draw.py`) removed the
#   mirror-branch failures there (0.90 → 0.95 on one draw) but none of the held-out failures
#   was of that kind: they are the bucket's estimate jumping while every keypoint is visible,
#   the detector's bias (docs/findings/control.md).
